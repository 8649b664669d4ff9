"""Compiled filter engine loop (private). The loop is cut into compiled steps
(:mod:`._steps`: nominal step, covariance propagation, feedback, stores;
:mod:`._epoch`: the measurement epoch) working on the named bundles of
:mod:`._bundles`, the nominal-state slots named in :mod:`._slots`; its update
primitives are in ``_update_kernels``. The equations are documented in
:mod:`deepnav.estimation.error_model` (F, Q), :mod:`deepnav.estimation.measurements`
(h, H) and :mod:`deepnav.estimation.engine` (loop, feedback); the kernels only
implement them, exploiting the sparsity of F and of each H row."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..ins._kernels import comp_mats
from ._borrow import borrowed
from ._bundles import (  # noqa: F401 (re-exported)
    Constraints,
    EpochOut,
    FilterState,
    Geometry,
    ImuInput,
    MeasBatch,
    Outputs,
    Recording,
    StateIndex,
    Tuning,
)
from ._epoch import (
    antenna_point,
    constraint_updates,
    loose_diag_rows,
    loose_whitened_antenna_rows,
    loose_whitened_rows,
    store_innovations,
    tdcp_rows,
    tdcp_screen,
    tight_rows,
)
from ._slots import (
    C_OUT,
    C_POUT,
    C_SACC,
    C_STARTED,
    CLC,
    CLK_HI,
    CLK_LO,
    CLOK,
    CLR_HI,
    CLR_LO,
    DTHP_HI,
    DTHP_LO,
    DVP_HI,
    DVP_LO,
    FACC_HI,
    FACC_LO,
    GG_HI,
    GG_LO,
    ISB_HI,
    ISB_LO,
    P_HI,
    P_LO,
    Q_HI,
    Q_LO,
    R_HI,
    R_LO,
    TACC,
    V_HI,
    V_LO,
    WACC_HI,
    WACC_LO,
    WLAST_HI,
    WLAST_LO,
)
from ._steps import (
    clone_feedback,
    clone_step,
    covariance_step,
    feedback_step,
    make_work,
    nominal_step,
    record_nominal,
    store_output,
)
from ._update_kernels import (  # noqa: F401 (re-exported)
    _inv_small,
    apply_feedback,
    batch_update,
    batch_update_ws,
    joseph_scalar,
    lever_att_row,
    phi_step,
    propagate_cov,
)


@njit(cache=True)
def run_filter(geo, imu, st, ix, tun, meas, cons, ep, out, rec, k_start, k_end):
    """The engine loop over IMU samples ``k_start..k_end`` (inclusive); see engine.py for
    the algorithm. Re-entrant: the whole filter state lives in ``st`` (``FilterState``:
    ``nav_s`` slots of :mod:`._slots`, ``cnt_s``, ``P``, ``x``, ``Phi``), updated in place,
    so a run can be cut into chunks (deep coupling). Returns the number of measurement
    epochs of ``meas`` processed.

    Bundles (:mod:`._bundles`): ``geo`` Geometry, ``imu`` ImuInput (``dts`` empty: every
    interval ``T``, then ``Tc = s_acc T``), ``ix`` StateIndex, ``tun`` Tuning (gate,
    huber_k, closed loop, lever arm, record), ``meas`` MeasBatch (mode 1 tight, 2 loose
    whitened, 3 loose diagonal), ``cons`` Constraints (ZUPT 1, ZARU 2, NHC 4: sequential
    scalar Joseph updates after the epoch's batch update, before the feedback), ``ep``
    EpochOut, ``out`` Outputs, ``rec`` Recording (``tun.record``: at each epoch P^-, P^+,
    Phi, dx and the corrected nominal). Inter-system biases: the pseudorange of system
    ``sys`` is predicted ``rho + isb[sys]`` and its row has a 1 in state ``ix.isb_s[sys]``.
    Block ``gyro_g_sens`` (``ix.pidx[27:36]``): the raw rate increment is first corrected
    ``dtheta_m - G_g_hat dv_c``, the feedback adds ``eps_G`` to G_g_hat, ``out.g`` receives
    G_g_hat at each output row. The loop itself is :func:`_loop` (on the scratch of
    :func:`._steps.make_work`, allocated here)."""
    w = make_work(st.P.shape[0], meas.M, ix, tun)
    return _loop(geo, imu, st, ix, tun, meas, cons, ep, out, rec, w, k_start, k_end)


@njit(cache=True)
def _loop(geo, imu, st, ix, tun, meas, cons, ep, out, rec, w, k_start, k_end):
    """:func:`run_filter`'s loop, ``w`` its scratch (``Work``). Every array of the
    arguments is borrowed first (:func:`._borrow.borrowed`: no reference counting; the
    caller holds them for the whole call); the bundles and slot views are unpacked once
    here, the steps (:mod:`._steps`, :mod:`._epoch`) get plain arrays."""
    geo, imu, st, ix, tun, meas, cons, ep, out, rec, w = borrowed((geo, imu, st, ix, tun, meas, cons, ep, out,
                                                                  rec, w))
    nav_s, cnt_s, P, x, Phi = st.nav_s, st.cnt_s, st.P, st.x, st.Phi
    q, v, r, clk = nav_s[Q_LO:Q_HI], nav_s[V_LO:V_HI], nav_s[R_LO:R_HI], nav_s[CLK_LO:CLK_HI]
    p, isb, Gh = nav_s[P_LO:P_HI], nav_s[ISB_LO:ISB_HI], nav_s[GG_LO:GG_HI]
    dth_p, dv_p, w_last = nav_s[DTHP_LO:DTHP_HI], nav_s[DVP_LO:DVP_HI], nav_s[WLAST_LO:WLAST_HI]
    w_acc, f_acc = nav_s[WACC_LO:WACC_HI], nav_s[FACC_LO:FACC_HI]
    frame_id, r0_i, C_il, r0_n, w_ie_n = geo.frame_id, geo.r0_i, geo.C_il, geo.r0_n, geo.w_ie_n
    dth_m, dv_m, T, dts, cov_steps = imu.dth_m, imu.dv_m, imu.T, imu.dts, imu.cov_steps
    pidx, ipos, ivel, iatt, iclk, isb_s, ptr, cols, icl = ix
    qpsd, clk_q2, gate, huber_k, closed_loop, lever_b, record = tun
    mode, midx, sat_pos, sat_vel, pr, prr = meas.mode, meas.idx, meas.sat_pos, meas.sat_vel, meas.pr, meas.prr
    pr_sig, prr_sig, ok, lz, ls, M, sys_idx = (meas.pr_sig, meas.prr_sig, meas.ok, meas.loose_z, meas.loose_sig,
                                               meas.M, meas.sys_idx)
    dadr, dadr_sig, sat_prev, clone_at, tdcp_use = meas.dadr, meas.dadr_sig, meas.sat_prev, meas.clone_at, meas.tdcp_use
    tdcp_broken = meas.tdcp_broken
    clr, clc, clok = nav_s[CLR_LO:CLR_HI], nav_s[CLC:CLC + 1], nav_s[CLOK:CLOK + 1]
    innov, innov_s, accepted, nis, nmeas = ep
    c_kind = cons.kind
    oidx, pidx_o, out_P = out.idx, out.pidx, out.P
    F, FP, tmp, qd, Ha, Hl, nu_b, R_b, res_b, s_b, ok_b, slot = w[:12]
    work, dth, dv, dth_g, dv_g, Ag, Aa, C, r_c, u, hr, a_n, va_n = w[12:25]
    r_a, v_a, w_eb, wl, hatt, hidx, hval, Ph, Kg, aidx, aidx_l, isb_col = w[25:37]
    na, ic0, wide, has_lever, igg, cl_col, TP, bws = w[37:]
    comp_mats(p, Ag, Aa)
    uniform = dts.shape[0] == 0
    K = midx.shape[0]
    Tc_last = T
    s_acc = cnt_s[C_SACC]  # IMU samples since the last covariance propagation
    t_acc = nav_s[TACC]    # their total duration (irregular sampling)
    jo = cnt_s[C_OUT]      # next output slot
    jp = cnt_s[C_POUT]     # next full-covariance output slot
    km = 0                 # next measurement epoch of this call
    npout = pidx_o.shape[0]
    nout = oidx.shape[0]
    for k in range(k_start, k_end + 1):
        if k > 0:
            Tk = T if uniform else dts[k - 1]
            nominal_step(k, frame_id, r0_i, C_il, dth_m, dv_m, Tk, cnt_s[C_STARTED] == 0, Ag, Aa, igg, q, v, r,
                         clk, p, dth_p, dv_p, w_acc, f_acc, Gh, work, dth, dv, dth_g, dv_g)
            cnt_s[C_STARTED] = 1
            s_acc += 1
            t_acc += Tk
        has_meas = km < K and midx[km] == k
        has_out = jo < nout and oidx[jo] == k
        # covariance epochs: every cov_steps samples since the last one, the grid k = j cov_steps
        # (the default output grid) and the measurement epochs; an output row off this
        # grid records the nominal state and the last propagated covariance
        if s_acc > 0 and (s_acc >= cov_steps or has_meas or k % cov_steps == 0):
            Tc = s_acc * T if uniform else t_acc
            Tc_last = Tc
            # an interval longer than the schedule (a bridged gap) is propagated in nsub
            # equal steps of at most cov_steps T with the same F (I + F Tc is first order)
            nsub = 1
            if not uniform and Tc > 1.5 * cov_steps * T:
                nsub = int(np.ceil(Tc / (cov_steps * T)))
            covariance_step(Tc, nsub, frame_id, r0_n, w_ie_n, q, r, w_acc, f_acc, w_last, P, x, Phi, pidx, ipos,
                            ivel, iatt, iclk, ptr, cols, qpsd, clk_q2, record, closed_loop, F, FP, tmp, qd, C, r_c)
            s_acc = 0
            t_acc = 0.0
        if has_meas:
            if record:
                rec.Pm[km] = P
                rec.Phi[km] = Phi
            nis_k = 0.0
            cnt = 0
            mm = 0
            antenna_point(frame_id, w_ie_n, q, v, r, w_last, lever_b, has_lever, C, a_n, va_n, r_a, v_a, w_eb, wl)
            if mode == 1:
                mm = tight_rows(km, M, ok, sat_pos, sat_vel, pr, prr, pr_sig, prr_sig, sys_idx, clk, isb, r_a, v_a,
                                a_n, has_lever, na, ic0, isb_col, Ha, nu_b, R_b, slot, u, hr, hatt)
                if cl_col >= 0 and clok[0] == 1.0:
                    mm0 = mm
                    mm = tdcp_rows(km, M, mm, ok, sat_pos, sat_prev, dadr, dadr_sig, tdcp_broken, clk, clr, clc, r_a,
                                   a_n, has_lever, na, ic0, cl_col, Ha, nu_b, R_b, slot, u, hatt)
                    mm = tdcp_screen(km, M, mm0, mm, Ha, nu_b, R_b, slot, na, 4.0, 0.04, tdcp_broken, innov, innov_s,
                                     accepted)
                    if not tdcp_use[km]:
                        mm = mm0           # screened only (disjoint pairs: the clone epoch's rows)
                nis_k, cnt = batch_update_ws(P, x, aidx, Ha, nu_b, R_b, mm, gate, res_b, s_b, ok_b, huber_k, bws)
            elif mode == 2 and not wide:
                mm = loose_whitened_rows(km, M, lz, ls, r, v, Hl, nu_b, R_b, slot)
                nis_k, cnt = batch_update_ws(P, x, aidx_l, Hl, nu_b, R_b, mm, gate, res_b, s_b, ok_b, huber_k, bws)
            elif mode == 2:
                mm = loose_whitened_antenna_rows(km, M, lz, ls, r_a, v_a, a_n, has_lever, na, Ha, nu_b, R_b, slot)
                nis_k, cnt = batch_update_ws(P, x, aidx, Ha, nu_b, R_b, mm, gate, res_b, s_b, ok_b, huber_k, bws)
            elif mode == 3:
                mm = loose_diag_rows(km, M, lz, ls, r_a, v_a, a_n, wide, na, Ha, nu_b, R_b, slot)
                nis_k, cnt = batch_update_ws(P, x, aidx, Ha, nu_b, R_b, mm, gate, res_b, s_b, ok_b, huber_k, bws)
            store_innovations(km, mm, M, slot, res_b, s_b, ok_b, innov, innov_s, accepted)
            ck = c_kind[km]
            if ck != 0:
                nis_k, cnt = constraint_updates(km, ck, cons, q, v, w_last, w_ie_n, P, x, pidx, ivel, iatt, qpsd,
                                                gate, Tc_last, nis_k, cnt, C, hidx, hval, Ph, Kg)
            nis[km] = nis_k
            nmeas[km] = cnt
            if record:
                rec.dx[km] = x
                rec.Pp[km] = P
            if closed_loop and cnt > 0:
                if icl >= 0:
                    clone_feedback(x, icl, clr, clc)
                feedback_step(q, v, r, clk, p, isb, Gh, x, pidx, ipos, ivel, iatt, iclk, isb_s, igg, Ag, Aa)
            if record:
                record_nominal(km, q, v, r, clk, p, isb, Phi, rec)
            if icl >= 0 and clone_at[km]:
                # TDCP: clone the corrected antenna position and clock (after the feedback)
                antenna_point(frame_id, w_ie_n, q, v, r, w_last, lever_b, has_lever, C, a_n, va_n, r_a, v_a, w_eb,
                              wl)
                clone_step(P, x, Phi, record, ipos, iatt, iclk, icl, a_n, has_lever, r_a, clk, clr, clc, clok, TP)
                tdcp_broken[:] = False
            km += 1
        if has_out:
            store_output(jo, q, v, r, clk, p, isb, Gh, x, P, out)
            jo += 1
        if jp < npout and pidx_o[jp] == k:
            out_P[jp] = P
            jp += 1
    cnt_s[C_SACC] = s_acc
    cnt_s[C_OUT] = jo
    cnt_s[C_POUT] = jp
    nav_s[TACC] = t_acc
    return km
