"""The scenario language's domain: the builder's views of the key table
(:mod:`deepnav.scenarios.keys`: units, matrices, tuning, choices) and the frozen dataclasses a scenario file is built into (:func:`deepnav.scenarios.config.load_scenario`;
the reading layer is :mod:`deepnav.scenarios.loader`). Read by the builder, by
:mod:`deepnav.scenarios.ranges` and by the schema (:mod:`deepnav.scenarios.schema`)."""
from __future__ import annotations

import dataclasses
import datetime as _dt
from dataclasses import dataclass

from ..constants import DEG, G0
from .keyrow import DIMS
from .keys import SCENARIO, keys, section_keys

__all__ = ["KEY_UNITS", "MATRIX_KEYS", "G_SENS_UNITS", "TUNING_KEYS", "CHOICES", "FilterTuning", "EventWindow",
           "GnssSetup", "Scenario"]


# The views of the key table (deepnav.scenarios.keys) the builder reads; the rows are the source.
_UNIT_TABLES = {"scenario": ("scenario",), "trajectory": ("trajectory",), "ballistic": ("trajectory.ballistic",),
                "stage": ("trajectory.ballistic.stages[]",),
                "angle_step": tuple(f"trajectory.ballistic.{a}_steps[]" for a in ("pitch", "yaw", "roll")),
                "segments": ("trajectory.segments",), "imu": ("imu",), "gnss": ("gnss",), "filter": ("filter",),
                "event": ("events.outage[]", "events.few_satellites[]"),
                "initial_errors": ("filter.initial_errors",)}


def _unit_of(r):
    """(dimension, default unit) the builder converts a row with; None: not a quantity."""
    if r.kind == "g_sensitivity" and r.shape == "3x3":
        return None         # [imu] gyro_g_sens: its own unit table (G_SENS_UNITS, config._matrix)
    if r.kind in DIMS:
        return (r.kind, r.unit or "")
    if r.kind in ("number", "mixed"):       # mixed: SI numbers after keys.normalize
        return ("number", "")
    return None


def _key_units() -> dict[str, dict[str, tuple[str, str]]]:
    out: dict[str, dict[str, tuple[str, str]]] = {}
    for name, sections in _UNIT_TABLES.items():
        out[name] = {r.name: _unit_of(r) for sec in sections for r in section_keys(SCENARIO, sec).values()
                     if _unit_of(r) is not None}
    out["leg"] = {r.name: _unit_of(r) for r in keys(SCENARIO) if r.section.startswith("trajectory.segments.legs[type=")
                  and _unit_of(r) is not None}
    return out


#: unit table -> key -> (dimension, default unit) of every quantity key (rows of deepnav.scenarios.keys)
KEY_UNITS: dict[str, dict[str, tuple[str, str]]] = _key_units()

#: choices of the [gnss] and [filter] keys: those handed to a dataclass that validates them
#: itself (FilterConfig, GnssErrorConfig __post_init__) are checked on load through this, so
#: the message names the file and the key (clock, coupling, layout are checked by the builder)
CHOICES: dict[tuple[str, str], tuple[str, ...]] = {
    (r.section, r.name): r.choices for r in keys(SCENARIO) if r.section in ("gnss", "filter") and r.choices}

#: 3x3 matrix keys of [imu] (3 lists of 3, row-major S + M / G_g; gyro_g_sens has its own
#: unit: numbers in deg/h/g, or strings "<x> deg/h/g" | "<x> rad/s/g" | "<x> rad/s/(m/s^2)")
MATRIX_KEYS = tuple(r.name for r in keys(SCENARIO) if r.section == "imu" and r.shape == "3x3")
G_SENS_UNITS = {"deg/h/g": DEG / 3600.0 / G0, "rad/s/g": 1.0 / G0, "rad/s/(m/s^2)": 1.0}

#: [filter.tuning]: key -> (dimension, default unit, SI unit of numbers when dimension is
#: "number"). PSDs are plain SI numbers (their units are not in deepnav.scenarios.units).
TUNING_KEYS: dict[str, tuple[str, str, str]] = {
    r.name: (r.kind, r.unit or "", r.si_unit) if r.kind in DIMS else ("number", "", r.si_unit)
    for r in section_keys(SCENARIO, "filter.tuning").values()}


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
    filter_mode: str               # [filter] coupling: "tight", "loose" or "none"
    filter: object                 # FilterConfig
    outages: tuple = ()
    few_satellites: tuple = ()
    mc_runs: int = 20
    mc_workers: int = 2
    source: str = "<defaults>"
    trajectory_format: str = "columns"
    tuning: FilterTuning = FilterTuning()
    # the file or preset read, then every one it extends, in order (files as resolved
    # paths, presets as "preset:NAME"): the loader's own walk of the chain; () built in code
    extends_chain: tuple = ()

    def with_seed(self, seed: int) -> "Scenario":
        return dataclasses.replace(self, seed=int(seed))

