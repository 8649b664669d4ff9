"""Covariance-only flight evaluation: the filter's covariance recursion along a given
trajectory, without sensors, estimates or Monte Carlo.

Why it is exact
---------------
In the engine (:mod:`deepnav.estimation.engine`) the covariance ``P`` never depends on
the measured values, only on the *linearization point* (the nominal the Jacobians are
evaluated at) and on which satellites are tracked::

    propagation, every covariance step of length Tc (error_model.py):
        F <- F(C_nb, mean compensated f_b, mean compensated w_b, r)
        P <- P + Tc (F P + P F^T) + Tc^2 F P F^T + diag(q) Tc  (+ exact clock terms)
    update at a receiver epoch (measurements.py, paper eqs. 3-4):
        pseudorange row    h = [u^T, 0, 0 | 1, 0]         on (dr, dv | cdt, cddt)
        rate row           h = [h_r^T, k u^T | 0, 1]
        P <- P - G W G^T   (exact Joseph form of the engine's batch update, G = P[:, a])

The batch update of the engine depends on its rows only through the information
``J = sum_i h_i h_i^T / sigma_i^2`` (an 8x8 matrix on the measured states, see
``estimation._kernels.batch_update``), so this module accumulates ``J``, factors it
(``J = L L^T``, Cholesky) and hands the engine's own ``batch_update`` the 8 rows
``L[:, k]^T`` with unit noise: the same update, 8 rows instead of
~26. F comes from ``error_model.build_F_nb``, the propagation from
``_kernels.propagate_cov`` and the rows from ``measurements.tight_predict_k_nb``: no
kernel is copied. With the filter's own nominal as the linearization point the
result equals the filter's covariance to round-off (tested on the paper preset, with
the open-loop filter, whose nominal is reproducible by a strapdown run).

Linearized along the truth instead (what a design study must do, before any filter
has run), the covariance differs from a closed-loop filter's only through the
nominal's errors: attitude (up to 40' at the start), instrument compensation
(2e-4 relative on f), position (metres, in the gravity gradient and the lines of
sight). These change F and H by ~1e-4 to 1e-2 relative, so sigmas agree to a few
per mille after the attitude has converged (tested, tolerance stated there).

Decimation (for a search)
-------------------------
``Geometry.weight`` lets one update stand for several receiver epochs: with a
covariance step of ``d`` receiver intervals and weight ``d``, the information of the
``d`` epochs of the step is applied once at its end (epochs up to ``d/rate`` s apart
treated as simultaneous; the state moves by ``F x Tc`` in between). The error this
makes is measured against the full-rate recursion (tested: <1.5 % on s_x, k2_x at
100 s for d = 10).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from ..estimation._kernels import batch_update, propagate_cov
from ..estimation.engine import FilterConfig, initial_covariance, process_noise
from ..estimation.error_model import build_F_nb, sparsity_pattern
from ..estimation.measurements import tight_predict_k_nb
from ..imu.grades import ImuSpec

__all__ = ["Linearization", "Geometry", "CovarianceResult", "covariance_flight",
           "linearization_from_truth", "linearization_from_nav", "geometry_from_epochs"]


@dataclass(frozen=True)
class Linearization:
    """The trajectory F and H are evaluated along, at covariance-step ends.

    ``t (J+1,)`` s, step ends (``t[0]`` the start); ``C_nb (J+1,3,3)``, ``r (J+1,3)``,
    ``v (J+1,3)`` (nav frame l: position from the launch point, inertial velocity) at
    those times; ``f_b, w_b (J,3)`` mean specific force (m/s^2) and angular rate (rad/s)
    along body axes over step ``j`` (from ``t[j]`` to ``t[j+1]``).
    """

    t: np.ndarray
    C_nb: np.ndarray
    r: np.ndarray
    v: np.ndarray
    f_b: np.ndarray
    w_b: np.ndarray


@dataclass(frozen=True)
class Geometry:
    """Satellites at the updates: ``step (K,)`` index into ``Linearization.t`` (>= 1,
    strictly increasing) of each update; ``sat_pos, sat_vel (K,M,3)`` nav frame (m,
    m/s); ``ok (K,M)``; ``pr_sigma, prr_sigma (K,M)`` 1-sigma (m, m/s; 0 = not used);
    ``weight (K,)`` number of receiver epochs each update stands for (1 = exact)."""

    step: np.ndarray
    sat_pos: np.ndarray
    sat_vel: np.ndarray
    ok: np.ndarray
    pr_sigma: np.ndarray
    prr_sigma: np.ndarray
    weight: np.ndarray


@dataclass(frozen=True)
class CovarianceResult:
    layout: object
    t: np.ndarray              # (J+1,) s
    sigma: np.ndarray          # (J+1, n) 1-sigma after the update of each step
    P_final: np.ndarray
    nsat: np.ndarray           # (K,) satellites used at each update

    def sigma3_at(self, label: str, t: float) -> float:
        """3-sigma of state ``label`` at the last step end <= t (s)."""
        i = self.layout.labels.index(label)
        j = int(np.searchsorted(self.t, t + 1e-9, side="right")) - 1
        return float(3.0 * self.sigma[max(j, 0), i])


@njit(cache=True)
def _info_rows(Jm, Ha):
    """Rows ``Ha[:m]`` with ``sum_k Ha_k^T Ha_k = Jm`` (8x8 symmetric positive semi-definite):
    outer-product Cholesky ``Jm = L L^T``, row k = column k of L; a pivot below 1e-12 of
    the largest diagonal (fewer than 4 satellites: a rank-deficient J) is dropped with
    its column, which is then zero to that precision. Destroys Jm. Returns m."""
    na = Jm.shape[0]
    dmax = 0.0
    for a in range(na):
        dmax = max(dmax, Jm[a, a])
    m = 0
    for c in range(na):
        piv = Jm[c, c]
        if piv <= 1e-12 * dmax:
            continue
        s = np.sqrt(piv)
        for a in range(na):
            Ha[m, a] = 0.0
        for a in range(c, na):
            Ha[m, a] = Jm[a, c] / s
        for a in range(c, na):
            for b in range(c, na):
                Jm[a, b] -= Ha[m, a] * Ha[m, b]
        m += 1
    return m


@njit(cache=True)
def _cov_kernel(frame_id, r0_n, w_ie_n, C, f, w, r, v, dt, ustep, sp, sv, ok, prs, prrs, wgt,
                P, qpsd, q2, pidx, ipos, ivel, iatt, iclk, ptr, cols, out_sig, nsat):
    """Covariance recursion (module doc). All state in the arrays; P updated in place."""
    n = P.shape[0]
    J = dt.shape[0]
    K = ustep.shape[0]
    M = sp.shape[1]
    F = np.zeros((n, n))
    FP = np.zeros((n, n))
    tmp = np.zeros((n, n))
    qd = np.empty(n)
    x = np.zeros(n)
    aidx = np.empty(8, dtype=np.int64)
    for i in range(3):
        aidx[i] = ipos + i
        aidx[3 + i] = ivel + i
    aidx[6] = iclk
    aidx[7] = iclk + 1
    Jm = np.zeros((8, 8))
    Ha = np.zeros((8, 8))
    nu = np.zeros(8)
    Rd = np.ones(8)
    res = np.empty(8)
    sres = np.empty(8)
    okb = np.zeros(8, dtype=np.bool_)
    h = np.zeros(8)
    u = np.empty(3)
    hr = np.empty(3)
    r_c = np.empty(3)
    Cj = np.empty((3, 3))
    for i in range(n):
        out_sig[0, i] = np.sqrt(max(P[i, i], 0.0))
    km = 0
    for j in range(1, J + 1):
        Tc = dt[j - 1]
        for a in range(3):
            r_c[a] = r0_n[a] + r[j, a]
            for b in range(3):
                Cj[a, b] = C[j, a, b]
        build_F_nb(frame_id, Cj, f[j - 1], w[j - 1], r_c, w_ie_n, pidx, ipos, ivel, iatt, iclk, F)
        for i in range(n):
            qd[i] = qpsd[i] * Tc
        propagate_cov(P, F, ptr, cols, Tc, qd, FP, tmp)
        if iclk >= 0:
            P[iclk, iclk] += q2 * Tc ** 3 / 3.0
            P[iclk, iclk + 1] += q2 * Tc ** 2 / 2.0
            P[iclk + 1, iclk] += q2 * Tc ** 2 / 2.0
        if km < K and ustep[km] == j:
            for a in range(8):
                for b in range(8):
                    Jm[a, b] = 0.0
            cnt = 0
            for m in range(M):
                if not ok[km, m]:
                    continue
                _, _, kf = tight_predict_k_nb(r[j], v[j], 0.0, 0.0, sp[km, m], sv[km, m], u, hr)
                used = False
                if prs[km, m] > 0.0:
                    for a in range(8):
                        h[a] = 0.0
                    for a in range(3):
                        h[a] = u[a]
                    h[6] = 1.0
                    iw = wgt[km] / prs[km, m] ** 2
                    for a in range(8):
                        for b in range(8):
                            Jm[a, b] += h[a] * h[b] * iw
                    used = True
                if prrs[km, m] > 0.0:
                    for a in range(3):
                        h[a] = hr[a]
                        h[3 + a] = kf * u[a]
                    h[6] = 0.0
                    h[7] = 1.0
                    iw = wgt[km] / prrs[km, m] ** 2
                    for a in range(8):
                        for b in range(8):
                            Jm[a, b] += h[a] * h[b] * iw
                    used = True
                if used:
                    cnt += 1
            nsat[km] = cnt
            if cnt > 0:
                mm = _info_rows(Jm, Ha)
                batch_update(P, x, aidx, Ha, nu, Rd, mm, 0.0, res, sres, okb)
            km += 1
        for i in range(n):
            out_sig[j, i] = np.sqrt(max(P[i, i], 0.0))
    return km


def covariance_flight(lin: Linearization, geo: Geometry, cfg: FilterConfig, spec: ImuSpec | None,
                      frame, P0: np.ndarray | None = None) -> CovarianceResult:
    """Run the covariance recursion (module doc) in the launch frame ``l`` of ``frame``
    (a :class:`deepnav.frames.LaunchFrame`) for the layout and noise of ``cfg``/``spec``;
    returns the 1-sigma history of every state at every step end."""
    L = cfg.layout
    if cfg.frame != "l":
        raise ValueError("covariance_flight: only the launch frame 'l' is supported")
    if "clock" not in L:
        raise ValueError("covariance_flight: tight coupling needs the 'clock' block")
    t = np.ascontiguousarray(lin.t, dtype=float)
    J = t.size - 1
    for name, a, shp in (("C_nb", lin.C_nb, (J + 1, 3, 3)), ("r", lin.r, (J + 1, 3)),
                         ("v", lin.v, (J + 1, 3)), ("f_b", lin.f_b, (J, 3)), ("w_b", lin.w_b, (J, 3))):
        if np.shape(a) != shp:
            raise ValueError(f"Linearization.{name}: expected shape {shp}, got {np.shape(a)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"Linearization.{name}: NaN or infinite values")
    dt = np.diff(t)
    if J < 1 or np.any(dt <= 0):
        raise ValueError("Linearization.t: need >= 2 strictly increasing times")
    step = np.ascontiguousarray(geo.step, dtype=np.int64)
    if step.size and (np.any(np.diff(step) <= 0) or step[0] < 1 or step[-1] > J):
        raise ValueError(f"Geometry.step: strictly increasing indices in [1, {J}] expected")
    P = initial_covariance(cfg, spec) if P0 is None else np.array(P0, dtype=float)
    qpsd, q2 = process_noise(cfg, spec)
    ptr, cols = _pattern(L.blocks)
    out_sig = np.empty((J + 1, L.n))
    nsat = np.zeros(step.size, dtype=np.int64)
    prs = np.where(cfg.use_pr, geo.pr_sigma, 0.0)
    prrs = np.where(cfg.use_prr, geo.prr_sigma, 0.0)
    _cov_kernel(0, np.ascontiguousarray(frame.r0_l), np.zeros(3),
                np.ascontiguousarray(lin.C_nb, dtype=float), np.ascontiguousarray(lin.f_b, dtype=float),
                np.ascontiguousarray(lin.w_b, dtype=float), np.ascontiguousarray(lin.r, dtype=float),
                np.ascontiguousarray(lin.v, dtype=float), dt, step,
                np.ascontiguousarray(geo.sat_pos, dtype=float), np.ascontiguousarray(geo.sat_vel, dtype=float),
                np.ascontiguousarray(geo.ok, dtype=np.bool_), np.ascontiguousarray(prs, dtype=float),
                np.ascontiguousarray(prrs, dtype=float), np.ascontiguousarray(geo.weight, dtype=float),
                P, qpsd, float(q2), L.param_index, L.start("pos"), L.start("vel"), L.start("att"),
                L.start("clock"), ptr, cols, out_sig, nsat)
    return CovarianceResult(L, t, out_sig, P, nsat)


@lru_cache(maxsize=16)
def _pattern(blocks):
    from ..estimation.layout import StateLayout
    return sparsity_pattern(StateLayout(blocks), "l")


# ----------------------------------------------------------------------------- builders
def linearization_from_truth(truth, cov_steps: int) -> Linearization:
    """Linearize along a :class:`deepnav.trajectory.base.Truth` (l frame): step ``j``
    covers IMU samples ``cov_steps j .. cov_steps (j+1)``; mean f, w are the true
    increments summed over the step divided by its length."""
    N = truth.dv_b.shape[0]
    J = N // cov_steps
    k = np.arange(J + 1) * cov_steps
    dvs = truth.dv_b[: J * cov_steps].reshape(J, cov_steps, 3).sum(1)
    dths = truth.dtheta_b[: J * cov_steps].reshape(J, cov_steps, 3).sum(1)
    Tc = cov_steps * truth.dt
    return Linearization(truth.t[k], truth.C_lb[k], truth.r_l[k], truth.v_l[k], dvs / Tc, dths / Tc)


def linearization_from_nav(t, C_nb, r, v, dtheta_c, dv_c, T: float, cov_steps: int) -> Linearization:
    """Linearize along a navigation solution given at every IMU sample (``C_nb (N+1,3,3)``,
    ``r, v (N+1,3)``) with its compensated increments ``dtheta_c, dv_c (N,3)`` of
    interval ``T`` (what the engine's F uses)."""
    N = np.shape(dv_c)[0]
    J = N // cov_steps
    k = np.arange(J + 1) * cov_steps
    dvs = np.asarray(dv_c)[: J * cov_steps].reshape(J, cov_steps, 3).sum(1)
    dths = np.asarray(dtheta_c)[: J * cov_steps].reshape(J, cov_steps, 3).sum(1)
    Tc = cov_steps * T
    return Linearization(np.asarray(t)[k], np.asarray(C_nb)[k], np.asarray(r)[k], np.asarray(v)[k],
                         dvs / Tc, dths / Tc)


def geometry_from_epochs(ep, cov_steps: int, k_max: int | None = None) -> Geometry:
    """Geometry of receiver epochs (:class:`deepnav.estimation.engine.GnssEpochs`, IMU
    sample indices ``ep.idx``) on a covariance grid of ``cov_steps`` samples; every
    epoch must fall on a step end (weight 1, exact)."""
    idx = np.asarray(ep.idx)
    sel = np.ones(idx.size, bool) if k_max is None else idx <= k_max
    idx = idx[sel]
    if np.any(idx % cov_steps):
        raise ValueError("geometry_from_epochs: receiver epochs must fall on covariance-step ends")
    ok = ep.ok[sel] & np.isfinite(ep.pr[sel]) & np.isfinite(ep.prr[sel])
    return Geometry(idx // cov_steps, ep.sat_pos[sel], ep.sat_vel[sel], ok, ep.pr_sigma[sel],
                    ep.prr_sigma[sel], np.ones(idx.size))
