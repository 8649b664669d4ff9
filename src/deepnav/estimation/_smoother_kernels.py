"""Recording forward pass (private numba kernel) for the RTS smoother and for real data.

Same loop, same equations and the same building blocks as the compiled engine
(:func:`deepnav.estimation._kernels.run_filter`: ``mech_step`` (compensation + strapdown),
``build_F_nb``, ``propagate_cov``, ``batch_update``, identical feedback), closed loop
only, with two additions:

* an IMU-to-antenna lever arm ``l_b`` (body axes, m) in the measurement model
  (see :mod:`deepnav.estimation.smoother` for the equations); ``l_b = 0`` reproduces
  the engine exactly (tested);
* recording, at every measurement epoch ``j``: the prior and posterior covariances
  ``P_j^-``, ``P_j^+``, the transition ``Phi_j`` from the previous epoch's posterior
  (or from the start) to this prior (product of the ``I + F Tc`` factors the
  covariance propagation used, so ``P_j^- = Phi_j P_{j-1}^+ Phi_j^T + Q_j`` holds
  exactly), the correction ``dx_j`` fed back at the reset, and the corrected nominal
  state (attitude quaternion, velocity, position, clock, instrument compensation).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..ins._kernels import mech_step, quat_to_dcm_nb
from ..ins._kernels import comp_mats
from ._kernels import apply_feedback, batch_update, propagate_cov
from .error_model import build_F_nb
from .measurements import tight_predict_k_nb


@njit(cache=True)
def _phi_step(Phi, F, ptr, cols, Tc, tmp):
    """Phi <- (I + F Tc) Phi using the sparse rows of F."""
    n = Phi.shape[0]
    for i in range(n):
        a, b = ptr[i], ptr[i + 1]
        for j in range(n):
            s = 0.0
            for kk in range(a, b):
                k = cols[kk]
                s += F[i, k] * Phi[k, j]
            tmp[i, j] = Phi[i, j] + Tc * s
    for i in range(n):
        for j in range(n):
            Phi[i, j] = tmp[i, j]


@njit(cache=True)
def lever_att_row(u, a_n, out):
    """Attitude columns of a range-type row with a lever arm: ``(u x a) . phi`` equals
    ``u . (a x phi)``, the change of ``u . r_a_hat`` for ``C_hat = (I - [phi x]) C``
    (``a = C l_b``). Fills ``out (3,)``."""
    out[0] = u[1] * a_n[2] - u[2] * a_n[1]
    out[1] = u[2] * a_n[0] - u[0] * a_n[2]
    out[2] = u[0] * a_n[1] - u[1] * a_n[0]


@njit(cache=True)
def run_recording(frame_id, dth_m, dv_m, T, cov_steps,
                  r0_i, C_il, r0_n, w_ie_n,
                  q0, v0, r0, clk0, p0, P0, qpsd, clk_q2,
                  pidx, ipos, ivel, iatt, iclk, ptr, cols,
                  meas_idx, mode, sat_pos, sat_vel, pr, prr, pr_sig, prr_sig, ch_ok,
                  loose_z, loose_sig, gate, lever_b,
                  out_idx, out_q, out_v, out_r, out_clk, out_p, out_sig,
                  innov, innov_s, accepted, nis, nmeas,
                  rec_Pm, rec_Pp, rec_Phi, rec_dx, rec_q, rec_v, rec_r, rec_clk, rec_p):
    n = P0.shape[0]
    N = dth_m.shape[0]
    K = meas_idx.shape[0]
    M = sat_pos.shape[1]
    q = q0.copy()
    v = v0.copy()
    r = r0.copy()
    clk = clk0.copy()
    p = p0.copy()
    P = P0.copy()
    x = np.zeros(n)
    F = np.zeros((n, n))
    FP = np.zeros((n, n))
    tmp = np.zeros((n, n))
    Phi = np.eye(n)
    qd = np.empty(n)
    # measured-state subspace: pos(3), vel(3), att(3), clock(2)
    na = 11
    aidx = np.empty(na, dtype=np.int64)
    for i in range(3):
        aidx[i] = ipos + i
        aidx[3 + i] = ivel + i
        aidx[6 + i] = iatt + i
    aidx[9] = iclk if iclk >= 0 else ipos
    aidx[10] = iclk + 1 if iclk >= 0 else ipos
    mmax = 2 * M + 6
    Ha = np.zeros((mmax, na))
    nu_b = np.empty(mmax)
    R_b = np.empty(mmax)
    res_b = np.empty(mmax)
    s_b = np.empty(mmax)
    ok_b = np.zeros(mmax, dtype=np.bool_)
    slot = np.empty(mmax, dtype=np.int64)
    work = np.empty((4, 3))
    dth = np.empty(3)
    dv = np.empty(3)
    dth_p = np.zeros(3)
    dv_p = np.zeros(3)
    f_acc = np.zeros(3)
    w_acc = np.zeros(3)
    w_last = np.zeros(3)
    Ag = np.eye(3)
    Aa = np.eye(3)
    comp_mats(p, Ag, Aa)
    C = np.empty((3, 3))
    r_c = np.empty(3)
    u = np.empty(3)
    hr = np.empty(3)
    a_n = np.empty(3)
    va_n = np.empty(3)
    r_a = np.empty(3)
    v_a = np.empty(3)
    w_eb = np.empty(3)
    wl = np.empty(3)
    hatt = np.empty(3)
    has_lever = lever_b[0] != 0.0 or lever_b[1] != 0.0 or lever_b[2] != 0.0
    s_acc = 0
    km = 0
    jo = 0
    nout = out_idx.shape[0]

    for k in range(N + 1):
        if k > 0:
            mech_step(frame_id, dth_m[k - 1], dv_m[k - 1], T, Ag, p[15:18], Aa, p[0:3], p[12:15], k == 1,
                      q, v, r, dth_p, dv_p, r0_i, C_il, work, dth, dv)
            clk[0] += clk[1] * T
            for i in range(3):
                f_acc[i] += dv[i]
                w_acc[i] += dth[i]
            s_acc += 1
        has_meas = km < K and meas_idx[km] == k
        has_out = jo < nout and out_idx[jo] == k
        if s_acc > 0 and (s_acc >= cov_steps or has_meas or has_out):
            Tc = s_acc * T
            for i in range(3):
                f_acc[i] /= Tc
                w_acc[i] /= Tc
                w_last[i] = w_acc[i]
            quat_to_dcm_nb(q, C)
            for i in range(3):
                r_c[i] = r0_n[i] + r[i]
            build_F_nb(frame_id, C, f_acc, w_acc, r_c, w_ie_n, pidx, ipos, ivel, iatt, iclk, F)
            for i in range(n):
                qd[i] = qpsd[i] * Tc
            propagate_cov(P, F, ptr, cols, Tc, qd, FP, tmp)
            _phi_step(Phi, F, ptr, cols, Tc, tmp)
            if iclk >= 0:
                P[iclk, iclk] += clk_q2 * Tc ** 3 / 3.0
                P[iclk, iclk + 1] += clk_q2 * Tc ** 2 / 2.0
                P[iclk + 1, iclk] += clk_q2 * Tc ** 2 / 2.0
            f_acc[:] = 0.0
            w_acc[:] = 0.0
            s_acc = 0
        if has_meas:
            rec_Pm[km] = P
            rec_Phi[km] = Phi
            nis_k = 0.0
            cnt = 0
            mm = 0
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
            if mode == 1:
                for m in range(M):
                    if not ch_ok[km, m]:
                        continue
                    rho, rdot, kf = tight_predict_k_nb(r_a, v_a, clk[0], clk[1], sat_pos[km, m], sat_vel[km, m], u, hr)
                    if pr_sig[km, m] > 0.0:
                        for i in range(na):
                            Ha[mm, i] = 0.0
                        for i in range(3):
                            Ha[mm, i] = u[i]
                        if has_lever:
                            lever_att_row(u, a_n, hatt)
                            for i in range(3):
                                Ha[mm, 6 + i] = hatt[i]
                        Ha[mm, 9] = 1.0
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
                        Ha[mm, 10] = 1.0
                        nu_b[mm] = prr[km, m] - rdot
                        R_b[mm] = prr_sig[km, m] ** 2
                        slot[mm] = M + m
                        mm += 1
            elif mode == 2:
                for c in range(6):
                    if loose_sig[km, c] <= 0.0:
                        continue
                    for i in range(na):
                        Ha[mm, i] = 0.0
                    if c < 3:
                        Ha[mm, c] = -1.0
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
                    R_b[mm] = loose_sig[km, c] ** 2
                    slot[mm] = (c % 3) + M * (c // 3)
                    mm += 1
            nis_k, cnt = batch_update(P, x, aidx, Ha, nu_b, R_b, mm, gate, res_b, s_b, ok_b)
            for a in range(mm):
                ch = slot[a] % M
                kind = slot[a] // M
                innov[km, ch, kind] = res_b[a]
                innov_s[km, ch, kind] = s_b[a]
                accepted[km, ch, kind] = ok_b[a]
            nis[km] = nis_k
            nmeas[km] = cnt
            rec_dx[km] = x
            rec_Pp[km] = P
            if cnt > 0:
                apply_feedback(q, v, r, clk, p, x, pidx, ipos, ivel, iatt, iclk)
                comp_mats(p, Ag, Aa)
            rec_q[km] = q
            rec_v[km] = v
            rec_r[km] = r
            rec_clk[km] = clk
            rec_p[km] = p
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
            for i in range(n):
                out_sig[jo, i] = np.sqrt(max(P[i, i], 0.0))
            jo += 1
    return P
