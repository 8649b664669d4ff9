"""The scenario language's rows of the key table (:mod:`deepnav.scenarios.keys`):
:data:`SCENARIO_KEYS`, one :func:`~deepnav.scenarios.keyrow.k` row per key of a scenario file
(``deepnav simulate``, ``estimate``, ``montecarlo``), per section in the order of the docs.

A leaf below :mod:`deepnav.scenarios.keys` (which adds the lookups and the old names):
it imports only the row machinery, :mod:`deepnav.scenarios.keyrow`.
"""
from __future__ import annotations

import math

from .keyrow import GRADE, REQUIRED, SCENARIO, Doc, k, table

__all__ = ["SCENARIO_KEYS"]

_TRUTH = Doc("none (the truth's value)")
_LEG = "trajectory.segments.legs"
_STEP = ("t0", "time s", REQUIRED, "[0, inf)", "start time of the step."), \
    ("duration", "time s", REQUIRED, "(0, inf)", "duration of the smooth angle change."), \
    ("delta", "angle deg", REQUIRED, "(-inf, inf)", "total angle change.")
_ANY = "(-inf, inf)"
_LAT, _LON, _ANGLE = "[-pi/2, pi/2]", "[-2*pi, 2*pi]", "[-2*pi, 2*pi]"

# ============================================================================ scenario files
SCENARIO_KEYS = table(SCENARIO, {
    "": [
        k("extends", "text", None, None, "preset name or scenario file this file overrides (chains allowed, "
          "relative to this file).", type="string (preset name or file path)"),
    ],
    "scenario": [
        k("name", "text", "custom", None, "name of the scenario (output metadata)."),
        k("description", "text", "", None, "one-line description (shown by `deepnav scenarios`)."),
        k("seed", "int", 1, "[0, inf)", "random seed of the simulation (Monte Carlo run i uses seed + i)."),
        k("duration", "time s", 800.0, "(0, inf)", "simulated time; duration x rate must fit memory and about 24 h "
          "of run time."),
    ],
    "trajectory": [
        k("kind", "str", "ballistic", ("ballistic", "segments", "file"), "trajectory generator: ballistic rocket, "
          "legs of segments, or a truth file."),
        k("rate", "frequency Hz", 200.0, "(0, inf)", "IMU (and truth) sample rate."),
        k("ballistic", "table", None, None, "table of the ballistic (sounding rocket) trajectory parameters."),
        k("segments", "table", None, None, "table of a trajectory made of legs (straight, turn, climb, ...)."),
        k("file", "path", None, None, 'truth trajectory file (kind = "file"), relative to the scenario file.'),
        k("format", "str", "columns", ("columns", "groves"), "truth file format: named-header columns, or Groves' "
          "headerless profile."),
    ],
    "trajectory.ballistic": [
        k("lat0", "angle deg", 40.0, _LAT, "geodetic latitude of the launch point."),
        k("lon0", "angle deg", 100.0, _LON, "longitude of the launch point."),
        k("h0", "length m", 1200.0, "[-1e4, 1e8]", "ellipsoidal height of the launch point."),
        k("azimuth", "angle deg", 75.0, _ANGLE, "launch azimuth from north, clockwise."),
        k("stages", "tables", Doc("2 tables"), None, "motor stages, in order ([[trajectory.ballistic.stages]])."),
        k("pitch0", "angle deg", 90.0, _ANGLE, "initial pitch (90 deg: vertical on the rail)."),
        k("yaw0", "angle deg", 0.0, _ANGLE, "initial yaw about the launch azimuth."),
        k("roll0", "angle deg", 0.0, _ANGLE, "initial roll."),
        k("pitch_steps", "tables", Doc("3 tables"), None, "programmed pitch manoeuvres ([[...pitch_steps]])."),
        k("yaw_steps", "tables", Doc("2 tables"), None, "programmed yaw manoeuvres."),
        k("roll_steps", "tables", Doc("2 tables"), None, "programmed roll manoeuvres."),
        k("wobble_amp", "angle deg", 0.05, "[0, pi]", "amplitude of the coning wobble of the body axis."),
        k("wobble_freq", "frequency Hz", 0.5, "[0, 1e6]", "frequency of the coning wobble."),
        k("wobble_t0", "time s", 1.0, "[0, inf)", "start time of the wobble."),
        k("wobble_rise", "time s", 5.0, "[0, inf)", "rise time of the wobble amplitude (> 0 when wobble_amp is not 0)."),
        k("drag_area_per_mass", "area_per_mass m^2/kg", 5e-5, "[0, inf)", "C_D A / m of the drag model."),
        k("rho0", "number kg/m^3", 1.225, "[0, inf)", "sea-level air density of the exponential atmosphere."),
        k("scale_height", "length m", 7200.0, "(0, inf)", "scale height of the exponential atmosphere."),
        k("duration", "time s", Doc("[scenario] duration"), "(0, inf)", "length of the generated trajectory."),
    ],
    "trajectory.ballistic.stages[]": [
        k("burn_time", "time s", REQUIRED, "(0, inf)", "burn duration of the stage."),
        k("accel0", "acceleration m/s^2", REQUIRED, "[0, inf)", "thrust acceleration at ignition."),
        k("mass_ratio", "ratio", REQUIRED, "(0, 1]", "burnout mass / ignition mass of the stage (thrust acceleration "
          "grows with burnt mass)."),
        k("ramp_up", "time s", 0.5, "[0, inf)", "thrust rise time."),
        k("ramp_down", "time s", 0.8, "[0, inf)", "thrust tail-off time."),
        k("coast_after", "time s", 0.0, "[0, inf)", "coast time after burn-out before the next stage."),
        k("throttle_next", "bool", False, None, "throttled ramp: the next stage ignites ramp_down before this "
          "burn-out, so the thrust moves from this level to the next without going through zero (needs "
          "coast_after = 0 and the next ramp_up equal to this ramp_down)."),
    ],
    "trajectory.ballistic.pitch_steps[]": [k(*row) for row in _STEP],
    "trajectory.ballistic.yaw_steps[]": [k(*row) for row in _STEP],
    "trajectory.ballistic.roll_steps[]": [k(*row) for row in _STEP],
    "trajectory.segments": [
        k("lat0", "angle deg", REQUIRED, _LAT, "geodetic latitude of the start."),
        k("lon0", "angle deg", REQUIRED, _LON, "longitude of the start."),
        k("h0", "length m", 0.0, "[-1e4, 1e8]", "ellipsoidal height of the start."),
        k("heading0", "angle deg", 0.0, _ANGLE, "initial heading from north, clockwise."),
        k("speed0", "speed m/s", 0.0, "[0, inf)", "initial ground speed."),
        k("bank", "str", "coordinated", ("coordinated", "none"), '"coordinated": bank into turns (aircraft); '
          '"none": stay level (car, pedestrian).'),
        k("legs", "tables", REQUIRED, None, "the legs, in order ([[trajectory.segments.legs]], each with a type)."),
    ],
    f"{_LEG}[]": [
        k("type", "str", REQUIRED, ("straight", "accelerate", "turn", "climb", "maneuver", "walk"),
          "kind of leg; the keys it takes are listed per type below."),
    ],
    f"{_LEG}[type=straight]": [
        k("duration", "time s", REQUIRED, "(0, inf)", "duration of the leg at constant velocity."),
    ],
    f"{_LEG}[type=accelerate]": [
        k("duration", "time s", REQUIRED, "(0, inf)", "duration of the leg."),
        k("d_speed", "speed m/s", REQUIRED, _ANY, "change of speed over the leg."),
        k("ramp", "time s", None, "(0, inf)", "rise time of the acceleration (default: a smooth profile over the "
          "whole leg)."),
    ],
    f"{_LEG}[type=turn]": [
        k("d_heading", "angle deg", REQUIRED, _ANY, "heading change (positive: to the right)."),
        k("rate", "angular_rate deg/s", None, "(0, inf)", "turn rate (give one of rate, radius, duration)."),
        k("radius", "length m", None, "(0, inf)", "turn radius."),
        k("duration", "time s", None, "(0, inf)", "duration of the turn."),
        k("ramp", "time s", 5.0, "(0, inf)", "roll-in / roll-out time."),
    ],
    f"{_LEG}[type=climb]": [
        k("d_height", "length m", REQUIRED, _ANY, "height change (negative: descent)."),
        k("fpa", "angle deg", 5.0, "(0, pi/2]", "flight-path angle of the climb."),
        k("transition", "time s", 4.0, "(0, inf)", "pull-up / push-over time."),
    ],
    f"{_LEG}[type=maneuver]": [
        k("duration", "time s", REQUIRED, "(0, inf)", "duration of the leg."),
        k("d_speed", "speed m/s", 0.0, _ANY, "speed change."),
        k("d_heading", "angle deg", 0.0, _ANY, "heading change."),
        k("d_fpa", "angle deg", 0.0, _ANY, "flight-path angle change."),
        k("ramp", "time s", None, "(0, inf)", "rise time of the changes."),
        k("osc", "any", None, None, "step oscillation (step_hz, bounce m, surge m/s, sway rad); normally set by a "
          "walk leg.", type="list of 4 numbers or omitted"),
    ],
    f"{_LEG}[type=walk]": [
        k("duration", "time s", REQUIRED, "(0, inf)", "duration of the walk."),
        k("d_speed", "speed m/s", 0.0, _ANY, "speed change over the leg."),
        k("d_heading", "angle deg", 0.0, _ANY, "heading change over the leg."),
        k("step_hz", "frequency Hz", 2.0, "[0.5, 4]", "step frequency."),
        k("bounce", "length m", 0.02, "[0, inf)", "vertical bounce amplitude per step."),
        k("surge", "speed m/s", 0.1, "[0, inf)", "forward speed oscillation amplitude per step."),
        k("sway", "angle deg", 2.0, "[0, pi]", "roll sway amplitude per step."),
        k("ramp", "time s", None, "(0, inf)", "rise time of the speed / heading change."),
    ],
    # [imu]: every default is the chosen grade's (deepnav.imu.grades.IMU_GRADES); 3-sigma
    "imu": [
        k("grade", "str", "paper", ("paper", "tactical", "mems", "consumer"), "preset IMU error model the keys "
          "below override."),
        k("accel_bias", "acceleration m/s^2", GRADE, "[0, 1e6]", "3-sigma of the drawn constant accelerometer bias.",
          shape="axes"),
        k("accel_sf", "ratio", GRADE, "[0, 1e6]", "3-sigma of the accelerometer scale factors.",
          shape="axes"),
        k("accel_misalign", "angle arcsec", GRADE, "[0, 1e6]", "3-sigma of the accelerometer misalignments.",
          shape="axes"),
        k("accel_k2", "inverse_acceleration 1/(m/s^2)", GRADE, "[0, 1e6]", "3-sigma of the accelerometer quadratic "
          "(g^2) coefficients.", shape="axes"),
        k("gyro_drift", "angular_rate deg/h", GRADE, "[0, 1e6]", "3-sigma of the drawn constant gyro drift (bias).",
          shape="axes"),
        k("gyro_sf", "ratio", GRADE, "[0, 1e6]", "3-sigma of the gyro scale factors.",
          shape="axes"),
        k("gyro_misalign", "angle arcsec", GRADE, "[0, 1e6]", "3-sigma of the gyro misalignments.", shape="axes"),
        k("arw", "angle_random_walk deg/sqrt(h)", GRADE, "[0, 1e6]", "angle random walk (gyro white noise)."),
        k("vrw", "velocity_random_walk m/s/sqrt(h)", GRADE, "[0, 1e6]", "velocity random walk (accelerometer white "
          "noise)."),
        k("gyro_bi_sigma", "angular_rate deg/h", GRADE, "[0, 1e6]", "gyro bias instability (Gauss-Markov sigma)."),
        k("gyro_bi_tau", "time s", GRADE, "(0, 1e12]", "correlation time of the gyro bias instability."),
        k("accel_bi_sigma", "acceleration m/s^2", GRADE, "[0, 1e6]", "accelerometer bias instability (Gauss-Markov "
          "sigma)."),
        k("accel_bi_tau", "time s", GRADE, "(0, 1e12]", "correlation time of the accelerometer bias instability."),
        k("gyro_quantum", "angle rad", GRADE, "[0, 1e6]", "gyro output quantization (angle increment LSB; 0: none)."),
        k("accel_quantum", "speed m/s", GRADE, "[0, 1e6]", "accelerometer output quantization (velocity increment "
          "LSB; 0: none)."),
        k("fixed_accel_bias", "acceleration m/s^2", None, _ANY, "fixed accelerometer bias (x, y, z) replacing the "
          "draw (Groves' b_a).", shape=3),
        k("fixed_accel_matrix", "ratio", None, _ANY, "fixed accelerometer scale factors + misalignments S + M "
          "replacing the draw (Groves' M_a).", shape="3x3"),
        k("fixed_gyro_bias", "angular_rate deg/h", None, _ANY, "fixed gyro bias (x, y, z) replacing the draw "
          "(Groves' b_g).", shape=3),
        k("fixed_gyro_matrix", "ratio", None, _ANY, "fixed gyro scale factors + misalignments S + M replacing the "
          "draw (Groves' M_g).", shape="3x3"),
        k("gyro_g_sens", "g_sensitivity deg/h/g", None, _ANY, "gyro g-sensitivity G_g (truth only); elements: "
          "numbers in deg/h/g or \"<x> deg/h/g\" | \"<x> rad/s/g\" | \"<x> rad/s/(m/s^2)\".", shape="3x3"),
    ],
    "gnss": [
        k("start", "datetime", Doc("2010-07-01T02:00:00"), None, "GPS time of t = 0 (ISO 8601, GPST), selects the "
          "constellation geometry."),
        k("rate", "frequency Hz", 100.0, "(0, trajectory.rate]", "GNSS measurement rate (at most the IMU rate)."),
        k("source", "text", "embedded", None, 'ephemerides: "embedded" (built-in almanac), "groves" (Groves\' '
          '30-satellite demo constellation) or a RINEX navigation file.',
          type='string ("embedded", "groves" or a RINEX nav path)'),
        k("systems", "text", "G", None, "constellations to simulate (letters of GREC; GEC with the embedded "
          "nominal constellations)."),
        k("clock", "str", "tcxo", ("tcxo", "ocxo", "rubidium", "ideal", "off"), "receiver oscillator model (Allan "
          'parameters), "ideal" (deterministic: clock_bias0, clock_drift0) or "off" (no receiver clock error).'),
        k("el_mask", "angle deg", 5.0, "[-pi/2, pi/2]", "elevation mask."),
        k("atmosphere_margin_m", "length m", 80e3, "[0, 1e8]", "line-of-sight grazing height below which a "
          "satellite is hidden by the Earth's atmosphere."),
        k("boresight_b", "any", None, None, "antenna boresight in body axes (3,); none: an omnidirectional antenna.",
          type="list of 3 numbers or omitted"),
        k("fov_half_angle", "angle deg", 90.0, "(0, pi]", "antenna field-of-view half angle about the boresight."),
        k("clock_bias0", "length m", None, _ANY, "initial receiver clock offset (none: the clock model's draw)."),
        k("clock_drift0", "speed m/s", None, _ANY, "initial receiver clock drift (none: the clock model's draw)."),
        k("sat_bias_sis", "length m", 0.0, "[0, 1e5]", "1-sigma per-satellite constant signal-in-space bias."),
        k("sat_bias_iono_zenith", "length m", 0.0, "[0, 1e5]", "1-sigma per-satellite constant zenith ionosphere "
          "bias (x Groves' obliquity 1/sqrt(1 - 0.899 cos^2 el))."),
        k("sat_bias_tropo_zenith", "length m", 0.0, "[0, 1e5]", "1-sigma per-satellite constant zenith troposphere "
          "bias (x 1/sqrt(1 - 0.998 cos^2 el))."),
        k("white_noise", "bool", True, None, "add white measurement noise (false: error-free measurements)."),
        k("pr_sigma", "length m", 10.0 / 3.0, "[1e-3, 1e5]", "1-sigma white noise of the pseudoranges.",
          field="pr_sigma_m"),
        k("prr_sigma", "speed m/s", 0.1, "[1e-5, 1e3]", "1-sigma white noise of the pseudorange rates.",
          field="prr_sigma_m_s"),
        k("orbit_clock", "str", "none", ("none", "precise", "synthetic"), "satellite orbit/clock error of the "
          "truth: none, precise or synthetic."),
        k("orbit_sigma_rac_m", "length m", (0.3, 1.0, 0.6), "[0, 1e5]", "1-sigma synthetic orbit error, radial / "
          "along-track / cross-track.", shape=3),
        k("sat_clock_sigma_m", "length m", 0.5, "[0, 1e5]", "1-sigma synthetic satellite clock error."),
        k("iono", "bool", True, None, "add the ionospheric delay (Klobuchar)."),
        k("klobuchar", "any", None, None, "(alpha (4,), beta (4,)) Klobuchar coefficients; none: those of the "
          "navigation header.", type="list of 2 lists of 4 or omitted"),
        k("tropo", "bool", True, None, "add the tropospheric delay."),
        k("tropo_mapping", "str", "niell", ("niell", "sine"), "tropospheric mapping function: niell or sine."),
        k("atmosphere_rates", "bool", True, None, "include the atmospheric delay rates in the pseudorange rates."),
        k("multipath", "bool", False, None, "add elevation-dependent Gauss-Markov multipath."),
        k("multipath_sigma0_m", "length m", 2.0, "[0, 1e5]", "multipath sigma at the horizon."),
        k("multipath_sigma90_m", "length m", 0.2, "[0, 1e5]", "multipath sigma at the zenith."),
        k("multipath_el_scale", "float rad", math.radians(15.0), "(0, pi]", "elevation scale of the multipath "
          "sigma decay."),
        k("multipath_tau_s", "time s", 10.0, "(0, 1e9]", "correlation time of the multipath."),
        k("carrier_phase", "bool", False, None, "add the L1 carrier phase (adr_m, adr_sigma_m, lli, slip_cycles in "
          "gnss.parquet; deepnav simulate also writes gnss.rnx, RINEX 3.05); off: the outputs are those without it, "
          "bit for bit."),
        k("pll_bandwidth_hz", "frequency Hz", 10.0, "(0, 100]", "PLL loop noise bandwidth B_L of the phase noise "
          "sigma = lambda/(2 pi) sqrt(B_L/(C/N0) (1 + 1/(2 T C/N0)))."),
        k("pll_integration_s", "time s", 0.02, "(0, 1]", "PLL coherent integration time T of the phase noise sigma."),
        k("slip_prob", "float 1", 0.0, "[0, 1]", "probability of a cycle slip per satellite and epoch (0: none)."),
        k("slip_half_fraction", "float 1", 0.5, "[0, 1]", "fraction of the slips that are half a cycle (the others "
          "one cycle; sign +-)."),
        k("slip_flag_fraction", "float 1", 0.0, "[0, 1]", "fraction of the slips the receiver flags as loss of lock "
          "(LLI bit 0; 0: silent slips)."),
        k("half_cycle_epochs", "int", 0, "[0, 1e9]", "epochs the half-cycle-unresolved flag (LLI bit 1) stays set "
          "from a half-cycle slip (0: never set)."),
    ],
    "filter": [
        k("coupling", "str", "tight", ("tight", "loose", "none"), "coupling of the filter: tight (pseudoranges), "
          "loose (positions) or none (INS only)."),
        k("layout", "str", "paper38", ("paper38", "bias17", "sf23", "sf29", "nav9"), "preset state layout (blocks of "
          "the error state)."),
        k("blocks", "strlist", None, None, "explicit list of state blocks, instead of layout.",
          type="list of block names (instead of layout)"),
        k("frame", "str", "l", ("l", "e"), "navigation frame of the filter: l (launch inertial) or e (ECEF)."),
        k("closed_loop", "bool", True, None, "feed the estimated errors back into the INS after each update."),
        k("use_pr", "bool", True, None, "use the pseudoranges."),
        k("use_prr", "bool", True, None, "use the pseudorange rates."),
        k("gate", "float 1", 25.0, "[0, 1e12]", "innovation gate (normalized innovation squared; 0: no gate)."),
        k("huber_k", "float 1", 0.0, "[0, 100]", "robust Huber weighting of the GNSS rows the gate keeps: a row "
          "whose normalized residual |z| exceeds huber_k enters with R x |z| / huber_k (0: off)."),
        k("use_tdcp", "bool", False, None, "time-differenced carrier-phase rows (needs [gnss] carrier_phase; adds "
          "the state block clone, the previous phase epoch's antenna position and clock)."),
        k("tdcp_pairs", "str", "all", ("all", "disjoint"), "TDCP epoch pairs (block clone, carrier phase): all "
          "consecutive pairs (correlated differences, not modelled: conservative) or disjoint pairs (independent, "
          "half the rows)."),
        k("tdcp_rate_sigma", "speed m/s", 0.002, "[0, 1]", "unmodelled rate of change of a TDCP difference "
          "(ionosphere, troposphere-model and broadcast errors of the change): adds (tdcp_rate_sigma dt)^2."),
        k("cov_rate", "frequency Hz", 100.0, "(0, 1e5]", "rate of the covariance propagation.",
          field="cov_rate_hz"),
        k("output_rate_hz", "frequency Hz", None, "(0, trajectory.rate]", "rate of the recorded output rows "
          "(solution, errors, instrument estimates, 1-sigma; default: cov_rate); rows between covariance "
          "epochs carry the last propagated 1-sigma."),
        k("pos_sigma", "length m", 10.0, "[1e-4, 1e8]", "1-sigma prior of the position error."),
        k("vel_sigma", "speed m/s", 0.1, "[1e-6, 1e5]", "1-sigma prior of the velocity error."),
        k("att_sigma", "angle arcmin", (1.5, 40.0 / 3.0, 1.5), "[1e-9, pi]", "1-sigma prior of the attitude errors "
          "(roll, pitch, yaw).", shape=3),
        k("clk_sigma", "length m, speed m/s", (30.0, 1.0), "[1e-6, 1e9]", "1-sigma prior of the receiver clock bias "
          "and drift."),
        k("instrument_rw", "float 1", 0.0, "[0, 1e6]", "random walk added to the instrument-error states "
          "(process-noise factor: q = (rw sigma)^2 / 1 h)."),
        k("clk_h0", "float s", 2e-19, "(0, 1e-12]", "Allan h0 (white frequency noise) of the filter's clock model."),
        k("clk_hm2", "float 1/s", 2e-20, "[0, 1e-12]", "Allan h-2 (random-walk frequency noise) of the filter's "
          "clock model."),
        k("isb_sigma", "float m", 100.0, "[1e-6, 1e9]", "1-sigma prior of the inter-system biases."),
        k("isb_rw", "float m^2/s", 0.0, "[0, 1e9]", "random walk (PSD) of the inter-system biases."),
        k("gyro_g_sens_sigma", "g_sensitivity deg/h/g", 100.0, "(0, 1]", "1-sigma prior of each entry of the "
          "g-dependent gyro bias G_g (block gyro_g_sens)."),
        k("gyro_g_sens_rw", "float (rad/s/(m/s^2))^2/s", 0.0, "[0, 1]", "random-walk PSD of the G_g states (block "
          "gyro_g_sens; 0: random constants)."),
        k("zupt_sigma", "float m/s", 0.02, "[1e-9, 1e3]", "sigma of a zero-velocity update."),
        k("zaru_sigma", "float rad/s", 1e-5, "[1e-12, 1]", "sigma of a zero-angular-rate update."),
        k("nhc_sigma", "float m/s", 0.1, "[1e-9, 1e3]", "sigma of the non-holonomic constraint."),
        k("tuning", "table", None, None, "table of the filter's own noise model, separate from the truth's "
          "([filter.tuning])."),
        k("initial_errors", "table", None, None, "table of fixed initial navigation errors "
          "([filter.initial_errors])."),
    ],
    "filter.tuning": [          # checked where it is read (config._tuning): > 0 or >= 0, finite
        k("pr_sigma", "length m", _TRUTH, "(0, inf)", "pseudorange 1-sigma the filter assumes."),
        k("prr_sigma", "speed m/s", _TRUTH, "(0, inf)", "pseudorange-rate 1-sigma the filter assumes."),
        k("accel_noise_psd", "number m^2/s^3", _TRUTH, "[0, inf)", "velocity process noise PSD (VRW^2)."),
        k("gyro_noise_psd", "number rad^2/s", _TRUTH, "[0, inf)", "attitude process noise PSD (ARW^2)."),
        k("accel_bias_sigma", "acceleration m/s^2", _TRUTH, "[0, inf)", "initial 1-sigma of the accelerometer bias "
          "states."),
        k("gyro_bias_sigma", "angular_rate deg/h", _TRUTH, "[0, inf)", "initial 1-sigma of the gyro bias states."),
        k("accel_bias_psd", "number m^2/s^5", _TRUTH, "[0, inf)", "random-walk PSD of the accelerometer bias states."),
        k("gyro_bias_psd", "number rad^2/s^3", _TRUTH, "[0, inf)", "random-walk PSD of the gyro bias states."),
        k("clock_phase_psd", "number m^2/s", _TRUTH, "[0, inf)", "receiver clock offset process noise PSD."),
        k("clock_freq_psd", "number m^2/s^3", _TRUTH, "[0, inf)", "receiver clock drift process noise PSD."),
    ],
    "filter.initial_errors": [
        k("att_ned", "angle deg", None, "[-pi, pi]", "fixed initial attitude error (NED roll, pitch, yaw), replacing "
          "the random draw.", shape=3),
        k("pos_ned", "length m", None, _ANY, 'fixed initial position error (north, east, down); "spp": the '
          "receiver's first single-point fix.", shape=3),
        k("vel_ned", "speed m/s", None, _ANY, 'fixed initial velocity error (north, east, down); "spp": from the '
          "receiver's first fix.", shape=3),
    ],
    "events.outage[]": [
        k("start", "time s", REQUIRED, "[0, inf)", "start of a window with all satellites lost."),
        k("duration", "time s", REQUIRED, "(0, inf)", "length of the window."),
    ],
    "events.few_satellites[]": [
        k("start", "time s", REQUIRED, "[0, inf)", "start of a window with only `count` satellites kept."),
        k("duration", "time s", REQUIRED, "(0, inf)", "length of the window."),
        k("count", "int", REQUIRED, "[1, inf)", "satellites kept (the highest)."),
    ],
    "montecarlo": [
        k("runs", "int", 20, "[1, inf)", "number of Monte Carlo runs."),
        k("workers", "int", 2, "[1, inf)", "processes running at once (memory is checked before starting)."),
    ],
})
