"""Human metadata of :mod:`deepnav.scenarios.schema`: one-line meaning and aliases of
every key (the types, units, defaults and ranges are read from the loaders).

Format of ``_TEXT``: ``language section`` headers, then ``key: meaning`` lines. A key
the loaders accept with no line here fails ``tests/scenarios/test_schema.py``."""
from __future__ import annotations

_TEXT = """
scenario
extends: preset name or scenario file this file overrides (chains allowed, relative to this file).
scenario scenario
name: name of the scenario (output metadata).
description: one-line description (shown by `deepnav scenarios`).
seed: random seed of the simulation (Monte Carlo run i uses seed + i).
duration: simulated time; duration x rate must fit memory and about 24 h of run time.
scenario trajectory
kind: trajectory generator: ballistic rocket, legs of segments, or a truth file.
rate: IMU (and truth) sample rate.
ballistic: table of the ballistic (sounding rocket) trajectory parameters.
segments: table of a trajectory made of legs (straight, turn, climb, ...).
file: truth trajectory file (kind = "file"), relative to the scenario file.
format: truth file format: named-header columns, or Groves' headerless profile.
scenario trajectory.ballistic
lat0: geodetic latitude of the launch point.
lon0: longitude of the launch point.
h0: ellipsoidal height of the launch point.
azimuth: launch azimuth from north, clockwise.
stages: motor stages, in order ([[trajectory.ballistic.stages]]).
pitch0: initial pitch (90 deg: vertical on the rail).
yaw0: initial yaw about the launch azimuth.
roll0: initial roll.
pitch_steps: programmed pitch manoeuvres ([[...pitch_steps]]).
yaw_steps: programmed yaw manoeuvres.
roll_steps: programmed roll manoeuvres.
wobble_amp: amplitude of the coning wobble of the body axis.
wobble_freq: frequency of the coning wobble.
wobble_t0: start time of the wobble.
wobble_rise: rise time of the wobble amplitude.
drag_area_per_mass: C_D A / m of the drag model.
rho0: sea-level air density of the exponential atmosphere (kg/m^3).
scale_height: scale height of the exponential atmosphere.
duration: length of the generated trajectory (default: [scenario] duration).
scenario trajectory.ballistic.stages[]
burn_time: burn duration of the stage.
accel0: thrust acceleration at ignition.
mass_ratio: initial / final mass of the stage (thrust acceleration grows with burnt mass).
ramp_up: thrust rise time.
ramp_down: thrust tail-off time.
coast_after: coast time after burn-out before the next stage.
scenario trajectory.ballistic.pitch_steps[]
t0: start time of the step.
duration: duration of the smooth angle change.
delta: total angle change.
scenario trajectory.ballistic.yaw_steps[]
t0: start time of the step.
duration: duration of the smooth angle change.
delta: total angle change.
scenario trajectory.ballistic.roll_steps[]
t0: start time of the step.
duration: duration of the smooth angle change.
delta: total angle change.
scenario trajectory.segments
lat0: geodetic latitude of the start.
lon0: longitude of the start.
h0: ellipsoidal height of the start.
heading0: initial heading from north, clockwise.
speed0: initial ground speed.
bank: "coordinated": bank into turns (aircraft); "none": stay level (car, pedestrian).
legs: the legs, in order ([[trajectory.segments.legs]], each with a type).
scenario trajectory.segments.legs[]
type: kind of leg; the keys it takes are listed per type below.
scenario trajectory.segments.legs[type=straight]
duration: duration of the leg at constant velocity.
scenario trajectory.segments.legs[type=accelerate]
duration: duration of the leg.
d_speed: change of speed over the leg.
ramp: rise time of the acceleration (default: a smooth profile over the whole leg).
scenario trajectory.segments.legs[type=turn]
d_heading: heading change (positive: to the right).
rate: turn rate (give one of rate, radius, duration).
radius: turn radius.
duration: duration of the turn.
ramp: roll-in / roll-out time.
scenario trajectory.segments.legs[type=climb]
d_height: height change (negative: descent).
fpa: flight-path angle of the climb.
transition: pull-up / push-over time.
scenario trajectory.segments.legs[type=maneuver]
duration: duration of the leg.
d_speed: speed change.
d_heading: heading change.
d_fpa: flight-path angle change.
ramp: rise time of the changes.
osc: step oscillation (step_hz, bounce m, surge m/s, sway rad); normally set by a walk leg.
scenario trajectory.segments.legs[type=walk]
duration: duration of the walk.
d_speed: speed change over the leg.
d_heading: heading change over the leg.
step_hz: step frequency.
bounce: vertical bounce amplitude per step.
surge: forward speed oscillation amplitude per step.
sway: roll sway amplitude per step.
ramp: rise time of the speed / heading change.
scenario imu
grade: preset IMU error model the keys below override.
accel_bias: 3-sigma of the drawn constant accelerometer bias.
accel_sf: 3-sigma of the accelerometer scale factors.
accel_misalign: 3-sigma of the accelerometer misalignments.
accel_k2: 3-sigma of the accelerometer quadratic (g^2) coefficients.
gyro_drift: 3-sigma of the drawn constant gyro drift (bias).
gyro_sf: 3-sigma of the gyro scale factors.
gyro_misalign: 3-sigma of the gyro misalignments.
arw: angle random walk (gyro white noise).
vrw: velocity random walk (accelerometer white noise).
gyro_bi_sigma: gyro bias instability (Gauss-Markov sigma).
gyro_bi_tau: correlation time of the gyro bias instability.
accel_bi_sigma: accelerometer bias instability (Gauss-Markov sigma).
accel_bi_tau: correlation time of the accelerometer bias instability.
gyro_quantum: gyro output quantization (angle increment LSB; 0: none).
accel_quantum: accelerometer output quantization (velocity increment LSB; 0: none).
fixed_accel_bias: fixed accelerometer bias (x, y, z) replacing the draw (Groves' b_a).
fixed_accel_matrix: fixed accelerometer scale factors + misalignments S + M replacing the draw (Groves' M_a).
fixed_gyro_bias: fixed gyro bias (x, y, z) replacing the draw (Groves' b_g).
fixed_gyro_matrix: fixed gyro scale factors + misalignments S + M replacing the draw (Groves' M_g).
gyro_g_sens: gyro g-sensitivity G_g (truth only).
scenario gnss
start: GPS time of t = 0 (ISO 8601, GPST), selects the constellation geometry.
rate: GNSS measurement rate (at most the IMU rate).
source: ephemerides: "embedded" (built-in almanac) or a RINEX navigation file.
systems: constellations to simulate (letters of GREC).
clock: receiver oscillator model (Allan parameters), or "off" (no receiver clock error).
el_mask: elevation mask.
atmosphere_margin_m: line-of-sight grazing height below which a satellite is hidden by the Earth's atmosphere.
boresight_b: antenna boresight in body axes (3,); none: an omnidirectional antenna.
fov_half_angle: antenna field-of-view half angle about the boresight.
white_noise: add white measurement noise (false: error-free measurements).
pr_sigma_m: 1-sigma white noise of the pseudoranges.
prr_sigma_m_s: 1-sigma white noise of the pseudorange rates.
orbit_clock: satellite orbit/clock error of the truth: none, precise or synthetic.
orbit_sigma_rac_m: 1-sigma synthetic orbit error, radial / along-track / cross-track.
sat_clock_sigma_m: 1-sigma synthetic satellite clock error.
iono: add the ionospheric delay (Klobuchar).
klobuchar: (alpha (4,), beta (4,)) Klobuchar coefficients; none: those of the navigation header.
tropo: add the tropospheric delay.
tropo_mapping: tropospheric mapping function: niell or sine.
atmosphere_rates: include the atmospheric delay rates in the pseudorange rates.
multipath: add elevation-dependent Gauss-Markov multipath.
multipath_sigma0_m: multipath sigma at the horizon.
multipath_sigma90_m: multipath sigma at the zenith.
multipath_el_scale: elevation scale (rad) of the multipath sigma decay.
multipath_tau_s: correlation time of the multipath.
carrier_phase: add the L1 carrier phase (adr_m, adr_sigma_m, lli, slip_cycles in gnss.parquet; deepnav simulate also writes gnss.rnx, RINEX 3.05); off: the outputs are those without it, bit for bit.
pll_bandwidth_hz: PLL loop noise bandwidth B_L of the phase noise sigma = lambda/(2 pi) sqrt(B_L/(C/N0) (1 + 1/(2 T C/N0))).
pll_integration_s: PLL coherent integration time T of the phase noise sigma.
slip_prob: probability of a cycle slip per satellite and epoch (0: none).
slip_half_fraction: fraction of the slips that are half a cycle (the others one cycle; sign +-).
slip_flag_fraction: fraction of the slips the receiver flags as loss of lock (LLI bit 0; 0: silent slips).
half_cycle_epochs: epochs the half-cycle-unresolved flag (LLI bit 1) stays set from a half-cycle slip (0: never set).
clock_bias0: initial receiver clock offset (none: the clock model's draw).
clock_drift0: initial receiver clock drift (none: the clock model's draw).
sat_bias_sis: 1-sigma per-satellite constant signal-in-space bias.
sat_bias_iono_zenith: 1-sigma per-satellite constant zenith ionosphere bias (x Groves' obliquity 1/sqrt(1 - 0.899 cos^2 el)).
sat_bias_tropo_zenith: 1-sigma per-satellite constant zenith troposphere bias (x 1/sqrt(1 - 0.998 cos^2 el)).
scenario filter
mode: coupling of the filter: tight (pseudoranges), loose (positions) or none (INS only).
layout: preset state layout (blocks of the error state).
blocks: explicit list of state blocks, instead of layout.
tuning: table of the filter's own noise model, separate from the truth's ([filter.tuning]).
initial_errors: table of fixed initial navigation errors ([filter.initial_errors]).
frame: navigation frame of the filter: l (launch inertial) or e (ECEF).
closed_loop: feed the estimated errors back into the INS after each update.
use_pr: use the pseudoranges.
use_prr: use the pseudorange rates.
gate: innovation gate (normalized innovation squared; 0: no gate).
huber_k: robust Huber weighting of the GNSS rows the gate keeps: a row whose normalized residual |z| exceeds huber_k enters with R x |z| / huber_k (0: off).
cov_rate_hz: rate of the covariance propagation.
output_rate_hz: rate of the recorded output rows (solution, errors, instrument estimates, 1-sigma; default: cov_rate_hz); rows between covariance epochs carry the last propagated 1-sigma.
pos_sigma: 1-sigma prior of the position error.
vel_sigma: 1-sigma prior of the velocity error.
att_sigma: 1-sigma prior of the attitude errors (roll, pitch, yaw).
clk_sigma: 1-sigma prior of the receiver clock bias (m) and drift (m/s).
instrument_rw: random walk added to the instrument-error states (process-noise factor).
clk_h0: Allan h0 (white frequency noise) of the filter's clock model.
clk_hm2: Allan h-2 (random-walk frequency noise) of the filter's clock model.
isb_sigma: 1-sigma prior of the inter-system biases (m).
isb_rw: random walk of the inter-system biases.
gyro_g_sens_sigma: 1-sigma prior of each entry of the g-dependent gyro bias G_g, a number in deg/h/g or "<x> deg/h/g" | "<x> rad/s/g" | "<x> rad/s/(m/s^2)" (block gyro_g_sens).
gyro_g_sens_rw: random-walk PSD of the G_g states, (rad/s/(m/s^2))^2/s (block gyro_g_sens; 0: random constants).
zupt_sigma: sigma of a zero-velocity update (m/s).
zaru_sigma: sigma of a zero-angular-rate update (rad/s).
nhc_sigma: sigma of the non-holonomic constraint (m/s).
scenario filter.tuning
pr_sigma: pseudorange 1-sigma the filter assumes (unset: the truth's).
prr_sigma: pseudorange-rate 1-sigma the filter assumes.
accel_noise_psd: velocity process noise PSD (VRW^2), m^2/s^3.
gyro_noise_psd: attitude process noise PSD (ARW^2), rad^2/s.
accel_bias_sigma: initial 1-sigma of the accelerometer bias states.
gyro_bias_sigma: initial 1-sigma of the gyro bias states.
accel_bias_psd: random-walk PSD of the accelerometer bias states, m^2/s^5.
gyro_bias_psd: random-walk PSD of the gyro bias states, rad^2/s^3.
clock_phase_psd: receiver clock offset process noise PSD, m^2/s.
clock_freq_psd: receiver clock drift process noise PSD, m^2/s^3.
scenario filter.initial_errors
att_ned: fixed initial attitude error (NED roll, pitch, yaw), replacing the random draw.
pos_ned: fixed initial position error (north, east, down).
vel_ned: fixed initial velocity error (north, east, down).
scenario events.outage[]
start: start of a window with all satellites lost.
duration: length of the window.
scenario events.few_satellites[]
start: start of a window with only `count` satellites kept.
duration: length of the window.
count: satellites kept (the highest).
scenario montecarlo
runs: number of Monte Carlo runs.
workers: processes running at once (memory is checked before starting).
process
extends: processing config this file overrides (chains allowed, relative to this file; its relative paths stay relative to it).
process run
name: run name (outputs, summary).
plots: write the figures.
reference: RTKLIB .pos reference trajectory (optional; needed for the outage evaluation).
platform: pedestrian, vehicle, aircraft or static: sets heading strategy, minimum speeds and constraints for every key not set (process.presets); empty: inferred from the GNSS speed profile and said on the summary line.
reference_height: heights of the reference file: ellipsoidal, or msl (sea level: the geoid height is added, given by reference_undulation or estimated from the broadcast fixes; process.reference_frame).
reference_undulation: geoid height N of the reference's site (h = H + N); empty: estimated from the data (median height of the broadcast fixes above the reference).
reference_offset: none, or estimate: a constant datum offset between the reference and the broadcast GNSS (SPP) solution, estimated, reported and removed (both figures shown).
output: epochs of solution.pos / smoothed.pos: imu (the IMU sample time of each GNSS epoch), gnss (the GNSS epochs' own time tags), or '<rate> Hz' (a regular grid, interpolated); the Parquet tables keep the filter's rows with their gps_sow.
process imu
grade: consumer, industrial, tactical or navigation: the documented 1-sigma error model (process.presets) for every error-model key not set; empty: inferred from the gyro noise floor of the log.
format: IMU log format.
path: IMU log file (relative to the config file).
on_bad: bad samples (gaps, NaN, saturation): stop with an error, or bridge them.
time_offset: added to the IMU stamps to get GPS seconds of week (t_gnss = t_imu + time_offset); "auto": estimated from the data (IMU yaw rate and specific force against the differenced GNSS fixes, docs/processing.md) and applied; the summary reports the estimate beside the configured value either way.
week: GPS week of the stamps (0: take the GNSS week).
tag: RTKLIB .tag file of a CSV with time_scale = "tag" (default: path + ".tag").
mount_rpy: roll, pitch, yaw of the IMU axes relative to the body axes (FRD), z-y-x.
mount_inverse: mount_rpy describes the body axes relative to the IMU axes instead.
unit_check: check the declared IMU units against physics before processing (median specific force 0.5-2 g; gyros below 5.7 deg/s in the quietest 1-s windows); false skips it (a turntable or a spinning rig).
gyro_bias: 1-sigma gyro bias of the filter's error model.
accel_bias: 1-sigma accelerometer bias.
gyro_sf: 1-sigma gyro scale factor.
accel_sf: 1-sigma accelerometer scale factor.
gyro_mis: 1-sigma gyro misalignment.
accel_mis: 1-sigma accelerometer misalignment.
accel_k2: 1-sigma accelerometer quadratic coefficient.
arw: angle random walk.
vrw: velocity random walk.
gyro_bi: gyro bias instability (Gauss-Markov sigma).
accel_bi: accelerometer bias instability (Gauss-Markov sigma).
bi_tau: correlation time of both bias instabilities.
process imu.layout
kind: the columns are rates or increments.
gyro_unit: unit of the gyro columns.
accel_unit: unit of the accelerometer columns.
time: time column.
gx: gyro x column.
gy: gyro y column.
gz: gyro z column.
ax: accelerometer x column.
ay: accelerometer y column.
az: accelerometer z column.
delimiter: column delimiter.
header_rows: header lines skipped.
comment: comment prefix of skipped lines.
time_unit: unit of the time column.
time_scale: time scale of the stamps (rel, gps_sow, gps_week_sow, gpst_unix, utc_unix, tag).
axes: sensor axis (optional sign) that becomes body axis x, y, z (right-handed only).
gyro_saturation: gyro saturation level in the column unit (samples at it are bad).
accel_saturation: accelerometer saturation level in the column unit.
rate_hz: nominal sample rate (default: from the stamps).
week: GPS week column (gps_week_sow).
process gnss
format: GNSS input: PSINS .mat, RINEX obs + nav, RTKLIB .pos fixes (loose), u-blox log.
path: GNSS file (psins_mat, pos, ubx).
obs: RINEX observation file.
nav: RINEX navigation file (ubx: extra ephemerides merged with the log's).
pr_sigma: pseudorange sigma, constant part: sigma^2 = pr_sigma^2 + (pr_sigma_el / sin el)^2.
pr_sigma_el: pseudorange sigma, elevation part.
prr_sigma: pseudorange-rate sigma, constant part.
prr_sigma_el: pseudorange-rate sigma, elevation part.
el_mask: elevation mask.
iono: apply the broadcast ionosphere model.
tropo: apply the troposphere model.
use_pr: use the pseudoranges.
use_prr: use the pseudorange rates (Doppler).
exclude: satellite ids not used (e.g. "G05").
reduce_to: keep only this many satellites from reduce_from on (0: all; filter only).
reduce_from: time after the IMU start at which the reduction starts.
q_scale: pos input: sigma factor for Q = 1 (fix), 2 (float), other.
pos_sigma_min: pos input: floor of the file's position sigmas.
vel_sigma_min: pos input: floor of the file's velocity sigmas.
max_pos_sigma: pos input: fixes with a larger scaled 3-D sigma are skipped.
use_vel: pos input: use the velocities too.
vel_lag: pos input: the file's velocities describe the instant vel_lag before their tag.
systems: constellations used (letters of GEC; ubx and RINEX 3).
freq: auto (default: the policy of deepnav spp, deepnav.gnss.freq_policy: single frequency unless a DCB table or a missing ionosphere model make the ionosphere-free pair better; the choice is on the summary), single, or dual (the ionosphere-free pair where observed).
cn0_sigma: weight term cn0_sigma^2 10^((cn0_ref - C/N0)/10) (m^2).
cn0_ref: reference C/N0 of the weight term (dB-Hz).
use_rcv_std: add the receiver-reported code / Doppler sigmas.
iono_sigma: zenith ionosphere sigma (L1) of a system with no broadcast model.
dcb: CODE P1-C1 DCB file (P1C1yymm.DCB): GPS C/A code made P1-equivalent, C1 + c DCB.
process init
mode: initialization: auto-detect, static start or moving start.
heading: initial heading from the GNSS course, gyrocompassing, or a search.
static_speed: SPP speed below which the start is static.
min_static: shortest static span used for levelling.
min_speed: speed above which the GNSS course gives the heading.
n_course: GNSS epochs averaged for the course.
pos_sigma: 1-sigma prior of the position error.
vel_sigma: 1-sigma prior of the velocity error.
att_sigma: 1-sigma prior of roll, pitch, yaw.
clk_sigma: 1-sigma prior of the receiver clock bias (m) and drift (m/s).
static_bias_prior: static start: gyro-bias prior sigma from the static mean.
static_spans: gyro bias from the still detector's static spans only.
process filter
coupling: tight (pseudoranges) or loose (positions).
layout: preset state layout.
gate: innovation gate (normalized innovation squared; 0: no gate).
huber_k: robust Huber weighting of the GNSS rows the gate keeps: a row whose normalized residual |z| exceeds huber_k enters with R x |z| / huber_k (0: off).
cov_rate: rate of the covariance propagation.
clk_h0: Allan h0 (white frequency noise) of the clock model.
clk_hm2: Allan h-2 (random-walk frequency noise) of the clock model.
instrument_rw: random walk of the instrument-error states (process-noise factor).
smoother: run the RTS smoother after the forward filter.
lever_arm: IMU -> antenna lever arm, body FRD.
nhc: non-holonomic constraint (land vehicle).
nhc_sigma: sigma of the lateral and vertical body velocity of the constraint.
nhc_rate: rate of the constraint epochs.
recover: re-initialise from SPP at a declared divergence.
adapt_noise: inconsistent forward pass (> 10 % of fixes gated out or robust normalized std > 3): rerun with ARW/VRW x4 until consistent (WARNING).
zupt: zero-velocity updates where the still detector says still.
zupt_sigma: sigma of each ECEF velocity component of a zero-velocity update.
zaru: zero-angular-rate updates where the detector says static.
zaru_sigma: sigma of each body rate component of a zero-angular-rate update (+ ARW^2 / Tc).
zupt_rate: rate of the ZUPT / ZARU epochs inside still / static spans.
process outage
windows: GNSS withheld in these [start, end] windows (GPS seconds of week).
start: start of the first window of the pattern.
length: length of each window of the pattern.
period: period of the pattern.
count: windows of the pattern (0: none).
"""

