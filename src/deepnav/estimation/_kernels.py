"""Compiled filter engine loop (private; its update primitives are in ``_update_kernels``).
The equations are documented in
:mod:`deepnav.estimation.error_model` (F, Q), :mod:`deepnav.estimation.measurements`
(h, H) and :mod:`deepnav.estimation.engine` (loop, feedback); this file only
implements them, exploiting the sparsity of F and of each H row."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..ins._kernels import comp_mats, compensate_nb, mech_step, quat_to_dcm_nb
from ._update_kernels import (_inv_small, apply_feedback, batch_update, joseph_scalar,  # noqa: F401 (re-exported)
                              lever_att_row, phi_step, propagate_cov)
from .constraints import nhc_row, zaru_row, zupt_row
from .error_model import build_F_nb
from .measurements import tight_predict_k_nb


@njit(cache=True)
def run_filter(frame_id, dth_m, dv_m, T, dts, cov_steps,
               r0_i, C_il, r0_n, w_ie_n,
               nav_s, cnt_s, P, x, qpsd, clk_q2,
               pidx, ipos, ivel, iatt, iclk, ptr, cols,
               meas_idx, mode, sat_pos, sat_vel, pr, prr, pr_sig, prr_sig, ch_ok, sys_idx, isb_s,
               c_kind, c_sig, c_res, c_var, c_acc,
               loose_z, loose_sig, gate, huber_k, closed_loop, lever_b,
               out_idx, out_q, out_v, out_r, out_clk, out_p, out_isb, out_g, out_x, out_sig,
               innov, innov_s, accepted, nis, nmeas, pout_idx, out_P,
               record, Phi, rec_Pm, rec_Pp, rec_Phi, rec_dx, rec_q, rec_v, rec_r, rec_clk, rec_p, rec_isb,
               k_start, k_end):
    """The engine loop over IMU samples ``k_start..k_end`` (inclusive); see engine.py for
    the algorithm. Re-entrant: the whole filter state lives in the arrays ``nav_s``
    (q 0:4, v 4:7, r 7:10, clk 10:12, p 12:39, previous dtheta 39:42 and dv 42:45,
    accumulated dtheta 45:48 and dv 48:51, mean compensated rate of the last covariance
    interval 51:54, time accumulated since the last covariance propagation 54, nominal
    inter-system biases 55:60 per system index G, E, C, R, J (m; G is the reference),
    the g-dependent gyro bias compensation G_g_hat 60:69 (row-major, rad/s per m/s^2)),
    ``cnt_s`` (samples since the last covariance propagation, next output slot, next
    covariance slot, started flag), ``P``, ``x`` and ``Phi``, all updated in place, so a
    run can be cut into chunks (deep coupling).

    Sample intervals: ``dts`` (N,) s, the actual length of each IMU interval; an empty
    ``dts`` means every interval is ``T`` (then ``Tc = s_acc T``, bit-identical to the
    uniform engine). Mode 1 tight, 2 loose whitened (``loose_sig (K,6,6)`` = W), 3 loose
    diagonal (``loose_sig[k, c, c]`` = sigma_c). ``lever_b`` (3,) body axes, m (zeros: none).
    ``record``: at each epoch store P^-, P^+, Phi, dx and the corrected nominal.
    ``sys_idx (K, M)`` system index of each satellite column, ``isb_s (5,)`` state index of
    each system's inter-system bias (-1: none): its pseudorange is predicted with
    ``rho + isb[sys]`` and its row has a 1 in that state's column.
    Constraints (:mod:`deepnav.estimation.constraints`): ``c_kind (K,)`` bit mask per
    epoch (ZUPT 1, ZARU 2, NHC 4), ``c_sig (3,)`` their sigmas, residual / variance /
    accepted flag of each scalar into ``c_res, c_var, c_acc (K, 8)``; sequential scalar
    Joseph updates after the epoch's batch update, before the feedback.
    ``pidx`` (36,) ``layout.instrument_index``: the 27 parameters, then the G_g states
    (block ``gyro_g_sens``, contiguous row-major, -1: absent). With them the raw rate
    increment is first corrected ``dtheta_m - G_g_hat dv_c`` (``dv_c`` the compensated
    velocity increment, i.e. ``G_g_hat f T``), the feedback adds ``eps_G`` to G_g_hat
    and ``out_g (J, 9)`` receives G_g_hat at each output row."""
    n = P.shape[0]
    K = meas_idx.shape[0]
    M = sat_pos.shape[1]
    uniform = dts.shape[0] == 0
    q = nav_s[0:4]
    v = nav_s[4:7]
    r = nav_s[7:10]
    clk = nav_s[10:12]
    p = nav_s[12:39]
    dth_p = nav_s[39:42]
    dv_p = nav_s[42:45]
    w_acc = nav_s[45:48]
    f_acc = nav_s[48:51]
    w_last = nav_s[51:54]
    isb = nav_s[55:60]
    Gh = nav_s[60:69]
    igg = pidx[27] if pidx.shape[0] > 27 else -1
    dth_g = np.empty(3)
    dv_g = np.empty(3)
    F = np.zeros((n, n))
    FP = np.zeros((n, n))
    tmp = np.zeros((n, n))
    qd = np.empty(n)
    has_lever = lever_b[0] != 0.0 or lever_b[1] != 0.0 or lever_b[2] != 0.0
    # measured-state subspace: pos(3), vel(3), clock(2); with a lever arm (or recording,
    # whose pass always carried them) also att(3): pos, vel, att, clock
    wide = has_lever or record
    na0 = 11 if wide else 8
    ic0 = 9 if wide else 6
    # inter-system bias states join the subspace after the clock
    isb_col = np.full(5, -1, dtype=np.int64)
    na = na0
    for s_ in range(5):
        if isb_s[s_] >= 0:
            isb_col[s_] = na
            na += 1
    aidx = np.empty(na, dtype=np.int64)
    for s_ in range(5):
        if isb_col[s_] >= 0:
            aidx[isb_col[s_]] = isb_s[s_]
    for i in range(3):
        aidx[i] = ipos + i
        aidx[3 + i] = ivel + i
        if wide:
            aidx[6 + i] = iatt + i
    aidx[ic0] = iclk if iclk >= 0 else ipos
    aidx[ic0 + 1] = iclk + 1 if iclk >= 0 else ipos
    aidx_l = aidx[:6].copy()
    mmax = 2 * M + 6
    Ha = np.zeros((mmax, na))
    Hl = np.zeros((mmax, 6))
    nu_b = np.empty(mmax)
    R_b = np.empty(mmax)
    res_b = np.empty(mmax)
    s_b = np.empty(mmax)
    ok_b = np.zeros(mmax, dtype=np.bool_)
    slot = np.empty(mmax, dtype=np.int64)
    work = np.empty((4, 3))
    dth = np.empty(3)
    dv = np.empty(3)
    Ag = np.eye(3)
    Aa = np.eye(3)
    comp_mats(p, Ag, Aa)
    C = np.empty((3, 3))
    r_c = np.empty(3)
    u = np.empty(3)
    hr = np.empty(3)
    a_n = np.zeros(3)
    va_n = np.empty(3)
    r_a = np.empty(3)
    v_a = np.empty(3)
    w_eb = np.empty(3)
    wl = np.empty(3)
    hatt = np.empty(3)
    hidx = np.zeros(8, dtype=np.int64)
    hval = np.zeros(8)
    Ph = np.empty(n)
    Kg = np.empty(n)
    Tc_last = T
    s_acc = cnt_s[0]  # IMU samples since the last covariance propagation
    t_acc = nav_s[54]  # their total duration (irregular sampling)
    jo = cnt_s[1]     # next output slot
    jp = cnt_s[2]     # next full-covariance output slot
    km = 0            # next measurement epoch of this call
    npout = pout_idx.shape[0]
    nout = out_idx.shape[0]

    for k in range(k_start, k_end + 1):
        if k > 0:
            Tk = T if uniform else dts[k - 1]
            if igg >= 0:
                # g-dependent gyro bias: dtheta_m - G_g_hat dv_c, then the usual compensation
                compensate_nb(dth_m[k - 1], dv_m[k - 1], Tk, Ag, p[15:18], Aa, p[0:3], p[12:15], dth_g, dv_g)
                for i in range(3):
                    dth_g[i] = dth_m[k - 1, i] - (Gh[3 * i] * dv_g[0] + Gh[3 * i + 1] * dv_g[1]
                                                  + Gh[3 * i + 2] * dv_g[2])
                mech_step(frame_id, dth_g, dv_m[k - 1], Tk, Ag, p[15:18], Aa, p[0:3], p[12:15],
                          cnt_s[3] == 0, q, v, r, dth_p, dv_p, r0_i, C_il, work, dth, dv)
            else:
                mech_step(frame_id, dth_m[k - 1], dv_m[k - 1], Tk, Ag, p[15:18], Aa, p[0:3], p[12:15],
                          cnt_s[3] == 0, q, v, r, dth_p, dv_p, r0_i, C_il, work, dth, dv)
            cnt_s[3] = 1
            clk[0] += clk[1] * Tk
            for i in range(3):
                f_acc[i] += dv[i]
                w_acc[i] += dth[i]
            s_acc += 1
            t_acc += Tk
        has_meas = km < K and meas_idx[km] == k
        has_out = jo < nout and out_idx[jo] == k
        # covariance epochs: every cov_steps samples since the last one, the grid k = j cov_steps
        # (the default output grid) and the measurement epochs; an output row off this
        # grid records the nominal state and the last propagated covariance
        if s_acc > 0 and (s_acc >= cov_steps or has_meas or k % cov_steps == 0):
            Tc = s_acc * T if uniform else t_acc
            Tc_last = Tc
            for i in range(3):
                f_acc[i] /= Tc
                w_acc[i] /= Tc
                w_last[i] = w_acc[i]
            quat_to_dcm_nb(q, C)
            for i in range(3):
                r_c[i] = r0_n[i] + r[i]
            build_F_nb(frame_id, C, f_acc, w_acc, r_c, w_ie_n, pidx, ipos, ivel, iatt, iclk, F)
            # an interval longer than the schedule (a bridged gap) is propagated in nsub
            # equal steps of at most cov_steps T with the same F (I + F Tc is first order)
            nsub = 1
            if not uniform and Tc > 1.5 * cov_steps * T:
                nsub = int(np.ceil(Tc / (cov_steps * T)))
            Ts = Tc / nsub
            for i in range(n):
                qd[i] = qpsd[i] * Ts
            for _sub in range(nsub):
                propagate_cov(P, F, ptr, cols, Ts, qd, FP, tmp)
                if record:
                    phi_step(Phi, F, ptr, cols, Ts, tmp)
                if iclk >= 0:
                    P[iclk, iclk] += clk_q2 * Ts ** 3 / 3.0
                    P[iclk, iclk + 1] += clk_q2 * Ts ** 2 / 2.0
                    P[iclk + 1, iclk] += clk_q2 * Ts ** 2 / 2.0
                if not closed_loop:
                    # propagate the (non-reset) error state: x <- (I + F Ts) x
                    xn = x.copy()
                    for i in range(n):
                        s = 0.0
                        for kk in range(ptr[i], ptr[i + 1]):
                            s += F[i, cols[kk]] * x[cols[kk]]
                        xn[i] += s * Ts
                    x[:] = xn
            f_acc[:] = 0.0
            w_acc[:] = 0.0
            s_acc = 0
            t_acc = 0.0
        if has_meas:
            if record:
                rec_Pm[km] = P
                rec_Phi[km] = Phi
            nis_k = 0.0
            cnt = 0
            mm = 0
            if has_lever:
                # antenna position/velocity: r_a = r + C l, v_a = v + C (w_nb_b x l)
                quat_to_dcm_nb(q, C)
                for i in range(3):
                    a_n[i] = C[i, 0] * lever_b[0] + C[i, 1] * lever_b[1] + C[i, 2] * lever_b[2]
                if frame_id == 1:
                    # w_eb_b = w_ib_b - C^T w_ie_e
                    for i in range(3):
                        w_eb[i] = w_last[i] - (C[0, i] * w_ie_n[0] + C[1, i] * w_ie_n[1] + C[2, i] * w_ie_n[2])
                else:
                    for i in range(3):
                        w_eb[i] = w_last[i]
                wl[0] = w_eb[1] * lever_b[2] - w_eb[2] * lever_b[1]
                wl[1] = w_eb[2] * lever_b[0] - w_eb[0] * lever_b[2]
                wl[2] = w_eb[0] * lever_b[1] - w_eb[1] * lever_b[0]
                for i in range(3):
                    va_n[i] = C[i, 0] * wl[0] + C[i, 1] * wl[1] + C[i, 2] * wl[2]
                    r_a[i] = r[i] + a_n[i]
                    v_a[i] = v[i] + va_n[i]
            else:
                for i in range(3):
                    r_a[i] = r[i]
                    v_a[i] = v[i]
            if mode == 1:
                for m in range(M):
                    if not ch_ok[km, m]:
                        continue
                    rho, rdot, kf = tight_predict_k_nb(r_a, v_a, clk[0], clk[1], sat_pos[km, m], sat_vel[km, m],
                                                       u, hr)
                    sy = sys_idx[km, m]
                    if sy > 0:
                        rho += isb[sy]
                    if pr_sig[km, m] > 0.0:
                        for i in range(na):
                            Ha[mm, i] = 0.0
                        for i in range(3):
                            Ha[mm, i] = u[i]
                        if has_lever:
                            lever_att_row(u, a_n, hatt)
                            for i in range(3):
                                Ha[mm, 6 + i] = hatt[i]
                        Ha[mm, ic0] = 1.0
                        if isb_col[sy] >= 0:
                            Ha[mm, isb_col[sy]] = 1.0
                        nu_b[mm] = pr[km, m] - rho
                        R_b[mm] = pr_sig[km, m] ** 2
                        slot[mm] = m
                        mm += 1
                    if prr_sig[km, m] > 0.0:
                        for i in range(na):
                            Ha[mm, i] = 0.0
                        for i in range(3):
                            Ha[mm, i] = hr[i]
                            Ha[mm, 3 + i] = kf * u[i]
                        if has_lever:
                            lever_att_row(hr, a_n, hatt)
                            for i in range(3):
                                Ha[mm, 6 + i] = hatt[i]
                        Ha[mm, ic0 + 1] = 1.0
                        nu_b[mm] = prr[km, m] - rdot
                        R_b[mm] = prr_sig[km, m] ** 2
                        slot[mm] = M + m
                        mm += 1
                nis_k, cnt = batch_update(P, x, aidx, Ha, nu_b, R_b, mm, gate, res_b, s_b, ok_b, huber_k)
            elif mode == 2 and not wide:
                # whitened fixes: loose_sig[km] = W (6x6) with W cov W^T = I, so each row
                # c is a unit-variance scalar  W_c (z - [r, v]) = -W_c [dr, dv] + noise
                for c in range(6):
                    wsum = 0.0
                    for i in range(6):
                        wsum += abs(loose_sig[km, c, i])
                    if wsum == 0.0:
                        continue
                    val = 0.0
                    for i in range(6):
                        Hl[mm, i] = -loose_sig[km, c, i]
                        val += loose_sig[km, c, i] * (loose_z[km, i] - (r[i] if i < 3 else v[i - 3]))
                    nu_b[mm] = val
                    R_b[mm] = 1.0
                    slot[mm] = (c % 3) + M * (c // 3)
                    mm += 1
                nis_k, cnt = batch_update(P, x, aidx_l, Hl, nu_b, R_b, mm, gate, res_b, s_b, ok_b, huber_k)
            elif mode == 2:
                # whitened fixes at the antenna: z - [r_a, v_a] = -[dr + a x phi, dv] + noise
                for c in range(6):
                    wsum = 0.0
                    for i in range(6):
                        wsum += abs(loose_sig[km, c, i])
                    if wsum == 0.0:
                        continue
                    for i in range(na):
                        Ha[mm, i] = 0.0
                    val = 0.0
                    for i in range(6):
                        wci = loose_sig[km, c, i]
                        Ha[mm, i] = -wci
                        if i < 3:
                            val += wci * (loose_z[km, i] - r_a[i])
                        else:
                            val += wci * (loose_z[km, i] - v_a[i - 3])
                    if has_lever:
                        # w . (a x phi) = (w x a) . phi, w = W_c[0:3]
                        w0, w1, w2 = loose_sig[km, c, 0], loose_sig[km, c, 1], loose_sig[km, c, 2]
                        Ha[mm, 6] = -(w1 * a_n[2] - w2 * a_n[1])
                        Ha[mm, 7] = -(w2 * a_n[0] - w0 * a_n[2])
                        Ha[mm, 8] = -(w0 * a_n[1] - w1 * a_n[0])
                    nu_b[mm] = val
                    R_b[mm] = 1.0
                    slot[mm] = (c % 3) + M * (c // 3)
                    mm += 1
                nis_k, cnt = batch_update(P, x, aidx, Ha, nu_b, R_b, mm, gate, res_b, s_b, ok_b, huber_k)
            elif mode == 3:
                # per-component fixes at the antenna, sigma_c = loose_sig[km, c, c]
                for c in range(6):
                    sc = loose_sig[km, c, c]
                    if sc <= 0.0:
                        continue
                    for i in range(na):
                        Ha[mm, i] = 0.0
                    if c < 3:
                        Ha[mm, c] = -1.0
                        if wide:
                            # -(a x phi)_c = -([a x] phi)_c
                            if c == 0:
                                Ha[mm, 7] = a_n[2]
                                Ha[mm, 8] = -a_n[1]
                            elif c == 1:
                                Ha[mm, 6] = -a_n[2]
                                Ha[mm, 8] = a_n[0]
                            else:
                                Ha[mm, 6] = a_n[1]
                                Ha[mm, 7] = -a_n[0]
                        nu_b[mm] = loose_z[km, c] - r_a[c]
                    else:
                        Ha[mm, c] = -1.0
                        nu_b[mm] = loose_z[km, c] - v_a[c - 3]
                    R_b[mm] = sc ** 2
                    slot[mm] = (c % 3) + M * (c // 3)
                    mm += 1
                nis_k, cnt = batch_update(P, x, aidx, Ha, nu_b, R_b, mm, gate, res_b, s_b, ok_b, huber_k)
            for a in range(mm):
                ch = slot[a] % M
                kind = slot[a] // M
                innov[km, ch, kind] = res_b[a]
                innov_s[km, ch, kind] = s_b[a]
                accepted[km, ch, kind] = ok_b[a]
            ck = c_kind[km]
            if ck != 0:
                quat_to_dcm_nb(q, C)
                for a in range(8):
                    nh = 0
                    nu = 0.0
                    Rc = 0.0
                    if a < 3 and (ck & 1) != 0:
                        nh, nu = zupt_row(a, v, ivel, hidx, hval)
                        Rc = c_sig[0] ** 2
                    elif 3 <= a < 6 and (ck & 2) != 0:
                        nh, nu = zaru_row(a - 3, C, w_last, w_ie_n, pidx, iatt, hidx, hval)
                        Rc = c_sig[1] ** 2 + qpsd[iatt] / Tc_last
                    elif a >= 6 and (ck & 4) != 0:
                        nh, nu = nhc_row(a - 5, C, v, ivel, iatt, hidx, hval)
                        Rc = c_sig[2] ** 2
                    if nh == 0:
                        continue
                    res, Sc, okc = joseph_scalar(P, x, hidx, hval, nh, nu, Rc, Ph, Kg, gate)
                    c_res[km, a] = res
                    c_var[km, a] = Sc
                    c_acc[km, a] = okc
                    if okc:
                        cnt += 1
                        nis_k += res * res / Sc
            nis[km] = nis_k
            nmeas[km] = cnt
            if record:
                rec_dx[km] = x
                rec_Pp[km] = P
            if closed_loop and cnt > 0:
                for s_ in range(5):
                    if isb_s[s_] >= 0:
                        isb[s_] += x[isb_s[s_]]
                if igg >= 0:
                    for i in range(9):
                        Gh[i] += x[igg + i]
                apply_feedback(q, v, r, clk, p, x, pidx, ipos, ivel, iatt, iclk)
                comp_mats(p, Ag, Aa)
            if record:
                rec_q[km] = q
                rec_v[km] = v
                rec_r[km] = r
                rec_clk[km] = clk
                rec_p[km] = p
                rec_isb[km] = isb
                # restart the transition product from this posterior
                for i in range(n):
                    for j in range(n):
                        Phi[i, j] = 1.0 if i == j else 0.0
            km += 1
        if has_out:
            out_q[jo] = q
            out_v[jo] = v
            out_r[jo] = r
            out_clk[jo] = clk
            out_p[jo] = p
            out_isb[jo] = isb
            out_g[jo] = Gh
            out_x[jo] = x
            for i in range(n):
                out_sig[jo, i] = np.sqrt(max(P[i, i], 0.0))
            jo += 1
        if jp < npout and pout_idx[jp] == k:
            out_P[jp] = P
            jp += 1
    cnt_s[0] = s_acc
    cnt_s[1] = jo
    cnt_s[2] = jp
    nav_s[54] = t_acc
    return km
