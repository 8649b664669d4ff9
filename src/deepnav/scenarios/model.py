"""The scenario language's domain: its key tables (units, matrices, tuning, choices) and
the frozen dataclasses a scenario file is built into (:func:`deepnav.scenarios.config.load_scenario`;
the reading layer is :mod:`deepnav.scenarios.loader`). Read by the builder, by
:mod:`deepnav.scenarios.ranges` and by the schema (:mod:`deepnav.scenarios.schema`)."""
from __future__ import annotations

import dataclasses
import datetime as _dt
from dataclasses import dataclass

from ..constants import DEG, G0

__all__ = ["KEY_UNITS", "MATRIX_KEYS", "G_SENS_UNITS", "TUNING_KEYS", "CHOICES", "FilterTuning", "EventWindow",
           "GnssSetup", "Scenario"]


# key -> (dimension, default human unit) for every quantity field of the domain classes
KEY_UNITS: dict[str, dict[str, tuple[str, str]]] = {
    "scenario": {"duration": ("time", "s")},
    "trajectory": {"rate": ("frequency", "Hz")},
    "ballistic": {"lat0": ("angle", "deg"), "lon0": ("angle", "deg"), "h0": ("length", "m"),
                  "azimuth": ("angle", "deg"), "pitch0": ("angle", "deg"), "yaw0": ("angle", "deg"),
                  "roll0": ("angle", "deg"), "wobble_amp": ("angle", "deg"),
                  "wobble_freq": ("frequency", "Hz"), "wobble_t0": ("time", "s"),
                  "wobble_rise": ("time", "s"), "drag_area_per_mass": ("area_per_mass", "m^2/kg"),
                  "rho0": ("number", ""), "scale_height": ("length", "m"), "duration": ("time", "s")},
    "stage": {"burn_time": ("time", "s"), "accel0": ("acceleration", "m/s^2"),
              "mass_ratio": ("ratio", ""), "ramp_up": ("time", "s"), "ramp_down": ("time", "s"),
              "coast_after": ("time", "s")},
    "angle_step": {"t0": ("time", "s"), "duration": ("time", "s"), "delta": ("angle", "deg")},
    "imu": {"accel_bias": ("acceleration", "m/s^2"), "accel_sf": ("ratio", ""),
            "accel_misalign": ("angle", "arcsec"), "accel_k2": ("inverse_acceleration", "1/(m/s^2)"),
            "gyro_drift": ("angular_rate", "deg/h"), "gyro_sf": ("ratio", ""),
            "gyro_misalign": ("angle", "arcsec"), "arw": ("angle_random_walk", "deg/sqrt(h)"),
            "vrw": ("velocity_random_walk", "m/s/sqrt(h)"), "gyro_bi_sigma": ("angular_rate", "deg/h"),
            "gyro_bi_tau": ("time", "s"), "accel_bi_sigma": ("acceleration", "m/s^2"),
            "accel_bi_tau": ("time", "s"), "gyro_quantum": ("angle", "rad"),
            "accel_quantum": ("speed", "m/s"), "fixed_accel_bias": ("acceleration", "m/s^2"),
            "fixed_gyro_bias": ("angular_rate", "deg/h"), "fixed_accel_matrix": ("ratio", ""),
            "fixed_gyro_matrix": ("ratio", "")},
    "gnss": {"rate": ("frequency", "Hz"), "pr_sigma_m": ("length", "m"),
             "prr_sigma_m_s": ("speed", "m/s"), "el_mask": ("angle", "deg"),
             "atmosphere_margin_m": ("length", "m"), "fov_half_angle": ("angle", "deg"),
             "multipath_sigma0_m": ("length", "m"), "multipath_sigma90_m": ("length", "m"),
             "multipath_tau_s": ("time", "s"), "sat_clock_sigma_m": ("length", "m"),
             "orbit_sigma_rac_m": ("length", "m"), "clock_bias0": ("length", "m"),
             "clock_drift0": ("speed", "m/s"), "sat_bias_sis": ("length", "m"),
             "sat_bias_iono_zenith": ("length", "m"), "sat_bias_tropo_zenith": ("length", "m"),
             "pll_bandwidth_hz": ("frequency", "Hz"), "pll_integration_s": ("time", "s")},   # carrier phase
    "filter": {"pos_sigma": ("length", "m"), "vel_sigma": ("speed", "m/s"),
               "att_sigma": ("angle", "arcmin"), "cov_rate_hz": ("frequency", "Hz"),
               "output_rate_hz": ("frequency", "Hz"), "clk_sigma": ("number", ""),
               "gyro_g_sens_sigma": ("g_sensitivity", "deg/h/g")},
    "event": {"start": ("time", "s"), "duration": ("time", "s")},
    "initial_errors": {"att_ned": ("angle", "deg"), "pos_ned": ("length", "m"), "vel_ned": ("speed", "m/s")},
    "segments": {"lat0": ("angle", "deg"), "lon0": ("angle", "deg"), "h0": ("length", "m"),
                 "heading0": ("angle", "deg"), "speed0": ("speed", "m/s")},
    "leg": {"duration": ("time", "s"), "d_speed": ("speed", "m/s"), "ramp": ("time", "s"),
            "d_heading": ("angle", "deg"), "rate": ("angular_rate", "deg/s"), "radius": ("length", "m"),
            "d_height": ("length", "m"), "fpa": ("angle", "deg"), "transition": ("time", "s"),
            "d_fpa": ("angle", "deg"), "step_hz": ("frequency", "Hz"), "bounce": ("length", "m"),
            "surge": ("speed", "m/s"), "sway": ("angle", "deg")},
}


