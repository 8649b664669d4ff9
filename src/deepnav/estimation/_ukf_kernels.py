"""Compiled error-state unscented filter (private). The equations are in
:mod:`deepnav.estimation.ukf`; this file only implements them. The strapdown steps,
the compensation and the pseudorange model are the same compiled functions the EKF
uses (``ins._kernels``, ``measurements.tight_predict_nb``), and the loop reuses the
EKF's nominal step, innovation store and output store (``_steps``, ``_epoch``) on the
same named bundles (``_bundles``)."""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ..ins._kernels import comp_mats, compensate_nb, mech_step, quat_left_rotvec
from ._epoch import store_innovations
from ._slots import (
    C_STARTED,
    CLK_HI,
    CLK_LO,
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
    V_HI,
    V_LO,
    WACC_HI,
    WACC_LO,
)
from ._steps import make_work, nominal_step, store_output
from .measurements import tight_predict_nb


# ----------------------------------------------------------------------------- small algebra
@njit(cache=True)
def rotvec_between(qa, qb, out):
    """Rotation vector of ``qa * conj(qb)`` (so that ``qa = exp(out/2) * qb``)."""
    b0, b1, b2, b3 = qb[0], -qb[1], -qb[2], -qb[3]
    a0, a1, a2, a3 = qa[0], qa[1], qa[2], qa[3]
    w = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    x = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
    y = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
    z = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = np.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        f = 2.0 / w     # 2 atan2(s, w)/s -> 2/w (error O(s^2), s < 1e-12)
    else:
        f = 2.0 * np.arctan2(s, w) / s
    out[0] = f * x
    out[1] = f * y
    out[2] = f * z


@njit(cache=True)
def perturb(q, v, r, clk, p, dx, pidx, ipos, ivel, iatt, iclk, q_o, v_o, r_o, clk_o, p_o):
    """The state implied by the error sample ``dx`` about the nominal ``(q, v, r, clk, p)``:
    ``r - dr``, ``v - dv``, ``exp([phi x]) C``, ``p + eps``, ``clk + dclk``. The same map is
    the closed-loop feedback (with ``dx`` the estimate)."""
    for i in range(3):
        r_o[i] = r[i] - dx[ipos + i]
        v_o[i] = v[i] - dx[ivel + i]
    for i in range(4):
        q_o[i] = q[i]
    quat_left_rotvec(q_o, dx[iatt:iatt + 3])
    for i in range(27):
        p_o[i] = p[i]
        if pidx[i] >= 0:
            p_o[i] += dx[pidx[i]]
    clk_o[0] = clk[0]
    clk_o[1] = clk[1]
    if iclk >= 0:
        clk_o[0] += dx[iclk]
        clk_o[1] += dx[iclk + 1]


@njit(cache=True)
def error_of(q, v, r, clk, p, qs, vs, rs, clks, ps, pidx, ipos, ivel, iatt, iclk, dx):
    """Inverse of :func:`perturb`: the error state of the nominal ``(q, v, r, clk, p)``
    with respect to the sample state ``(qs, vs, rs, clks, ps)`` (taken as the truth)."""
    n = dx.shape[0]
    for i in range(n):
        dx[i] = 0.0
    for i in range(3):
        dx[ipos + i] = r[i] - rs[i]
        dx[ivel + i] = v[i] - vs[i]
    ph = np.empty(3)
    rotvec_between(qs, q, ph)
    for i in range(3):
        dx[iatt + i] = ph[i]
    for i in range(27):
        if pidx[i] >= 0:
            dx[pidx[i]] = ps[i] - p[i]
    if iclk >= 0:
        dx[iclk] = clks[0] - clk[0]
        dx[iclk + 1] = clks[1] - clk[1]


