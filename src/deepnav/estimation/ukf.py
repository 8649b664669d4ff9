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
from ._bundles import EpochOut
from .engine import FilterConfig, FilterResult, FilterSession, GnssEpochs, NavInit, _meas_arrays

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
            p_rate_hz: float = 1.0, ukf: UkfConfig = UkfConfig(), return_stats: bool = False, *,
            dt=None, lever_b=None, constraints=None):
    """The unscented twin of :func:`deepnav.estimation.engine.run_filter` (its positional
    arguments, the same :class:`FilterResult`; the same compiled nominal step and stores).
    ``return_stats`` also returns a :class:`UkfStats`. What the EKF engine has and the UKF
    has not is refused by name (ValueError): ``dt`` (irregular sampling), ``lever_b``,
    ``constraints``, inter-system-bias blocks (``isb_*``) and a non-zero ``init.isb``, the
    ``gyro_g_sens`` and ``clone`` (TDCP) blocks, loose measurements, open loop, Huber weighting."""
    L = cfg.layout
    if not cfg.closed_loop:
        raise ValueError("run_ukf: only the closed-loop filter is implemented (cfg.closed_loop=False)")
    if cfg.huber_k > 0:
        raise ValueError("run_ukf: robust (Huber) weighting is not implemented in the UKF (cfg.huber_k > 0)")
    if "clone" in L:
        raise ValueError("run_ukf: the state block 'clone' (TDCP, carrier phase) is not implemented in the UKF; "
                         "use the EKF (run_filter)")
    if "gyro_g_sens" in L:
        raise ValueError("run_ukf: the state block 'gyro_g_sens' (g-dependent gyro bias) is not implemented in "
                         "the UKF (its sigma points carry the 27 instrument parameters only); use the EKF engine")
    if dt is not None:
        raise ValueError("run_ukf: 'dt' (irregular sample intervals) is not implemented in the UKF: every "
                         "interval is the nominal T; use the EKF engine")
    if lever_b is not None and np.any(np.asarray(lever_b, float) != 0.0):
        raise ValueError("run_ukf: 'lever_b' (IMU-to-antenna lever arm) is not implemented in the UKF; "
                         "use the EKF engine")
    if constraints is not None:
        raise ValueError("run_ukf: 'constraints' (ZUPT, ZARU, NHC) are not implemented in the UKF; "
                         "use the EKF engine")
    isb_blocks = [b for b in L.blocks if b.startswith("isb_")]
    if isb_blocks:
        raise ValueError(f"run_ukf: the inter-system-bias blocks {isb_blocks} are not implemented in the UKF "
                         "(its pseudoranges carry no per-system bias); use the EKF engine")
    if np.any(np.asarray(init.isb, float) != 0.0):
        raise ValueError("run_ukf: a non-zero 'init.isb' (nominal inter-system biases) is not implemented in "
                         "the UKF; use the EKF engine")
    if meas is not None and not isinstance(meas, GnssEpochs):
        raise ValueError(f"run_ukf: tight coupling only (GnssEpochs or None), got {type(meas).__name__}")
    if cfg.frame == "l" and frame is None:
        raise ValueError("run_ukf: the launch frame is needed for frame 'l'")
    ses = FilterSession(frame, dtheta_m, dv_m, T, init, cfg, spec, P0, p_rate_hz)
    N, n = ses.N, L.n
    if meas is not None and "clock" not in L:
        raise ValueError("tight coupling needs the 'clock' block in the state layout")
    mb = _meas_arrays(meas, cfg, L)
    midx, Kn, M = mb.idx, mb.idx.size, mb.M
    if midx.size and (np.any(np.diff(midx) <= 0) or midx[0] < 1 or midx[-1] > N):
        raise ValueError("measurement epochs: IMU sample indices must be strictly increasing in [1, N]")
    ut = UK.UtWeights(*ut_weights(n, ukf))
    ep = EpochOut(innov=np.full((Kn, M, 2), np.nan), innov_s=np.full((Kn, M, 2), np.nan),
                  accepted=np.zeros((Kn, M, 2), dtype=np.bool_), nis=np.zeros(Kn),
                  nmeas=np.zeros(Kn, dtype=np.int64))
    stats = np.zeros(4)
    t0, c0 = time.perf_counter(), time.process_time()
    UK.run_ukf(ses.geo, ses._imu_input(), ses._state(), ses._state_index(), ses._tuning(), ut, mb, ep,
               ses._outputs(), stats)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    oi, pi = ses.out_idx, ses.pout_idx
    res = FilterResult(layout=L, frame=cfg.frame, closed_loop=True, out_idx=oi, t=oi * T,
                       C_nb=quat_to_dcm(ses.out_q), v=ses.out_v, r=ses.out_r, clk=ses.out_clk, params=ses.out_p,
                       x=ses.out_x, sigma=ses.out_sig, meas_idx=midx, innov=ep.innov, innov_var=ep.innov_s,
                       accepted=ep.accepted, nis=ep.nis, nmeas=ep.nmeas, P_final=ses.P, P_idx=pi, P_hist=ses.out_P)
    if return_stats:
        return res, UkfStats(int(stats[0]), int(stats[1]), float(stats[2]), int(stats[3]), wall, cpu)
    return res
