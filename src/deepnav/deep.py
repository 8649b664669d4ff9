"""Deep coupling: the navigation filter aids the receiver's tracking loops, in one closed loop.

Frames, units, signs
--------------------
Navigation frame ``l`` (launch-inertial, :class:`~deepnav.frames.LaunchFrame`), SI units,
processing time ``t`` = s since the run epoch. A pseudorange is in metres, a rate in m/s;
Doppler ``f_D = -rhodot / lambda`` (Hz), carrier phase ``phi = -rho_phase / lambda`` (cycles),
code delay ``tau = rho / chip_m`` (chips, chip_m = c / R_c). Errors are estimate minus truth.

Signal truth (per satellite, per correlator interval T: 1 ms ... 20 ms; T = 20 ms needs
aid_rate_hz = 50 since the aiding interval must hold a whole number of intervals)
------------------------------------------------------------------------------------
From the truth trajectory, the broadcast satellites and the receiver clock, on the
aiding grid (rate ``aid_rate_hz``, 100 Hz) by :func:`signal_table` (the noise-free
observation model of :mod:`deepnav.gnss.observables`)::

    rho_code  = |S| + c (dt_r - dt_s) + I + T_trop          (code pseudorange, m)
    rho_phase = |S| + c (dt_r - dt_s) - I + T_trop          (carrier "range", m)
    C/N0      = link budget (range, off-boresight angle) + cn0_offset_db, jammed as
                (C/N0)_eff = 1 / (1/(C/N0) + (J/S)/(Q R_c))      (Q = jammer_q)

interpolated to the interval edges with a 4-point Lagrange cubic (error < 1e-6 m for
the paper trajectory); mid-interval code/phase = edge mean, Doppler = exact interval
mean ``-(rho_phase(t+T) - rho_phase(t)) / (lambda T)``; random data bits (+/-1 per 20 ms).
A satellite that is not visible (Earth limb / elevation mask, :mod:`deepnav.gnss.visibility`)
has no signal: C/N0 = -30 dB-Hz (pure noise).

Closed loop (one aiding interval W = 1/aid_rate_hz, at t_j = j W)
------------------------------------------------------------------
1. Prediction from the filter's current state (``FilterSession`` at t_j: r, v in l,
   a = C_lb f_b + g(r) from the last IMU increment, clock cdt, cddt) and the ephemeris
   (:class:`InertialSatCache`, light-time solved in l)::

       rho_p = |S| + cdt - c (dt_s - TGD),   rhodot_p = u.(v_s - v)/(1 + u.v_s/c) + cddt - c ddt_s
       rhoddot_p = u.(a_s - a) + (|v_s - v|^2 - (u.(v_s - v))^2) / |S|

2. Aiding over [t_j, t_j + W]: carrier NCO ``f = -(rhodot_p + rhoddot_p s)/lambda``,
   ``fdot = -rhoddot_p / lambda``, code rate ``-(rhodot_p + rhoddot_p s)/chip_m``,
   predicted delay ``(rho_p + rhodot_p s + rhoddot_p s^2/2)/chip_m`` (s = time since t_j).
3. The channels (compiled kernel, :class:`deepnav.tracking.vector.FastBank`) track the
   residual over the W/T intervals and output at t_{j+1}:
   ``rho_hat = tau_NCO c/R_c`` and ``rhodot_hat = -lambda dtheta_NCO / W`` (window mean,
   moved to t_{j+1} with ``+ rhoddot_p W/2``).
4. These become one ``GnssEpochs`` epoch at IMU index ``round(t_{j+1}/dt)``: satellite
   at transmit time (extrapolated from the step-1 solution by W: ``r_s + v_s W + a_s W^2/2``),
   ``pr + c (dt_s - TGD)``, ``prr + c ddt_s``, sigmas from the tracking-loop model
   (:func:`deepnav.tracking.channel.measurement_sigmas` at the estimated C/N0), inflated
   for the time correlation of loop-filtered noise: ``sigma_eff = sigma sqrt(rate/(2 B_n))``
   (a first-order process of correlation time 1/(4 B_n) sampled at ``rate`` carries the
   information of white samples of that variance). ``FilterSession.advance`` applies it;
   the closed-loop corrections enter the next prediction (step 1).

Modes
-----
``unaided``: scalar 3rd-order PLL (typical 15 Hz, T = 1 ms) + carrier-aided DLL, no
external aiding; the filter still consumes its measurements (tight coupling). ``aided``:
the paper's deep coupling, aided 3rd-order PLL (narrow, 3 Hz, T = 10 ms: aiding removes
the dynamics, which is what allows the longer coherent integration) + carrier-aided DLL
(0.5 Hz). ``vector``: the navigation filter closes both loops (VDLL + vector FLL), no
per-channel loop filter at all:

* code: the code NCO is set to the predicted pseudorange every W and driven at the
  predicted code rate; measurement ``rho = rho_NCO + chip_m mean(eps_hat)`` (white,
  :func:`deepnav.tracking.vector.vdll_pr_sigma_m`);
* carrier: ``LoopConfig(carrier_loop='open')``: the carrier NCO runs at the predicted
  Doppler and Doppler rate only; the cross/dot FLL discriminator
  ``e_f = atan(cross/dot) / (2 pi T)`` (Costas form, insensitive to data bits; exact for
  ``|df| < 1/(4T)``) is measured, not fed back; measurement
  ``rhodot = -lambda (f_NCO,mean + mean(e_f)) + rhoddot_p W / 2``, sigma
  :func:`deepnav.tracking.channel.vfll_freq_sigma_hz` (telescoping window mean;
  successive windows correlated -1/2, no inflation). The carrier phase is not tracked;
  lock is the C/N0 detector's verdict (estimate >= ``cn0_lock_threshold_dbhz``).

Filter (``DeepConfig.filter``)
------------------------------
``centralized``: one 38-state :class:`~deepnav.estimation.engine.FilterSession` takes
every channel's measurements and aids every channel. ``federated``: Carlson's federated
filter (:class:`~deepnav.estimation.federated.FederatedSession`): ``fed_groups`` local
38-state filters (channel i belongs to local ``i mod G``), each fed only its channels and
time-updated with ``Q / beta`` (beta = 1/G), each aiding its own channels (steps 1-2 use
the local's state), fused into the master ``P_f = (sum P_g^-1)^-1``,
``dx_f = P_f sum P_g^-1 dx_g`` every ``fusion_period_s`` and reset to it
(``fed_reset``). Fused every epoch it is the centralized filter up to the locals' own
chi-square gating; the result reported is the master's (fused at each fusion,
propagated between).

Bandwidth schedule: after any (re)initialisation a channel runs its PLL at
``pullin_bn_hz`` (10 Hz) for ``pullin_s`` (0.5 s), and all channels do so for the first
``initial_wide_s`` (3 s) while the filter's clock drift converges (a 0.3 m/s common
aiding error is a 1.6 Hz frequency step for every channel at once, which a 3-Hz Costas
loop does not survive when the filter corrects it). The lock verdict counts only after
``initial_wide_s + settle_s``.

Receiver oscillator: :data:`OCXO_LOW_NOISE` by default (see there; the project's TCXO
model makes any 3-Hz loop slip, which ``test_narrow_loop_fails_with_tcxo`` pins); its
acceleration sensitivity is optional truth (:func:`simulate_deep` ``g_sensitivity``),
not modelled by the filter.

Channel management: up to ``n_channels`` satellites (visible, highest C/N0 first) are
tracked. A channel that loses lock is re-initialised from the prediction (no search: loop
states zeroed, code NCO at the predicted delay; the kernel does it for aided channels, the
engine for unaided ones). A channel whose satellite sets is freed every
``assign_period_s`` and given to a risen one, initialised from the prediction (the
acquisition search itself is not simulated: detection of a present signal is assumed).
Measurements are withheld for ``settle_s`` after any (re)initialisation and whenever the
lock detector is off. At t = 0 the filter clock comes from acquisition-grade pseudoranges
(truth + 10 m / 0.3 m/s noise, :func:`deepnav.pipeline.initial_state`).

"Lock kept" (threshold and bandwidth studies): over every epoch at which the
satellite is visible and has been for ``settle_s`` (and stays so for 0.5 s), and the
channel has been assigned to it for ``settle_s`` + 0.5 s (acquisition transients of a
rising satellite excluded; later re-initialisations are not excluded), the channel
never declares loss (``n_reacq``: a re-initialisation by the lock detector for the
scalar modes; a drop of the C/N0 detector for ``vector``) and never leaves its
discriminator's range (``n_slips``): scalar modes, the true carrier-phase error never
moves by more than 1/4 cycle from its value at the end of settling (no Costas half-cycle
slip); vector, the true window-mean frequency error stays within +/- 1/(4T) (the cross/dot
FLL's range) and the true code error within +/- 0.5 chip.

Data bits: integration is aligned with the 20-ms bit edges, which a deep receiver knows
from the prediction (receiver time minus predicted transit time gives the transmit time
to microseconds); bit synchronisation is therefore assumed, not simulated.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .constants import C_LIGHT, G0
from .earth import gravitation_nb
from .estimation.engine import FilterSession, GnssEpochs
from .estimation.federated import FederatedSession
from .frames import ecef_to_eci
from .ins._kernels import quat_to_dcm_nb
from .gnss.observables import ReceiverTrack, SatelliteCache, simulate_observables
from .gnss.rxclock import Oscillator
from .gnss.visibility import VISIBLE, VisibilityConfig
from .tracking.channel import LoopConfig, init_state, pack_params
from .tracking.correlator import jammed_cn0_dbhz
from .tracking.vector import FastBank

__all__ = [
    "MODES",
    "DeepConfig",
    "DeepResult",
    "DeepSim",
    "InertialSatCache",
    "SignalTable",
    "federated_study",
    "gsensitivity_study",
    "loop_config",
    "run_deep",
    "signal_table",
    "simulate_deep",
]

MODES = ("unaided", "aided", "vector")
FILTERS = ("centralized", "federated")
NO_SIGNAL_DBHZ = -30.0


@dataclass(frozen=True)
class DeepConfig:
    """Deep-coupling run parameters (SI; bandwidths one-sided noise bandwidths, Hz)."""

    mode: str = "aided"                 # 'unaided' | 'aided' | 'vector'
    T: float | None = None              # coherent interval, s (None: 1 ms unaided, 10 ms aided/vector)
    aid_rate_hz: float = 100.0          # aiding = tracking output = filter epoch rate
    pll_bn_hz: float | None = None      # None: 15 Hz unaided, 3 Hz aided / vector
    pll_order: int = 3
    dll_bn_hz: float = 0.5
    spacing_chips: float = 1.0
    n_channels: int = 12
    t_end: float | None = None          # span [0, t_end] (None: scenario duration)
    cn0_offset_db: float = 0.0          # added to every satellite's link-budget C/N0
    js_db: float | None = None          # jammer-to-signal ratio, dB (None: no jammer)
    jammer_q: float = 1.5               # spectral separation factor (1.5 spread spectrum)
    settle_s: float = 1.0               # measurements withheld after (re)initialisation
    pullin_bn_hz: float | None = 10.0   # PLL bandwidth for the first pullin_s after (re)init
    pullin_s: float = 0.5
    initial_wide_s: float = 3.0         # all channels at pullin_bn_hz until the filter has converged
    assign_period_s: float = 1.0
    r_inflation: bool = True
    pr_sigma_floor_m: float = 0.3
    prr_sigma_floor_m_s: float = 0.02
    record: bool = True                 # keep per-epoch tracking histories
    filter: str = "centralized"         # 'centralized' | 'federated' (Carlson, see module doc)
    fed_groups: int = 4                 # federated: local filters (channel i -> local i mod G)
    fusion_period_s: float = 1.0        # federated: time between fusions (>= 1/aid_rate_hz)
    fed_reset: bool = True              # federated: fusion-reset mode (False: no-reset)
    stop_on_loss: bool = False          # end the run at the first counted loss of lock (studies)
    detector_losses: bool = True        # vector: a C/N0-detector drop counts as a loss of lock

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"DeepConfig.mode={self.mode!r}: one of {MODES}")
        if self.n_channels < 1:
            raise ValueError("DeepConfig.n_channels must be >= 1")
        if self.filter not in FILTERS:
            raise ValueError(f"DeepConfig.filter={self.filter!r}: one of {FILTERS}")
        if self.fed_groups < 1:
            raise ValueError("DeepConfig.fed_groups must be >= 1")
        if not self.fusion_period_s * self.aid_rate_hz >= 1.0 - 1e-9:
            raise ValueError("DeepConfig.fusion_period_s must be >= one aiding interval 1/aid_rate_hz")

    @property
    def T_s(self) -> float:
        if self.T is not None:
            return float(self.T)
        return 1e-3 if self.mode == "unaided" else 1e-2

    @property
    def bn_hz(self) -> float:
        if self.pll_bn_hz is not None:
            return float(self.pll_bn_hz)
        return 15.0 if self.mode == "unaided" else 3.0


def loop_config(cfg: DeepConfig) -> LoopConfig:
    """The channel LoopConfig of a mode (see module doc)."""
    base = dict(T=cfg.T_s, cn0_estimator="nwpr" if cfg.T_s <= 5e-3 else "moments", pll_order=cfg.pll_order, pll_bn_hz=cfg.bn_hz, dll_order=1,
                dll_bn_hz=cfg.dll_bn_hz, spacing_chips=cfg.spacing_chips,
                output_rate_hz=cfg.aid_rate_hz, reacquire=True)
    if cfg.mode == "unaided":
        return LoopConfig(carrier_aiding=False, code_aiding="carrier", **base)
    if cfg.mode == "aided":
        return LoopConfig(carrier_aiding=True, code_aiding="carrier", **base)
    base["dll_bn_hz"] = 1e-6            # VDLL: no scalar code loop (filter closes it)
    return LoopConfig(carrier_aiding=True, carrier_loop="open", code_aiding="external", **base)


# ----------------------------------------------------------------------------- signal truth
@dataclass(frozen=True)
class SignalTable:
    """Noise-free signal parameters on the aiding grid t_g = g / rate, g = 0..E-1, per
    satellite (E, S): code and carrier pseudoranges (m), link-budget C/N0 (dB-Hz),
    visibility; data bits (S, nbits) per 20 ms; the observation table (for the clock
    truth used by :func:`deepnav.pipeline.compute_errors`)."""

    rate_hz: float
    sats: tuple
    pr_code: np.ndarray
    pr_phase: np.ndarray
    cn0_dbhz: np.ndarray
    visible: np.ndarray
    bits: np.ndarray
    obs: object

    @property
    def n_epochs(self) -> int:
        return self.pr_code.shape[0]


def signal_table(sim, rng: np.random.Generator, rate_hz: float = 100.0, t_end: float | None = None,
                 sats=None) -> SignalTable:
    """Signal truth of all satellites of the scenario on the aiding grid (module doc).

    ``sim``: a :class:`DeepSim` or :class:`deepnav.pipeline.Simulation` (truth, nav, t0,
    scenario); ``rng`` draws the receiver clock (first) and then the data bits."""
    sc = sim.scenario
    tr = sim.truth
    t_end = tr.t[-1] if t_end is None else min(float(t_end), tr.t[-1])
    n = int(np.floor(t_end / tr.dt + 1e-9)) + 1
    track = ReceiverTrack.from_truth(tr, np.arange(n))
    err = dataclasses.replace(sc.gnss.errors, white_noise=False, multipath=False)
    vis = VisibilityConfig(el_mask=sc.gnss.el_mask, atmosphere_margin_m=sc.gnss.atmosphere_margin_m,
                           boresight_b=sc.gnss.boresight_b, fov_half_angle=sc.gnss.fov_half_angle)
    if sats is None:
        sats = [s for s in sim.nav.satellites() if s[0] in sc.gnss.systems]
    sats = sorted(sats)
    obs = simulate_observables(track, sim.nav, sim.t0, err, rng, rate_hz=rate_hz, sats=sats, vis=vis,
                               keep_invisible=True)
    S = len(sats)
    E = len(obs["k"]) // S
    flags = np.asarray(obs["flags"]).reshape(E, S)
    visible = (flags & VISIBLE) > 0
    keep = visible.any(axis=0)                 # drop satellites never visible in the span
    sel = lambda name: np.asarray(obs[name], float).reshape(E, S)[:, keep]
    pr = sel("pr_m")
    iono = sel("iono_m")
    nbits = int(np.ceil(E / rate_hz / 0.02)) + 2
    bits = np.where(rng.random((int(keep.sum()), nbits)) < 0.5, -1.0, 1.0)
    return SignalTable(float(rate_hz), tuple(np.array(sats)[keep]), np.ascontiguousarray(pr),
                       np.ascontiguousarray(pr - 2.0 * iono), np.ascontiguousarray(sel("cn0_dbhz")),
                       np.ascontiguousarray(visible[:, keep]), bits, obs)


def _lagrange_weights(x):
    """4-point Lagrange weights on nodes -1, 0, 1, 2 at x (n,) in [0, 1] -> (n, 4)."""
    x = np.asarray(x, float)
    return np.stack([-x * (x - 1) * (x - 2) / 6.0, (x + 1) * (x - 1) * (x - 2) / 2.0,
                     -(x + 1) * x * (x - 2) / 2.0, (x + 1) * x * (x - 1) / 6.0], axis=1)


# --------------------------------------------------------------------- satellites in l frame
class InertialSatCache:
    """Satellite positions/velocities in the launch-inertial frame l on a uniform grid of
    transmit time, cubic-Hermite interpolated (vectorized over satellites), with the
    light-time solution in l for one reception epoch (:meth:`geometry`).

    Built from a :class:`~deepnav.gnss.observables.SatelliteCache` (ECEF, broadcast):
    ``r_i = C_ie(t) r_e``, ``v_i = C_ie(t)(v_e + w_ie x r_e)``, ``r_l = C_li (r_i - r0)``.
    Acceleration = second derivative of the Hermite cubic (the inertial orbit is smooth:
    interpolation error ``h^4 max|r''''| / 384 ~ 1e-8 m`` at h = 5 s).
    """

    def __init__(self, nav, sats, t0, frame, t_start: float, t_end: float, step: float = 5.0):
        self.sats = tuple(sats)
        self.frame = frame
        base = SatelliteCache(nav, self.sats, t0, t_start, t_end, step)
        self.grid, self.step, self.t_first = base.grid, base.step, base.t_first
        S, n = len(self.sats), base.grid.size
        self.pos = np.empty((S, n, 3))
        self.vel = np.empty((S, n, 3))
        for j in range(S):
            r_i, v_i = ecef_to_eci(base.grid, base.pos[j], base.vel[j])
            self.pos[j], self.vel[j] = frame.from_eci(r_i, v_i)
        self.clk, self.drift, self.tgd, self.ok = base.clk, base.drift, base.tgd, base.ok
        self._rows = np.arange(S)

    def states(self, t_tx):
        """(pos (S,3), vel (S,3), acc (S,3), clk (S,), drift (S,), tgd (S,), valid (S,))
        at transmit times t_tx (S,) (one per satellite)."""
        x = (np.asarray(t_tx, float) - self.t_first) / self.step
        i = np.clip(np.floor(x).astype(np.int64), 0, self.grid.size - 2)
        s = (x - i)[:, None]
        h = self.step
        s2, s3 = s * s, s * s * s
        rows = self._rows
        p0, p1, v0, v1 = self.pos[rows, i], self.pos[rows, i + 1], self.vel[rows, i], self.vel[rows, i + 1]
        pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1
        vel = ((6 * s2 - 6 * s) / h) * p0 + (3 * s2 - 4 * s + 1) * v0 + ((-6 * s2 + 6 * s) / h) * p1 \
            + (3 * s2 - 2 * s) * v1
        acc = ((12 * s - 6) / h ** 2) * p0 + ((6 * s - 4) / h) * v0 + ((-12 * s + 6) / h ** 2) * p1 \
            + ((6 * s - 2) / h) * v1
        sv = s[:, 0]
        k0, k1, f0, f1 = self.clk[rows, i], self.clk[rows, i + 1], self.drift[rows, i], self.drift[rows, i + 1]
        sv2, sv3 = sv * sv, sv * sv * sv
        clk = (2 * sv3 - 3 * sv2 + 1) * k0 + (sv3 - 2 * sv2 + sv) * h * f0 + (-2 * sv3 + 3 * sv2) * k1 \
            + (sv3 - sv2) * h * f1
        drift = ((6 * sv2 - 6 * sv) / h) * k0 + (3 * sv2 - 4 * sv + 1) * f0 + ((-6 * sv2 + 6 * sv) / h) * k1 \
            + (3 * sv2 - 2 * sv) * f1
        valid = (x >= 0) & (x <= self.grid.size - 1) & self.ok[rows, i] & self.ok[rows, i + 1]
        return pos, vel, acc, clk, drift, self.tgd[rows, i], valid

    def geometry(self, t: float, r_l, v_l, a_l=None):
        """Light-time solution in l for reception at t (s) by a receiver at r_l, v_l (3,)
        (inertial velocity), a_l (3,) inertial acceleration (or None -> zero).

        Returns dict: rho (S,), u (S,3) satellite minus receiver, rr (S,) range rate (with
        the light-time factor), acc (S,) range acceleration, r_s, v_s, a_s (S,3) at
        transmit, clk, drift, tgd (S,) s, s/s, s; valid (S,); tau (S,) light time."""
        r = np.asarray(r_l, float)
        tau = np.full(len(self.sats), 0.075)
        for _ in range(3):
            ps, vs, as_, clk, drift, tgd, valid = self.states(t - tau)
            tau_new = np.linalg.norm(ps - r, axis=1) / C_LIGHT
            # fixed point on the linearised satellite (contraction |v_s|/c ~ 1e-5)
            tau = tau_new
        ps, vs, as_, clk, drift, tgd, valid = self.states(t - tau)
        d = ps - r
        rho = np.linalg.norm(d, axis=1)
        u = d / rho[:, None]
        dv = vs - np.asarray(v_l, float)
        udv = np.einsum("ij,ij->i", u, dv)
        rr = udv / (1.0 + np.einsum("ij,ij->i", u, vs) / C_LIGHT)
        a = np.zeros(3) if a_l is None else np.asarray(a_l, float)
        acc = np.einsum("ij,ij->i", u, as_ - a) + (np.einsum("ij,ij->i", dv, dv) - udv * udv) / rho
        return dict(rho=rho, u=u, rr=rr, acc=acc, r_s=ps, v_s=vs, a_s=as_, clk=clk, drift=drift,
                    tgd=tgd, valid=valid, tau=tau)

    def geometry_from_nav(self, t: float, nav_s, dv_last, dt: float):
        """Compiled equivalent of :meth:`geometry` for a FilterSession state vector
        ``nav_s`` (q_lb, v, r) with the receiver acceleration from the last velocity
        increment ``dv_last`` (3,) over ``dt``: ``a = C_lb dv/dt + g_l(r)``. Same dict keys
        (without ``u``/``tau``)."""
        S = len(self.sats)
        o, o3 = np.empty((S, 7)), np.empty((S, 3, 3))
        self.geometry_into(t, nav_s, np.ascontiguousarray(dv_last, dtype=float), dt, o, o3)
        return dict(rho=o[:, 0], rr=o[:, 1], acc=o[:, 2], clk=o[:, 3], drift=o[:, 4], tgd=o[:, 5],
                    valid=o[:, 6] > 0.5, r_s=o3[:, 0], v_s=o3[:, 1], a_s=o3[:, 2])

    def geometry_into(self, t: float, nav_s, dv_last, dt: float, out_s, out3) -> None:
        """:meth:`geometry_from_nav` written into ``out_s (S, 7)`` (rho, rr, acc, clk, drift,
        tgd, valid) and ``out3 (S, 3, 3)`` (r_s, v_s, a_s), no allocation (the loop's path)."""
        if not hasattr(self, "_ok_c"):
            self._ok_c = np.ascontiguousarray(self.ok)
            f = self.frame
            self._fr = (np.ascontiguousarray(f.r0_e), np.ascontiguousarray(f.C_il), np.ascontiguousarray(f.C_li))
        _predict_nb(self.pos, self.vel, self.clk, self.drift, self.tgd, self._ok_c, self.t_first, self.step,
                    float(t), nav_s, dv_last, float(dt), *self._fr, out_s, out3)


@njit(cache=True)
def _epoch_inputs(j, tj, cs, active, pp, rp, ap, code_pad, phase_pad, lw, s_start, s_mid, lam, chip_m, T,
                  cn0_tab, bits, no_sig, a_f, a_fd, a_cd, a_tau, tau, ph, fd, cn0, bit, edges):
    """Signal truth and aiding of one aiding interval for every channel (the loop's step 2,
    module doc), into preallocated (n_out, nch) arrays. Edges t_j + m T (m = 0..n_out) by
    the 4-point Lagrange weights ``lw`` on rows j..j+3 of the padded tables; ``edges``
    (3, nch) returns code at the last edge, phase at the first and last edges (m)."""
    n_out = s_start.shape[0]
    nch = cs.shape[0]
    ce = np.empty(n_out + 1)
    pe = np.empty(n_out + 1)
    for c in range(nch):
        s = cs[c]
        for m in range(n_out + 1):
            a = 0.0
            b = 0.0
            for q in range(4):
                a += lw[m, q] * code_pad[j + q, s]
                b += lw[m, q] * phase_pad[j + q, s]
            ce[m] = a
            pe[m] = b
        edges[0, c] = ce[n_out]
        edges[1, c] = pe[0]
        edges[2, c] = pe[n_out]
        cn = cn0_tab[j, s] if active[c] else no_sig
        for m in range(n_out):
            rr = rp[c] + ap[c] * s_start[m]
            a_f[m, c] = -rr / lam
            a_fd[m, c] = -ap[c] / lam
            a_cd[m, c] = -rr / chip_m
            a_tau[m, c] = (pp[c] + rp[c] * s_mid[m] + 0.5 * ap[c] * s_mid[m] * s_mid[m]) / chip_m
            tau[m, c] = 0.5 * (ce[m + 1] + ce[m]) / chip_m
            ph[m, c] = -0.5 * (pe[m + 1] + pe[m]) / lam
            fd[m, c] = -(pe[m + 1] - pe[m]) / (lam * T)
            cn0[m, c] = cn
            bit[m, c] = bits[s, int(np.floor((tj + s_start[m]) / 0.02 + 1e-9))]


@njit(cache=True)
def _predict_nb(pos, vel, clk_t, drift_t, tgd_t, ok_t, t_first, step, t, nav_s, dv_last, dt,
                r0_e, C_il, C_li, out_s, out3):
    """Compiled :meth:`InertialSatCache.geometry` for the receiver state of the filter.

    nav_s: the FilterSession state vector (q_lb scalar-first [0:4], v [4:7], r [7:10]);
    receiver acceleration ``a = C_lb dv_last/dt + C_li g(r0 + C_il r)``. Outputs per
    satellite: out_s (S, 7) = rho, rr, acc, clk, drift, tgd, valid; out3 (S, 3, 3) =
    r_s, v_s, a_s."""
    C = np.empty((3, 3))
    quat_to_dcm_nb(nav_s[0:4], C)
    v = nav_s[4:7]
    r = nav_s[7:10]
    ri = np.empty(3)
    for a_ in range(3):
        ri[a_] = r0_e[a_] + C_il[a_, 0] * r[0] + C_il[a_, 1] * r[1] + C_il[a_, 2] * r[2]
    gx, gy, gz = gravitation_nb(ri[0], ri[1], ri[2])
    acc_rx = np.empty(3)
    for a_ in range(3):
        acc_rx[a_] = (C[a_, 0] * dv_last[0] + C[a_, 1] * dv_last[1] + C[a_, 2] * dv_last[2]) / dt \
            + C_li[a_, 0] * gx + C_li[a_, 1] * gy + C_li[a_, 2] * gz
    S = pos.shape[0]
    n = pos.shape[1]
    h = step
    ps = np.empty(3)
    vs = np.empty(3)
    as_ = np.empty(3)
    for j in range(S):
        tau = 0.075
        for it in range(4):
            x = (t - tau - t_first) / h
            i = int(np.floor(x))
            i = max(i, 0)
            i = min(i, n - 2)
            sg = x - i
            s2 = sg * sg
            s3 = s2 * sg
            h00, h10, h01, h11 = 2*s3 - 3*s2 + 1, s3 - 2*s2 + sg, -2*s3 + 3*s2, s3 - s2
            d00, d10, d01, d11 = (6*s2 - 6*sg) / h, 3*s2 - 4*sg + 1, (-6*s2 + 6*sg) / h, 3*s2 - 2*sg
            e00, e10, e01, e11 = (12*sg - 6) / (h*h), (6*sg - 4) / h, (-12*sg + 6) / (h*h), (6*sg - 2) / h
            rho2 = 0.0
            for a_ in range(3):
                p0, p1 = pos[j, i, a_], pos[j, i + 1, a_]
                w0, w1 = vel[j, i, a_], vel[j, i + 1, a_]
                ps[a_] = h00 * p0 + h10 * h * w0 + h01 * p1 + h11 * h * w1
                vs[a_] = d00 * p0 + d10 * w0 + d01 * p1 + d11 * w1
                as_[a_] = e00 * p0 + e10 * w0 + e01 * p1 + e11 * w1
                rho2 += (ps[a_] - r[a_]) ** 2
            if it < 3:
                tau = np.sqrt(rho2) / 299792458.0
        rho = np.sqrt(rho2)
        udv = 0.0
        uvs = 0.0
        uda = 0.0
        dv2 = 0.0
        for a_ in range(3):
            u = (ps[a_] - r[a_]) / rho
            dva = vs[a_] - v[a_]
            udv += u * dva
            uvs += u * vs[a_]
            uda += u * (as_[a_] - acc_rx[a_])
            dv2 += dva * dva
            out3[j, 0, a_] = ps[a_]
            out3[j, 1, a_] = vs[a_]
            out3[j, 2, a_] = as_[a_]
        k0, k1, f0, f1 = clk_t[j, i], clk_t[j, i + 1], drift_t[j, i], drift_t[j, i + 1]
        out_s[j, 0] = rho
        out_s[j, 1] = udv / (1.0 + uvs / 299792458.0)
        out_s[j, 2] = uda + (dv2 - udv * udv) / rho
        out_s[j, 3] = h00 * k0 + h10 * h * f0 + h01 * k1 + h11 * h * f1
        out_s[j, 4] = d00 * k0 + d10 * f0 + d01 * k1 + d11 * f1
        out_s[j, 5] = tgd_t[j, i]
        ok = (x >= 0.0) and (x <= n - 1) and ok_t[j, i] and ok_t[j, i + 1]
        out_s[j, 6] = 1.0 if ok else 0.0


# ----------------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class DeepSim:
    """Truth, IMU output, broadcast ephemeris and signal truth of one run (filter side sees
    only ``imu`` and ``nav``; ``table`` drives the correlators)."""

    scenario: object
    truth: object
    imu: object
    nav: object
    t0: object
    table: SignalTable
    seed: object

    @property
    def obs(self):                      # for pipeline.compute_errors (receiver clock truth)
        return self.table.obs


#: Receiver oscillator assumed for deep coupling. The project's TCXO model (h0 = 2e-19)
#: has a white-frequency noise of 0.95 m/s rms over 10 ms (Allan deviation 3e-9 at 10 ms):
#: no 3-Hz carrier loop follows that (phase jitter ~0.2 cycle rms), and even a 15-Hz loop
#: slips. Deep coupling with narrow loops presupposes a low-phase-noise reference, so the
#: deep studies use this one (sigma_y(1 s) = 1e-11, an ordinary good OCXO) unless told
#: otherwise; ``simulate_deep(..., oscillator=TCXO)`` reproduces the failure.
OCXO_LOW_NOISE = Oscillator("OCXO low phase noise", 2e-22, 2e-22, 4e-23)


def simulate_deep(sc, seed=None, t_end: float | None = None, rate_hz: float = 100.0,
                  oscillator: Oscillator | None = OCXO_LOW_NOISE, g_sensitivity=None) -> DeepSim:
    """Truth + IMU (the pipeline's streams for ``seed``) + signal table over [0, t_end].

    ``oscillator`` replaces the scenario's receiver oscillator (None: keep the scenario's);
    the filter's clock process noise is set to the same Allan parameters in
    :func:`run_deep` (``DeepSim.oscillator``).

    ``g_sensitivity`` (3,) (fractional frequency per g, along the body axes x, y, z; None:
    none): the crystal's acceleration sensitivity, truth only (the filter does not model
    it). The oscillator feels the specific force, so its fractional frequency gains
    ``y_g(t) = Gamma . f_b(t) / g0`` and the receiver clock bias ``x_g(t) = int_0^t y_g dt``
    (trapezoid on the IMU grid, linear to the table epochs): every code and carrier
    pseudorange gains ``c x_g``, every rate ``c y_g``, and the clock truth used for the
    clock errors (``rx_clk_s``, ``rx_clk_drift``) gains the same. Typical values: 1e-9/g
    (TCXO, ordinary OCXO) to 1e-10/g (SC-cut OCXO), 1e-11/g with vibration isolation."""
    from . import pipeline as pl
    from .imu import draw_errors, simulate_imu
    from .time import GpsTime
    g = pl.seed_streams(sc.seed if seed is None else seed)
    truth = pl.make_truth(sc)
    errors = draw_errors(sc.imu, g["imu_errors"])
    imu = simulate_imu(truth.t[1:], truth.dtheta_b, truth.dv_b, truth.dt, sc.imu, errors, g["imu_noise"])
    t0 = GpsTime.from_datetime(sc.gnss.start, "gpst")
    nav = pl.make_nav(sc, t0)
    if oscillator is not None:
        err = dataclasses.replace(sc.gnss.errors, clock=dataclasses.replace(sc.gnss.errors.clock,
                                                                             oscillator=oscillator))
        sc = dataclasses.replace(sc, gnss=dataclasses.replace(sc.gnss, errors=err))
    partial = DeepSim(sc, truth, imu, nav, t0, None, seed)
    table = signal_table(partial, g["gnss"], rate_hz, t_end)
    if g_sensitivity is not None:
        table = _apply_g_sensitivity(table, truth, np.asarray(g_sensitivity, float))
    return dataclasses.replace(partial, table=table)


def _apply_g_sensitivity(table: SignalTable, truth, gamma) -> SignalTable:
    """Receiver-clock acceleration sensitivity added to the signal table (simulate_deep)."""
    from .gnss.observables import ObservationTable
    if gamma.shape != (3,) or not np.isfinite(gamma).all():
        raise ValueError(f"g_sensitivity: expected 3 finite values (1/g per body axis), got {gamma!r}")
    y = truth.f_b @ gamma / G0                                   # (N+1,) s/s
    x = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(truth.t))])
    tg = np.arange(table.n_epochs) / table.rate_hz
    dx = C_LIGHT * np.interp(tg, truth.t, x)[:, None]
    cols = dict(table.obs.columns)
    ts = np.asarray(cols["t_s"], float)
    cols["rx_clk_s"] = np.asarray(cols["rx_clk_s"], float) + np.interp(ts, truth.t, x)
    cols["rx_clk_drift"] = np.asarray(cols["rx_clk_drift"], float) + np.interp(ts, truth.t, y)
    obs = ObservationTable(cols, table.obs.t0, {**table.obs.meta, "g_sensitivity_per_g": gamma.tolist()})
    return dataclasses.replace(table, pr_code=np.ascontiguousarray(table.pr_code + dx),
                               pr_phase=np.ascontiguousarray(table.pr_phase + dx), obs=obs)


# ----------------------------------------------------------------------------- the engine
@dataclass
class DeepResult:
    """Output of :func:`run_deep`. Histories per output epoch t (E,) and channel (E, nch):
    ``sat`` (index into ``sats``, -1 free), ``dphi_cyc`` true carrier-phase error (signal
    minus replica, relative to the end of settling; NaN before), ``lock`` (detector),
    ``used`` (measurement given to the filter), ``cn0_est``, ``pr_err_m`` (measured minus
    true pseudorange), ``prr_err_m_s``; ``lost_events`` count, ``lock_kept`` verdict
    (module doc), the filter result and errors, wall time."""

    config: DeepConfig
    sats: tuple
    t: np.ndarray
    sat: np.ndarray
    dphi_cyc: np.ndarray
    lock: np.ndarray
    used: np.ndarray
    cn0_est: np.ndarray
    pr_err_m: np.ndarray
    prr_err_m_s: np.ndarray
    n_reacq: int
    n_slips: int
    lock_kept: bool
    filter_result: object
    errors: dict
    wall_s: float
    stats: dict = field(default_factory=dict)
    df_hz: np.ndarray | None = None


def _acq_init(sim, cache, rng, pos_sigma=10.0):
    """Filter initial state (truth + alignment errors) with the clock from acquisition-grade
    pseudoranges at t = 0 (pipeline.initial_state)."""
    from . import pipeline as pl
    tb = sim.table
    geo0 = cache.geometry(0.0, sim.truth.r_l[0], sim.truth.v_l[0])
    S = len(tb.sats)
    ok = tb.visible[0] & geo0["valid"]
    pr = tb.pr_code[0] + C_LIGHT * (geo0["clk"] - geo0["tgd"]) + 10.0 * rng.standard_normal(S)
    prr_true = (tb.pr_phase[1] - tb.pr_phase[0]) * tb.rate_hz
    prr = prr_true + C_LIGHT * geo0["drift"] + 0.3 * rng.standard_normal(S)
    ep = GnssEpochs(np.array([1]), geo0["r_s"][None], geo0["v_s"][None], pr[None], prr[None],
                    np.full((1, S), 10.0), np.full((1, S), 0.3), ok[None], tb.sats)
    return pl.initial_state(sim, rng, ep)


def run_deep(sim: DeepSim, cfg: DeepConfig = DeepConfig(), seed=None, filter_cfg=None) -> DeepResult:
    """One closed deep-coupling run over [0, t_end] (module doc). ``seed``: int or
    SeedSequence for the tracking noise and the initial errors."""
    from . import pipeline as pl
    wall0 = time.perf_counter()
    sc = sim.scenario
    tb = sim.table
    fcfg = filter_cfg or sc.filter
    if filter_cfg is None:                 # the filter assumes the receiver's oscillator
        osc = sc.gnss.errors.clock.oscillator
        fcfg = dataclasses.replace(fcfg, clk_h0=osc.h0, clk_hm2=osc.h_m2)
    if fcfg.frame != "l":
        raise ValueError("run_deep: the deep-coupling engine works in the launch frame 'l'")
    ss = np.random.SeedSequence(0 if seed is None else seed) if not isinstance(seed, np.random.SeedSequence) else seed
    g_track, g_init = [np.random.default_rng(s) for s in ss.spawn(2)]
    lc = loop_config(cfg)
    T, W = cfg.T_s, 1.0 / cfg.aid_rate_hz
    if abs(tb.rate_hz - cfg.aid_rate_hz) > 1e-9:
        raise ValueError(f"signal table rate {tb.rate_hz} Hz != aid_rate_hz {cfg.aid_rate_hz}")
    n_out = lc.n_out
    dt = sim.truth.dt
    step_imu = int(round(W / dt))
    if abs(step_imu * dt - W) > 1e-9:
        raise ValueError(f"aiding interval {W} s is not a multiple of the IMU interval {dt} s")
    t_end = (tb.n_epochs - 1) * W if cfg.t_end is None else min(cfg.t_end, (tb.n_epochs - 1) * W)
    E = int(np.floor(t_end / W + 1e-9))            # output epochs 1..E
    E = min(E, (sim.imu.dv_b.shape[0]) // step_imu)
    frame = sim.truth.frame
    cache = InertialSatCache(sim.nav, tb.sats, sim.t0, frame, 0.0, t_end + 1.0)
    init = _acq_init(sim, cache, g_init)
    nch = min(cfg.n_channels, len(tb.sats))
    if cfg.filter == "federated":               # local g closes the loops of channels i = g mod G
        G = min(cfg.fed_groups, nch)
        grp = np.arange(nch) % G
        ses = FederatedSession(frame, sim.imu.dtheta_b, sim.imu.dv_b, dt, init, fcfg, sc.imu,
                               [np.nonzero(grp == g)[0] for g in range(G)],
                               fusion_every=int(round(cfg.fusion_period_s * cfg.aid_rate_hz)), reset=cfg.fed_reset)
        navs = [ses.local_nav(g) for g in range(G)]
    else:
        G = 1
        grp = np.zeros(nch, np.int64)
        ses = FilterSession(frame, sim.imu.dtheta_b, sim.imu.dv_b, dt, init, fcfg, sc.imu)
        navs = [ses.nav_s]
    lam, chip_m = lc.wavelength_m, lc.chip_m
    lw = _lagrange_weights(np.arange(n_out + 1) * T / W)          # (n_out+1, 4)
    s_start = np.arange(n_out) * T
    s_mid = s_start + 0.5 * T
    code_pad = np.vstack([2 * tb.pr_code[0] - tb.pr_code[1], tb.pr_code, 2 * tb.pr_code[-1] - tb.pr_code[-2]])
    phase_pad = np.vstack([2 * tb.pr_phase[0] - tb.pr_phase[1], tb.pr_phase, 2 * tb.pr_phase[-1] - tb.pr_phase[-2]])
    cn0_tab = tb.cn0_dbhz + cfg.cn0_offset_db
    if cfg.js_db is not None:
        cn0_tab = jammed_cn0_dbhz(cn0_tab, cfg.js_db, cfg.jammer_q, lc.chip_rate)
    cn0_tab = np.where(tb.visible, cn0_tab, NO_SIGNAL_DBHZ)
    infl_pr = np.sqrt(max(1.0, cfg.aid_rate_hz / (2.0 * cfg.dll_bn_hz))) if cfg.r_inflation else 1.0
    infl_prr = np.sqrt(max(1.0, cfg.aid_rate_hz / (2.0 * cfg.bn_hz))) if cfg.r_inflation else 1.0
    vector = cfg.mode == "vector"
    if vector:                                  # open loops: no loop-filter time correlation
        infl_pr = infl_prr = 1.0
    f_range_hz = 0.25 / T                       # atan cross/dot FLL: exact for |df| < 1/(4T)
    bad = np.zeros(nch, bool)                   # vector: true error outside the discriminator range
    lock_prev = np.ones(nch, bool)

    # channel allocation at t = 0: visible, highest C/N0
    order = [s for s in np.argsort(-tb.cn0_dbhz[0]) if tb.visible[0, s]]
    ch_sat = np.full(nch, -1, np.int64)
    ch_sat[:min(nch, len(order))] = order[:nch]
    bank = FastBank([lc] * nch, None, g_track)
    use_pullin = (cfg.pullin_bn_hz is not None and cfg.pullin_bn_hz > lc.pll_bn_hz
                  and lc.carrier_loop == "closed")
    if use_pullin:
        row_narrow = bank.P[0].copy()
        row_wide = pack_params([dataclasses.replace(lc, pll_bn_hz=cfg.pullin_bn_hz)])[0][0]
    wide = np.zeros(nch, bool)
    since = np.zeros(nch)                      # time since (re)initialisation, s
    ref_phase = np.full(nch, np.nan)           # phase error at end of settling, cycles
    nreacq_prev = np.zeros(nch)
    rec = cfg.record
    H = E if rec else 1
    h_sat = np.full((H, nch), -1, np.int16)
    h_dphi = np.full((H, nch), np.nan, np.float32)
    h_df = np.full((H, nch), np.nan, np.float32)
    h_lock = np.zeros((H, nch), bool)
    h_used = np.zeros((H, nch), bool)
    h_cn0 = np.full((H, nch), np.nan, np.float32)
    h_pre = np.full((H, nch), np.nan, np.float32)
    h_prre = np.full((H, nch), np.nan, np.float32)
    n_reacq = n_slips = 0
    kept = True
    vis = tb.visible
    settle_ep = int(round(cfg.settle_s / W))
    guard = int(round(0.5 / W))
    j_count0 = int(round(((cfg.initial_wide_s if use_pullin else 0.0) + cfg.settle_s) / W))
    assign_every = max(1, int(round(cfg.assign_period_s / W)))

    assigned_j = np.zeros(nch, np.int64)      # epoch of the channel's (satellite) assignment

    def init_channel(i, s, j):
        g = grp[i]
        row = init_state([lc], np.array([pr_pg[g, s] / chip_m]),
                         0.0 if lc.carrier_aiding else -prr_pg[g, s] / lam,
                         -pr_pg[g, s] / lam, 40.0,
                         fdot_hz_s=0.0 if lc.carrier_aiding else -acc_pg[g, s] / lam, t0_s=j * W)
        bank.reset_channel(i, row[0])
        since[i] = 0.0
        ref_phase[i] = np.nan
        nreacq_prev[i] = 0.0

    dv_b = np.ascontiguousarray(sim.imu.dv_b)
    S_all = len(tb.sats)
    geo_s = np.empty((G, S_all, 7))
    geo_3 = np.empty((G, S_all, 3, 3))
    ep_arrays = [np.empty((n_out, nch)) for _ in range(9)]
    a_f, a_fd, a_cd, a_tau, tau_t, ph_t, fd_t, cn0_t, bit_t = ep_arrays
    edges = np.empty((3, nch))
    bits_c = np.ascontiguousarray(tb.bits)
    for j in range(E):
        tj = j * W
        # 1. prediction from the filter state at t_j (federated: channel i from its local filter)
        k_last = max(ses.k, 1) - 1
        dvl = dv_b[k_last]
        for g in range(G):
            cache.geometry_into(tj, navs[g], dvl, dt, geo_s[g], geo_3[g])
        clk_g = np.array([[nv[10], nv[11]] for nv in navs]) if G > 1 else navs[0][10:12][None]
        dts_g = geo_s[:, :, 3] - geo_s[:, :, 5]                          # (G, S) s
        pr_pg = geo_s[:, :, 0] + clk_g[:, :1] - C_LIGHT * dts_g
        prr_pg = geo_s[:, :, 1] + clk_g[:, 1:] - C_LIGHT * geo_s[:, :, 4]
        acc_pg = geo_s[:, :, 2]
        # channel management
        if j == 0:
            for i in range(nch):
                if ch_sat[i] >= 0:
                    init_channel(i, ch_sat[i], j)
        elif j % assign_every == 0:
            for i in range(nch):
                if ch_sat[i] >= 0 and not vis[j, ch_sat[i]]:
                    ch_sat[i] = -1
            free = [i for i in range(nch) if ch_sat[i] < 0]
            if free:
                cand = [s for s in np.argsort(-tb.cn0_dbhz[j]) if vis[j, s] and s not in ch_sat]
                for i, s in zip(free, cand):
                    ch_sat[i] = s
                    init_channel(i, s, j)
                    assigned_j[i] = j
        cs = np.where(ch_sat >= 0, ch_sat, 0)
        # unaided: assisted re-initialisation after declared loss
        if not lc.carrier_aiding and j > 0:
            for i in np.nonzero(~bank.locked)[0]:
                init_channel(i, cs[i], j)
                n_reacq += int(ch_sat[i] >= 0 and _counted(vis, j, cs[i], settle_ep, guard, max(j_count0, assigned_j[i] + settle_ep + guard)))
        pp, rp, ap = pr_pg[grp, cs], prr_pg[grp, cs], acc_pg[grp, cs]
        if cfg.mode == "vector":
            bank.set_delay_chips(pp / chip_m)
        if use_pullin:                          # bandwidth schedule: wide during pull-in
            want = (since < cfg.pullin_s) | (tj < cfg.initial_wide_s)
            for i in np.nonzero(want != wide)[0]:
                bank.P[i] = row_wide if want[i] else row_narrow
            wide = want
        # 2. aiding and signal truth over the interval (edges t_j + m T; node j is row j+1 of the pads)
        _epoch_inputs(j, tj, cs, ch_sat >= 0, pp, rp, ap, code_pad, phase_pad, lw, s_start, s_mid, lam,
                      chip_m, T, cn0_tab, bits_c, NO_SIGNAL_DBHZ, a_f, a_fd, a_cd, a_tau, tau_t, ph_t, fd_t,
                      cn0_t, bit_t, edges)
        code_last, ph_first, ph_last = edges
        th_start = bank.phase_cyc.copy()
        o = bank.step_arrays(tau_t, ph_t, fd_t, cn0_t, bit_t, a_f, a_fd, a_cd, a_tau)
        # 3. tracked (above)
        since += W
        # reacquisitions by the kernel (aided)
        nre = bank.reinitialisations
        new_re = nre > nreacq_prev
        for i in np.nonzero(new_re)[0]:
            n_reacq += int(ch_sat[i] >= 0 and _counted(vis, j, cs[i], settle_ep, guard, max(j_count0, assigned_j[i] + settle_ep + guard)))
            since[i] = 0.0
            ref_phase[i] = np.nan
        nreacq_prev[:] = nre
        # true errors at t_{j+1}: carrier phase, window-mean frequency, code (end of window)
        dphi = -ph_last / lam - bank.phase_cyc
        df_true = -(ph_last - ph_first) / (lam * W) - (bank.phase_cyc - th_start) / W
        settled = since >= cfg.settle_s
        if vector:                              # open carrier loop: phase is not tracked
            eps_end = code_last / chip_m - bank.delay_chips
            now_bad = settled & ((np.abs(df_true) > f_range_hz) | (np.abs(eps_end) > 0.5))
            lost = settled & lock_prev & ~o.lock        # C/N0 detector declares the signal absent
            for i in np.nonzero((now_bad & ~bad) | lost)[0]:
                if ch_sat[i] >= 0 and _counted(vis, j, cs[i], settle_ep, guard,
                                               max(j_count0, assigned_j[i] + settle_ep + guard)):
                    if now_bad[i] and not bad[i]:
                        n_slips += 1
                    if lost[i] and cfg.detector_losses:
                        n_reacq += 1
            bad = now_bad
            lock_prev = o.lock.copy()
            rel = np.full(nch, np.nan)
        else:
            setref = settled & np.isnan(ref_phase)
            ref_phase[setref] = dphi[setref]
            rel = dphi - ref_phase
            for i in np.nonzero(settled & (np.abs(rel) > 0.25))[0]:
                if ch_sat[i] >= 0 and _counted(vis, j, cs[i], settle_ep, guard, max(j_count0, assigned_j[i] + settle_ep + guard)):
                    n_slips += 1
                ref_phase[i] = dphi[i]              # count each slip once
        # 4. measurements -> filter
        if cfg.mode == "vector":
            pr_meas = o.pr_m + chip_m * o.code_disc_chips
            _, _, prs = bank.sigmas(o.cn0_dbhz)
        else:
            pr_meas = o.pr_m
            prs = o.pr_sigma_m
        prr_meas = o.prr_m_s + ap * W * 0.5
        if vector:                              # vector FLL: NCO rate + measured residual
            prr_meas = prr_meas - lam * o.freq_disc_hz
        used = (ch_sat >= 0) & o.lock & settled & np.isfinite(pr_meas) & np.isfinite(prr_meas)
        g3 = geo_3[grp, cs]                                              # (nch, 3, 3)
        a_s, drift_c = g3[:, 2], geo_s[grp, cs, 4]
        sp = g3[:, 0] + g3[:, 1] * W + 0.5 * a_s * W * W
        sv = g3[:, 1] + a_s * W
        dts1 = dts_g[grp, cs] + drift_c * W
        ep = GnssEpochs(np.array([(j + 1) * step_imu]), sp[None], sv[None],
                        (pr_meas + C_LIGHT * dts1)[None], (prr_meas + C_LIGHT * drift_c)[None],
                        np.maximum(prs * infl_pr, cfg.pr_sigma_floor_m)[None],
                        np.maximum(o.prr_sigma_m_s * infl_prr, cfg.prr_sigma_floor_m_s)[None],
                        used[None])
        ses.advance((j + 1) * step_imu, ep)
        if cfg.stop_on_loss and (n_reacq or n_slips):
            E = j + 1
            break
        if rec:
            h_sat[j] = ch_sat
            h_dphi[j] = np.where(settled & (ch_sat >= 0) & vis[min(j + 1, vis.shape[0] - 1), cs], rel, np.nan)
            h_df[j] = np.where(settled & (ch_sat >= 0), df_true, np.nan)
            h_lock[j] = o.lock
            h_used[j] = used
            h_cn0[j] = o.cn0_dbhz
            h_pre[j] = pr_meas - tb.pr_code[j + 1, cs]
            h_prre[j] = prr_meas - (tb.pr_phase[min(j + 2, tb.n_epochs - 1), cs]
                                    - tb.pr_phase[j, cs]) * tb.rate_hz * 0.5
    if ses.k < ses.N:
        pass                                   # span ends before the IMU record: result up to here
    kept = (n_reacq == 0) and (n_slips == 0)
    res = ses.result()
    errors = pl.compute_errors(sim, res)
    wall = time.perf_counter() - wall0
    t = (np.arange(E) + 1) * W if rec else np.zeros(0)
    if rec:
        h_sat, h_dphi, h_lock, h_used, h_df = h_sat[:E], h_dphi[:E], h_lock[:E], h_used[:E], h_df[:E]
        h_cn0, h_pre, h_prre = h_cn0[:E], h_pre[:E], h_prre[:E]
    stats = {"epochs": E, "channels": nch, "channel_epochs_1ms": E * n_out * nch,
             "wall_s": wall, "filter": cfg.filter, "local_filters": G,
             "fusions": int(getattr(ses, "n_fusions", 0))}
    return DeepResult(cfg, tb.sats, t, h_sat, h_dphi, h_lock, h_used, h_cn0, h_pre, h_prre,
                      n_reacq, n_slips, kept, res, errors, wall, stats, h_df)


def _counted(vis, j, s, settle_ep, guard, j0=0) -> bool:
    """Epoch j counts for the lock verdict if j >= settle + guard (the initial pull-in is
    excluded) and satellite s is visible from j - settle - guard to j + guard (rising and
    setting transients excluded)."""
    lo = j - settle_ep - guard
    if lo < 0 or j < j0:
        return False
    hi = min(vis.shape[0], j + guard + 1)
    return bool(vis[lo:hi, s].all())


# ----------------------------------------------------------------------------- studies
def _seeds(base: int, n: int):
    return np.random.SeedSequence(int(base)).spawn(int(n))


def _fresh(ss: np.random.SeedSequence) -> np.random.SeedSequence:
    """An unspawned copy of ``ss``: ``SeedSequence.spawn`` advances the object, so a
    simulation drawn twice from the same object would differ; a copy gives the same
    simulation every time (paired comparisons between variants)."""
    return np.random.SeedSequence(ss.entropy, spawn_key=ss.spawn_key, pool_size=ss.pool_size)


def _sims(sc, seeds, t_end):
    return [simulate_deep(sc, _fresh(s), t_end=t_end) for s in seeds]


def _kept(sims, cfg) -> bool:
    for k, sim in enumerate(sims):
        r = run_deep(sim, dataclasses.replace(cfg, stop_on_loss=True, record=False), seed=1000 + k)
        if not r.lock_kept:
            return False
    return True


def lowest_bandwidth(sims, mode: str, grid, **kw) -> float:
    """Narrowest PLL noise bandwidth on ``grid`` (ascending, Hz) at which ``mode`` keeps
    lock on every satellite for every simulation (NaN if none does)."""
    for bn in grid:
        if _kept(sims, DeepConfig(mode=mode, pll_bn_hz=float(bn), **kw)):
            return float(bn)
    return float("nan")


def lowest_cn0_offset(sims, mode: str, lo: float = -24.0, hi: float = 0.0, tol: float = 0.5, **kw) -> float:
    """Most negative C/N0 offset (dB, applied to every satellite's link budget) at which
    ``mode`` keeps lock for every simulation (bisection; NaN if it fails at ``hi``)."""
    f = lambda d: _kept(sims, DeepConfig(mode=mode, cn0_offset_db=float(d), **kw))
    if not f(hi):
        return float("nan")
    if f(lo):
        return float(lo)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if f(mid):
            hi = mid
        else:
            lo = mid
    return float(hi)


def min_tracked_cn0(sim, n_channels: int = 12, t_settle: float = 1.0) -> float:
    """Lowest link-budget C/N0 (dB-Hz) of a visible satellite among the strongest
    ``n_channels`` over the span after ``t_settle`` (the satellite that sets the threshold)."""
    tb = sim.table
    j0 = int(round(t_settle * tb.rate_hz))
    c = np.where(tb.visible[j0:], tb.cn0_dbhz[j0:], np.inf)
    c = np.sort(c, axis=1)[:, ::-1]
    c = np.where(np.isfinite(c), c, np.nan)[:, :n_channels]
    return float(np.nanmin(c))


def dynamics_study(sc, n_seeds: int = 3, base_seed: int = 7, t_end: float = 150.0,
                   unaided_bn: float = 15.0, aided_bn: float = 3.0,
                   unaided_grid=(4.0, 5.0, 6.0, 8.0, 10.0, 12.5, 15.0, 18.0, 22.0),
                   aided_grid=(0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0), progress=None) -> dict:
    """Analysis (1): the boost [0, t_end]. Histories of one seed at the nominal bandwidths
    (unaided 3rd-order PLL ``unaided_bn``, aided ``aided_bn``) and, over all seeds, the
    narrowest bandwidth keeping lock in each mode."""
    sims = _sims(sc, _seeds(base_seed, n_seeds), t_end)
    hist = {}
    for mode, bn in (("unaided", unaided_bn), ("aided", aided_bn)):
        r = run_deep(sims[0], DeepConfig(mode=mode, pll_bn_hz=bn), seed=1000)
        hist[mode] = r
        if progress:
            progress()
    out = {"t_end_s": t_end, "n_seeds": n_seeds, "nominal_bn_hz": {"unaided": unaided_bn, "aided": aided_bn},
           "nominal_lock_kept": {m: bool(r.lock_kept) for m, r in hist.items()},
           "nominal_reacq": {m: int(r.n_reacq) for m, r in hist.items()},
           "nominal_slips": {m: int(r.n_slips) for m, r in hist.items()},
           "nominal_max_abs_dphi_cyc": {m: float(np.nanmax(np.abs(r.dphi_cyc))) for m, r in hist.items()},
           "nominal_rms_dphi_deg": {m: float(np.sqrt(np.nanmean(r.dphi_cyc.astype(float) ** 2)) * 360.0)
                                    for m, r in hist.items()}}
    out["lowest_bn_hz"] = {"unaided": lowest_bandwidth(sims, "unaided", unaided_grid),
                           "aided": lowest_bandwidth(sims, "aided", aided_grid)}
    if progress:
        progress()
    return out, hist


def threshold_study(sc, n_seeds: int = 3, base_seed: int = 11, t_end: float = 150.0,
                    modes=MODES, tol: float = 0.5, unaided_bn: float = 20.0, progress=None) -> dict:
    """Analysis (2): lowest C/N0 (offset sweep) at which each mode keeps lock on all
    satellites over [0, t_end] for every seed; aided-over-unaided improvement in dB.

    ``unaided_bn``: PLL bandwidth of the unaided loop, which must keep lock through the
    boost at the nominal C/N0 for the threshold to exist (the CLI passes the narrowest
    bandwidth found by :func:`dynamics_study`); aided and vector use their defaults."""
    sims = _sims(sc, _seeds(base_seed, n_seeds), t_end)
    ref = min(min_tracked_cn0(s) for s in sims)
    off = {}
    for m in modes:
        kw = {"pll_bn_hz": unaided_bn} if m == "unaided" else {}
        off[m] = lowest_cn0_offset(sims, m, tol=tol, **kw)
        if progress:
            progress()
    thr = {m: ref + d for m, d in off.items()}
    out = {"t_end_s": t_end, "n_seeds": n_seeds, "weakest_nominal_cn0_dbhz": ref,
           "pll_bn_hz": {m: (unaided_bn if m == "unaided" else None if m == "vector" else DeepConfig(mode=m).bn_hz)
                         for m in modes},
           "T_s": {m: DeepConfig(mode=m).T_s for m in modes},
           "lowest_offset_db": off, "threshold_cn0_dbhz": thr}
    if "aided" in off and "unaided" in off:
        out["aided_gain_db"] = off["unaided"] - off["aided"]
    if "vector" in off and "unaided" in off:
        out["vector_gain_db"] = off["unaided"] - off["vector"]
    if "vector" in modes:
        # the same sweep with the C/N0 detector's verdict ignored: how far the vector loops'
        # true frequency and code errors stay inside the discriminator ranges
        d = lowest_cn0_offset(sims, "vector", tol=tol, detector_losses=False)
        out["vector_errors_only_offset_db"] = d
        out["vector_errors_only_cn0_dbhz"] = ref + d
        if progress:
            progress()
    return out


def _nees_per_dof(r, dt: float, t_from: float = 100.0) -> dict:
    """Time-averaged NEES per degree of freedom of one run at the stored covariances
    (1 Hz) from ``t_from``: navigation block (position, velocity, attitude; 9 dof) and
    instrument block (the layout's instrument states). 1 = consistent, < 1 conservative."""
    from .analysis.consistency import error_state, nees
    fr = r.filter_result
    L = fr.layout
    m = (fr.P_idx * dt >= t_from) & (fr.P_idx <= fr.out_idx[-1])
    if not m.any():
        return {"nees_nav_per_dof": float("nan"), "nees_instr_per_dof": float("nan")}
    e = error_state(r.errors, fr, fr.P_idx[m])
    P = fr.P_hist[m]
    nav = np.r_[np.arange(L.n)[L.pos], np.arange(L.n)[L.vel], np.arange(L.n)[L.att]]
    ins = np.array([s_ for s_ in L.param_index if s_ >= 0])
    return {"nees_nav_per_dof": float(np.mean(nees(e, P, nav)) / nav.size),
            "nees_instr_per_dof": float(np.mean(nees(e, P, ins)) / ins.size)}


def variant_config(label: str) -> DeepConfig:
    """DeepConfig of a navigation-study variant: a mode (``aided``), optionally with
    ``-federated`` (4 local filters, fusion-reset at 1 Hz: ``aided-federated``)."""
    mode, _, rest = label.partition("-")
    if mode not in MODES or rest not in ("", "federated"):
        raise ValueError(f"variant {label!r}: expected MODE or MODE-federated, MODE one of {', '.join(MODES)}")
    return DeepConfig(mode=mode, filter="federated" if rest else "centralized")


def navigation_study(sc, n_seeds: int = 3, base_seed: int = 23, modes=("aided",), t_end=None,
                     progress=None) -> dict:
    """Analysis (3): the filter with tracking-loop measurements over the flight, per run
    the paper's claim metrics (:func:`deepnav.analysis.claims.claim_metrics`). ``modes``:
    variant labels (:func:`variant_config`); every variant sees the same simulations and
    tracking-noise seeds, so centralized and federated differ only by the filter."""
    from .analysis.claims import CLAIMS, claim_metrics
    out = {"n_seeds": n_seeds, "modes": {}}
    runs = {}
    seeds = _seeds(base_seed, n_seeds)
    cfgs = {m: variant_config(m) for m in modes}
    for m in modes:
        per = []
        for k, s in enumerate(seeds):
            sim = simulate_deep(sc, _fresh(s), t_end=t_end)   # the same simulation for every variant
            r = run_deep(sim, cfgs[m], seed=2000 + k)
            cm = claim_metrics(r.errors, r.filter_result)
            used = r.used
            pe = np.where(used, r.pr_err_m, np.nan)[:-1]
            qe = np.where(used, r.prr_err_m_s, np.nan)[:-1]
            per.append({"claims": {key: [float(v[0]), float(v[1])] for key, v in cm.items()},
                        "reacq": int(r.n_reacq), "slips": int(r.n_slips), "wall_s": float(r.wall_s),
                        "pr_err_rms_m": float(np.sqrt(np.nanmean(pe.astype(float) ** 2))),
                        "prr_err_rms_m_s": float(np.sqrt(np.nanmean(qe.astype(float) ** 2))),
                        "used_fraction": float(used.mean()),
                        "filter": r.stats["filter"], "fusions": r.stats["fusions"],
                        "final_pos_sigma_m": float(np.linalg.norm(r.filter_result.sigma[-1, :3])),
                        **_nees_per_dof(r, sim.truth.dt)})
            runs.setdefault(m, []).append(r)
            if progress:
                progress()
        summ = {}
        for c in CLAIMS:
            vals = np.array([p["claims"][c.key][0] for p in per])
            sig = np.array([p["claims"][c.key][1] for p in per])
            summ[c.key] = {"bound_si": c.bound_si, "p95": float(np.percentile(vals, 95)),
                           "max": float(vals.max()), "mean": float(vals.mean()),
                           "filter_3sigma_max": float(sig.max()), "pass": bool(np.percentile(vals, 95) < c.bound_si)}
        out["modes"][m] = {"runs": per, "summary": summ,
                           "nees_nav_per_dof": float(np.mean([p["nees_nav_per_dof"] for p in per])),
                           "nees_instr_per_dof": float(np.mean([p["nees_instr_per_dof"] for p in per]))}
    return out, runs


def federated_study(sc, n_seeds: int = 3, base_seed: int = 31, periods=(0.01, 0.1, 1.0, 10.0),
                    groups: int = 4, per_channel_period: float | None = 1.0, mode: str = "aided",
                    t_end=None, progress=None) -> dict:
    """Federated against centralized in the closed deep loop: for each fusion period (s),
    ``groups`` local filters (fusion-reset), plus (``per_channel_period``) one local filter
    per channel, and the centralized filter, on the same simulations and tracking-noise
    seeds. Per variant, over the seeds and t >= 100 s:
    rms position / velocity error, the position NEES per degree of freedom
    (``mean(e^T P_pos^-1 e) / 3`` from the master's 3x3 position covariance at 1 Hz,
    1 for a consistent filter), the ratio of the master's position sigma to the
    centralized one, losses of lock, wall time."""
    variants = [("centralized", {})] + [(f"federated {p:g} s", {"filter": "federated", "fusion_period_s": float(p),
                                                                  "fed_groups": int(groups)}) for p in periods]
    if per_channel_period is not None:
        variants.append((f"federated {per_channel_period:g} s, per channel",
                         {"filter": "federated", "fusion_period_s": float(per_channel_period), "fed_groups": 10 ** 6}))
    acc = {name: {"pos2": [], "vel2": [], "nees": [], "sig": [], "losses": 0, "wall": []} for name, _ in variants}
    for k, s_ in enumerate(_seeds(base_seed, n_seeds)):
        sim = simulate_deep(sc, _fresh(s_), t_end=t_end)
        sig_c = None
        for name, kw in variants:
            r = run_deep(sim, DeepConfig(mode=mode, record=False, **kw), seed=3000 + k)
            e, fr = r.errors, r.filter_result
            w = e["t"] >= 100.0
            a = acc[name]
            a["pos2"].append(np.mean(np.sum(e["pos"][w] ** 2, axis=1)))
            a["vel2"].append(np.mean(np.sum(e["vel"][w] ** 2, axis=1)))
            jp = np.searchsorted(fr.out_idx, fr.P_idx)
            okp = (fr.P_idx * sim.truth.dt >= 100.0) & (jp < fr.out_idx.size)
            nees = [float(e["pos"][jj] @ np.linalg.solve(P[:3, :3], e["pos"][jj])) / 3.0
                    for jj, P in zip(jp[okp], fr.P_hist[okp])]
            a["nees"].append(np.mean(nees))
            sp = np.linalg.norm(fr.sigma[w][:, :3], axis=1)
            if name == "centralized":
                sig_c = sp
            a["sig"].append(float(np.mean(sp / sig_c)))
            a["losses"] += int(r.n_reacq + r.n_slips)
            a["wall"].append(r.wall_s)
            if progress:
                progress()
    out = {"n_seeds": n_seeds, "mode": mode, "groups": groups, "variants": {}}
    for name, _ in variants:
        a = acc[name]
        out["variants"][name] = {"pos_rms_m": float(np.sqrt(np.mean(a["pos2"]))),
                                 "vel_rms_m_s": float(np.sqrt(np.mean(a["vel2"]))),
                                 "pos_nees_per_dof": float(np.mean(a["nees"])),
                                 "pos_sigma_ratio": float(np.mean(a["sig"])),
                                 "losses": int(a["losses"]), "wall_s": float(np.mean(a["wall"]))}
    return out


def gsensitivity_study(sc, n_seeds: int = 3, base_seed: int = 41, gammas=(1e-10, 3e-10, 1e-9),
                       axis: int = 0, t_end: float = 150.0,
                       aided_grid=(3.0, 4.0, 6.0, 8.0, 10.0, 15.0), progress=None) -> dict:
    """Oscillator acceleration sensitivity on the boost (truth only; the filter does not
    model it): for each ``gamma`` (1/g, along body ``axis``, the thrust axis x by default)
    whether the aided 3-Hz loop and the vector loop keep lock on every satellite for every
    seed, the narrowest aided bandwidth on ``aided_grid`` that does, and (seed 1) the
    largest true phase error (aided), frequency error (vector) and clock-drift error of
    the filter. Same lock verdict as the other studies. Returns (results, {gamma: (aided,
    vector) DeepResult of seed 1})."""
    seeds = _seeds(base_seed, n_seeds)
    out = {"t_end_s": t_end, "n_seeds": n_seeds, "axis": "xyz"[axis], "gammas_per_g": list(gammas), "cases": {}}
    hist = {}
    for gam in gammas:
        gv = np.zeros(3)
        gv[axis] = gam
        sims = [simulate_deep(sc, _fresh(s_), t_end=t_end, g_sensitivity=gv) for s_ in seeds]
        case = {"aided_kept": _kept(sims, DeepConfig(mode="aided")),
                "vector_kept": _kept(sims, DeepConfig(mode="vector")),
                "aided_lowest_bn_hz": lowest_bandwidth(sims, "aided", aided_grid)}
        ra = run_deep(sims[0], DeepConfig(mode="aided"), seed=1000)
        rv = run_deep(sims[0], DeepConfig(mode="vector"), seed=1000)
        case["aided_max_abs_dphi_cyc"] = float(np.nanmax(np.abs(ra.dphi_cyc)))
        case["vector_max_abs_df_hz"] = float(np.nanmax(np.abs(rv.df_hz)))
        case["aided_max_clock_drift_err_m_s"] = float(np.abs(ra.errors["clock"][:, 1]).max())
        case["vector_max_clock_drift_err_m_s"] = float(np.abs(rv.errors["clock"][:, 1]).max())
        span = sims[0].truth.t <= t_end
        case["clock_drift_swing_m_s"] = float(C_LIGHT * gam * np.ptp(sims[0].truth.f_b[span, axis]) / G0)
        out["cases"][f"{gam:g}"] = case
        hist[f"{gam:g}"] = (ra, rv)
        if progress:
            progress()
    return out, hist
