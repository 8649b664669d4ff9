"""Compiled steps of the engine loop (private): the scratch and measured-state subspace
(``make_work``), the nominal step, the covariance propagation, the feedback and the
stores; the measurement rows are in :mod:`._epoch`, the loop in :mod:`._kernels`.

The loop unpacks its named bundles (:mod:`._bundles`) and the views of the nominal-state
slots (:mod:`._slots`) once, then calls the steps with plain arrays: arrays passed to a
compiled function are borrowed (no reference counting per call), which keeps the cut
loop as fast as the single function it was cut from. Each step does the same
floating-point operations in the same order as that function (the golden tests hold
the outputs bit-identical)."""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ..ins._kernels import comp_mats, compensate_nb, mech_step, quat_to_dcm_nb
from ._update_kernels import apply_feedback, batch_scratch, phi_step, propagate_cov
from .error_model import build_F_nb

Work = namedtuple("Work", ("F", "FP", "tmp", "qd", "Ha", "Hl", "nu_b", "R_b", "res_b", "s_b", "ok_b", "slot",
                           "work", "dth", "dv", "dth_g", "dv_g", "Ag", "Aa", "C", "r_c", "u", "hr", "a_n", "va_n",
                           "r_a", "v_a", "w_eb", "wl", "hatt", "hidx", "hval", "Ph", "Kg", "aidx", "aidx_l",
                           "isb_col", "na", "ic0", "wide", "has_lever", "igg", "cl_col", "TP", "bws"))
Work.__doc__ = """Scratch of one ``run_filter`` call and its measured-state subspace: ``aidx (na,)``
error-state index of each column of the dense row block ``Ha (2M+6, na)`` (pos 3, vel 3,
[att 3 when ``wide``], clock 2 from column ``ic0``, then one column per inter-system
bias state, ``isb_col (5,)``, -1: none); ``aidx_l`` the 6 pos/vel columns of the
narrow loose rows ``Hl``; ``igg`` first G_g state (-1: no gyro_g_sens block); ``cl_col``
first of the 4 columns of the TDCP clone (-1: no clone block; rows ``Ha`` then
``3M + 6``); ``TP (4, n)`` the clone step's scratch; ``bws`` the batch update's
(:func:`._update_kernels.batch_scratch`, for the ``na`` columns or the 6 of ``Hl``)."""


@njit(cache=True, inline="always")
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
    cl_col = -1
    if ix.icl >= 0:
        cl_col = na
        na += 4
    aidx = np.empty(na, dtype=np.int64)
    if cl_col >= 0:
        for i in range(4):
            aidx[cl_col + i] = ix.icl + i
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
    ntp = 0
    if cl_col >= 0:
        mmax += M
        ntp = n
    igg = ix.pidx[27] if ix.pidx.shape[0] > 27 else -1
    return Work(np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.empty(n),
                np.zeros((mmax, na)), np.zeros((mmax, 6)), np.empty(mmax), np.empty(mmax), np.empty(mmax),
                np.empty(mmax), np.zeros(mmax, dtype=np.bool_), np.empty(mmax, dtype=np.int64),
                np.empty((4, 3)), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.eye(3), np.eye(3),
                np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(3), np.zeros(3), np.empty(3),
                np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3),
                np.zeros(8, dtype=np.int64), np.zeros(8), np.empty(n), np.empty(n), aidx, aidx_l,
                isb_col, na, ic0, wide, has_lever, igg, cl_col, np.zeros((4, ntp)), batch_scratch(n, max(na, 6)))


