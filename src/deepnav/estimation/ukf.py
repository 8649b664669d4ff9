"""Error-state unscented (sigma-point) Kalman filter: the same filter as the EKF engine
(:mod:`deepnav.estimation.engine`) with the two linearizations replaced by unscented
transforms through the nonlinear models.

Same as the EKF: state layout (:class:`~deepnav.estimation.layout.StateLayout`), raw
IMU increments and instrument compensation, strapdown kernels (``ins._kernels``),
tight measurements (:class:`~deepnav.estimation.engine.GnssEpochs`,
``measurements.tight_predict_nb``), initial covariance and process noise
(``engine.initial_covariance``, ``engine.process_noise``), scalar chi-square gate,
closed-loop feedback and reset, output (:class:`~deepnav.estimation.engine.FilterResult`).

Error state and the map between an error sample and a state
-----------------------------------------------------------
Error-state definitions (``layout.py``): ``dr = r_hat - r``, ``dv = v_hat - v``,
``C_hat = (I - [phi x]) C`` (to first order; exactly ``C_hat = exp(-[phi x]) C``),
instrument and clock states ``eps = p - p_hat``, ``dclk = clk - clk_hat`` (true minus
estimated). An error sample ``dx`` about the nominal ``(r_hat, v_hat, C_hat, p_hat,
clk_hat)`` therefore stands for the state::

    r = r_hat - dr,  v = v_hat - dv,  C = exp([phi x]) C_hat  (q = exp(phi/2) * q_hat),
    p = p_hat + eps,  clk = clk_hat + dclk                                     (perturb)

and a state ``(r, v, C, p, clk)`` has, with respect to the nominal, the error::

    dr = r_hat - r,  dv = v_hat - v,  phi = rotvec(q * conj(q_hat)),
    eps = p - p_hat,  dclk = clk - clk_hat                                   (error_of)

``perturb`` with ``dx`` the estimate is also the closed-loop feedback (the EKF uses the
same map with a 2nd-order expansion of the exponential).

Sigma points (scaled unscented transform, Julier & Uhlmann)
-----------------------------------------------------------
``lambda = alpha^2 (n + kappa) - n``, ``gamma = sqrt(n + lambda)``,
``Wm_0 = lambda/(n+lambda)``, ``Wc_0 = Wm_0 + 1 - alpha^2 + beta``,
``W_i = 1/(2(n+lambda))``; ``X_0 = 0``, ``X_{+-j} = +- gamma S[:, j]`` with
``S S^T = P`` (Cholesky, computed on the correlation matrix, see below). In closed
loop the mean is always zero when points are drawn (it has just been fed back).

Default ``alpha = 1, beta = 2, kappa = 0``: ``lambda = 0``, so every weight is
non-negative (``Wm_0 = 0``, ``Wc_0 = 2``, ``W_i = 1/(2n)``) and the predicted
covariance is a positive combination of outer products plus Q, positive
semi-definite by construction. With ``beta = 0`` it is exactly the third-degree
spherical-radial cubature rule (Arasaratnam & Haykin 2009). The points sit at
``sqrt(n) = 6.2`` sigma for the 38 states; that is still well inside the region where
the models are smooth (``6.2 x 13 arcmin`` of yaw = 1.3 deg). Small ``alpha`` (the
classic 1e-3) gives ``Wm_0 ~ -1e6`` for n = 38: the covariance is then a difference of
huge numbers and loses positive definiteness; it is allowed but not recommended.

Algorithm (one pass over the IMU samples, compiled in ``_ukf_kernels.run_ukf``)::

    at the start of each propagation block (every `cov_steps` samples / epoch):
        S = chol(P); draw 2n points X_i; state_i = perturb(nominal, X_i);
        each point gets its own compensation matrices from p_i
    for each IMU interval in the block:
        nominal:  (dtheta, dv) = compensate(raw, p_hat); strapdown step; clock
        point i:  (dtheta, dv) = compensate(raw, p_i);  the same strapdown step
                  (coning/sculling from point i's own previous compensated increments)
    end of block (Tc = block length):
        X_i  = error_of(nominal, state_i)                 (full nonlinear propagation)
        xbar = sum W_i X_i
        P    = Wc_0 xbar xbar^T + sum W_i (X_i - xbar)(X_i - xbar)^T + Q_d(Tc)
        feedback xbar into the nominal (perturb), reset
    at a measurement epoch (after the block that ends there):
        S = chol(P); measurement points Z_i = h(perturb(nominal, X_i)) with
        h = tight_predict_nb (pseudorange |s - r| + cdt, rate (sdot - v).u + cddt)
        zbar, Pzz (+R), Pxz; gate each scalar: (z - zbar)_a^2 > gate Pzz_aa -> rejected
        K = Pxz Pzz^-1 (Cholesky of Pzz), dx = K (z - zbar), P <- P - K Pzz K^T
        feedback dx into the nominal, reset

``Q_d`` is the EKF's (diagonal ``qpsd Tc`` plus the exact two-state clock block).

Positive definiteness: the propagated P is PSD by construction (non-negative
weights); the update ``P - K Pzz K^T`` is evaluated as ``P - A A^T`` with
``A = Pxz Lz^-T`` and mirrored (exactly symmetric). The square root is taken of the
correlation matrix ``D^-1 P D^-1`` (the variances span ~18 decades: 900 m^2 on the
clock, ~1e-13 on k2); if that Cholesky fails a jitter ``eps I`` (1e-12 ... 1e-4)
is added to the correlation matrix and counted (:attr:`UkfStats.n_jitter`).

Only closed loop and tight (``GnssEpochs``) or no measurements are implemented.

Cost per epoch: two 38 x 38 Cholesky factorizations, 76 x 2 strapdown steps with
compensation, O(2n n^2) for P and O(n^2 m) for the update.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..attitude import dcm_to_quat, quat_to_dcm
from ..frames import LaunchFrame
from ..imu.grades import ImuSpec
from . import _ukf_kernels as UK
from .engine import (FilterConfig, FilterResult, GnssEpochs, NavInit, history_steps, initial_covariance,
                     output_steps, process_noise)

__all__ = ["UkfConfig", "UkfStats", "ut_weights", "run_ukf", "perturb_state", "state_error",
           ]


@dataclass(frozen=True)
class UkfConfig:
    """Scaled unscented transform parameters (see module doc)."""

    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0

    def __post_init__(self):
        if not self.alpha > 0:
            raise ValueError(f"UkfConfig.alpha must be positive, got {self.alpha}")


@dataclass(frozen=True)
class UkfStats:
    n_sqrt: int          # covariance square roots taken
    n_jitter: int        # of those, how many needed a jitter on the correlation matrix
    max_jitter: float    # largest jitter used (relative, on the correlation matrix)
    n_blocks: int        # sigma-point propagation blocks
    wall_s: float        # wall time of the compiled loop (includes numba compilation on a first call)
    cpu_s: float = float("nan")   # CPU time of this process over the loop (one thread)


def ut_weights(n: int, ukf: UkfConfig = UkfConfig()):
    """(gamma, Wm0, Wc0, Wi) of the scaled UT for dimension n."""
    lam = ukf.alpha ** 2 * (n + ukf.kappa) - n
    if n + lam <= 0:
        raise ValueError(f"UkfConfig: n + lambda = {n + lam} must be positive (alpha, kappa)")
    gam = np.sqrt(n + lam)
    Wm0 = lam / (n + lam)
    Wc0 = Wm0 + 1.0 - ukf.alpha ** 2 + ukf.beta
    Wi = 1.0 / (2.0 * (n + lam))
    return float(gam), float(Wm0), float(Wc0), float(Wi)


def _quat(C):
    return np.ascontiguousarray(dcm_to_quat(np.asarray(C, float)))


def perturb_state(layout, nav: NavInit, dx):
    """The state an error sample ``dx (n,)`` stands for about the nominal ``nav``
    (module doc, ``perturb``). Returns a :class:`NavInit`."""
    q, v, r = _quat(nav.C_nb), np.asarray(nav.v, float), np.asarray(nav.r, float)
    clk = np.array([nav.cdt, nav.cddt], float)
    p = np.asarray(nav.p, float)
    qo, vo, ro, co, po = np.empty(4), np.empty(3), np.empty(3), np.empty(2), np.empty(27)
    L = layout
    UK.perturb(q, v, r, clk, p, np.asarray(dx, float), L.param_index, L.start("pos"), L.start("vel"),
               L.start("att"), L.start("clock"), qo, vo, ro, co, po)
    return NavInit(quat_to_dcm(qo), vo, ro, float(co[0]), float(co[1]), po)


def state_error(layout, nominal: NavInit, state: NavInit) -> np.ndarray:
    """Error state ``(n,)`` of ``nominal`` with respect to ``state`` (module doc, ``error_of``)."""
    L = layout
    dx = np.empty(L.n)
    UK.error_of(_quat(nominal.C_nb), np.asarray(nominal.v, float), np.asarray(nominal.r, float),
                np.array([nominal.cdt, nominal.cddt]), np.asarray(nominal.p, float),
                _quat(state.C_nb), np.asarray(state.v, float), np.asarray(state.r, float),
                np.array([state.cdt, state.cddt]), np.asarray(state.p, float),
                L.param_index, L.start("pos"), L.start("vel"), L.start("att"), L.start("clock"), dx)
    return dx


def run_ukf(frame: LaunchFrame | None, dtheta_m, dv_m, T: float, init: NavInit, cfg: FilterConfig,
            spec: ImuSpec | None, meas: GnssEpochs | None, P0: np.ndarray | None = None,
            p_rate_hz: float = 1.0, ukf: UkfConfig = UkfConfig(), return_stats: bool = False):
    """The unscented twin of :func:`deepnav.estimation.engine.run_filter` (same arguments,
    same :class:`FilterResult`). ``return_stats`` also returns a :class:`UkfStats`."""
    L = cfg.layout
    if not cfg.closed_loop:
        raise ValueError("run_ukf: only the closed-loop filter is implemented (cfg.closed_loop=False)")
    if cfg.huber_k > 0:
        raise ValueError("run_ukf: robust (Huber) weighting is not implemented in the UKF (cfg.huber_k > 0)")
    if "gyro_g_sens" in L:
        raise ValueError("run_ukf: the state block 'gyro_g_sens' (g-dependent gyro bias) is not implemented in "
                         "the UKF (its sigma points carry the 27 instrument parameters only); use the EKF engine")
    if meas is not None and not isinstance(meas, GnssEpochs):
        raise ValueError(f"run_ukf: tight coupling only (GnssEpochs or None), got {type(meas).__name__}")
    dtheta_m = np.ascontiguousarray(dtheta_m, dtype=float)
    dv_m = np.ascontiguousarray(dv_m, dtype=float)
    N = dtheta_m.shape[0]
    cov_steps = max(1, int(round(1.0 / (cfg.cov_rate_hz * T))))
    out_steps = output_steps(cfg, T, cov_steps)
    out_idx = np.arange(0, N + 1, out_steps, dtype=np.int64)
    J = out_idx.size
    if cfg.frame == "l":
        if frame is None:
            raise ValueError("run_ukf: the launch frame is needed for frame 'l'")
        r0_i, C_il, fid = np.ascontiguousarray(frame.r0_e), np.ascontiguousarray(frame.C_il), 0
    else:
        r0_i, C_il, fid = np.zeros(3), np.eye(3), 1
    P0 = initial_covariance(cfg, spec) if P0 is None else np.array(P0, dtype=float)
    qpsd, q2 = process_noise(cfg, spec)
    n = L.n
    iclk = L.start("clock")
    if meas is None:
        mode, Kn, M = 0, 0, 1
        sp = sv = np.zeros((0, 1, 3))
        pr = prr = prs = prrs = np.zeros((0, 1))
        ok = np.zeros((0, 1), dtype=np.bool_)
        midx = np.zeros(0, dtype=np.int64)
    else:
        if iclk < 0:
            raise ValueError("tight coupling needs the 'clock' block in the state layout")
        mode, Kn, M = 1, meas.idx.size, meas.sat_pos.shape[1]
        sp, sv = np.ascontiguousarray(meas.sat_pos, float), np.ascontiguousarray(meas.sat_vel, float)
        pr, prr = np.ascontiguousarray(meas.pr, float), np.ascontiguousarray(meas.prr, float)
        prs = np.ascontiguousarray(np.where(cfg.use_pr, meas.pr_sigma, 0.0), dtype=float)
        prrs = np.ascontiguousarray(np.where(cfg.use_prr, meas.prr_sigma, 0.0), dtype=float)
        ok = np.ascontiguousarray(meas.ok & np.isfinite(meas.pr) & np.isfinite(meas.prr), dtype=np.bool_)
        midx = np.ascontiguousarray(meas.idx, dtype=np.int64)
    if midx.size and (np.any(np.diff(midx) <= 0) or midx[0] < 1 or midx[-1] > N):
        raise ValueError("measurement epochs: IMU sample indices must be strictly increasing in [1, N]")
    gam, Wm0, Wc0, Wi = ut_weights(n, ukf)
    out_q, out_v, out_r = np.empty((J, 4)), np.empty((J, 3)), np.empty((J, 3))
    out_clk, out_p = np.empty((J, 2)), np.empty((J, 27))
    out_x, out_sig = np.empty((J, n)), np.empty((J, n))
    innov, innov_s = np.full((Kn, M, 2), np.nan), np.full((Kn, M, 2), np.nan)
    accepted = np.zeros((Kn, M, 2), dtype=np.bool_)
    nis, nmeas = np.zeros(Kn), np.zeros(Kn, dtype=np.int64)
    p_step = history_steps(cov_steps, out_steps, p_rate_hz, T)
    pout_idx = np.arange(0, N + 1, p_step, dtype=np.int64)
    out_P = np.empty((pout_idx.size, n, n))
    stats = np.zeros(4)
    t0, c0 = time.perf_counter(), time.process_time()
    Pf = UK.run_ukf(
        fid, dtheta_m, dv_m, float(T), cov_steps, r0_i, C_il,
        _quat(init.C_nb), np.asarray(init.v, float).copy(), np.asarray(init.r, float).copy(),
        np.array([init.cdt, init.cddt], float), np.asarray(init.p, float).copy(), P0, qpsd, float(q2),
        L.param_index, L.start("pos"), L.start("vel"), L.start("att"), iclk,
        midx, mode, sp, sv, pr, prr, prs, prrs, ok, float(cfg.gate),
        gam, Wm0, Wc0, Wi,
        out_idx, out_q, out_v, out_r, out_clk, out_p, out_x, out_sig,
        innov, innov_s, accepted, nis, nmeas, pout_idx, out_P, stats)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    res = FilterResult(L, cfg.frame, True, out_idx, out_idx * T, quat_to_dcm(out_q), out_v, out_r, out_clk,
                       out_p, out_x, out_sig, midx, innov, innov_s, accepted, nis, nmeas, Pf,
                       pout_idx, out_P)
    if return_stats:
        return res, UkfStats(int(stats[0]), int(stats[1]), float(stats[2]), int(stats[3]), wall, cpu)
    return res


