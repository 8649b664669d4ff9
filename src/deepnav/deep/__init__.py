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
``ultra``: see below. ``unaided``: scalar 3rd-order PLL (typical 15 Hz, T = 1 ms) + carrier-aided DLL, no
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

``vector_pll``: VDLL as ``vector``; carrier NCO = the filter's aiding plus a first-order
phase-only feedback per channel (no frequency integrator: the filter closes the frequency
loop), and the carrier phase reaches the filter as an accumulated-delta-range range rate
over chained ``adr_window_s`` windows (:mod:`deepnav.deep.adr`); phase tracked, so the
truth lock verdict is the phase-tracking one (1/4 cycle, Costas).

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

Bandwidth schedule: all channels run their PLL at the pull-in bandwidth
``pullin_hz`` (``pullin_bn_hz`` = 10 Hz capped at B_n T = ``pullin_bnt_max``: 0.05 for
the aided Costas loops, 5 Hz at T = 10 ms; 0.1 for ultra) for the first
``initial_wide_s`` (3 s) while the filter's clock drift converges (a 0.3 m/s common
aiding error is a 1.6 Hz frequency step for every channel at once, which a 3-Hz Costas
loop does not survive when the filter corrects it). A channel (re)initialised later
starts with ``pullin_s`` (0.5 s) at the pull-in bandwidth unless the navigation-aided
pull-in applies (``aided_pullin``): the filter's predicted-Doppler sigma (federated: of the
solution aiding the channel, the fused P right after a fusion-reset, else the local's P_g)
``sigma_f <= (sqrt(lambda_max P_vv) + sqrt(P_cddt)) / lambda`` is small enough that the
narrow loop's peak phase transient for a 3-sigma Doppler step, ``k_n 2 pi 3 sigma_f / w0``
(k_3 = 0.310, k_2 = 0.456: peak of the loop's frequency-step response), stays below
``aided_pullin_rad`` (15 deg); then it starts at the tracking bandwidth (0.06 Hz after
100 s on the paper trajectory, limit 0.17 Hz for 3 Hz). The lock verdict counts only after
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

Loss of lock (one definition for every mode; ``DeepConfig.verdict`` picks which counts)
----------------------------------------------------------------------------------------
Counted over every epoch at which the satellite is visible and has been for ``settle_s``
(and stays so for 0.5 s), and the channel has been assigned to it for ``settle_s`` +
0.5 s (acquisition transients of a rising satellite excluded; later re-initialisations
are not), after the first ``initial_wide_s + settle_s``:

* from truth (``n_slips``; ``verdict='truth'``): the true code error at the end of a
  window beyond +/- 0.5 chip (the E-L discriminator's range at d = 1), or the carrier
  beyond its discriminator's range: phase-tracking modes (unaided, aided, ultra), the true
  carrier-phase error moves by more than the discriminator's half-range from its
  reference -- 1/4 cycle for the Costas atan (data bits present or estimated), 1/2 cycle
  for the four-quadrant atan2 (ultra with known bits); a cycle slip (1/2 or 1 cycle) is
  such an excursion. The reference is the phase error once the channel has been settled
  ``settle_s`` at its final (narrow) bandwidth, so a pull-in transient is not taken as
  the lock point; after an excursion the reference restarts (each slip counted once).
  Vector (no phase tracked): the true window-mean frequency error beyond +/- 1/(4T), the
  cross/dot FLL's range. With ``verdict='truth'`` the detectors neither re-initialise a
  channel nor count (their flag still gates the measurements);
* from the detectors (``n_reacq``; ``verdict='detector'``): a re-initialisation they
  cause (scalar: the phase-lock indicator below its threshold for 5 blocks of 20 ms, or
  the code-lock detector) or, where they do not re-initialise (vector), a drop of the
  code-lock flag. With ``p_fa`` both detectors are designed for ``p_fa`` false alarms per
  second: the code-lock detector is the power detector of
  :mod:`deepnav.tracking.detectors` over 1-s windows (non-coherent sum of 1000, 100 or
  50 prompts at T = 1, 10, 20 ms), its threshold set for ``p_fa`` per decision on a
  channel without signal (per mode, since it depends on T); the phase-lock indicator
  (smoothed with the mode's time constant ``DeepConfig.pld_time_constant_s``: unaided
  0.5 s, aided and vector PLL 1 s, ultra 2 s) has the threshold
  :func:`deepnav.tracking.detectors.pld_threshold` for ``p_fa * 0.02`` per 20-ms block
  on an out-of-lock carrier (phase uniform, signal present), evaluated each block from
  the power estimate for the normalised indicators. Without ``p_fa``: the loops'
  NWPR/moments estimator with a fixed 20 dB-Hz, and the indicator's fixed 0.5
  (time constant 0.1 s, ultra 1 s);
* ``verdict='both'`` (default): either.

Ultra-tight mode (``ultra``)
----------------------------
Aided 3rd-order PLL (3 Hz) with T = 20 ms coherent integration, one interval per data
bit, at a 50-Hz aiding / filter rate (the signal table subsampled,
:func:`resample_table`), carrier-aided DLL at 0.05 Hz (the carrier removes the
dynamics; at 0.5 Hz the code error, 0.15 chip rms at 16 dB-Hz, leaves the 0.5-chip range), C/N0 and code lock from a non-coherent
accumulation of 50 prompts per second; pull-in bandwidth capped at 0.1/T = 5 Hz (a
discrete 3rd-order loop needs B_n T << 1). Bit synchronisation is assumed from the
filter's time (receiver time minus the predicted transit time gives the transmit time
to microseconds, so the 20-ms edges are known). Data wipe-off: ``wipeoff='known'``
removes the bits before the loop (as from a navigation-message prediction; the channel
then uses the linear pilot discriminator ``Q / A_hat`` of :mod:`deepnav.tracking.channel`,
range +/- 1/2 cycle, no squaring loss and, unlike the four-quadrant atan2
(``known_disc='atan2'``), no low-SNR penalty: 2.8 dB at 16 dB-Hz); ``wipeoff='estimated'`` estimates each bit as the sign of the 20-ms
prompt I, which is the Costas atan(Q/I) (range +/- 1/4 cycle) with its squaring loss
``1 + 1/(2 C/N0 T)`` in the phase variance (1.8 dB at 15 dB-Hz, T = 20 ms).

Non-coherent ultra-tight (study label ``ultra-nc``, :func:`deepnav.deep.studies.variant_kw`):
``DeepConfig(mode='vector', T=0.02, aid_rate_hz=50)``. Below the Costas threshold no
loop of usable bandwidth holds the carrier phase with the bits unknown (3 Hz, 20 ms:
~18-19 dB-Hz by the 15-deg rule), so this variant drops phase lock altogether: the filter
drives the carrier NCO, the cross/dot FLL (atan, range +/- 1/(4T) = 12.5 Hz, insensitive
to a bit-sign change between consecutive 20-ms intervals) and the VDLL discriminators go
to the filter as the vector mode's, over one coherent interval per data bit. No bit
estimate is needed; the price is the vector FLL's rate accuracy (no carrier phase).

Data bits: integration is aligned with the 20-ms bit edges in every mode (bit
synchronisation assumed, not simulated, as above).
"""
from __future__ import annotations

from .config import FILTERS, MODES, NO_SIGNAL_DBHZ, VERDICTS, DeepConfig, loop_config
from .loop import DeepResult, run_deep
from .loop import _counted as _counted  # re-exported for the tests
from .simulation import (
    OCXO_LOW_NOISE,
    DeepSim,
    InertialSatCache,
    SignalTable,
    resample_table,
    signal_table,
    simulate_deep,
)
from .studies import (
    THRESHOLD_VARIANTS,
    dynamics_study,
    federated_study,
    gsensitivity_study,
    lowest_bandwidth,
    lowest_cn0_offset,
    min_tracked_cn0,
    navigation_study,
    threshold_study,
    variant_config,
    variant_kw,
)
from .studies import _fresh as _fresh  # re-exported for the tests (seed helpers)
from .studies import _kept as _kept
from .studies import _seeds as _seeds
from .studies import _sims as _sims

__all__ = [
    "FILTERS",
    "MODES",
    "NO_SIGNAL_DBHZ",
    "THRESHOLD_VARIANTS",
    "VERDICTS",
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
    "variant_kw",
    "resample_table",
]