@njit(cache=True, inline="always")
def nominal_step(k, frame_id, r0_i, C_il, dth_m, dv_m, Tk, first, Ag, Aa, igg, q, v, r, clk, p, dth_p, dv_p,
                 w_acc, f_acc, Gh, work, dth, dv, dth_g, dv_g):
    """IMU interval ``k-1 -> k`` (k >= 1, length ``Tk`` s) of the nominal: compensation
    (with G_g_hat when ``igg >= 0``: ``dtheta_m - G_g_hat dv_c``), strapdown step in the
    nav frame (``first``: no previous increments for coning/sculling), clock
    ``cdt += cddt Tk``, and the accumulation of the compensated increments (slots WACC,
    FACC: rad, m/s) for the next covariance epoch."""
    if igg >= 0:
        # g-dependent gyro bias: dtheta_m - G_g_hat dv_c, then the usual compensation
        compensate_nb(dth_m[k - 1], dv_m[k - 1], Tk, Ag, p[15:18], Aa, p[0:3], p[12:15], dth_g, dv_g)
        for i in range(3):
            dth_g[i] = dth_m[k - 1, i] - (Gh[3 * i] * dv_g[0] + Gh[3 * i + 1] * dv_g[1]
                                          + Gh[3 * i + 2] * dv_g[2])
        mech_step(frame_id, dth_g, dv_m[k - 1], Tk, Ag, p[15:18], Aa, p[0:3], p[12:15],
                  first, q, v, r, dth_p, dv_p, r0_i, C_il, work, dth, dv)
    else:
        mech_step(frame_id, dth_m[k - 1], dv_m[k - 1], Tk, Ag, p[15:18], Aa, p[0:3], p[12:15],
                  first, q, v, r, dth_p, dv_p, r0_i, C_il, work, dth, dv)
    clk[0] += clk[1] * Tk
    for i in range(3):
        f_acc[i] += dv[i]
        w_acc[i] += dth[i]


@njit(cache=True, inline="always")
def covariance_step(Tc, nsub, frame_id, r0_n, w_ie_n, q, r, w_acc, f_acc, w_last, P, x, Phi, pidx, ipos, ivel,
                    iatt, iclk, ptr, cols, qpsd, clk_q2, record, closed_loop, F, FP, tmp, qd, C, r_c):
    """Covariance epoch over ``Tc`` s since the last one: mean specific force and rate
    (WACC, FACC divided by Tc; WLAST keeps the rate, rad/s), F at the nominal,
    ``P <- P + Ts (F P + P F^T) + Ts^2 F P F^T + Q Ts`` in ``nsub`` equal steps ``Ts``
    (more than one across a bridged gap), the clock's exact two-state noise, Phi
    (``record``) and, in open loop, ``x <- (I + F Ts) x``."""
    n = P.shape[0]
    for i in range(3):
        f_acc[i] /= Tc
        w_acc[i] /= Tc
        w_last[i] = w_acc[i]
    quat_to_dcm_nb(q, C)
    for i in range(3):
        r_c[i] = r0_n[i] + r[i]
    build_F_nb(frame_id, C, f_acc, w_acc, r_c, w_ie_n, pidx, ipos, ivel, iatt, iclk, F)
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


@njit(cache=True, inline="always")
def feedback_step(q, v, r, clk, p, isb, Gh, x, pidx, ipos, ivel, iatt, iclk, isb_s, igg, Ag, Aa):
    """Closed-loop feedback of the posterior error state into the nominal: ISB (m),
    G_g_hat, then ``apply_feedback`` (r -= dr, v -= dv, attitude, p_hat += eps, clock;
    x <- 0) and the compensation matrices of the new p_hat."""
    for s_ in range(5):
        if isb_s[s_] >= 0:
            isb[s_] += x[isb_s[s_]]
    if igg >= 0:
        for i in range(9):
            Gh[i] += x[igg + i]
    apply_feedback(q, v, r, clk, p, x, pidx, ipos, ivel, iatt, iclk)
    comp_mats(p, Ag, Aa)


@njit(cache=True, inline="always")
def clone_feedback(x, icl, clr, clc):
    """Closed loop: the clone's posterior error into its nominal (``r_c -= dr_c``,
    ``cdt_c += d(cdt_c)``; same signs as :func:`apply_feedback`), before ``x <- 0``. Only
    matters at an epoch that updates without re-cloning (no phase there)."""
    for i in range(3):
        clr[i] -= x[icl + i]
    clc[0] += x[icl + 3]


