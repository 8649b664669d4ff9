"""Covariance propagation, measurement updates, feedback and the smoother's transition
product (private numba kernels of the engine, :mod:`deepnav.estimation._kernels`; the
equations are documented in :mod:`deepnav.estimation.engine` and
:mod:`deepnav.estimation.smoother`)."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..ins._kernels import quat_left_rotvec


@njit(cache=True)
def propagate_cov(P, F, ptr, cols, T, qd, FP, tmp):
    """P <- P + T (F P + P F^T) + T^2 F P F^T + diag(qd) (sparse rows of F)."""
    n = P.shape[0]
    for i in range(n):
        a, b = ptr[i], ptr[i + 1]
        if a == b:
            continue
        for j in range(n):
            s = 0.0
            for kk in range(a, b):
                k = cols[kk]
                s += F[i, k] * P[k, j]
            FP[i, j] = s
    # tmp = FP F^T (only rows/cols with non-empty F rows)
    for i in range(n):
        if ptr[i] == ptr[i + 1]:
            continue
        for j in range(n):
            a, b = ptr[j], ptr[j + 1]
            if a == b:
                continue
            s = 0.0
            for kk in range(a, b):
                k = cols[kk]
                s += F[j, k] * FP[i, k]
            tmp[i, j] = s
    T2 = T * T
    for i in range(n):
        ri = ptr[i] != ptr[i + 1]
        for j in range(i, n):
            rj = ptr[j] != ptr[j + 1]
            add = 0.0
            if ri:
                add += T * FP[i, j]
                if rj:
                    add += T2 * tmp[i, j]
            if rj:
                add += T * FP[j, i]
            v = P[i, j] + add
            P[i, j] = v
            P[j, i] = v
        P[i, i] += qd[i]


@njit(cache=True)
def joseph_scalar(P, x, hidx, hval, nh, nu, R, Ph, K, gate):
    """Scalar update with a sparse row h (indices hidx[:nh], values hval[:nh]).

    ``nu`` is the innovation about the nominal (``z - h(x_nom)``); the state already
    holds ``x``, so the residual is ``nu - h x``. Joseph form
    ``P <- (I - K h) P (I - K h)^T + K R K^T``, expanded (exact for any gain K, so it
    keeps its robustness to round-off in K). Returns (residual, S, accepted)."""
    n = P.shape[0]
    for i in range(n):
        s = 0.0
        for kk in range(nh):
            s += P[i, hidx[kk]] * hval[kk]
        Ph[i] = s
    S = R
    for kk in range(nh):
        S += hval[kk] * Ph[hidx[kk]]
    res = nu
    for kk in range(nh):
        res -= hval[kk] * x[hidx[kk]]
    if gate > 0.0 and res * res > gate * S:
        return res, S, False
    for i in range(n):
        K[i] = Ph[i] / S
    for i in range(n):
        x[i] += K[i] * res
    # Joseph form expanded for a scalar: (I-Kh)P(I-Kh)^T + K R K^T
    #   = P - K Ph^T - Ph K^T + (h P h^T + R) K K^T,   h P h^T + R = S
    # evaluated on the upper triangle and mirrored (one pass, exactly symmetric).
    for i in range(n):
        Ki = K[i]
        Pi = Ph[i]
        for j in range(i, n):
            m = P[i, j] - Ki * Ph[j] - Pi * K[j] + S * Ki * K[j]
            P[i, j] = m
            P[j, i] = m
    return res, S, True


@njit(cache=True)
def _inv_small(A, out, na):
    """Gauss-Jordan inverse with partial pivoting of the leading na x na block."""
    _inv_small_ws(A, out, na, np.empty((na, 2 * na)))


@njit(cache=True)
def _inv_small_ws(A, out, na, W):
    """:func:`_inv_small` in the caller's scratch ``W (na, 2 na)`` (overwritten)."""
    for i in range(na):
        for j in range(2 * na):
            W[i, j] = 0.0
    for i in range(na):
        for j in range(na):
            W[i, j] = A[i, j]
        W[i, na + i] = 1.0
    for c in range(na):
        piv = c
        big = abs(W[c, c])
        for r in range(c + 1, na):
            if abs(W[r, c]) > big:
                big = abs(W[r, c])
                piv = r
        if piv != c:
            for j in range(2 * na):
                t = W[c, j]
                W[c, j] = W[piv, j]
                W[piv, j] = t
        d = W[c, c]
        for j in range(2 * na):
            W[c, j] /= d
        for r in range(na):
            if r != c:
                f = W[r, c]
                if f != 0.0:
                    for j in range(2 * na):
                        W[r, j] -= f * W[c, j]
    for i in range(na):
        for j in range(na):
            out[i, j] = W[i, na + j]


