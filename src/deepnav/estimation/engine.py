"""The filter engine: closed-loop (or open-loop) error-state EKF over raw IMU increments.

Algorithm (one pass over the IMU samples ``k = 1..N``, compiled in ``_kernels.run_filter``)::

    for each IMU interval k (length T_k = t_k - t_{k-1}; T_k = T when no ``dt`` is given):
        (dtheta, dv) <- compensate(raw increments, p_hat, T_k)     # instrument feedback
        strapdown step (l or e) over T_k                            # ins/strapdown.py
        clock nominal: cdt <- cdt + cddt T_k
        every `cov_steps` samples, and at every measurement epoch:
            Tc = sum of the T_k since the last propagation          # actual elapsed time
            F <- F(C_nb, mean f_b, mean w_b, r)                     # error_model.py
            P <- P + Tc (F P + P F^T) + Tc^2 F P F^T + Q Tc         # sparse rows of F
        at a measurement epoch (matched by IMU sample index):
            sequential scalar updates, Joseph form, each gated by
            residual^2 > gate * S  (chi-square, 1 dof) -> rejected
            closed loop: r -= dr, v -= dv, C_nb <- exp([phi x]) C_nb,
                         p_hat += eps, clock += d(clock), x <- 0
                         (block gyro_g_sens: G_g_hat += eps_G; the raw rate increment
                          is corrected dtheta_m - G_g_hat dv_c before the compensation)

Irregular sampling: ``dt`` (N,) s gives each sample its own interval; the nominal ``T``
then only schedules the covariance (``cov_steps = round(1 / (cov_rate_hz T))`` samples per
propagation) and the output grid (``output_rate_hz``, default the covariance rate; an
output row never triggers a covariance propagation); gravity, Coriolis, Earth rotation, the bias
compensation ``b T_k``, the clock and the covariance all use the actual time. Without
``dt`` the engine is bit-identical to the uniform one. Lever arm ``lever_b`` and the
smoother's recording (``record=True``) are options of the same loop (docs/engine.md).

In open-loop (feed-forward) mode the INS runs on the initial compensation only, the
error state is propagated with ``x <- (I + F Tc) x`` and never reset; the corrected
solution is ``nominal - dx``.

Process noise (continuous PSDs): velocity states VRW^2, attitude ARW^2 (both isotropic,
so frame independent), instrument states optional random walks, clock
``q1 = c^2 h0 / 2`` on cdt and ``q2 = c^2 2 pi^2 h_-2`` on cddt with the exact
two-state discretization ``[[q1 T + q2 T^3/3, q2 T^2/2], [q2 T^2/2, q2 T]]``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..attitude import dcm_to_quat, quat_to_dcm
from ..frames import W_IE_E, LaunchFrame
from ..imu.grades import ImuSpec
from ..imu.model import PARAM_NAMES
from . import _kernels as K
from . import _slots as S
from ._batch import _meas_arrays, _with_constraints  # noqa: F401 (_meas_arrays: also ukf.py)
from ._bundles import (
    Constraints,
    EpochOut,
    FilterState,
    Geometry,
    ImuInput,
    Outputs,
    Recording,
    StateIndex,
    Tuning,
)
from .constraints import N_SLOTS
from .error_model import sparsity_pattern
from .layout import SYSTEMS, StateLayout, system_of

__all__ = ["FilterConfig", "GnssEpochs", "LooseEpochs", "NavInit", "FilterResult", "FilterSession", "run_filter",
           "initial_covariance", "process_noise", "sample_intervals"]


@dataclass(frozen=True)
class FilterConfig:
    layout: StateLayout = field(default_factory=lambda: StateLayout.preset("paper38"))
    frame: str = "l"                 # 'l' launch-inertial or 'e' ECEF
    closed_loop: bool = True
    use_pr: bool = True
    use_prr: bool = True
    gate: float = 25.0               # chi-square(1) threshold on each scalar residual; 0 = off
    # robust (Huber) weighting of the GNSS rows kept by the gate: a row whose normalized
    # prior residual exceeds huber_k enters with R x |z| / huber_k; 0 = off (plain update)
    huber_k: float = 0.0
    # TDCP epoch pairs (GnssEpochs.adr, layout block 'clone'): 'all' = every consecutive
    # pair (each phase epoch is in two differences: their noises are correlated, -sigma^2,
    # which the filter does not model: conservative, velocity NEES below its band), or
    # 'disjoint' = pairs (0,1), (2,3), ... (independent differences: exact, half the pairs)
    tdcp_pairs: str = "all"
    # m/s: unmodelled rate of change of a TDCP difference (ionosphere change, troposphere-model
    # and broadcast orbit/clock errors of the change; slant TEC moves 0.1-1 TECU/min, 0.3-3 mm/s
    # on L1), added as (tdcp_rate_sigma dt)^2 to the difference's variance over its interval dt
    tdcp_rate_sigma: float = 0.002
    cov_rate_hz: float = 100.0       # covariance propagation rate (>= measurement rate)
    # rate of the output rows (navigation solution, instrument estimates, 1-sigma); None:
    # cov_rate_hz. Rows between covariance epochs carry the nominal state of that sample
    # and the 1-sigma / error state of the last covariance propagation.
    output_rate_hz: float | None = None
    # initial 1-sigma of the navigation errors and clock
    pos_sigma: float = 10.0          # m
    vel_sigma: float = 0.1           # m/s
    att_sigma: tuple = (4.5 / 3 / 60 * np.pi / 180, 40 / 3 / 60 * np.pi / 180, 4.5 / 3 / 60 * np.pi / 180)
    clk_sigma: tuple = (30.0, 1.0)   # m, m/s
    # process noise
    instrument_rw: float = 0.0       # random-walk PSD factor on instrument states: q = (rw*sigma)^2 / 1 h
    clk_h0: float = 2e-19            # Allan parameters of the oscillator model the filter assumes
    clk_hm2: float = 2e-20
    # inter-system bias states (layout blocks isb_E, isb_C, ...): initial 1-sigma and the
    # PSD of their random walk
    isb_sigma: float = 100.0         # m
    isb_rw: float = 0.0              # m^2/s
    # g-dependent gyro bias states (layout block gyro_g_sens, 9 entries of G_g): initial
    # 1-sigma of each entry (rad/s per m/s^2; default 100 deg/h/g) and the PSD of their
    # random walk ((rad/s/(m/s^2))^2 / s; 0: random constants). instrument_rw also applies.
    gyro_g_sens_sigma: float = 100.0 * np.pi / 180.0 / 3600.0 / 9.80665
    gyro_g_sens_rw: float = 0.0
    # constraint pseudo-measurements (estimation/constraints.py), 1-sigma
    zupt_sigma: float = 0.02         # m/s, each ECEF velocity component at rest
    zaru_sigma: float = 1e-5         # rad/s, each body rate component at rest (+ ARW^2 / Tc)
    nhc_sigma: float = 0.1           # m/s, body lateral and vertical velocity of a land vehicle

    def __post_init__(self):
        if self.frame not in ("l", "e"):
            raise ValueError(f"FilterConfig.frame: expected 'l' or 'e', got {self.frame!r}")
        if not (self.use_pr or self.use_prr):
            raise ValueError("FilterConfig: at least one of use_pr, use_prr must be true")
        if not (np.isfinite(self.gyro_g_sens_sigma) and self.gyro_g_sens_sigma > 0):
            raise ValueError(f"FilterConfig: key 'gyro_g_sens_sigma' must be > 0 and finite (rad/s per m/s^2), "
                             f"got {self.gyro_g_sens_sigma!r}")
        if not (np.isfinite(self.gyro_g_sens_rw) and self.gyro_g_sens_rw >= 0):
            raise ValueError(f"FilterConfig: key 'gyro_g_sens_rw' must be >= 0 and finite, got {self.gyro_g_sens_rw!r}")


def output_steps(cfg: FilterConfig, T: float, cov_steps: int) -> int:
    """IMU samples per output row: ``round(1 / (output_rate_hz T))`` (>= 1), or
    ``cov_steps`` when ``output_rate_hz`` is None. The covariance is propagated on its own
    grid (every ``cov_steps`` samples and at measurement epochs) whatever the output rate,
    so the values at the samples common to two output rates are identical."""
    if cfg.output_rate_hz is None:
        return cov_steps
    return max(1, int(round(1.0 / (cfg.output_rate_hz * T))))


def history_steps(cov_steps: int, out_steps: int, p_rate_hz: float, T: float) -> int:
    """IMU samples between two stored full covariances: the largest multiple of
    ``lcm(cov_steps, out_steps)`` not above ``round(1 / (p_rate_hz T))`` (at least one),
    so every stored P is at a covariance epoch *and* at an output row (the consistency
    analysis pairs them). With the default output grid this is the historical rule."""
    grid = int(np.lcm(cov_steps, out_steps))
    return max(grid, int(round(1.0 / (p_rate_hz * T))) // grid * grid)


@dataclass(frozen=True)
class NavInit:
    """Initial nominal state of the INS (nav frame of the config) and compensation."""

    C_nb: np.ndarray
    v: np.ndarray
    r: np.ndarray
    cdt: float = 0.0
    cddt: float = 0.0
    p: np.ndarray = field(default_factory=lambda: np.zeros(27))
    isb: np.ndarray = field(default_factory=lambda: np.zeros(5))   # m, per system index G E C R J
    gsens: np.ndarray = field(default_factory=lambda: np.zeros(9))  # G_g_hat row-major, rad/s per m/s^2


@dataclass(frozen=True, kw_only=True)
class GnssEpochs:
    """Tight-coupling measurements prepared by the receiver side, in the nav frame.

    ``idx (K,)`` IMU sample index of each epoch (the measurement applies at the end of
    IMU interval ``idx``; strictly increasing); ``sat_pos, sat_vel (K, M, 3)`` satellite
    at the transmit time given by its time tag (``t_rx - PR/c`` corrected for the
    satellite clock); ``pr, prr (K, M)`` pseudorange (m) and rate (m/s), corrected for
    satellite clock, group delay and modelled atmosphere; sigmas (K, M), ``ok (K, M)``;
    ``sats (M,)`` names ('G05', 'C12', ...); ``sys_idx`` (M,) or (K, M) int, the system
    index of each measurement in ``layout.SYSTEMS`` = 'GECRJ' (G 0, E 1, C 2, R 3, J 4);
    None: from the first letter of ``sats`` (all GPS if ``sats`` is empty; SBAS and
    other letters count as GPS, index 0).

    Carrier phase for TDCP (optional; needs the layout block ``clone``): ``adr (K, M)`` m,
    ``lambda L`` corrected like the pseudorange but with the ionosphere's phase-advance
    sign (``+ c dt_s - T + I``; constants such as the group delay cancel in the
    difference), NaN where absent; ``adr_sigma (K, M)`` m its 1-sigma; ``adr_cont (K, M)``
    bool: continuous since the previous epoch of this table (no slip, no gap, no change of
    ephemeris record; None: all). The engine forms the differences between consecutive
    epochs (``_batch._tdcp_arrays``).
    """

    idx: np.ndarray
    sat_pos: np.ndarray
    sat_vel: np.ndarray
    pr: np.ndarray
    prr: np.ndarray
    pr_sigma: np.ndarray
    prr_sigma: np.ndarray
    ok: np.ndarray
    sats: tuple = ()
    sys_idx: np.ndarray | None = None
    adr: np.ndarray | None = None
    adr_sigma: np.ndarray | None = None
    adr_cont: np.ndarray | None = None

    def system_index(self) -> np.ndarray:
        """(K, M) int64 system index of every measurement (class doc)."""
        K, M = self.pr.shape
        if self.sys_idx is not None:
            s = np.asarray(self.sys_idx, dtype=np.int64)
            s = np.broadcast_to(s, (K, M)) if s.ndim == 1 else s
        elif self.sats:
            s = np.broadcast_to(np.array([system_of(n, 0) for n in self.sats], dtype=np.int64), (K, M))
        else:
            s = np.zeros((K, M), np.int64)
        if s.shape != (K, M) or (s.size and (s.min() < 0 or s.max() >= len(SYSTEMS))):
            raise ValueError(f"GnssEpochs.sys_idx: expected (K, M) = {(K, M)} indices in 0..4, got {s.shape}")
        return np.ascontiguousarray(s)


@dataclass(frozen=True)
class LooseEpochs:
    """Position/velocity fixes in the nav frame: ``idx (K,)``, ``z (K,6)`` = [r, v], and
    either ``sigma (K,6)`` (uncorrelated) or the full ``cov (K,6,6)`` of each fix (the
    single-point solution's position and velocity covariances are strongly anisotropic:
    the engine whitens each fix with ``W = chol(cov)^-1``, so that the scalar updates
    see unit-variance, uncorrelated components)."""

    idx: np.ndarray
    z: np.ndarray
    sigma: np.ndarray | None = None
    cov: np.ndarray | None = None

    def whitening(self) -> np.ndarray:
        if self.cov is not None:
            C = np.asarray(self.cov, dtype=float)
            Lc = np.linalg.cholesky(C)
            return np.linalg.inv(Lc)
        s = np.asarray(self.sigma, dtype=float)
        W = np.zeros(s.shape + (6,))
        with np.errstate(divide="ignore"):
            inv = np.where(s > 0, 1.0 / np.where(s > 0, s, 1.0), 0.0)
        for i in range(6):
            W[:, i, i] = inv[:, i]
        return W


@dataclass(frozen=True, kw_only=True)
class FilterResult:
    layout: StateLayout
    frame: str
    closed_loop: bool
    out_idx: np.ndarray        # (J,) IMU sample index of each output row
    t: np.ndarray              # (J,) s
    C_nb: np.ndarray           # (J,3,3) corrected solution
    v: np.ndarray              # (J,3)
    r: np.ndarray              # (J,3)
    clk: np.ndarray            # (J,2) cdt, cddt
    params: np.ndarray         # (J,27) estimated instrument errors (compensation + residual)
    x: np.ndarray              # (J,n) error state at output time (zero in closed loop)
    sigma: np.ndarray          # (J,n) filter 1-sigma
    meas_idx: np.ndarray       # (K,)
    innov: np.ndarray          # (K,M,2) residuals (pr, prr) after previous scalars; (K,M,3) with TDCP
    innov_var: np.ndarray      # (K,M,2) their predicted variances
    accepted: np.ndarray       # (K,M,2)
    nis: np.ndarray            # (K,) sum of normalized squared residuals at each epoch
    nmeas: np.ndarray          # (K,) number of accepted scalars
    P_final: np.ndarray
    P_idx: np.ndarray          # (Jp,) IMU sample index of each stored full covariance
    P_hist: np.ndarray         # (Jp,n,n) full covariance at those samples
    meas_t: np.ndarray | None = None   # (K,) s since the start, time of each measurement epoch
    isb: np.ndarray | None = None      # (J,5) m, inter-system biases per system index G E C R J
    cons_kind: np.ndarray | None = None  # (K,) constraint bit mask applied at each epoch (0: none)
    cons_res: np.ndarray | None = None   # (K,8) constraint residuals: ZUPT x y z (m/s), ZARU x y z (rad/s), NHC y z (m/s)
    cons_var: np.ndarray | None = None   # (K,8) their predicted variances
    cons_acc: np.ndarray | None = None   # (K,8) accepted by the gate
    gsens: np.ndarray | None = None      # (J,3,3) estimated G_g (rad/s per m/s^2), block gyro_g_sens only

    def param(self, name: str) -> np.ndarray:
        return self.params[:, PARAM_NAMES.index(name)]


def initial_covariance(cfg: FilterConfig, spec: ImuSpec | None) -> np.ndarray:
    L = cfg.layout
    P = np.zeros((L.n, L.n))
    d = np.zeros(L.n)
    d[L.pos] = cfg.pos_sigma ** 2
    d[L.vel] = cfg.vel_sigma ** 2
    d[L.att] = np.asarray(cfg.att_sigma) ** 2
    if "clock" in L:
        d[L.clock] = np.asarray(cfg.clk_sigma) ** 2
    for s in L.isb_index:
        if s >= 0:
            d[s] = cfg.isb_sigma ** 2
    if "gyro_g_sens" in L:
        d[L.gyro_g_sens] = cfg.gyro_g_sens_sigma ** 2
    if spec is not None:
        sig = spec.sigma_vector()
        for k, s in enumerate(L.param_index):
            if s >= 0:
                d[s] = sig[k] ** 2
    P[np.diag_indices(L.n)] = d
    return P


def process_noise(cfg: FilterConfig, spec: ImuSpec | None):
    """(qpsd (n,), q2) continuous PSDs; see module doc."""
    from ..constants import C_LIGHT
    L = cfg.layout
    q = np.zeros(L.n)
    if spec is not None:
        q[L.vel] = spec.vrw ** 2
        q[L.att] = spec.arw ** 2
        # Gauss-Markov bias instability of the truth IMU, seen by the filter as a random
        # walk of the bias states with the GM driving-noise PSD 2 sigma^2 / tau
        if "accel_bias" in L and spec.accel_bi_sigma > 0:
            q[L.accel_bias] += 2 * spec.accel_bi_sigma ** 2 / spec.accel_bi_tau
        if "gyro_drift" in L and spec.gyro_bi_sigma > 0:
            q[L.gyro_drift] += 2 * spec.gyro_bi_sigma ** 2 / spec.gyro_bi_tau
        if cfg.instrument_rw > 0:
            sig = spec.sigma_vector()
            for k, s in enumerate(L.param_index):
                if s >= 0:
                    q[s] = (cfg.instrument_rw * sig[k]) ** 2 / 3600.0
    for s in L.isb_index:
        if s >= 0:
            q[s] = cfg.isb_rw
    if "gyro_g_sens" in L:
        q[L.gyro_g_sens] = cfg.gyro_g_sens_rw + (cfg.instrument_rw * cfg.gyro_g_sens_sigma) ** 2 / 3600.0
    q2 = 0.0
    if "clock" in L:
        i = L.start("clock")
        q[i] = C_LIGHT ** 2 * cfg.clk_h0 / 2.0
        q2 = C_LIGHT ** 2 * 2 * np.pi ** 2 * cfg.clk_hm2
        q[i + 1] = q2
    return q, q2


def sample_intervals(dt, N: int, T: float):
    """Validate per-sample intervals: returns ``(dts, t_samples)`` for the kernel, ``dts``
    (N,) s or an empty array when ``dt`` is None (every interval the nominal ``T``), and
    ``t_samples`` (N+1,) the end time of each sample from the start (``t_samples[0] = 0``;
    ``k T`` exactly when uniform)."""
    if dt is None:
        return np.zeros(0), np.arange(N + 1) * float(T)
    d = np.ascontiguousarray(dt, dtype=float)
    if d.shape != (N,):
        raise ValueError(f"dt: expected one interval per IMU sample, shape ({N},), got {d.shape}")
    bad = ~np.isfinite(d) | (d <= 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"dt: sample intervals must be finite and > 0 s; sample {i} has {d[i]!r}")
    return d, np.concatenate([[0.0], np.cumsum(d)])


class FilterSession:
    """The engine as a re-entrant object: ``advance(k_end, meas)`` runs the IMU samples up
    to ``k_end`` and the measurement epochs of ``meas`` that fall in that span, so the
    filter can be driven in chunks (deep coupling feeds each epoch's tracking output in
    as it is produced). ``run_filter`` is one ``advance`` over the whole record.

    Keywords: ``dt`` (N,) s actual interval of each IMU sample (None: all ``T``);
    ``lever_b`` (3,) m IMU-to-antenna lever arm in body axes (None: zero); ``record``:
    keep, per measurement epoch, what the RTS smoother needs (closed loop only; see
    :func:`deepnav.estimation.smoother.run_recording_filter`). ``p_rate_hz`` None or 0:
    store no full covariance history."""

    def __init__(self, frame: LaunchFrame | None, dtheta_m, dv_m, T: float, init: NavInit, cfg: FilterConfig,
                 spec: ImuSpec | None, P0: np.ndarray | None = None, p_rate_hz: float = 1.0, *,
                 dt=None, lever_b=None, record: bool = False):
        L = cfg.layout
        self.cfg, self.L, self.T, self.spec = cfg, L, float(T), spec
        self.record = bool(record)
        if self.record and not cfg.closed_loop:
            raise ValueError("recording: closed loop only (FilterConfig.closed_loop=True)")
        self.lever_b = np.zeros(3) if lever_b is None else np.asarray(lever_b, dtype=float).reshape(3).copy()
        if not np.isfinite(self.lever_b).all():
            raise ValueError(f"lever_b: expected 3 finite values (m), got {lever_b!r}")
        self.dth = np.ascontiguousarray(dtheta_m, dtype=float)
        self.dv = np.ascontiguousarray(dv_m, dtype=float)
        if self.dth.ndim != 2 or self.dth.shape[1] != 3 or self.dv.shape != self.dth.shape:
            raise ValueError(f"increments: expected two (N, 3) arrays, got {self.dth.shape} and {self.dv.shape}")
        if not (np.isfinite(self.dth).all() and np.isfinite(self.dv).all()):
            raise ValueError("increments contain NaN or infinite values")
        N = self.N = self.dth.shape[0]
        self.dts, self.t_samples = sample_intervals(dt, N, self.T)
        self.cov_steps = max(1, int(round(1.0 / (cfg.cov_rate_hz * T))))
        out_steps = output_steps(cfg, self.T, self.cov_steps)
        self.out_idx = np.arange(0, N + 1, out_steps, dtype=np.int64)
        J = self.out_idx.size
        if cfg.frame == "l":
            if frame is None:
                raise ValueError("run_filter: the launch frame is needed for frame 'l'")
            self.geo = Geometry(frame_id=0, r0_i=np.ascontiguousarray(frame.r0_e),
                                C_il=np.ascontiguousarray(frame.C_il), r0_n=np.ascontiguousarray(frame.r0_l),
                                w_ie_n=np.zeros(3))
        else:
            self.geo = Geometry(frame_id=1, r0_i=np.zeros(3), C_il=np.eye(3), r0_n=np.zeros(3), w_ie_n=W_IE_E.copy())
        self.P = initial_covariance(cfg, spec) if P0 is None else np.array(P0, dtype=float)
        self.x = np.zeros(L.n)
        self.qpsd, self.q2 = process_noise(cfg, spec)
        self.ptr, self.cols = sparsity_pattern(L, cfg.frame)
        self.nav_s = np.zeros(S.NAV_SIZE)
        self.nav_s[S.Q_LO:S.Q_HI] = dcm_to_quat(init.C_nb)
        self.nav_s[S.V_LO:S.V_HI] = init.v
        self.nav_s[S.R_LO:S.R_HI] = init.r
        self.nav_s[S.CLK_LO:S.CLK_HI] = (init.cdt, init.cddt)
        self.nav_s[S.P_LO:S.P_HI] = init.p
        self.nav_s[S.ISB_LO:S.ISB_HI] = np.asarray(init.isb, dtype=float).reshape(5)
        self.nav_s[S.GG_LO:S.GG_HI] = np.asarray(init.gsens, dtype=float).reshape(9)
        self.cnt_s = np.zeros(S.CNT_SIZE, dtype=np.int64)
        self.k = -1                               # last IMU sample processed
        n = L.n
        self.out_q, self.out_v, self.out_r = np.empty((J, 4)), np.empty((J, 3)), np.empty((J, 3))
        self.out_clk, self.out_p, self.out_isb = np.empty((J, 2)), np.empty((J, 27)), np.empty((J, 5))
        self.out_x, self.out_sig = np.empty((J, n)), np.empty((J, n))
        self.out_g = np.full((J, 9), np.nan)
        if p_rate_hz is None or p_rate_hz <= 0:
            self.pout_idx = np.zeros(0, dtype=np.int64)
        else:
            p_step = history_steps(self.cov_steps, out_steps, p_rate_hz, T)
            self.pout_idx = np.arange(0, N + 1, p_step, dtype=np.int64)
        self.Phi = np.eye(n)
        self.out_P = np.empty((self.pout_idx.size, n, n))
        self._batches = []
        self._phase_carry = {}                    # the TDCP clone epoch's phase, across batches (_batch)

    # current nominal state (after the last advance)
    @property
    def C_nb(self):
        return quat_to_dcm(self.nav_s[S.Q_LO:S.Q_HI])

    @property
    def v(self):
        return self.nav_s[S.V_LO:S.V_HI].copy()

    @property
    def r(self):
        return self.nav_s[S.R_LO:S.R_HI].copy()

    @property
    def clock(self):
        return self.nav_s[S.CLK_LO:S.CLK_HI].copy()

    @property
    def compensation(self):
        return self.nav_s[S.P_LO:S.P_HI].copy()

    # the kernel's named bundles (:mod:`._bundles`) of this session; built per call, so a
    # driver may swap an array (federated.py scales qpsd) between two calls
    def _imu_input(self) -> ImuInput:
        return ImuInput(dth_m=self.dth, dv_m=self.dv, T=self.T, dts=self.dts, cov_steps=self.cov_steps)

    def _state(self) -> FilterState:
        return FilterState(nav_s=self.nav_s, cnt_s=self.cnt_s, P=self.P, x=self.x, Phi=self.Phi)

    def _state_index(self) -> StateIndex:
        L = self.L
        return StateIndex(pidx=L.instrument_index, ipos=L.start("pos"), ivel=L.start("vel"), iatt=L.start("att"),
                          iclk=L.start("clock"), isb_s=L.isb_index, ptr=self.ptr, cols=self.cols,
                          icl=L.start("clone"))

    def _tuning(self) -> Tuning:
        cfg = self.cfg
        return Tuning(qpsd=self.qpsd, clk_q2=self.q2, gate=float(cfg.gate), huber_k=float(cfg.huber_k),
                      closed_loop=bool(cfg.closed_loop), lever_b=self.lever_b, record=self.record)

    def _outputs(self) -> Outputs:
        return Outputs(idx=self.out_idx, q=self.out_q, v=self.out_v, r=self.out_r, clk=self.out_clk, p=self.out_p,
                       isb=self.out_isb, g=self.out_g, x=self.out_x, sig=self.out_sig, pidx=self.pout_idx,
                       P=self.out_P)

    def advance(self, k_end: int, meas=None, constraints=None):
        """Process IMU samples ``self.k + 1 .. k_end`` and the epochs of ``meas`` and of
        ``constraints`` (:class:`deepnav.estimation.constraints.ConstraintEpochs`) in that
        span. A constraint at a sample without measurements makes an epoch of its own
        (recorded like the others); the results' epoch list is the union."""
        cfg, L = self.cfg, self.L
        k_end = int(k_end)
        if not (self.k < k_end <= self.N):
            raise ValueError(f"advance: k_end must be in ({self.k}, {self.N}], got {k_end}")
        t_ep = self.t_samples[np.clip(np.asarray(meas.idx, np.int64), 0, self.N)] if meas is not None else None
        arrs = _meas_arrays(meas, cfg, L, diag_loose=self.record, phase_carry=self._phase_carry, t_epoch=t_ep)
        midx = arrs.idx
        lo = max(self.k, 0) + 1
        if midx.size and (np.any(np.diff(midx) <= 0) or midx[0] < lo or midx[-1] > k_end):
            raise ValueError(f"measurement epochs: IMU sample indices must be strictly increasing in [{lo}, {k_end}]")
        mb, ckind = _with_constraints(arrs, constraints, lo, k_end, cfg)
        midx, M = mb.idx, mb.M
        Kn = midx.size
        cons = Constraints(kind=ckind, sig=np.array([cfg.zupt_sigma, cfg.zaru_sigma, cfg.nhc_sigma], dtype=float),
                           res=np.full((Kn, N_SLOTS), np.nan), var=np.full((Kn, N_SLOTS), np.nan),
                           acc=np.zeros((Kn, N_SLOTS), dtype=np.bool_))
        n = L.n
        nk = 3 if "clone" in L else 2       # row kinds: pr, prr [, TDCP]
        ep = EpochOut(innov=np.full((Kn, M, nk), np.nan), innov_s=np.full((Kn, M, nk), np.nan),
                      accepted=np.zeros((Kn, M, nk), dtype=np.bool_), nis=np.zeros(Kn),
                      nmeas=np.zeros(Kn, dtype=np.int64))
        Kr = Kn if self.record else 0
        rec = Recording(Pm=np.empty((Kr, n, n)), Pp=np.empty((Kr, n, n)), Phi=np.empty((Kr, n, n)),
                        dx=np.empty((Kr, n)), q=np.empty((Kr, 4)), v=np.empty((Kr, 3)), r=np.empty((Kr, 3)),
                        clk=np.empty((Kr, 2)), p=np.empty((Kr, 27)), isb=np.empty((Kr, 5)))
        K.run_filter(self.geo, self._imu_input(), self._state(), self._state_index(), self._tuning(), mb, cons, ep,
                     self._outputs(), rec, self.k + 1, k_end)
        self.k = k_end
        innov, innov_s, accepted, nis, nmeas = ep
        self._batches.append((midx, innov, innov_s, accepted, nis, nmeas, ckind, cons.res, cons.var, cons.acc)
                             + (tuple(rec) if self.record else ()))
        return innov, innov_s, accepted, nis, nmeas

    def result(self) -> FilterResult:
        L, cfg = self.L, self.cfg
        J = int(self.cnt_s[S.C_OUT])
        Jp = int(self.cnt_s[S.C_POUT])
        sl = slice(0, J)
        out_r, out_v, out_clk = self.out_r[sl].copy(), self.out_v[sl].copy(), self.out_clk[sl].copy()
        out_x = self.out_x[sl].copy()
        C = quat_to_dcm(self.out_q[sl])
        params = self.out_p[sl].copy()
        isb = self.out_isb[sl].copy()
        gs = self.out_g[sl].copy() if "gyro_g_sens" in L else None
        if not cfg.closed_loop:
            if gs is not None:
                gs += out_x[:, L.gyro_g_sens]
            for k, s in enumerate(L.isb_index):
                if s >= 0:
                    isb[:, k] += out_x[:, s]
            from ..attitude import rotvec_to_dcm
            out_r = out_r - out_x[:, L.pos]
            out_v = out_v - out_x[:, L.vel]
            C = rotvec_to_dcm(out_x[:, L.att]) @ C
            for k, s in enumerate(L.param_index):
                if s >= 0:
                    params[:, k] += out_x[:, s]
            if "clock" in L:
                out_clk = out_clk + out_x[:, L.clock]
        Mmax = max((b[1].shape[1] for b in self._batches), default=1)

        def cat(i, fill, dtype=float):
            parts = []
            for b in self._batches:
                a = b[i]
                if a.ndim == 3 and a.shape[1] < Mmax:
                    pad = np.full((a.shape[0], Mmax - a.shape[1], a.shape[2]), fill, dtype=a.dtype)
                    a = np.concatenate([a, pad], axis=1)
                parts.append(a)
            return np.concatenate(parts) if parts else np.zeros((0,), dtype)
        midx = np.concatenate([b[0] for b in self._batches]) if self._batches else np.zeros(0, np.int64)
        innov = cat(1, np.nan)
        innov_s = cat(2, np.nan)
        accepted = cat(3, False)
        nis = np.concatenate([b[4] for b in self._batches]) if self._batches else np.zeros(0)
        nmeas = np.concatenate([b[5] for b in self._batches]) if self._batches else np.zeros(0, np.int64)

        def cat2(i, shape, fill, dtype):
            # batches written by other drivers (federated.py) may carry no constraint arrays
            parts = [b[i] if len(b) > i else np.full((b[0].size,) + shape[1:], fill, dtype) for b in self._batches]
            return np.concatenate(parts) if parts else np.zeros(shape, dtype)
        cons = (cat2(6, (0,), 0, np.int64), cat2(7, (0, N_SLOTS), np.nan, float),
                cat2(8, (0, N_SLOTS), np.nan, float), cat2(9, (0, N_SLOTS), False, bool))
        if innov.ndim == 1:
            nk = 3 if "clone" in L else 2
            innov = innov.reshape(0, Mmax, nk)
            innov_s = innov_s.reshape(0, Mmax, nk)
            accepted = accepted.reshape(0, Mmax, nk).astype(bool)
        oi = self.out_idx[sl]
        return FilterResult(layout=L, frame=cfg.frame, closed_loop=cfg.closed_loop, out_idx=oi, t=self.t_samples[oi],
                            C_nb=C, v=out_v, r=out_r, clk=out_clk, params=params, x=out_x,
                            sigma=self.out_sig[sl].copy(), meas_idx=midx, innov=innov, innov_var=innov_s,
                            accepted=accepted, nis=nis, nmeas=nmeas, P_final=self.P.copy(),
                            P_idx=self.pout_idx[:Jp], P_hist=self.out_P[:Jp].copy(), meas_t=self.t_samples[midx],
                            isb=isb, cons_kind=cons[0], cons_res=cons[1], cons_var=cons[2], cons_acc=cons[3],
                            gsens=None if gs is None else gs.reshape(-1, 3, 3))


