"""Value ranges of a processing config: part of the schema, checked by
:func:`deepnav.process.config.load_process_config` after the types and units (SI).

Rules: measurement and prior sigmas finite and inside ``[lo, hi]`` with ``lo > 0`` (a
zero or tiny sigma makes every residual fail the gate and the filter silently runs as
pure INS; a huge one overflows ``sigma^2``); error-model sigmas, random walks and
process-noise factors finite and ``>= 0``; correlation times and rates ``> 0``; Allan
``h0 > 0`` (``h0 <= 0``: singular clock covariance, no GNSS update accepted); counts
``>= 1`` where 0 has no meaning (``n_course``), ``>= 0`` where 0 means "off"
(``reduce_to``, ``outage.count``). Only keys given in the file are checked (the
defaults satisfy the rules). A failure raises :class:`~deepnav.io.errors.InputError`
naming the file and ``section.key``.

Groups (:data:`GROUPS`, issue 21 item 7): keys that only mean something together are
given all or none; a half-given group (``[outage]`` with ``start``, ``length`` and
``period`` but no ``count`` used to be ignored: the run had no outage) is refused naming
the file that set the group's first key and the missing key(s).
"""
from __future__ import annotations

import math

from ..io.errors import InputError

__all__ = ["RANGES", "GROUPS", "check_ranges", "check_groups"]

_INF = math.inf
# (section, key) -> (lo, hi, lo_open, unit shown in the message)
RANGES: dict[tuple[str, str], tuple[float, float, bool, str]] = {
    ("imu", "time_offset"): (-1e9, 1e9, False, "s"),
    ("imu", "week"): (0, 1e5, False, ""),
    ("imu", "gyro_bias"): (0.0, 1.0, False, "rad/s"),
    ("imu", "accel_bias"): (0.0, 100.0, False, "m/s^2"),
    ("imu", "gyro_sf"): (0.0, 1.0, False, ""),
    ("imu", "accel_sf"): (0.0, 1.0, False, ""),
    ("imu", "gyro_mis"): (0.0, 1.0, False, "rad"),
    ("imu", "accel_mis"): (0.0, 1.0, False, "rad"),
    ("imu", "accel_k2"): (0.0, 1.0, False, "1/(m/s^2)"),
    ("imu", "arw"): (0.0, 1.0, False, "rad/sqrt(s)"),
    ("imu", "vrw"): (0.0, 10.0, False, "m/s/sqrt(s)"),
    ("imu", "gyro_bi"): (0.0, 1.0, False, "rad/s"),
    ("imu", "accel_bi"): (0.0, 100.0, False, "m/s^2"),
    ("imu", "bi_tau"): (0.0, 1e9, True, "s"),
    ("gnss", "pr_sigma"): (1e-3, 1e5, False, "m"),
    ("gnss", "pr_sigma_el"): (0.0, 1e5, False, "m"),
    ("gnss", "prr_sigma"): (1e-5, 1e3, False, "m/s"),
    ("gnss", "prr_sigma_el"): (0.0, 1e3, False, "m/s"),
    ("gnss", "phase_sigma"): (1e-4, 1.0, False, "m"),
    ("gnss", "phase_sigma_el"): (0.0, 1.0, False, "m"),
    ("gnss", "el_mask"): (-math.pi / 2, math.pi / 2, False, "rad"),
    ("gnss", "reduce_to"): (0, 1000, False, ""),
    ("gnss", "reduce_from"): (0.0, 1e9, False, "s"),
    ("gnss", "q_scale"): (1e-6, 1e6, False, ""),
    ("gnss", "pos_sigma_min"): (1e-4, 1e5, False, "m"),
    ("gnss", "vel_sigma_min"): (1e-5, 1e3, False, "m/s"),
    ("gnss", "max_pos_sigma"): (1e-4, 1e8, False, "m"),
    ("gnss", "vel_lag"): (-10.0, 10.0, False, "s"),
    ("gnss", "cn0_sigma"): (0.0, 1e3, False, ""),
    ("gnss", "iono_sigma"): (0.0, 1e3, False, "m"),
    ("init", "static_speed"): (0.0, 1e3, True, "m/s"),
    ("init", "min_static"): (0.0, 1e6, True, "s"),
    ("init", "min_speed"): (0.0, 1e4, True, "m/s"),
    ("init", "n_course"): (1, 1e6, False, ""),
    ("init", "pos_sigma"): (1e-4, 1e8, False, "m"),
    ("init", "vel_sigma"): (1e-6, 1e5, False, "m/s"),
    ("init", "att_sigma"): (1e-9, math.pi, False, "rad"),
    ("init", "clk_sigma"): (1e-6, 1e9, False, ""),
    ("filter", "gate"): (0.0, 1e12, False, ""),
    ("filter", "huber_k"): (0.0, 100.0, False, ""),
    ("run", "reference_undulation"): (-200.0, 200.0, False, "m"),
    ("filter", "cov_rate"): (0.0, 1e5, True, "Hz"),
    ("filter", "clk_h0"): (0.0, 1e-12, True, ""),
    ("filter", "clk_hm2"): (0.0, 1e-12, False, ""),
    ("filter", "instrument_rw"): (0.0, 1e6, False, ""),
    ("filter", "lever_arm"): (-1e3, 1e3, False, "m"),
    ("filter", "nhc_sigma"): (1e-6, 1e3, False, "m/s"),
    ("filter", "nhc_rate"): (0.0, 1e4, True, "Hz"),
    ("filter", "zupt_sigma"): (1e-6, 1e3, False, "m/s"),
    ("filter", "zaru_sigma"): (1e-12, 1.0, False, "rad/s"),
    ("filter", "zupt_rate"): (0.0, 1e4, True, "Hz"),
    ("outage", "start"): (0.0, 1e9, False, "s"),
    ("outage", "length"): (0.0, 1e9, False, "s"),
    ("outage", "period"): (0.0, 1e9, False, "s"),
    ("outage", "count"): (0, 1e6, False, ""),
}


