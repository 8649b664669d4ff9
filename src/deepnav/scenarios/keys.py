"""The key table: every key of both configuration languages, one row each.

Scenario files (``deepnav simulate``, ``estimate``, ``montecarlo``) and processing configs
(``deepnav process``) draw everything they know about a key from this table: the loader
(:mod:`deepnav.scenarios.loader`: old names, mixed-unit lists), the builders
(:func:`deepnav.scenarios.config.load_scenario`, :func:`deepnav.process.config.load_process_config`:
allowed keys, kinds, units, choices, defaults of the keys they handle by hand), the range
checks (:mod:`deepnav.scenarios.ranges`, :mod:`deepnav.process.ranges`) and the docs
(``docs/config.md`` and ``deepnav scenarios --keys``, :mod:`deepnav.scenarios.schema`).

**Adding a key is one row** here, ``k(name, kind, default, range or choices, meaning)``, in
its language's table under its section (:mod:`deepnav.scenarios.keyrow` says what a kind
and a range may be), plus the field of the model it sets when the key is new to the
model (``deepnav.process.config.GnssSource``, ``deepnav.gnss.observables.GnssErrorConfig``,
...). E.g. a processing key ``[gnss] use_tdcp`` is the field ``use_tdcp: bool = False`` of
``GnssSource`` and the row ``k("use_tdcp", "bool", False, None, "use time-differenced
carrier phase.")`` in the ``"gnss"`` list of ``PROCESS_KEYS``; a simulated carrier-phase
sigma of a scenario's ``[gnss]`` is a field of ``GnssErrorConfig`` and a row such as
``k("cp_sigma_m", "length m", 0.003, "[1e-5, 1]", "...")`` in the ``"gnss"`` list of
``SCENARIO_KEYS``. Then regenerate the page
(``python -m deepnav.scenarios.schema --write docs/config.md``). ``tests/scenarios/test_schema.py``
fails on a key the loaders accept without a row, a row they refuse, a numeric key without
unit or range, a key without meaning, a default that is not the model's, a range not
enforced, and a page not regenerated.

Defaults are written in the key's unit (or as ``"<number> <unit>"``), ranges in SI. A
renamed key keeps its old name in :data:`MIGRATION` (old name -> key, per language and
section): the loader renames it before anything else, and refuses a file giving both.
"""
from __future__ import annotations

import math
from functools import lru_cache

from .keyrow import GRADE, PROCESS, REQUIRED, SCENARIO, Doc, Key, k, table