@njit(cache=True, inline="always")
def clone_step(P, x, Phi, record, ipos, iatt, iclk, icl, a_n, has_lever, r_a, clk, clr, clc, clok, TP):
    """Stochastic cloning at a phase epoch (after the feedback): the clone states take the
    error of the antenna position and of the clock, ``x_c = T x`` with
    ``T = [[I, 0, [a x]], [0 .. 1 on cdt]]`` over (pos, att, clock)
    (``dr_a = dr + [a x] phi``, ``a = C_nb l_b`` m, the attitude term only with a lever
    arm), i.e. ``P_cx = T P``, ``P_cc = T P T^T`` (the old clone rows are overwritten; T
    has no clone column). Nominal clone: ``r_c = r_a`` (nav frame, m), ``cdt_c = cdt``.
    Recording: the smoother's transition from this posterior starts at ``Phi = J`` (the
    augmentation ``x <- J x``, identity but the clone rows = T) instead of I."""
    n = P.shape[0]
    # T restricted to its columns (pos x y z, att x y z, cdt): rows dr_a (3) and cdt
    cols = np.array([ipos, ipos + 1, ipos + 2, iatt, iatt + 1, iatt + 2, iclk])
    Tm = np.zeros((4, 7))
    for i in range(3):
        Tm[i, i] = 1.0
    Tm[3, 6] = 1.0
    if has_lever:                     # [a x] = (0, -a2, a1), (a2, 0, -a0), (-a1, a0, 0)
        Tm[0, 4], Tm[0, 5] = -a_n[2], a_n[1]
        Tm[1, 3], Tm[1, 5] = a_n[2], -a_n[0]
        Tm[2, 3], Tm[2, 4] = -a_n[1], a_n[0]
    # TP (4, n) = T P; cc = T P T^T from the columns of TP
    for j in range(n):
        for i in range(4):
            v = 0.0
            for c in range(7):
                v += Tm[i, c] * P[cols[c], j]
            TP[i, j] = v
    cc = np.zeros((4, 4))
    for i in range(4):
        for m in range(4):
            for c in range(7):
                cc[i, m] += Tm[m, c] * TP[i, cols[c]]
    for i in range(4):
        for j in range(n):
            P[icl + i, j] = TP[i, j]
            P[j, icl + i] = TP[i, j]
    for i in range(4):
        for m in range(4):
            P[icl + i, icl + m] = 0.5 * (cc[i, m] + cc[m, i])
    # x_c = T x (x = 0 after the closed-loop feedback; TDCP is closed loop only)
    for i in range(4):
        v = 0.0
        for c in range(7):
            v += Tm[i, c] * x[cols[c]]
        x[icl + i] = v
    if record:                        # Phi = J: the clone rows are T
        for i in range(4):
            for j in range(n):
                Phi[icl + i, j] = 0.0
            for c in range(7):
                Phi[icl + i, cols[c]] = Tm[i, c]
    for i in range(3):
        clr[i] = r_a[i]
    clc[0] = clk[0]
    clok[0] = 1.0


@njit(cache=True, inline="always")
def record_nominal(km, q, v, r, clk, p, isb, Phi, rec):
    """Smoother record (``Recording``) of epoch ``km``: the corrected nominal; restarts
    the transition product Phi at I."""
    n = Phi.shape[0]
    rec.q[km] = q
    rec.v[km] = v
    rec.r[km] = r
    rec.clk[km] = clk
    rec.p[km] = p
    rec.isb[km] = isb
    # restart the transition product from this posterior
    for i in range(n):
        for j in range(n):
            Phi[i, j] = 1.0 if i == j else 0.0


@njit(cache=True, inline="always")
def store_output(jo, q, v, r, clk, p, isb, Gh, x, P, out):
    """Output row ``jo`` of ``out`` (``Outputs``): the nominal, the error state and the
    1-sigma of P."""
    n = P.shape[0]
    out.q[jo] = q
    out.v[jo] = v
    out.r[jo] = r
    out.clk[jo] = clk
    out.p[jo] = p
    out.isb[jo] = isb
    out.g[jo] = Gh
    out.x[jo] = x
    sig = out.sig
    for i in range(n):
        sig[jo, i] = np.sqrt(max(P[i, i], 0.0))
