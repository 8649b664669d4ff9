"""Real-data INS/GNSS post-processing: recorded IMU log + raw GNSS -> tight (or loose) ECEF filter.

Pipeline (:func:`process`), top to bottom::

    config   = load_process_config(path)                 TOML, human units -> SI (frozen)
    imu      = IMU log (PSINS .mat / .imu, or CSV with an ImuLayout), body axes FRD
    gnss     = dense (E, S) pseudoranges/rates + broadcast ephemeris (RINEX or PSINS .mat)
    spp      = single-point solution (every epoch, all satellites): init + comparison
    align    = each GNSS epoch -> nearest IMU sample (GPS time), measurement shifted to it
    init     = static (tilt from the accelerometers, gyro bias from the mean rate, heading
               from the GNSS course once moving) or moving start (course + SPP velocity)
    forward  = closed-loop ECEF error-state EKF with lever arm, recording (estimation.smoother)
    smooth   = closed-loop RTS smoother (optional)
    report   = SPP agreement, innovation statistics, bias convergence, continuity

Frames and signs: navigation frame ECEF (``e``), Earth-relative velocity; body axes
forward-right-down; NED attitude in the outputs; error states as in
:mod:`deepnav.estimation.layout` (``dr = r_hat - r``, ``C_hat = (I - [phi x]) C``,
instrument residual = true - estimated).

Time alignment. Everything runs on GPS time. IMU sample ``i`` (0-based) of the used
span ends at ``t_imu[i]`` (GPS seconds of week, after the configured ``time_offset``);
the run epoch (processing time 0) is ``t_imu[i0] - T`` (``T = 1 / rate``, the filter's
nominal interval; the actual sample times may jitter, e.g. PSINS's two late samples).
A GNSS epoch tagged ``s`` goes to the sample with the nearest ``t_imu``; engine index
``k = i - i0 + 1`` (the measurement applies at the end of interval k). The residual
offset ``dt = s - t_imu[i]`` (|dt| <= T/2 on a regular log) is removed by moving the
measurement to the IMU time to first order: ``PR(t_imu) = PR(s) - PRR dt``, tag
``s - dt`` (the rate itself is kept; its change over ``dt`` is < 1 mm/s). Epochs with
``|dt| > T`` (outside the IMU span or inside a gap) are dropped and counted. The
receiver clock offset of the tag itself (the tag is receiver time) is not corrected:
PR/PRR are consistent with the tag; a receiver clock error ``delta`` shifts the
geometry by ``range rate * delta`` (< 1 mm for ``delta`` < 1 us, receivers that steer
their clock to GPST; a free-running clock drifting to 1 ms would matter).

Lever arm ``l_b`` (body FRD, m, IMU -> antenna): modelled in the measurement geometry
with the current attitude estimate (``r_a = r + C_eb l_b``, ``v_a = v + C_eb (w_eb_b x
l_b)``, attitude columns in H; see :mod:`deepnav.estimation.smoother`). SPP fixes are
antenna positions; the IMU position is ``r_a - C_eb l_b`` at initialization and in the
comparison.

Initialization (``[init] mode``):

* ``static`` (or ``auto`` when the SPP speed stays below ``static_speed`` for at least
  ``min_static`` s at the start): roll and pitch by accelerometer levelling and the
  gyro bias as the mean rate minus the Earth rate over the static window
  (:func:`deepnav.ins.alignment.coarse_align_log`); with ``heading = "gyrocompass"``
  the coarse gyrocompass heading is used and refined by
  :func:`deepnav.ins.alignment.fine_align`; with ``heading = "gnss"`` (MEMS: a gyro bias
  of 6e-4 rad/s is 8 times the Earth rate, gyrocompassing is impossible) the
  attitude is propagated with the gyros (bias-compensated, NED strapdown) from the
  start to the first ``n_course`` epochs whose SPP horizontal speed exceeds
  ``min_speed``, the heading offset ``course(SPP velocity) - INS heading`` (circular
  mean) is applied back at the start as a rotation about the local down axis, and
  the filter runs from the first sample (so the static part feeds the bias
  estimates through the zero Doppler velocity). Assumes no sideslip and the IMU
  forward axis along the vehicle's (the initial heading sigma covers it).
  Position: mean SPP fix over the static window; velocity 0.
* ``moving``: the filter starts at the first epoch faster than ``min_speed``: position
  and velocity from SPP, heading = course, roll = pitch = 0 (sigma ``att_sigma``).

The clock starts from the median of ``PR_c - |s - r|`` (and the rate analogue) of the
first epoch, as a receiver would; without Doppler the drift comes from the first two
single-point clock biases; the bias is carried back to processing time 0 with that
drift (a free-running receiver clock drifts by hundreds of m/s). A satellite without a
rate keeps its pseudorange (the rate row is disabled by a zero sigma).

Reduced-satellite runs (``[gnss] reduce_to``): the satellites kept are the
``reduce_to`` highest (SPP elevation) at the first epoch at or after ``reduce_from`` s
from the IMU start, fixed from then on; the SPP used for initialization and for the
comparison always uses every satellite.

Package layout (modules follow the data's path; imports only downward):
``config`` -> ``loading`` -> ``geometry`` -> ``init`` -> ``result`` -> ``stats`` -> ``run``
-> ``output`` (``output`` imports :mod:`deepnav.plots.process` lazily; the figures import
``stats`` and ``geometry`` only).
"""
from __future__ import annotations

from .config import FilterSettings, GnssSource, ImuSource, InitConfig, ProcessConfig, load_process_config
from .loading import GnssData, align_epochs, load_gnss, load_imu, nav_from_psins_eph
from .output import write_outputs
from .result import ProcessResult
from .run import process
from .stats import compute_stats, spp_comparison_table, summary_text

__all__ = ["ImuSource", "GnssSource", "InitConfig", "FilterSettings", "ProcessConfig",
           "load_process_config", "GnssData", "load_imu", "load_gnss", "align_epochs",
           "ProcessResult", "process", "compute_stats", "write_outputs", "summary_text",
           "spp_comparison_table", "nav_from_psins_eph"]