@njit(cache=True)
def chol_lower(A, L, n):
    """Cholesky ``A = L L^T`` of the leading n x n block; returns False if not PD."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > 0.0):
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def sqrt_cov(P, S, Rw, Lw, dsc):
    """Lower-triangular ``S`` with ``S S^T = P`` (to within the jitter), computed on the
    correlation matrix ``D^-1 P D^-1`` (the states span 18 orders of magnitude in
    variance). If that is not numerically PD a jitter ``eps I`` (1e-12, 1e-10, ... 1e-4)
    is added to the correlation matrix. Returns the jitter used (0.0 normally)."""
    n = P.shape[0]
    for i in range(n):
        d = P[i, i]
        dsc[i] = np.sqrt(d) if d > 0.0 else 0.0
    for i in range(n):
        for j in range(n):
            if dsc[i] > 0.0 and dsc[j] > 0.0:
                Rw[i, j] = 0.5 * (P[i, j] + P[j, i]) / (dsc[i] * dsc[j])
            else:
                Rw[i, j] = 1.0 if i == j else 0.0
    jit = 0.0
    ok = chol_lower(Rw, Lw, n)
    while not ok:
        jit = 1e-12 if jit == 0.0 else jit * 100.0
        if jit > 1e-4:
            raise ValueError("UKF: covariance is not positive definite (jitter 1e-4 exceeded)")
        for i in range(n):
            Rw[i, i] = 1.0 + jit
        ok = chol_lower(Rw, Lw, n)
    for i in range(n):
        for j in range(n):
            S[i, j] = dsc[i] * Lw[i, j]
    return jit


@njit(cache=True)
def ut_update(P, S, gam, Wm0, Wc0, Wi, Z, nu, Rd, m, gate, dx, res_out, s_out, ok_out,
              Pxz, Pzz, Lz, zbar):
    """Unscented measurement update from measurement sigma points.

    The error-state sigma points are ``X_0 = 0``, ``X_{+j} = gam S[:, j]``,
    ``X_{-j} = -gam S[:, j]`` (``j < n``); ``Z[i, :m]`` the predicted measurement of
    point ``i`` (row 0 the nominal, rows ``1..n`` the + points, ``n+1..2n`` the - ones)
    and ``nu[:m]`` the measurements. Then::

        zbar = sum_i Wm_i Z_i,  Pzz = sum_i Wc_i (Z_i - zbar)(Z_i - zbar)^T + diag(Rd)
        Pxz  = sum_i Wc_i X_i (Z_i - zbar)^T = gam Wi sum_j S[:, j] (Z_{+j} - Z_{-j})^T
        each scalar gated on its prior residual: (nu_a - zbar_a)^2 > gate Pzz_aa -> out
        Lz Lz^T = Pzz (accepted),  A = Pxz Lz^-T,  e = Lz^-1 (nu - zbar)
        dx = A e  (= K res),  P <- P - A A^T  (= P - K Pzz K^T),  NIS = e^T e

    (``sum_i Wm_i X_i = 0`` for the symmetric set.) Returns (NIS, accepted count)."""
    n = P.shape[0]
    for a in range(m):
        t = Wm0 * Z[0, a]
        for i in range(1, 2 * n + 1):
            t += Wi * Z[i, a]
        zbar[a] = t
    for a in range(m):
        for b in range(a, m):
            t = Wc0 * (Z[0, a] - zbar[a]) * (Z[0, b] - zbar[b])
            for i in range(1, 2 * n + 1):
                t += Wi * (Z[i, a] - zbar[a]) * (Z[i, b] - zbar[b])
            Pzz[a, b] = t
            Pzz[b, a] = t
        Pzz[a, a] += Rd[a]
    # gating on each scalar's own prior residual
    acc = np.empty(m, dtype=np.int64)
    na = 0
    for a in range(m):
        r = nu[a] - zbar[a]
        res_out[a] = r
        s_out[a] = Pzz[a, a]
        ok = not (gate > 0.0 and r * r > gate * Pzz[a, a])
        ok_out[a] = ok
        if ok:
            acc[na] = a
            na += 1
    for i in range(n):
        dx[i] = 0.0
    if na == 0:
        return 0.0, 0
    D = np.empty((n, na))
    for j in range(n):
        for b in range(na):
            D[j, b] = Z[1 + j, acc[b]] - Z[1 + n + j, acc[b]]
    Pxz[:, :na] = np.dot(S, D) * (gam * Wi)
    Pa = np.empty((na, na))
    for a in range(na):
        for b in range(na):
            Pa[a, b] = Pzz[acc[a], acc[b]]
    if not chol_lower(Pa, Lz, na):
        raise ValueError("UKF: innovation covariance is not positive definite")
    # A = Pxz Lz^-T : solve Lz A^T = Pxz^T row by row (forward substitution)
    A = np.empty((n, na))
    for i in range(n):
        for b in range(na):
            t = Pxz[i, b]
            for c in range(b):
                t -= Lz[b, c] * A[i, c]
            A[i, b] = t / Lz[b, b]
    e = np.empty(na)
    nis = 0.0
    for b in range(na):
        t = res_out[acc[b]]
        for c in range(b):
            t -= Lz[b, c] * e[c]
        e[b] = t / Lz[b, b]
        nis += e[b] * e[b]
    for i in range(n):
        t = 0.0
        for b in range(na):
            t += A[i, b] * e[b]
        dx[i] = t
    AAt = np.dot(A, A.T)
    for i in range(n):
        for j in range(i, n):
            v = P[i, j] - 0.5 * (AAt[i, j] + AAt[j, i])
            P[i, j] = v
            P[j, i] = v
    return nis, na


# ----------------------------------------------------------------------------- the loop
UkfWork = namedtuple("UkfWork", ("S", "Rw", "Lw", "dsc", "qs", "vs", "rs", "cs", "ps", "Ags", "Aas", "dthp_s",
                                 "dvp_s", "X", "Xc", "dxs", "xbar", "Z", "nu_b", "R_b", "res_b", "s_b", "ok_b",
                                 "slot", "Pxz", "Pzz", "Lz", "zbar", "rr", "vv", "stats"))
UkfWork.__doc__ = """Scratch of the UKF loop: the 2n sigma states (``qs, vs, rs, cs, ps`` and their
compensation), their errors ``X``, the measurement sigma points ``Z`` and the batch
rows; ``stats`` (4,) out: square roots, of those with jitter, largest jitter, blocks."""

UtWeights = namedtuple("UtWeights", ("gam", "Wm0", "Wc0", "Wi"))


@njit(cache=True)
def make_ukf_work(n, M, stats):
    ns = 2 * n
    mmax = 2 * M
    return UkfWork(np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros(n),
                   np.empty((ns, 4)), np.empty((ns, 3)), np.empty((ns, 3)), np.empty((ns, 2)), np.empty((ns, 27)),
                   np.empty((ns, 3, 3)), np.empty((ns, 3, 3)), np.empty((ns, 3)), np.empty((ns, 3)),
                   np.empty((ns, n)), np.empty((ns, n)), np.empty(n), np.empty(n),
                   np.empty((ns + 1, mmax)), np.empty(mmax), np.empty(mmax), np.empty(mmax), np.empty(mmax),
                   np.zeros(mmax, dtype=np.bool_), np.empty(mmax, dtype=np.int64), np.empty((n, mmax)),
                   np.empty((mmax, mmax)), np.zeros((mmax, mmax)), np.empty(mmax), np.empty(3), np.empty(3), stats)


@njit(cache=True)
def _sqrt_counted(P, u):
    jt = sqrt_cov(P, u.S, u.Rw, u.Lw, u.dsc)
    u.stats[0] += 1
    if jt > 0.0:
        u.stats[1] += 1
        u.stats[2] = max(u.stats[2], jt)


@njit(cache=True)
def ukf_draw(k, imu, st, ix, ut, w, u):
    """Draw the 2n sigma states about the nominal (x = 0 after the reset), each with its
    compensation, and the previous compensated increments (coning/sculling) of the
    nominal and of every sigma state, each with its own p."""
    nav_s, P = st.nav_s, st.P
    n = P.shape[0]
    q, v, r = nav_s[Q_LO:Q_HI], nav_s[V_LO:V_HI], nav_s[R_LO:R_HI]
    clk, p = nav_s[CLK_LO:CLK_HI], nav_s[P_LO:P_HI]
    T, dth_m, dv_m = imu.T, imu.dth_m, imu.dv_m
    qs, vs, rs, cs, ps, Ags, Aas, dthp_s, dvp_s = u.qs, u.vs, u.rs, u.cs, u.ps, u.Ags, u.Aas, u.dthp_s, u.dvp_s
    dxs, S, gam = u.dxs, u.S, ut.gam
    pidx, ipos, ivel, iatt, iclk = ix.pidx, ix.ipos, ix.ivel, ix.iatt, ix.iclk
    _sqrt_counted(P, u)
    u.stats[3] += 1
    for j in range(n):
        for sgn in range(2):
            i = j + sgn * n
            f = gam if sgn == 0 else -gam
            for a in range(n):
                dxs[a] = f * S[a, j]
            perturb(q, v, r, clk, p, dxs, pidx, ipos, ivel, iatt, iclk, qs[i], vs[i], rs[i], cs[i], ps[i])
            comp_mats(ps[i], Ags[i], Aas[i])
    kp = k - 2 if k >= 2 else 0
    for i in range(2 * n):
        compensate_nb(dth_m[kp], dv_m[kp], T, Ags[i], ps[i, 15:18], Aas[i], ps[i, 0:3],
                      ps[i, 12:15], dthp_s[i], dvp_s[i])
    compensate_nb(dth_m[kp], dv_m[kp], T, w.Ag, p[15:18], w.Aa, p[0:3], p[12:15], nav_s[DTHP_LO:DTHP_HI],
                  nav_s[DVP_LO:DVP_HI])


@njit(cache=True)
def ukf_sigma_step(k, geo, imu, w, u):
    """IMU interval ``k-1 -> k`` of every sigma state through the full mechanization."""
    T, dth_m, dv_m = imu.T, imu.dth_m, imu.dv_m
    qs, vs, rs, cs, ps, Ags, Aas, dthp_s, dvp_s = u.qs, u.vs, u.rs, u.cs, u.ps, u.Ags, u.Aas, u.dthp_s, u.dvp_s
    frame_id, r0_i, C_il, work, dth, dv = geo.frame_id, geo.r0_i, geo.C_il, w.work, w.dth, w.dv
    for i in range(ps.shape[0]):
        mech_step(frame_id, dth_m[k - 1], dv_m[k - 1], T, Ags[i], ps[i, 15:18], Aas[i], ps[i, 0:3],
                  ps[i, 12:15], k == 1, qs[i], vs[i], rs[i], dthp_s[i], dvp_s[i], r0_i, C_il, work, dth, dv)
        cs[i, 0] += cs[i, 1] * T


@njit(cache=True)
def ukf_covariance_step(st, ix, tun, ut, Tc, w, u):
    """Back to error space after ``Tc`` s: errors X_i of the nominal w.r.t. each sigma
    state, the weighted mean and covariance, the process noise, then the closed-loop
    feedback of the predicted mean into the nominal (reset)."""
    nav_s, P = st.nav_s, st.P
    n = P.shape[0]
    q, v, r = nav_s[Q_LO:Q_HI], nav_s[V_LO:V_HI], nav_s[R_LO:R_HI]
    clk, p = nav_s[CLK_LO:CLK_HI], nav_s[P_LO:P_HI]
    X, Xc, xbar, Wi, iclk = u.X, u.Xc, u.xbar, ut.Wi, ix.iclk
    ns = 2 * n
    qs, vs, rs, cs, ps = u.qs, u.vs, u.rs, u.cs, u.ps
    pidx, ipos, ivel, iatt = ix.pidx, ix.ipos, ix.ivel, ix.iatt
    for i in range(ns):
        error_of(q, v, r, clk, p, qs[i], vs[i], rs[i], cs[i], ps[i], pidx, ipos, ivel, iatt, iclk, X[i])
    for a in range(n):
        t = 0.0
        for i in range(ns):
            t += X[i, a]
        xbar[a] = Wi * t          # the nominal (point 0) has error 0
    for i in range(ns):
        for a in range(n):
            Xc[i, a] = X[i, a] - xbar[a]
    XtX = np.dot(Xc.T, Xc)        # BLAS; the sum of outer products
    Wc0, qpsd = ut.Wc0, tun.qpsd
    for a in range(n):
        for b in range(a, n):
            t = Wc0 * xbar[a] * xbar[b] + Wi * 0.5 * (XtX[a, b] + XtX[b, a])
            P[a, b] = t
            P[b, a] = t
        P[a, a] += qpsd[a] * Tc
    if iclk >= 0:
        P[iclk, iclk] += tun.clk_q2 * Tc ** 3 / 3.0
        P[iclk, iclk + 1] += tun.clk_q2 * Tc ** 2 / 2.0
        P[iclk + 1, iclk] += tun.clk_q2 * Tc ** 2 / 2.0
    # closed loop: feed the predicted mean back into the nominal, reset
    perturb(q, v, r, clk, p, xbar, pidx, ipos, ivel, iatt, iclk, q, v, r, clk, p)
    comp_mats(p, w.Ag, w.Aa)


@njit(cache=True)
def ukf_measurement_sigma_points(km, st, ix, ut, meas, w, u):
    """Rows of tight epoch ``km`` (pr, prr per usable channel) and their values at the
    2n+1 measurement sigma points about the (reset) nominal into ``u.Z``. Returns mm."""
    nav_s = st.nav_s
    n = st.P.shape[0]
    r, v = nav_s[R_LO:R_HI], nav_s[V_LO:V_HI]
    S, Z, slot, rr, vv, M = u.S, u.Z, u.slot, u.rr, u.vv, meas.M
    ok, pr, prr, pr_sig, prr_sig, nu_b, R_b = meas.ok, meas.pr, meas.prr, meas.pr_sig, meas.prr_sig, u.nu_b, u.R_b
    sat_pos, sat_vel, wu, whr = meas.sat_pos, meas.sat_vel, w.u, w.hr
    ipos, ivel, iclk, gam = ix.ipos, ix.ivel, ix.iclk, ut.gam
    _sqrt_counted(st.P, u)
    mm = 0
    for m in range(M):
        if not ok[km, m]:
            continue
        if pr_sig[km, m] > 0.0:
            nu_b[mm] = pr[km, m]
            R_b[mm] = pr_sig[km, m] ** 2
            slot[mm] = m
            mm += 1
        if prr_sig[km, m] > 0.0:
            nu_b[mm] = prr[km, m]
            R_b[mm] = prr_sig[km, m] ** 2
            slot[mm] = M + m
            mm += 1
    for i in range(2 * n + 1):
        # the measurement depends on r, v and the clock of the sample state
        c0 = nav_s[CLK_LO]
        c1 = nav_s[CLK_LO + 1]
        if i == 0:
            for a in range(3):
                rr[a] = r[a]
                vv[a] = v[a]
        else:
            j = (i - 1) % n
            f = gam if i <= n else -gam
            for a in range(3):
                rr[a] = r[a] - f * S[ipos + a, j]
                vv[a] = v[a] - f * S[ivel + a, j]
            c0 += f * S[iclk, j]
            c1 += f * S[iclk + 1, j]
        a = 0
        while a < mm:
            ch = slot[a] % M
            rho, rdot = tight_predict_nb(rr, vv, c0, c1, sat_pos[km, ch], sat_vel[km, ch], wu, whr)
            Z[i, a] = rho if slot[a] < M else rdot
            if a + 1 < mm and slot[a + 1] == M + ch:     # the same channel's rate
                Z[i, a + 1] = rdot
                a += 1
            a += 1
    return mm


@njit(cache=True)
def run_ukf(geo, imu, st, ix, tun, ut, meas, ep, out, stats):
    """The UKF loop over IMU samples ``0..N``; see ukf.py for the algorithm. The same
    bundles as the EKF's ``_kernels.run_filter`` (:mod:`._bundles`; ``ut`` the
    ``UtWeights``) and its nominal step and stores (:mod:`._steps`); ``stats`` (4,) out:
    number of covariance square roots, of those needing jitter, largest jitter, number of
    sigma-point propagation blocks. Not supported (refused by ukf.run_ukf): irregular
    ``imu.dts``, a lever arm, constraints, inter-system-bias and G_g states, loose
    measurements, open loop, Huber weighting."""
    nav_s, P, x = st.nav_s, st.P, st.x
    n = P.shape[0]
    N = imu.dth_m.shape[0]
    K = meas.idx.shape[0]
    M = meas.M
    T, cov_steps = imu.T, imu.cov_steps
    for i in range(n):
        for j in range(i + 1, n):
            a = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = a
            P[j, i] = a
    w = make_work(n, M, ix, tun)
    u = make_ukf_work(n, M, stats)
    comp_mats(nav_s[P_LO:P_HI], w.Ag, w.Aa)
    q, v, r, clk = nav_s[Q_LO:Q_HI], nav_s[V_LO:V_HI], nav_s[R_LO:R_HI], nav_s[CLK_LO:CLK_HI]
    p, isb, Gh = nav_s[P_LO:P_HI], nav_s[ISB_LO:ISB_HI], nav_s[GG_LO:GG_HI]
    dth_p, dv_p = nav_s[DTHP_LO:DTHP_HI], nav_s[DVP_LO:DVP_HI]
    w_acc, f_acc = nav_s[WACC_LO:WACC_HI], nav_s[FACC_LO:FACC_HI]
    cnt_s = st.cnt_s
    s_acc = 0
    km = 0
    jo = 0
    jp = 0
    npout = out.pidx.shape[0]
    nout = out.idx.shape[0]
    for k in range(N + 1):
        if k > 0:
            if s_acc == 0:
                ukf_draw(k, imu, st, ix, ut, w, u)
            nominal_step(k, geo.frame_id, geo.r0_i, geo.C_il, imu.dth_m, imu.dv_m, T, cnt_s[C_STARTED] == 0, w.Ag,
                         w.Aa, -1, q, v, r, clk, p, dth_p, dv_p, w_acc, f_acc, Gh, w.work, w.dth, w.dv, w.dth_g,
                         w.dv_g)
            cnt_s[C_STARTED] = 1
            ukf_sigma_step(k, geo, imu, w, u)
            s_acc += 1
        has_meas = km < K and meas.idx[km] == k
        has_out = jo < nout and out.idx[jo] == k
        # covariance epochs on their own grid (k = j cov_steps) and at measurements; an
        # output row off the grid records the nominal state and the last covariance
        if s_acc > 0 and (s_acc >= cov_steps or has_meas or k % cov_steps == 0):
            ukf_covariance_step(st, ix, tun, ut, s_acc * T, w, u)
            s_acc = 0
        if has_meas and meas.mode == 1:
            mm = ukf_measurement_sigma_points(km, st, ix, ut, meas, w, u)
            nis_k, cnt = ut_update(P, u.S, ut.gam, ut.Wm0, ut.Wc0, ut.Wi, u.Z, u.nu_b, u.R_b, mm, tun.gate, x,
                                   u.res_b, u.s_b, u.ok_b, u.Pxz, u.Pzz, u.Lz, u.zbar)
            store_innovations(km, mm, M, u.slot, u.res_b, u.s_b, u.ok_b, ep.innov, ep.innov_s, ep.accepted)
            ep.nis[km] = nis_k
            ep.nmeas[km] = cnt
            if cnt > 0:
                perturb(q, v, r, clk, p, x, ix.pidx, ix.ipos, ix.ivel, ix.iatt, ix.iclk, q, v, r, clk, p)
                comp_mats(p, w.Ag, w.Aa)
                x[:] = 0.0
        if has_meas:
            km += 1
        if has_out:
            store_output(jo, q, v, r, clk, p, isb, Gh, x, P, out)
            jo += 1
        if jp < npout and out.pidx[jp] == k:
            out.P[jp] = P
            jp += 1