# (language, section, key) -> other names accepted for the key: the other language's name
# of the same thing (the unit system carries the unit, so `pr_sigma` = `pr_sigma_m`)
ALIASES: dict[tuple[str, str, str], tuple[str, ...]] = {
    ("scenario", "gnss", "pr_sigma_m"): ("pr_sigma",),
    ("scenario", "gnss", "prr_sigma_m_s"): ("prr_sigma",),
    ("scenario", "filter", "mode"): ("coupling",),
    ("scenario", "filter", "cov_rate_hz"): ("cov_rate",),
    ("process", "gnss", "pr_sigma"): ("pr_sigma_m",),
    ("process", "gnss", "prr_sigma"): ("prr_sigma_m_s",),
    ("process", "filter", "coupling"): ("mode",),
    ("process", "filter", "cov_rate"): ("cov_rate_hz",),
}

# (language, section, key) -> (dimension, default unit) of each element of a list whose
# elements are quantities of different dimensions (receiver clock bias, drift)
MIXED_UNITS: dict[tuple[str, str, str], tuple[tuple[str, str], ...]] = {
    ("scenario", "filter", "clk_sigma"): (("length", "m"), ("speed", "m/s")),
    ("process", "init", "clk_sigma"): (("length", "m"), ("speed", "m/s")),
}


