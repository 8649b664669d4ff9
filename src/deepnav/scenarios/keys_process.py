"""The processing language's rows of the key table (:mod:`deepnav.scenarios.keys`):
:data:`PROCESS_KEYS`, one :func:`~deepnav.scenarios.keyrow.k` row per key of a processing
config (``deepnav process``), per section in the order of the docs.

A leaf below :mod:`deepnav.scenarios.keys` (which adds the lookups and the old names):
it imports only the row machinery, :mod:`deepnav.scenarios.keyrow`.
"""
from __future__ import annotations

from .keyrow import PROCESS, REQUIRED, Doc, k, table

__all__ = ["PROCESS_KEYS"]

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
