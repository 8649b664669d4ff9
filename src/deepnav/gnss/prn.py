"""Satellite-number ranges of the observation-type files (SP3, RINEX clock and
observation files), kept apart from :mod:`deepnav.gnss.sp3` so that the RINEX
observation reader checks ids without importing the SP3 reader."""
from __future__ import annotations

from .errors import FormatError

__all__ = ["PRN_RANGE", "check_prn"]

#: PRN range per system letter (inclusive); L (LEO) and others unchecked
PRN_RANGE = {"G": (1, 37), "R": (1, 30), "E": (1, 36), "C": (1, 63), "J": (1, 10),
             "S": (20, 158), "I": (1, 14)}


def check_prn(sid: str, path, lineno, field="satellite"):
    """Raise FormatError if ``sid`` ('G05') has a PRN outside its system's range."""
    rng = PRN_RANGE.get(sid[0])
    if rng is not None and not rng[0] <= int(sid[1:]) <= rng[1]:
        raise FormatError(path, lineno, field, f"satellite {sid}: PRN outside "
                          f"{rng[0]}-{rng[1]} for system {sid[0]}")