def run_filter(frame: LaunchFrame | None, dtheta_m, dv_m, T: float, init: NavInit, cfg: FilterConfig,
               spec: ImuSpec | None, meas: GnssEpochs | LooseEpochs | None,
               P0: np.ndarray | None = None, p_rate_hz: float = 1.0, *, dt=None, lever_b=None,
               constraints=None) -> FilterResult:
    """Run the engine over N raw IMU increments ``(N,3)`` (rad, m/s) of nominal interval
    ``T`` s; the full covariance is stored at ``p_rate_hz`` (for NEES and observability
    analysis). ``dt`` (N,) s: the actual interval of each sample (irregular logs; None =
    every interval ``T``); ``lever_b`` (3,) m, IMU to antenna in body axes (None = 0);
    ``constraints``: :class:`deepnav.estimation.constraints.ConstraintEpochs` (ZUPT, ZARU,
    NHC at flagged samples; frame 'e')."""
    ses = FilterSession(frame, dtheta_m, dv_m, T, init, cfg, spec, P0, p_rate_hz, dt=dt, lever_b=lever_b)
    if meas is not None and meas.idx.size and (np.any(np.diff(meas.idx) <= 0) or meas.idx[0] < 1
                                               or meas.idx[-1] > ses.N):
        raise ValueError("measurement epochs: IMU sample indices must be strictly increasing in [1, N]")
    ses.advance(ses.N, meas, constraints)
    return ses.result()
