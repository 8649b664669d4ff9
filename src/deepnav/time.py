"""GNSS time.

Absolute time is carried as :class:`GpsTime` (integer GPS week, float seconds of
week) or, in arrays, as integer week plus float seconds of week; never as float
seconds since 1980 (a float of ~1.4e9 s keeps only ~0.2 us). Inside a run, one
processing clock: float seconds since the run epoch ``t0`` (a :class:`GpsTime`).

Time scales: GPST (continuous, epoch 1980-01-06 00:00 UTC); BDT = GPST - 14 s
(epoch 2006-01-01, BDT week 0 = GPS week 1356); GST = GPST (Galileo weeks are
GPS weeks minus 1024, with RINEX writing GAL weeks in the GPS numbering);
UTC = GPST - leap seconds.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass

from .constants import BDT_WEEK_OFFSET, GPS_BDT_OFFSET_S, SECONDS_PER_WEEK

GPS_EPOCH = _dt.datetime(1980, 1, 6)

# (UTC date from which it applies, GPST - UTC in seconds)
_LEAP_TABLE = [
    (_dt.datetime(1981, 7, 1), 1), (_dt.datetime(1982, 7, 1), 2), (_dt.datetime(1983, 7, 1), 3),
    (_dt.datetime(1985, 7, 1), 4), (_dt.datetime(1988, 1, 1), 5), (_dt.datetime(1990, 1, 1), 6),
    (_dt.datetime(1991, 1, 1), 7), (_dt.datetime(1992, 7, 1), 8), (_dt.datetime(1993, 7, 1), 9),
    (_dt.datetime(1994, 7, 1), 10), (_dt.datetime(1996, 1, 1), 11), (_dt.datetime(1997, 7, 1), 12),
    (_dt.datetime(1999, 1, 1), 13), (_dt.datetime(2006, 1, 1), 14), (_dt.datetime(2009, 1, 1), 15),
    (_dt.datetime(2012, 7, 1), 16), (_dt.datetime(2015, 7, 1), 17), (_dt.datetime(2017, 1, 1), 18),
]


def leap_seconds(utc: _dt.datetime) -> int:
    """GPST - UTC (s) at a UTC instant (table to 2017-01-01; no leap second since)."""
    n = 0
    for d, k in _LEAP_TABLE:
        if utc >= d:
            n = k
    return n


@dataclass(frozen=True, order=True)
class GpsTime:
    """An instant in GPST: integer week and float seconds of week in [0, 604800)."""

    week: int
    sow: float

    def __post_init__(self):
        if not (0.0 <= self.sow < SECONDS_PER_WEEK):
            w, s = divmod(self.sow, SECONDS_PER_WEEK)
            object.__setattr__(self, "week", int(self.week + w))
            object.__setattr__(self, "sow", float(s))

    def __add__(self, dt: float) -> "GpsTime":
        return GpsTime(self.week, self.sow + float(dt))

    def __sub__(self, other):
        if isinstance(other, GpsTime):
            return (self.week - other.week) * SECONDS_PER_WEEK + (self.sow - other.sow)
        return GpsTime(self.week, self.sow - float(other))

    @classmethod
    def from_datetime(cls, t: _dt.datetime, scale: str = "gpst") -> "GpsTime":
        """From a calendar instant given in ``scale`` ('gpst', 'utc', 'bdt', 'gst')."""
        if t.tzinfo is not None:
            t = t.astimezone(_dt.timezone.utc).replace(tzinfo=None)
        if scale == "utc":
            t = t + _dt.timedelta(seconds=leap_seconds(t))
        elif scale == "bdt":
            t = t + _dt.timedelta(seconds=GPS_BDT_OFFSET_S)
        elif scale not in ("gpst", "gst"):
            raise ValueError(f"unknown time scale {scale!r}; expected gpst, utc, bdt or gst")
        d = t - GPS_EPOCH
        secs = d.days * 86400 + d.seconds
        week, sow = divmod(secs, SECONDS_PER_WEEK)
        return cls(int(week), float(sow) + d.microseconds * 1e-6)

    def to_datetime(self, scale: str = "gpst") -> _dt.datetime:
        t = GPS_EPOCH + _dt.timedelta(weeks=self.week, seconds=self.sow)
        if scale == "utc":
            return t - _dt.timedelta(seconds=leap_seconds(t - _dt.timedelta(seconds=18)))
        if scale == "bdt":
            return t - _dt.timedelta(seconds=GPS_BDT_OFFSET_S)
        return t


def bdt_to_gpst(week_bdt: int, sow_bdt: float) -> GpsTime:
    """BDT (BDT week, seconds of BDT week) -> GPST."""
    return GpsTime(week_bdt + BDT_WEEK_OFFSET, sow_bdt + GPS_BDT_OFFSET_S)
