"""Named inputs of the compiled engine loop (``_kernels.run_filter``): numba-compatible
named tuples, built by :class:`deepnav.estimation.engine.FilterSession` (and the UKF,
the federated filter). Arrays are passed by reference: the ``FilterState``,
``EpochOut``, ``Outputs``, ``Constraints`` (res/var/acc) and ``Recording`` arrays are
written in place. Units and frames in each docstring; the nominal-state slots of
``FilterState.nav_s`` are named in :mod:`deepnav.estimation._slots`.
"""
from collections import namedtuple

Geometry = namedtuple("Geometry", ("frame_id", "r0_i", "C_il", "r0_n", "w_ie_n"))
Geometry.__doc__ = """Navigation frame: ``frame_id`` 0 launch-inertial l, 1 ECEF e; ``r0_i`` (3,) m launch
point in ECI (l) or zeros; ``C_il`` (3,3) l -> ECI (l) or I; ``r0_n`` (3,) m the frame
origin offset added to the nominal position for gravity (l: launch point in l, e: zeros);
``w_ie_n`` (3,) rad/s Earth rate in the nav frame (l: zeros, the frame is inertial)."""

ImuInput = namedtuple("ImuInput", ("dth_m", "dv_m", "T", "dts", "cov_steps"))
ImuInput.__doc__ = """Raw increments ``dth_m, dv_m (N,3)`` rad, m/s (body axes); ``T`` s nominal
interval; ``dts`` (N,) s actual interval of each sample (empty: every one ``T``, the
uniform engine); ``cov_steps`` IMU samples per scheduled covariance propagation."""

FilterState = namedtuple("FilterState", ("nav_s", "cnt_s", "P", "x", "Phi"))
FilterState.__doc__ = """The re-entrant state of a session, updated in place: ``nav_s (74,)``
nominal + accumulators (:mod:`._slots`), ``cnt_s (4,)`` int64 counters, ``P (n,n)``,
error state ``x (n,)`` (zero in closed loop after each feedback), ``Phi (n,n)`` the
transition product since the last epoch (recording only)."""

StateIndex = namedtuple("StateIndex", ("pidx", "ipos", "ivel", "iatt", "iclk", "isb_s", "ptr", "cols", "icl"))
StateIndex.__doc__ = """Where things are in the error state (``layout.StateLayout``): ``pidx``
(36,) ``instrument_index`` (27 parameters then 9 G_g states, -1 absent); ``ipos, ivel,
iatt, iclk`` block starts (-1: no clock); ``isb_s (5,)`` state of each system's
inter-system bias (-1: none); ``ptr, cols`` the CSR sparsity pattern of F; ``icl`` first
state of the TDCP clone block (-1: none)."""

Tuning = namedtuple("Tuning", ("qpsd", "clk_q2", "gate", "huber_k", "closed_loop", "lever_b", "record"))
Tuning.__doc__ = """Filter options: ``qpsd (n,)`` continuous PSDs; ``clk_q2`` (m/s)^2/s the
clock drift PSD; ``gate`` chi-square(1) threshold per scalar (0 off); ``huber_k`` robust
weighting threshold on the normalized prior residual (0 off); ``closed_loop``;
``lever_b (3,)`` m IMU -> antenna in body axes (zeros: none); ``record`` keep the
smoother's record (``Recording``)."""

MeasBatch = namedtuple("MeasBatch", ("mode", "idx", "sat_pos", "sat_vel", "pr", "prr", "pr_sig", "prr_sig", "ok",
                                     "loose_z", "loose_sig", "M", "sys_idx", "dadr", "dadr_sig", "sat_prev",
                                     "clone_at", "tdcp_use", "tdcp_broken"))
MeasBatch.__doc__ = """One batch of measurement epochs, K rows at IMU samples ``idx (K,)``.
``mode`` 0 none, 1 tight, 2 loose whitened (``loose_sig (K,6,6)`` = W), 3 loose
diagonal (``loose_sig[k, c, c]`` = sigma_c). Tight: ``sat_pos, sat_vel (K,M,3)`` nav
frame, m and m/s; ``pr, prr (K,M)`` m, m/s; ``pr_sig, prr_sig (K,M)`` (0: row unused);
``ok (K,M)``; ``sys_idx (K,M)`` system index G E C R J. TDCP (tight, layout block
``clone``): ``dadr (K,M)`` m corrected carrier-phase change since the previous phase epoch
of the same channel, ``dadr_sig (K,M)`` its sigma (0: no row), ``sat_prev (K,M,3)`` the
satellite position at that previous epoch (nav frame, m), ``clone_at (K,)`` bool: the
clone is taken at this epoch, ``tdcp_use (K,)`` bool: its TDCP rows update the state (else
they are only screened for slips); zeros without TDCP; ``tdcp_broken (M,)`` bool, the
session's, written in place: channels the screen found slipped since the clone epoch
(skipped until the next clone).
Loose: ``loose_z (K,6)`` = [r, v] nav frame. ``M`` columns (tight: channels; loose: 3,
one per axis)."""

Constraints = namedtuple("Constraints", ("kind", "sig", "res", "var", "acc"))
Constraints.__doc__ = """Pseudo-measurements per epoch (:mod:`.constraints`): ``kind (K,)`` bit
mask ZUPT 1, ZARU 2, NHC 4; ``sig (3,)`` their sigmas (m/s, rad/s, m/s); out ``res, var,
acc (K, 8)`` residual, predicted variance, accepted flag of each scalar."""

EpochOut = namedtuple("EpochOut", ("innov", "innov_s", "accepted", "nis", "nmeas"))
EpochOut.__doc__ = """Per-epoch outputs: ``innov, innov_s, accepted (K,M,2)`` residual, its
predicted variance and the gate flag of each row (kind 0 pr / loose position, 1 prr /
loose velocity); ``nis (K,)`` sum of normalized squared residuals; ``nmeas (K,)`` int
accepted scalars (constraints included)."""

Outputs = namedtuple("Outputs", ("idx", "q", "v", "r", "clk", "p", "isb", "g", "x", "sig", "pidx", "P"))
Outputs.__doc__ = """Output rows at IMU samples ``idx (J,)``: nominal ``q (J,4)``, ``v, r (J,3)``,
``clk (J,2)``, ``p (J,27)``, ``isb (J,5)``, ``g (J,9)``, error state ``x (J,n)``,
1-sigma ``sig (J,n)``; full covariances ``P (Jp,n,n)`` at samples ``pidx (Jp,)``."""

Recording = namedtuple("Recording", ("Pm", "Pp", "Phi", "dx", "q", "v", "r", "clk", "p", "isb"))
Recording.__doc__ = """The smoother's record per epoch (K rows, or 0 when not recording):
``Pm, Pp (K,n,n)`` prior / posterior covariance, ``Phi (K,n,n)`` transition since the
previous epoch, ``dx (K,n)`` posterior error state, then the corrected nominal ``q, v, r,
clk, p, isb``."""