@njit(cache=True)
def batch_update(P, x, aidx, Ha, nu, Rd, m, gate, res_out, s_out, ok_out, huber_k=0.0):
    """Update with ``m`` scalars that all depend on the same few states ``aidx`` (na <= 8).

    ``H = [Ha 0]`` (columns ``aidx``), uncorrelated noise ``R = diag(Rd)``. With
    ``G = P[:, aidx]``, ``J = Ha^T R^-1 Ha``, ``b = Ha^T R^-1 res`` and
    ``Mi = (I + J P_aa)^-1`` (matrix inversion lemma, all na x na)::

        K res = G Mi b                       gain applied to the residuals
        L Ha  = Mi J,   L S L^T = Mi (J P_aa J + J) Mi^T     (L = Ha^T S^-1)
        Joseph: (I-KH)P(I-KH)^T + K R K^T = P - G W G^T,
                W = L Ha + (L Ha)^T - L S L^T
        NIS = res^T S^-1 res = res^T R^-1 res - b^T Mi^T P_aa b

    Cost O(n^2 na + m na^2) for the whole batch instead of O(m n^2) for m scalar
    updates; the tests check it against sequential scalar Joseph updates.

    Each scalar is gated on its own prior residual first (``res^2 > gate S_ii``
    rejects it; gate <= 0 disables). ``res = nu - Ha x_a``. Returns (NIS, accepted).

    Robust weighting (``huber_k > 0``, Huber's M-estimator in its Kalman form): a scalar
    kept by the gate whose normalized prior residual ``z = |res| / sqrt(S_ii)`` exceeds
    ``huber_k`` enters with its noise variance inflated, ``R_ii <- R_ii z / huber_k``
    (weight ``huber_k / z`` on the information), so a multipath outlier pulls the state
    linearly, not quadratically, in its size. ``s_out`` keeps the un-inflated prior
    ``S_ii`` so that consistency statistics see the measurement as it came (the
    down-weighting never hides an inconsistency). ``huber_k = 0``: plain update
    (bit-identical).

    This entry allocates its scratch; the engine loop keeps one (:func:`batch_scratch`)
    and calls :func:`batch_update_ws`, the same update without an allocation."""
    return batch_update_ws(P, x, aidx, Ha, nu, Rd, m, gate, res_out, s_out, ok_out, huber_k,
                           batch_scratch(P.shape[0], aidx.shape[0]))


@njit(cache=True)
def batch_scratch(n, na):
    """Scratch of :func:`batch_update_ws` for ``n`` states and up to ``na`` columns."""
    return np.empty(11 * na * na + 3 * na + 2 * n * na)