def normalize(language: str, section: str, table: dict, fail) -> dict:
    """The loaders' first step on a table: aliases renamed to the key's name, lists of
    :data:`MIXED_UNITS` converted element by element to SI numbers. ``fail(key, reason)``
    returns the loader's exception (it names the file, the section and the key)."""
    from .units import UnitError, parse_quantity
    t = dict(table)
    for (lg, sec, key), names in ALIASES.items():
        if lg == language and sec == section:
            for a in names:
                if a in t:
                    if key in t:
                        raise fail(a, f"alias of '{key}', which is given too")
                    t[key] = t.pop(a)
    for (lg, sec, key), dims in MIXED_UNITS.items():
        if lg == language and sec == section and key in t:
            v = t[key]
            units = ", ".join(u for _, u in dims)
            if not isinstance(v, list) or len(v) != len(dims):
                raise fail(key, f"expected a list of {len(dims)} quantities ({units})")
            try:
                t[key] = [parse_quantity(x, d, u, f"[{i}]") for i, (x, (d, u)) in enumerate(zip(v, dims))]
            except UnitError as e:
                raise fail(key, str(e)) from None
    return t


def _parse(text: str) -> dict:
    out, head = {}, None
    for line in text.strip().splitlines():
        if ":" not in line:
            parts = line.split(None, 1)
            head = (parts[0], parts[1] if len(parts) > 1 else "")
            continue
        k, m = line.split(":", 1)
        out[(head[0], head[1], k.strip())] = m.strip()
    return out


MEANINGS: dict[tuple[str, str, str], str] = _parse(_TEXT)
