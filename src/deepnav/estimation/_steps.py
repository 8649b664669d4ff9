"""Compiled steps of the engine loop (private): the nominal step, the covariance
propagation, the feedback and the stores; the measurement rows and the epoch update are
in :mod:`._epoch`, the loop in :mod:`._kernels`. Every step works on the named bundles
of :mod:`._bundles` and the slots of :mod:`._slots`; each is inlined into the loop
(``inline='always'``: no call overhead, the same floating-point operations in the same
order as the single-function loop they were cut from)."""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ..ins._kernels import comp_mats, compensate_nb, mech_step, quat_to_dcm_nb
from ._slots import (C_STARTED, CLK_HI, CLK_LO, DTHP_HI, DTHP_LO, DVP_HI, DVP_LO, FACC_HI, FACC_LO, GG_HI, GG_LO,
                     ISB_HI, ISB_LO, P_HI, P_LO, Q_HI, Q_LO, R_HI, R_LO, V_HI, V_LO, WACC_HI, WACC_LO, WLAST_HI,
                     WLAST_LO)
from ._update_kernels import apply_feedback, phi_step, propagate_cov
from .error_model import build_F_nb

Work = namedtuple("Work", ("F", "FP", "tmp", "qd", "Ha", "Hl", "nu_b", "R_b", "res_b", "s_b", "ok_b", "slot",
                           "work", "dth", "dv", "dth_g", "dv_g", "Ag", "Aa", "C", "r_c", "u", "hr", "a_n", "va_n",
                           "r_a", "v_a", "w_eb", "wl", "hatt", "hidx", "hval", "Ph", "Kg", "aidx", "aidx_l",
                           "isb_col", "na", "ic0", "wide", "has_lever", "igg"))
Work.__doc__ = """Scratch of one ``run_filter`` call and its measured-state subspace: ``aidx (na,)``
error-state index of each column of the dense row block ``Ha (2M+6, na)`` (pos 3, vel 3,
[att 3 when ``wide``], clock 2 from column ``ic0``, then one column per inter-system
bias state, ``isb_col (5,)``, -1: none); ``aidx_l`` the 6 pos/vel columns of the
narrow loose rows ``Hl``; ``igg`` first G_g state (-1: no gyro_g_sens block)."""


@njit(cache=True)
def make_work(n, M, ix, tun):
    """Allocate the scratch (``Work``) for n states and M measurement columns."""
    has_lever = tun.lever_b[0] != 0.0 or tun.lever_b[1] != 0.0 or tun.lever_b[2] != 0.0
    # measured-state subspace: pos(3), vel(3), clock(2); with a lever arm (or recording,
    # whose pass always carried them) also att(3): pos, vel, att, clock
    wide = has_lever or tun.record
    na0 = 11 if wide else 8
    ic0 = 9 if wide else 6
    # inter-system bias states join the subspace after the clock
    isb_col = np.full(5, -1, dtype=np.int64)
    na = na0
    for s_ in range(5):
        if ix.isb_s[s_] >= 0:
            isb_col[s_] = na
            na += 1
    aidx = np.empty(na, dtype=np.int64)
    for s_ in range(5):
        if isb_col[s_] >= 0:
            aidx[isb_col[s_]] = ix.isb_s[s_]
    for i in range(3):
        aidx[i] = ix.ipos + i
        aidx[3 + i] = ix.ivel + i
        if wide:
            aidx[6 + i] = ix.iatt + i
    aidx[ic0] = ix.iclk if ix.iclk >= 0 else ix.ipos
    aidx[ic0 + 1] = ix.iclk + 1 if ix.iclk >= 0 else ix.ipos
    aidx_l = aidx[:6].copy()
    mmax = 2 * M + 6
    igg = ix.pidx[27] if ix.pidx.shape[0] > 27 else -1
    return Work(np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.empty(n),
                np.zeros((mmax, na)), np.zeros((mmax, 6)), np.empty(mmax), np.empty(mmax), np.empty(mmax),
                np.empty(mmax), np.zeros(mmax, dtype=np.bool_), np.empty(mmax, dtype=np.int64),
                np.empty((4, 3)), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.eye(3), np.eye(3),
                np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(3), np.zeros(3), np.empty(3),
                np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3),
                np.zeros(8, dtype=np.int64), np.zeros(8), np.empty(n), np.empty(n), aidx, aidx_l,
                isb_col, na, ic0, wide, has_lever, igg)


