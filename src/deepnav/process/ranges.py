"""Value ranges of a processing config, checked by
:func:`deepnav.process.config.load_process_config` after the types and units (SI). The
ranges are the rows of the key table (:mod:`deepnav.scenarios.keys`); this module applies
them and the groups.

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
from ..scenarios.keys import PROCESS, ranges

__all__ = ["RANGES", "GROUPS", "check_ranges", "check_groups"]

# (section, key) -> (lo, hi, lo_open, SI unit shown in the message): the rows of the key
# table (deepnav.scenarios.keys.PROCESS_KEYS) that have a range
RANGES: dict[tuple[str, str], tuple[float, float, bool, str]] = ranges(PROCESS)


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
                    si = "" if unit.startswith("(") else " (SI)"      # "(column unit)": the log's own
                    sign = "positive, " if (lo > 0 or (lo == 0 and lo_open)) else \
                        "non-negative, " if lo == 0 else ""
                    raise InputError((origins or {}).get((sec, key), fname), None, f"{sec}.{key}",
                                     f"must be {sign}finite and in {'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"
                                     f"{si}, got {v!r}")
    check_groups(fname, sections, origins)
