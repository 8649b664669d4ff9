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

from .config import FILTERS, MODES, NO_SIGNAL_DBHZ, DeepConfig, loop_config
from .loop import DeepResult, _counted, run_deep
from .simulation import OCXO_LOW_NOISE, DeepSim, InertialSatCache, SignalTable, signal_table, simulate_deep
from .studies import (
    _fresh,
    _kept,
    _seeds,
    _sims,
    dynamics_study,
    federated_study,
    gsensitivity_study,
    lowest_bandwidth,
    lowest_cn0_offset,
    min_tracked_cn0,
    navigation_study,
    threshold_study,
    variant_config,
)

__all__ = [
    "FILTERS",
    "MODES",
    "NO_SIGNAL_DBHZ",
    "OCXO_LOW_NOISE",
    "DeepConfig",
    "DeepResult",
    "DeepSim",
    "InertialSatCache",
    "SignalTable",
    "dynamics_study",
    "federated_study",
    "gsensitivity_study",
    "loop_config",
    "lowest_bandwidth",
    "lowest_cn0_offset",
    "min_tracked_cn0",
    "navigation_study",
    "run_deep",
    "signal_table",
    "simulate_deep",
    "threshold_study",
    "variant_config",
]