__all__ = ["KEYS", "SCENARIO_KEYS", "PROCESS_KEYS", "MIGRATION", "SCENARIO", "PROCESS", "Key", "keys", "key",
           "section_keys", "default", "ranges", "dynamic_hi", "normalize"]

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
        k("systems", "text", "G", None, "constellations to simulate (letters of GREC)."),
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
        k("pr_sigma_m", "length m", 10.0 / 3.0, "[1e-3, 1e5]", "1-sigma white noise of the pseudoranges."),
        k("prr_sigma_m_s", "speed m/s", 0.1, "[1e-5, 1e3]", "1-sigma white noise of the pseudorange rates."),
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
        k("mode", "str", "tight", ("tight", "loose", "none"), "coupling of the filter: tight (pseudoranges), loose "
          "(positions) or none (INS only)."),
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
        k("cov_rate_hz", "frequency Hz", 100.0, "(0, 1e5]", "rate of the covariance propagation."),
        k("output_rate_hz", "frequency Hz", None, "(0, trajectory.rate]", "rate of the recorded output rows "
          "(solution, errors, instrument estimates, 1-sigma; default: cov_rate_hz); rows between covariance "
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

# ============================================================================ processing configs
_LAYOUT_COL = "column name or index"
PROCESS_KEYS = table(PROCESS, {
    "": [
        k("extends", "path", None, None, "processing config this file overrides (chains allowed, relative to this "
          "file; its relative paths stay relative to it).", type="path (another processing config)"),
    ],
    "run": [
        k("name", "text", Doc("<config file stem>"), None, "run name (outputs, summary)."),
        k("plots", "bool", True, None, "write the figures."),
        k("reference", "path", "", None, "RTKLIB .pos reference trajectory (optional; needed for the outage "
          "evaluation)."),
        k("platform", "str", "", ("pedestrian", "vehicle", "aircraft", "static"), "sets heading strategy, minimum "
          "speeds and constraints for every key not set (process.presets); empty: inferred from the GNSS speed "
          "profile and said on the summary line."),
        k("reference_height", "str", "ellipsoidal", ("ellipsoidal", "msl"), "heights of the reference file: "
          "ellipsoidal, or msl (sea level: the geoid height is added, given by reference_undulation or estimated "
          "from the broadcast fixes; process.reference_frame)."),
        k("reference_undulation", "length m", None, "[-200, 200]", "geoid height N of the reference's site "
          "(h = H + N); empty: estimated from the data (median height of the broadcast fixes above the reference)."),
        k("reference_offset", "str", "none", ("none", "estimate"), "none, or estimate: a constant datum offset "
          "between the reference and the broadcast GNSS (SPP) solution, estimated, reported and removed (both "
          "figures shown)."),
        k("output", "text", "imu", None, "epochs of solution.pos / smoothed.pos: imu (the IMU sample time of each "
          "GNSS epoch), gnss (the GNSS epochs' own time tags), or '<rate> Hz' with 0 < rate <= 1000 (a regular "
          "grid, interpolated); the Parquet tables keep the filter's rows with their gps_sow."),
    ],
    "imu": [
        k("format", "str", REQUIRED, ("psins_mat", "psins_imu", "csv"), "IMU log format."),
        k("path", "path", REQUIRED, None, "IMU log file (relative to the config file)."),
        k("grade", "str", "", ("consumer", "industrial", "tactical", "navigation"), "the documented 1-sigma error "
          "model (process.presets) for every error-model key not set; empty: inferred from the gyro noise floor "
          "of the log."),
        k("on_bad", "str", "bridge", ("error", "bridge"), "bad samples (gaps, NaN, saturation): stop with an error, "
          "or bridge them."),
        k("time_offset", "time s", 0.0, "[-1e9, 1e9]", "added to the IMU stamps to get GPS seconds of week "
          '(t_gnss = t_imu + time_offset); "auto": estimated from the data (IMU yaw rate and specific force against '
          "the differenced GNSS fixes, docs/processing.md) and applied; the summary reports the estimate beside the "
          "configured value either way."),
        k("week", "int", 0, "[0, 1e5]", "GPS week of the stamps (0: take the GNSS week)."),
        k("tag", "path", "", None, 'RTKLIB .tag file of a CSV with time_scale = "tag" (default: path + ".tag").'),
        k("mount_rpy", "angle deg", (0.0, 0.0, 0.0), "[-2*pi, 2*pi]", "roll, pitch, yaw of the IMU axes relative to "
          "the body axes (FRD), z-y-x.", shape=3),
        k("mount_inverse", "bool", False, None, "mount_rpy describes the body axes relative to the IMU axes "
          "instead."),
        k("unit_check", "bool", True, None, "check the declared IMU units against physics before processing "
          "(median specific force 0.5-2 g; gyros below 5.7 deg/s in the quietest 1-s windows); false skips it (a "
          "turntable or a spinning rig)."),
        k("gyro_bias", "angular_rate rad/s", 6e-4, "[0, 1]", "1-sigma gyro bias of the filter's error model."),
        k("accel_bias", "acceleration m/s^2", 0.03, "[0, 100]", "1-sigma accelerometer bias."),
        k("gyro_sf", "ratio", 1e-3, "[0, 1]", "1-sigma gyro scale factor."),
        k("accel_sf", "ratio", 1e-3, "[0, 1]", "1-sigma accelerometer scale factor."),
        k("gyro_mis", "angle rad", 1e-3, "[0, 1]", "1-sigma gyro misalignment."),
        k("accel_mis", "angle rad", 1e-3, "[0, 1]", "1-sigma accelerometer misalignment."),
        k("accel_k2", "inverse_acceleration 1/(m/s^2)", 1e-5, "[0, 1]", "1-sigma accelerometer quadratic "
          "coefficient."),
        k("arw", "angle_random_walk deg/sqrt(h)", 0.3, "[0, 1]", "angle random walk."),
        k("vrw", "velocity_random_walk m/s/sqrt(h)", 0.1, "[0, 10]", "velocity random walk."),
        k("gyro_bi", "angular_rate deg/h", 10.0, "[0, 1]", "gyro bias instability (Gauss-Markov sigma)."),
        k("accel_bi", "acceleration mg", 0.1, "[0, 100]", "accelerometer bias instability (Gauss-Markov sigma)."),
        k("bi_tau", "time s", 300.0, "(0, 1e9]", "correlation time of both bias instabilities."),
    ],
    "imu.layout": [             # deepnav.io.imu_readers.ImuLayout checks the units and scales itself
        k("kind", "text", "rate", None, "the columns are rates or increments (rate, increment)."),
        k("gyro_unit", "text", "rad/s", None, "unit of the gyro columns."),
        k("accel_unit", "text", "m/s^2", None, "unit of the accelerometer columns."),
        k("time", "col", "time", None, "time column."),
        k("gx", "col", "gx", None, "gyro x column."),
        k("gy", "col", "gy", None, "gyro y column."),
        k("gz", "col", "gz", None, "gyro z column."),
        k("ax", "col", "ax", None, "accelerometer x column."),
        k("ay", "col", "ay", None, "accelerometer y column."),
        k("az", "col", "az", None, "accelerometer z column."),
        k("delimiter", "text", ",", None, "column delimiter."),
        k("header_rows", "int", 1, "[0, 1e6]", "header lines skipped."),
        k("comment", "text", "#", None, "comment prefix of skipped lines."),
        k("time_unit", "text", "s", None, "unit of the time column (s, ms, us, ns)."),
        k("time_scale", "text", "rel", None, "time scale of the stamps (rel, gps_sow, gps_week_sow, gpst_unix, "
          "utc_unix, tag)."),
        k("axes", "strlist", ("x", "y", "z"), None, "sensor axis (optional sign) that becomes body axis x, y, z "
          "(right-handed only)."),
        k("gyro_saturation", "float (column unit)", None, "(0, inf)", "gyro saturation level in the column unit "
          "(samples at it are bad)."),
        k("accel_saturation", "float (column unit)", None, "(0, inf)", "accelerometer saturation level in the "
          "column unit."),
        k("rate_hz", "frequency Hz", None, "(0, 1e6]", "nominal sample rate (default: from the stamps)."),
        k("week", "col", None, None, "GPS week column (gps_week_sow)."),
    ],
    "gnss": [
        k("format", "str", "psins_mat", ("psins_mat", "rinex", "pos", "ubx"), "GNSS input: PSINS .mat, RINEX obs + "
          "nav, RTKLIB .pos fixes (loose), u-blox log."),
        k("path", "path", "", None, "GNSS file (psins_mat, pos, ubx)."),
        k("obs", "path", "", None, "RINEX observation file."),
        k("nav", "path", "", None, "RINEX navigation file (ubx: extra ephemerides merged with the log's)."),
        k("pr_sigma", "length m", 3.0, "[1e-3, 1e5]", "pseudorange sigma, constant part: sigma^2 = pr_sigma^2 + "
          "(pr_sigma_el / sin el)^2."),
        k("pr_sigma_el", "length m", 0.0, "[0, 1e5]", "pseudorange sigma, elevation part."),
        k("prr_sigma", "speed m/s", 0.1, "[1e-5, 1e3]", "pseudorange-rate sigma, constant part."),
        k("prr_sigma_el", "speed m/s", 0.0, "[0, 1e3]", "pseudorange-rate sigma, elevation part."),
        k("el_mask", "angle deg", 10.0, "[-pi/2, pi/2]", "elevation mask."),
        k("iono", "bool", True, None, "apply the broadcast ionosphere model."),
        k("tropo", "bool", True, None, "apply the troposphere model."),
        k("use_pr", "bool", True, None, "use the pseudoranges."),
        k("use_prr", "bool", True, None, "use the pseudorange rates (Doppler)."),
        k("use_tdcp", "bool", False, None, "add time-differenced carrier-phase rows (consecutive epochs, "
          "slip-checked; u-blox / RINEX phase; tight coupling; docs/carrier_phase.md)."),
        k("phase_sigma", "length m", 0.003, "[1e-4, 1]", "carrier-phase sigma per epoch, constant part: sigma^2 = "
          "phase_sigma^2 + (phase_sigma_el / sin el)^2 + the PLL thermal noise from C/N0."),
        k("phase_sigma_el", "length m", 0.003, "[0, 1]", "carrier-phase sigma, elevation part."),
        k("tdcp_pairs", "str", "all", ("all", "disjoint"), "TDCP epoch pairs: all consecutive pairs (correlated "
          "differences, not modelled: conservative) or disjoint pairs (independent, half the rows)."),
        k("tdcp_rate_sigma", "speed m/s", 0.002, "[0, 1]", "unmodelled rate of change of a TDCP difference "
          "(ionosphere, troposphere-model and broadcast errors of the change): adds (tdcp_rate_sigma dt)^2."),
        k("exclude", "strlist", (), None, 'satellite ids not used (e.g. "G05").'),
        k("reduce_to", "int", 0, "[0, 1000]", "keep only this many satellites from reduce_from on (0: all; filter "
          "only)."),
        k("reduce_from", "time s", 0.0, "[0, 1e9]", "time after the IMU start at which the reduction starts."),
        k("q_scale", "float 1", (1.0, 3.0, 10.0), "[1e-6, 1e6]", "pos input: sigma factor for Q = 1 (fix), 2 "
          "(float), other.", shape=3),
        k("pos_sigma_min", "length m", 0.01, "[1e-4, 1e5]", "pos input: floor of the file's position sigmas."),
        k("vel_sigma_min", "speed m/s", 0.01, "[1e-5, 1e3]", "pos input: floor of the file's velocity sigmas."),
        k("max_pos_sigma", "length m", 10.0, "[1e-4, 1e8]", "pos input: fixes with a larger scaled 3-D sigma are "
          "skipped."),
        k("use_vel", "bool", True, None, "pos input: use the velocities too."),
        k("vel_lag", "time s", 0.0, "[-10, 10]", "pos input: the file's velocities describe the instant vel_lag "
          "before their tag."),
        k("systems", "text", "GEC", None, "constellations used (distinct letters of GEC; ubx and RINEX 3)."),
        k("freq", "str", "auto", ("auto", "single", "dual"), "auto (default: the policy of deepnav spp, "
          "deepnav.gnss.freq_policy: single frequency unless a DCB table or a missing ionosphere model make the "
          "ionosphere-free pair better; the choice is on the summary), single, or dual (the ionosphere-free pair "
          "where observed)."),
        k("cn0_sigma", "length m", 0.3, "[0, 1e3]", "weight term cn0_sigma^2 10^((cn0_ref - C/N0)/10) (m^2)."),
        k("cn0_ref", "float dB-Hz", 45.0, "[0, 100]", "reference C/N0 of the weight term."),
        k("use_rcv_std", "bool", True, None, "add the receiver-reported code / Doppler sigmas."),
        k("iono_sigma", "length m", 5.0, "[0, 1e3]", "zenith ionosphere sigma (L1) of a system with no broadcast "
          "model."),
        k("dcb", "path", "", None, "CODE P1-C1 DCB file (P1C1yymm.DCB): GPS C/A code made P1-equivalent, C1 + c DCB."),
    ],
    "init": [
        k("mode", "str", "auto", ("auto", "static", "moving"), "initialization: auto-detect, static start or moving "
          "start."),
        k("heading", "str", "gnss", ("gnss", "gyrocompass", "search"), "initial heading from the GNSS course, "
          "gyrocompassing, or a search."),
        k("static_speed", "speed m/s", 0.3, "(0, 1e3]", "SPP speed below which the start is static."),
        k("min_static", "time s", 10.0, "(0, 1e6]", "shortest static span used for levelling."),
        k("min_speed", "speed m/s", 2.0, "(0, 1e4]", "speed above which the GNSS course gives the heading."),
        k("n_course", "int", 5, "[1, 1e6]", "GNSS epochs averaged for the course."),
        k("pos_sigma", "length m", 5.0, "[1e-4, 1e8]", "1-sigma prior of the position error."),
        k("vel_sigma", "speed m/s", 0.2, "[1e-6, 1e5]", "1-sigma prior of the velocity error."),
        k("att_sigma", "angle deg", (1.0, 1.0, 5.0), "[1e-9, pi]", "1-sigma prior of roll, pitch, yaw.", shape=3),
        k("clk_sigma", "length m, speed m/s", (10.0, 1.0), "[1e-6, 1e9]", "1-sigma prior of the receiver clock bias "
          "and drift."),
        k("static_bias_prior", "bool", True, None, "static start: gyro-bias prior sigma from the static mean."),
        k("static_spans", "bool", True, None, "gyro bias from the still detector's static spans only."),
    ],
    "filter": [
        k("coupling", "str", "tight", ("tight", "loose"), "tight (pseudoranges) or loose (positions)."),
        k("layout", "str", "bias17", ("bias17", "sf23", "sf29", "paper38", "nav9"), "preset state layout."),
        k("gate", "float 1", 25.0, "[0, 1e12]", "innovation gate (normalized innovation squared; 0: no gate)."),
        k("huber_k", "float 1", 2.0, "[0, 100]", "robust Huber weighting of the GNSS rows the gate keeps: a row "
          "whose normalized residual |z| exceeds huber_k enters with R x |z| / huber_k (0: off)."),
        k("cov_rate", "frequency Hz", 50.0, "(0, 1e5]", "rate of the covariance propagation."),
        k("clk_h0", "float s", 2e-19, "(0, 1e-12]", "Allan h0 (white frequency noise) of the clock model."),
        k("clk_hm2", "float 1/s", 2e-20, "[0, 1e-12]", "Allan h-2 (random-walk frequency noise) of the clock model."),
        k("instrument_rw", "float 1", 0.0, "[0, 1e6]", "random walk of the instrument-error states (process-noise "
          "factor)."),
        k("smoother", "bool", True, None, "run the RTS smoother after the forward filter."),
        k("lever_arm", "length m", (0.0, 0.0, 0.0), "[-1e3, 1e3]", "IMU -> antenna lever arm, body FRD.", shape=3),
        k("nhc", "bool", False, None, "non-holonomic constraint (land vehicle)."),
        k("nhc_sigma", "speed m/s", 0.1, "[1e-6, 1e3]", "sigma of the lateral and vertical body velocity of the "
          "constraint."),
        k("nhc_rate", "frequency Hz", 10.0, "(0, 1e4]", "rate of the constraint epochs."),
        k("recover", "bool", True, None, "re-initialise from SPP at a declared divergence."),
        k("adapt_noise", "bool", True, None, "inconsistent forward pass (> 10 % of fixes gated out or robust "
          "normalized std > 3): rerun with ARW/VRW x4 until consistent (WARNING)."),
        k("zupt", "bool", False, None, "zero-velocity updates where the still detector says still."),
        k("zupt_sigma", "speed m/s", 0.02, "[1e-6, 1e3]", "sigma of each ECEF velocity component of a zero-velocity "
          "update."),
        k("zaru", "bool", False, None, "zero-angular-rate updates where the detector says static."),
        k("zaru_sigma", "angular_rate rad/s", 1e-5, "[1e-12, 1]", "sigma of each body rate component of a "
          "zero-angular-rate update (+ ARW^2 / Tc)."),
        k("zupt_rate", "frequency Hz", 10.0, "(0, 1e4]", "rate of the ZUPT / ZARU epochs inside still / static "
          "spans."),
    ],
    "outage": [                 # start, length, period, count: all or none (process.ranges.GROUPS)
        k("windows", "pairs", (), None, "GNSS withheld in these [start, end] windows (GPS seconds of week)."),
        k("start", "time s", 0.0, "[0, 1e9]", "start of the first window of the pattern."),
        k("length", "time s", 0.0, "[0, 1e9]", "length of each window of the pattern."),
        k("period", "time s", 0.0, "[0, 1e9]", "period of the pattern."),
        k("count", "int", 0, "[0, 1e6]", "windows of the pattern (0: none)."),
    ],
})

KEYS: tuple[Key, ...] = SCENARIO_KEYS + PROCESS_KEYS

#: old names still read: (language, section, old name) -> the key's name. They are the
#: other language's names of the same thing (the unit system carries the unit, so the
#: process ``pr_sigma`` is the scenario ``pr_sigma_m``); renaming a key adds a line here.
MIGRATION: dict[tuple[str, str, str], str] = {
    (SCENARIO, "gnss", "pr_sigma"): "pr_sigma_m",
    (SCENARIO, "gnss", "prr_sigma"): "prr_sigma_m_s",
    (SCENARIO, "filter", "coupling"): "mode",
    (SCENARIO, "filter", "cov_rate"): "cov_rate_hz",
    (PROCESS, "gnss", "pr_sigma_m"): "pr_sigma",
    (PROCESS, "gnss", "prr_sigma_m_s"): "prr_sigma",
    (PROCESS, "filter", "mode"): "coupling",
    (PROCESS, "filter", "cov_rate_hz"): "cov_rate",
}


# ============================================================================ views
def keys(language: str | None = None) -> tuple[Key, ...]:
    """Every row, or the rows of one language, in table order."""
    return KEYS if language is None else SCENARIO_KEYS if language == SCENARIO else PROCESS_KEYS


@lru_cache(maxsize=None)
def section_keys(language: str, section: str) -> dict[str, Key]:
    """name -> row of one section (``{}`` for a section with no keys)."""
    return {r.name: r for r in keys(language) if r.section == section}


def key(language: str, section: str, name: str) -> Key:
    """The row of ``section.name`` (KeyError if the table has none)."""
    return section_keys(language, section)[name]


def default(language: str, section: str, name: str):
    """The key's default in SI (None when omitted or required)."""
    v = key(language, section, name).default_si
    return None if isinstance(v, Doc) else v


@lru_cache(maxsize=None)
def ranges(language: str) -> dict[tuple[str, str], tuple[float, float, bool, str]]:
    """(section, key) -> (lo, hi, lo_open, SI unit) of every key with a numeric range."""
    return {(r.section, r.name): (r.range.lo, r.range.hi, r.range.lo_open, r.si_unit)
            for r in keys(language) if r.range is not None}


def dynamic_hi(language: str) -> dict[tuple[str, str], tuple[str, str]]:
    """(section, key) -> (section, key) of the key whose value is its upper bound."""
    return {(r.section, r.name): tuple(r.range.hi_key.rsplit(".", 1))
            for r in keys(language) if r.range is not None and r.range.hi_key}


def normalize(language: str, section: str, tab: dict, fail) -> dict:
    """The loader's first step on a table of a file: old names (:data:`MIGRATION`) renamed,
    lists of elements of different dimensions converted element by element to SI numbers.
    ``fail(key, reason)`` returns the loader's exception (naming the file and the key)."""
    from .units import UnitError, parse_quantity
    t = dict(tab)
    for (lg, sec, old), new in MIGRATION.items():
        if lg == language and sec == section and old in t:
            if new in t:
                raise fail(old, f"alias of '{new}', which is given too")
            t[new] = t.pop(old)
    for name, r in section_keys(language, section).items():
        if r.kind == "mixed" and name in t:
            v = t[name]
            if not isinstance(v, list) or len(v) != len(r.dims):
                raise fail(name, f"expected a list of {len(r.dims)} quantities ({r.unit})")
            try:
                t[name] = [parse_quantity(x, d, u, f"[{i}]") for i, (x, (d, u)) in enumerate(zip(v, r.dims))]
            except UnitError as e:
                raise fail(name, str(e)) from None
    return t