@njit(cache=True, inline="always")
def nominal_step(k, geo, imu, st, w):
    """IMU interval ``k-1 -> k`` (k >= 1) of the nominal: compensation (with G_g_hat when
    the block is present: ``dtheta_m - G_g_hat dv_c``), strapdown step in the nav frame,
    clock ``cdt += cddt T_k``, and the accumulation of the compensated increments
    (``nav_s`` slots WACC, FACC) for the next covariance epoch. Returns ``T_k`` s."""
    nav_s, cnt_s = st.nav_s, st.cnt_s
    q = nav_s[Q_LO:Q_HI]
    v = nav_s[V_LO:V_HI]
    r = nav_s[R_LO:R_HI]
    clk = nav_s[CLK_LO:CLK_HI]
    p = nav_s[P_LO:P_HI]
    dth_p = nav_s[DTHP_LO:DTHP_HI]
    dv_p = nav_s[DVP_LO:DVP_HI]
    w_acc = nav_s[WACC_LO:WACC_HI]
    f_acc = nav_s[FACC_LO:FACC_HI]
    Gh = nav_s[GG_LO:GG_HI]
    dth_m, dv_m = imu.dth_m, imu.dv_m
    Tk = imu.T if imu.dts.shape[0] == 0 else imu.dts[k - 1]
    dth, dv, dth_g, dv_g = w.dth, w.dv, w.dth_g, w.dv_g
    if w.igg >= 0:
        # g-dependent gyro bias: dtheta_m - G_g_hat dv_c, then the usual compensation
        compensate_nb(dth_m[k - 1], dv_m[k - 1], Tk, w.Ag, p[15:18], w.Aa, p[0:3], p[12:15], dth_g, dv_g)
        for i in range(3):
            dth_g[i] = dth_m[k - 1, i] - (Gh[3 * i] * dv_g[0] + Gh[3 * i + 1] * dv_g[1]
                                          + Gh[3 * i + 2] * dv_g[2])
        mech_step(geo.frame_id, dth_g, dv_m[k - 1], Tk, w.Ag, p[15:18], w.Aa, p[0:3], p[12:15],
                  cnt_s[C_STARTED] == 0, q, v, r, dth_p, dv_p, geo.r0_i, geo.C_il, w.work, dth, dv)
    else:
        mech_step(geo.frame_id, dth_m[k - 1], dv_m[k - 1], Tk, w.Ag, p[15:18], w.Aa, p[0:3], p[12:15],
                  cnt_s[C_STARTED] == 0, q, v, r, dth_p, dv_p, geo.r0_i, geo.C_il, w.work, dth, dv)
    cnt_s[C_STARTED] = 1
    clk[0] += clk[1] * Tk
    for i in range(3):
        f_acc[i] += dv[i]
        w_acc[i] += dth[i]
    return Tk