# string keys whose values the domain dataclasses validate themselves (FilterConfig,
# GnssErrorConfig __post_init__): checked on load so the message names the file and the key
CHOICES: dict[tuple[str, str], tuple[str, ...]] = {
    ("filter", "frame"): ("l", "e"),
    ("gnss", "orbit_clock"): ("none", "precise", "synthetic"),
    ("gnss", "tropo_mapping"): ("niell", "sine"),
}


# 3x3 matrix keys of [imu] (3 lists of 3, row-major S + M / G_g; gyro_g_sens has its own
# unit: numbers in deg/h/g, or strings "<x> deg/h/g" | "<x> rad/s/g" | "<x> rad/s/(m/s^2)")
MATRIX_KEYS = ("fixed_accel_matrix", "fixed_gyro_matrix", "gyro_g_sens")
G_SENS_UNITS = {"deg/h/g": DEG / 3600.0 / G0, "rad/s/g": 1.0 / G0, "rad/s/(m/s^2)": 1.0}

# [filter.tuning]: key -> (dimension, default unit, SI unit of numbers when dimension is
# "number"). PSDs are plain SI numbers (their units are not in deepnav.scenarios.units).
TUNING_KEYS: dict[str, tuple[str, str, str]] = {
    "pr_sigma": ("length", "m", "m"),                 # pseudorange 1-sigma the filter assumes
    "prr_sigma": ("speed", "m/s", "m/s"),             # pseudorange-rate 1-sigma
    "accel_noise_psd": ("number", "", "m^2/s^3"),     # velocity process noise (VRW^2)
    "gyro_noise_psd": ("number", "", "rad^2/s"),      # attitude process noise (ARW^2)
    "accel_bias_sigma": ("acceleration", "m/s^2", "m/s^2"),   # initial 1-sigma of the bias states
    "gyro_bias_sigma": ("angular_rate", "deg/h", "rad/s"),
    "accel_bias_psd": ("number", "", "m^2/s^5"),      # random walk of the accel bias states
    "gyro_bias_psd": ("number", "", "rad^2/s^3"),     # random walk of the gyro bias states
    "clock_phase_psd": ("number", "", "m^2/s"),       # receiver clock offset process noise
    "clock_freq_psd": ("number", "", "m^2/s^3"),      # receiver clock drift process noise
}


@dataclass(frozen=True)
class FilterTuning:
    """What the filter assumes, separate from the truth (None = the truth's value).

    ``spec``: the ImuSpec the filter reads (initial instrument sigmas, ARW/VRW, bias
    random walks as ``2 sigma^2 / tau`` with ``tau = 1 s``); ``pr_sigma``/``prr_sigma``
    measurement 1-sigma (m, m/s); ``init_att_ned`` = delta (roll, pitch, yaw error,
    rad), as in Groves' Initialize_NED_attitude: ``C^b_n_hat = C(-delta) C^b_n`` with ``C(e)`` the n->b
    coordinate matrix of the Euler angles e (so, small, ``C^n_b_hat = (I + [delta x])
    C^n_b``: delta is minus the project's phi, in NED axes); ``init_pos_ned`` (m),
    ``init_vel_ned`` (m/s): estimate minus truth in the local NED axes. Each fixed
    error replaces its random draw.
    """

    spec: object = None
    pr_sigma: float | None = None
    prr_sigma: float | None = None
    init_att_ned: tuple | None = None
    init_pos_ned: tuple | None = None
    init_vel_ned: tuple | str | None = None   # "spp" (also init_pos_ned): from the receiver's first fix


@dataclass(frozen=True)
class EventWindow:
    start: float
    duration: float
    count: int = 0       # satellites kept (0 = outage)


@dataclass(frozen=True)
class GnssSetup:
    start: _dt.datetime = _dt.datetime(2010, 7, 1, 2, 0, 0)     # GPST of t = 0
    rate: float = 100.0
    source: str = "embedded"
    systems: str = "G"
    clock: str = "tcxo"
    el_mask: float = 5.0 * DEG
    atmosphere_margin_m: float = 80e3
    boresight_b: tuple | None = None
    fov_half_angle: float = 90.0 * DEG
    clock_bias0: float | None = None       # m, initial receiver clock offset (None: clock model's)
    clock_drift0: float | None = None      # m/s
    sat_bias_sis: float = 0.0              # m, per-satellite constant bias, signal in space 1-sigma
    sat_bias_iono_zenith: float = 0.0      # m, zenith 1-sigma x 1/sqrt(1 - 0.899 cos^2 el)
    sat_bias_tropo_zenith: float = 0.0     # m, zenith 1-sigma x 1/sqrt(1 - 0.998 cos^2 el)
    errors: object = None          # deepnav.gnss.observables.GnssErrorConfig


@dataclass(frozen=True, kw_only=True)
class Scenario:
    name: str
    description: str
    seed: int
    duration: float
    trajectory_kind: str
    imu_rate: float
    ballistic: object              # BallisticParams
    segments: tuple
    trajectory_file: str | None
    imu_grade: str
    imu: object                    # ImuSpec
    gnss: GnssSetup
    filter_mode: str
    filter: object                 # FilterConfig
    outages: tuple = ()
    few_satellites: tuple = ()
    mc_runs: int = 20
    mc_workers: int = 2
    source: str = "<defaults>"
    trajectory_format: str = "columns"
    tuning: FilterTuning = FilterTuning()

    def with_seed(self, seed: int) -> "Scenario":
        return dataclasses.replace(self, seed=int(seed))