#: section -> keys given all together or not at all
GROUPS: dict[str, tuple[str, ...]] = {
    "outage": ("start", "length", "period", "count"),     # the window pattern
}


def check_groups(fname: str, sections: dict[str, dict], origins: dict | None = None) -> None:
    """Every group of :data:`GROUPS` all given or all absent (see module doc)."""
    for sec, keys in GROUPS.items():
        d = sections.get(sec) or {}
        given = [k for k in keys if k in d]
        if given and len(given) < len(keys):
            missing = [k for k in keys if k not in d]
            raise InputError((origins or {}).get((sec, given[0]), fname), None, f"{sec}.{missing[0]}",
                             f"[{sec}] gives {', '.join(given)} but not {', '.join(missing)}: the keys "
                             f"{', '.join(keys)} go together (all or none)")


def check_ranges(fname: str, sections: dict[str, dict], origins: dict | None = None) -> None:
    """``sections``: section name -> the converted keys given in the file; ``origins``
    (section, key) -> the file that set the key when not ``fname`` (extends chain).
    Then the groups (:func:`check_groups`)."""
    for sec, d in sections.items():
        for key, v in d.items():
            rule = RANGES.get((sec, key))
            if rule is None:
                continue
            lo, hi, lo_open, unit = rule
            vals = v if isinstance(v, tuple) else (v,)
            for x in vals:
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    continue
                ok = math.isfinite(x) and (x > lo if lo_open else x >= lo) and x <= hi
                if not ok:
                    u = f" {unit}" if unit else ""
                    sign = "positive, " if (lo > 0 or (lo == 0 and lo_open)) else \
                        "non-negative, " if lo == 0 else ""
                    raise InputError((origins or {}).get((sec, key), fname), None, f"{sec}.{key}",
                                     f"must be {sign}finite and in {'(' if lo_open else '['}{lo:g}, {hi:g}]{u} "
                                     f"(SI), got {v!r}")
    check_groups(fname, sections, origins)