@njit(cache=True, inline="always")
def covariance_step(geo, imu, st, ix, tun, s_acc, t_acc, w):
    """Covariance epoch after ``s_acc`` samples of total duration ``t_acc`` s: mean specific
    force and rate over the interval ``Tc`` (WACC, FACC -> WLAST), F at the nominal,
    ``P <- P + Tc (F P + P F^T) + Tc^2 F P F^T + Q Tc`` (in ``nsub`` equal steps across a
    bridged gap), the clock's exact two-state noise, Phi (recording) and, in open loop,
    ``x <- (I + F Ts) x``. Returns ``Tc`` s."""
    nav_s, P, x = st.nav_s, st.P, st.x
    n = P.shape[0]
    T, cov_steps = imu.T, imu.cov_steps
    uniform = imu.dts.shape[0] == 0
    q = nav_s[Q_LO:Q_HI]
    r = nav_s[R_LO:R_HI]
    w_acc = nav_s[WACC_LO:WACC_HI]
    f_acc = nav_s[FACC_LO:FACC_HI]
    w_last = nav_s[WLAST_LO:WLAST_HI]
    F, qd, C, r_c = w.F, w.qd, w.C, w.r_c
    ptr, cols, iclk = ix.ptr, ix.cols, ix.iclk
    clk_q2 = tun.clk_q2
    Tc = s_acc * T if uniform else t_acc
    for i in range(3):
        f_acc[i] /= Tc
        w_acc[i] /= Tc
        w_last[i] = w_acc[i]
    quat_to_dcm_nb(q, C)
    for i in range(3):
        r_c[i] = geo.r0_n[i] + r[i]
    build_F_nb(geo.frame_id, C, f_acc, w_acc, r_c, geo.w_ie_n, ix.pidx, ix.ipos, ix.ivel, ix.iatt, iclk, F)
    # an interval longer than the schedule (a bridged gap) is propagated in nsub
    # equal steps of at most cov_steps T with the same F (I + F Tc is first order)
    nsub = 1
    if not uniform and Tc > 1.5 * cov_steps * T:
        nsub = int(np.ceil(Tc / (cov_steps * T)))
    Ts = Tc / nsub
    for i in range(n):
        qd[i] = tun.qpsd[i] * Ts
    for _sub in range(nsub):
        propagate_cov(P, F, ptr, cols, Ts, qd, w.FP, w.tmp)
        if tun.record:
            phi_step(st.Phi, F, ptr, cols, Ts, w.tmp)
        if iclk >= 0:
            P[iclk, iclk] += clk_q2 * Ts ** 3 / 3.0
            P[iclk, iclk + 1] += clk_q2 * Ts ** 2 / 2.0
            P[iclk + 1, iclk] += clk_q2 * Ts ** 2 / 2.0
        if not tun.closed_loop:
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
    return Tc


@njit(cache=True, inline="always")
def feedback_step(st, ix, w):
    """Closed-loop feedback of the posterior error state into the nominal (ISB, G_g_hat,
    then ``apply_feedback``: r -= dr, v -= dv, attitude, p_hat += eps, clock; x <- 0) and
    the compensation matrices of the new p_hat."""
    nav_s, x = st.nav_s, st.x
    isb = nav_s[ISB_LO:ISB_HI]
    Gh = nav_s[GG_LO:GG_HI]
    p = nav_s[P_LO:P_HI]
    for s_ in range(5):
        if ix.isb_s[s_] >= 0:
            isb[s_] += x[ix.isb_s[s_]]
    if w.igg >= 0:
        for i in range(9):
            Gh[i] += x[w.igg + i]
    apply_feedback(nav_s[Q_LO:Q_HI], nav_s[V_LO:V_HI], nav_s[R_LO:R_HI], nav_s[CLK_LO:CLK_HI], p, x, ix.pidx,
                   ix.ipos, ix.ivel, ix.iatt, ix.iclk)
    comp_mats(p, w.Ag, w.Aa)


@njit(cache=True, inline="always")
def record_nominal(km, st, rec):
    """Smoother record of epoch ``km``: the corrected nominal; restarts Phi at I."""
    nav_s, Phi = st.nav_s, st.Phi
    n = Phi.shape[0]
    rec.q[km] = nav_s[Q_LO:Q_HI]
    rec.v[km] = nav_s[V_LO:V_HI]
    rec.r[km] = nav_s[R_LO:R_HI]
    rec.clk[km] = nav_s[CLK_LO:CLK_HI]
    rec.p[km] = nav_s[P_LO:P_HI]
    rec.isb[km] = nav_s[ISB_LO:ISB_HI]
    # restart the transition product from this posterior
    for i in range(n):
        for j in range(n):
            Phi[i, j] = 1.0 if i == j else 0.0


@njit(cache=True, inline="always")
def store_output(jo, st, out):
    """Output row ``jo``: the nominal, the error state and the 1-sigma of P."""
    nav_s, P = st.nav_s, st.P
    n = P.shape[0]
    out.q[jo] = nav_s[Q_LO:Q_HI]
    out.v[jo] = nav_s[V_LO:V_HI]
    out.r[jo] = nav_s[R_LO:R_HI]
    out.clk[jo] = nav_s[CLK_LO:CLK_HI]
    out.p[jo] = nav_s[P_LO:P_HI]
    out.isb[jo] = nav_s[ISB_LO:ISB_HI]
    out.g[jo] = nav_s[GG_LO:GG_HI]
    out.x[jo] = st.x
    for i in range(n):
        out.sig[jo, i] = np.sqrt(max(P[i, i], 0.0))