@njit(cache=True)
def batch_update_ws(P, x, aidx, Ha, nu, Rd, m, gate, res_out, s_out, ok_out, huber_k, ws):
    """:func:`batch_update` in the caller's scratch ``ws`` (:func:`batch_scratch`, sized for
    at least ``aidx.shape[0]`` columns; overwritten): the same operations in the same
    order, no allocation."""
    n = P.shape[0]
    na = aidx.shape[0]
    sq = ws[:9 * na * na].reshape((9, na, na))
    Paa, J, A, Mi, JP, Q, LH, MQ, W = sq[0], sq[1], sq[2], sq[3], sq[4], sq[5], sq[6], sq[7], sq[8]
    o = 9 * na * na
    Wi = ws[o:o + 2 * na * na].reshape((na, 2 * na))
    o += 2 * na * na
    vec = ws[o:o + 3 * na].reshape((3, na))
    b, hp, dxa = vec[0], vec[1], vec[2]
    o += 3 * na
    tall = ws[o:o + 2 * n * na].reshape((2, n, na))
    G, GW = tall[0], tall[1]
    for i in range(na):
        for j in range(na):
            Paa[i, j] = P[aidx[i], aidx[j]]
    J[:, :] = 0.0
    b[:] = 0.0
    nis = 0.0
    mk = 0
    for i in range(m):
        r = nu[i]
        for j in range(na):
            r -= Ha[i, j] * x[aidx[j]]
        sii = Rd[i]
        for j in range(na):
            t = 0.0
            for k in range(na):
                t += Paa[j, k] * Ha[i, k]
            hp[j] = t
            sii += t * Ha[i, j]
        res_out[i] = r
        s_out[i] = sii
        ok = not (gate > 0.0 and r * r > gate * sii)
        ok_out[i] = ok
        if ok:
            mk += 1
            w = 1.0 / Rd[i]
            if huber_k > 0.0:
                zz = r * r / sii
                if zz > huber_k * huber_k:
                    w *= huber_k / np.sqrt(zz)
            nis += r * r * w
            for j in range(na):
                hj = Ha[i, j] * w
                b[j] += hj * r
                for k in range(na):
                    J[j, k] += hj * Ha[i, k]
    if mk == 0:
        return 0.0, 0
    for i in range(na):
        for j in range(na):
            A[i, j] = 1.0 if i == j else 0.0
    for i in range(na):
        for j in range(na):
            t = 0.0
            for k in range(na):
                t += J[i, k] * Paa[k, j]
            A[i, j] += t
    _inv_small_ws(A, Mi, na, Wi)
    # JPJ + J
    for i in range(na):
        for j in range(na):
            t = 0.0
            for k in range(na):
                t += J[i, k] * Paa[k, j]
            JP[i, j] = t
    for i in range(na):
        for j in range(na):
            t = J[i, j]
            for k in range(na):
                t += JP[i, k] * J[k, j]
            Q[i, j] = t
    for i in range(na):
        for j in range(na):
            t = 0.0
            u = 0.0
            for k in range(na):
                t += Mi[i, k] * J[k, j]
                u += Mi[i, k] * Q[k, j]
            LH[i, j] = t
            MQ[i, j] = u
    for i in range(na):
        for j in range(na):
            t = 0.0
            for k in range(na):
                t += MQ[i, k] * Mi[j, k]
            W[i, j] = LH[i, j] + LH[j, i] - t
    for i in range(na):
        t = 0.0
        for k in range(na):
            t += Mi[i, k] * b[k]
        dxa[i] = t
    # NIS correction  b^T Mi^T Paa b = (Mi b)^T Paa b
    for i in range(na):
        t = 0.0
        for k in range(na):
            t += Paa[i, k] * b[k]
        nis -= dxa[i] * t
    for i in range(n):
        for j in range(na):
            G[i, j] = P[i, aidx[j]]
    for i in range(n):
        s = 0.0
        for j in range(na):
            s += G[i, j] * dxa[j]
        x[i] += s
        for j in range(na):
            t = 0.0
            for k in range(na):
                t += G[i, k] * W[k, j]
            GW[i, j] = t
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for a in range(na):
                s += GW[i, a] * G[j, a]
            v = P[i, j] - s
            P[i, j] = v
            P[j, i] = v
    return nis, mk


@njit(cache=True)
def apply_feedback(q, v, r, clk, p, x, pidx, ipos, ivel, iatt, iclk):
    """Closed-loop correction and reset (engine.py): ``r -= dr``, ``v -= dv``,
    ``C_nb <- exp([phi x]) C_nb`` (``q <- q(phi) * q``, exact), instrument compensation
    ``p += eps``, clock ``+= d(clock)``, ``x <- 0``."""
    for i in range(3):
        r[i] -= x[ipos + i]
        v[i] -= x[ivel + i]
    quat_left_rotvec(q, x[iatt:iatt + 3])
    for pp in range(27):
        if pidx[pp] >= 0:
            p[pp] += x[pidx[pp]]
    if iclk >= 0:
        clk[0] += x[iclk]
        clk[1] += x[iclk + 1]
    x[:] = 0.0


@njit(cache=True)
def phi_step(Phi, F, ptr, cols, Tc, tmp):
    """Phi <- (I + F Tc) Phi using the sparse rows of F (the transition the covariance
    propagation applies, accumulated between measurement epochs for the smoother)."""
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
