"""Plausibility checks of broadcast ephemeris records after parsing (issue 14).

A record that parses but carries a value no GPS / Galileo / BeiDou satellite can
broadcast (a non-finite number, an orbit outside the system's shell, a harmonic
correction beyond its ICD bit range, a week that disagrees with the record's own
epoch, a PRN outside the system's range) is *dropped* by the reader with a counted
:class:`~deepnav.gnss.errors.EphemerisScreeningWarning` naming file and line; a file
left with no usable record is a :class:`~deepnav.gnss.errors.FormatError`.

Bounds (SI: m^0.5, rad, rad/s, s, s/s, s/s^2, m). The harmonic-correction, rate and
clock bounds come from the broadcast word sizes (IS-GPS-200 Table 20-III, Galileo OS
SIS ICD Table 60, BDS-SIS-ICD-B1I 3.0 Table 5-8: e.g. Cus is 16 bits x 2^-29 rad, so
|Cus| <= 2^15 2^-29 = 6.1e-5 rad; BeiDou 18 bits x 2^-31 gives the same). Cuc, Cus,
Cic, Cis use that exact maximum (+0.1 %); the other bounds are rounded up by a factor
of ~1.6 or more; the orbit bands come from the constellations:

======== ================================= ============ =================
system   sqrt(A) band (m^0.5)              e            i0 (deg)
======== ================================= ============ =================
GPS      5000-5300 (A = 26 560 km)         [0, 0.1)     [45, 65]
Galileo  5250-5500 (29 600 km; E14/E18 ecc) [0, 0.2)    [45, 65]
BeiDou   5200-5350 MEO, 6400-6600 IGSO/GEO [0, 0.1)     [0, 65]
======== ================================= ============ =================

Real eccentricities are < 0.03 except Galileo E14/E18 (0.16, hence 0.2). A record
with e and Cus swapped (e ~ 1e-6, Cus ~ 0.01 rad) fails the Cus bound when the true
e > 6.1e-5 (the smallest e in the shared files is 9.8e-5), or the e >= 0 test when
the true Cus < 0.
"""
from __future__ import annotations

import math

__all__ = ["PRN_RANGE", "check_record"]

#: valid PRN per system (inclusive)
PRN_RANGE = {"G": (1, 32), "E": (1, 36), "C": (1, 63)}
_SQRT_A = {"G": ((5000.0, 5300.0),), "E": ((5250.0, 5500.0),),
           "C": ((5200.0, 5350.0), (6400.0, 6600.0))}
_E_MAX = {"G": 0.1, "E": 0.2, "C": 0.1}
_I0_DEG = {"G": (45.0, 65.0), "E": (45.0, 65.0), "C": (0.0, 65.0)}
_IOD_MAX = {"G": 255, "E": 1023, "C": 255}
#: largest broadcastable angular harmonic correction (rad): GPS/Galileo 16 bits x 2^-29,
#: BeiDou 18 bits x 2^-31 -- both 2^-14 = 6.1035e-5 rad -- plus 0.1 %
_C_MAX = 2.0 ** -14 * 1.001
# |value| bounds: (record key, RINEX field name, bound, unit)
_ABS = (
    ("cuc", "Cuc", _C_MAX, "rad"), ("cus", "Cus", _C_MAX, "rad"),
    ("cic", "Cic", _C_MAX, "rad"), ("cis", "Cis", _C_MAX, "rad"),
    ("crc", "Crc", 2100.0, "m"), ("crs", "Crs", 2100.0, "m"),
    ("delta_n", "delta_n", 5e-8, "rad/s"), ("idot", "IDOT", 1e-8, "rad/s"),
    ("omega_dot", "OMEGA_DOT", 1e-6, "rad/s"),
    ("m0", "M0", 2 * math.pi + 1e-6, "rad"), ("omega", "omega", 2 * math.pi + 1e-6, "rad"),
    ("omega0", "OMEGA0", 2 * math.pi + 1e-6, "rad"),
    ("af0", "af0", 1e-2, "s"), ("af1", "af1", 1e-7, "s/s"), ("af2", "af2", 1e-12, "s/s^2"),
    ("tgd", "TGD", 1e-6, "s"),
)
# fields that must be finite (key -> RINEX name); tgd2 may be NaN (absent)
_FINITE = {"sqrt_a": "sqrtA", "e": "e", "i0": "i0", "omega0": "OMEGA0", "omega": "omega",
           "m0": "M0", "delta_n": "delta_n", "omega_dot": "OMEGA_DOT", "idot": "IDOT",
           "cuc": "Cuc", "cus": "Cus", "crc": "Crc", "crs": "Crs", "cic": "Cic", "cis": "Cis",
           "af0": "af0", "af1": "af1", "af2": "af2", "toe_sys": "toe", "tgd": "TGD",
           "health": "SV health", "iode": "IODE", "iodc": "IODC", "week": "week",
           "fit_interval_s": "fit interval"}


def check_record(rec: dict, toc_week: int | None = None) -> tuple[str, str] | None:
    """None if the record is plausible, else ``(field, reason)`` of the first failure.

    ``rec`` holds the parsed values (keys as in :class:`NavigationData`, plus ``week``
    = the week field as broadcast on the GPS week scale, and raw floats for
    ``health``, ``iode``, ``iodc``); ``toc_week`` the GPS week of the record's epoch
    (the week field must be within one week of it)."""
    s = rec["system"]
    prn = rec["prn"]
    lo, hi = PRN_RANGE[s]
    if not lo <= prn <= hi:
        return "PRN", f"PRN {prn} outside {lo}-{hi} for system {s}"
    for k, name in _FINITE.items():
        v = rec.get(k)
        if v is not None and not math.isfinite(v):
            return name, f"{name} = {v!r} is not a finite number"
    bands = _SQRT_A[s]
    if not any(a <= rec["sqrt_a"] <= b for a, b in bands):
        txt = " or ".join(f"{a:.0f}-{b:.0f}" for a, b in bands)
        return "sqrtA", f"sqrt(A) = {rec['sqrt_a']!r} m^0.5 outside the {s} band {txt}"
    if not 0.0 <= rec["e"] < _E_MAX[s]:
        return "e", f"eccentricity {rec['e']!r} outside [0, {_E_MAX[s]})"
    i_lo, i_hi = _I0_DEG[s]
    i_deg = math.degrees(rec["i0"])
    if not i_lo <= i_deg <= i_hi:
        return "i0", f"inclination {i_deg:.3f} deg outside [{i_lo:.0f}, {i_hi:.0f}] deg"
    for k, name, bound, unit in _ABS:
        v = rec[k]
        if abs(v) > bound:
            return name, f"|{name}| = {abs(v):.4g} {unit} exceeds {bound:.3g} {unit}"
    for k in ("health", "iode", "iodc"):
        v = rec[k]
        if v != int(v) or abs(v) > 2 ** 31:
            return _FINITE[k], f"{_FINITE[k]} = {v!r} is not an integer"
    iod_max = _IOD_MAX[s]
    if not 0 <= rec["iode"] <= iod_max:
        return "IODE", f"issue of data {rec['iode']:.0f} outside 0-{iod_max}"
    if s == "G":
        if not 0 <= rec["iodc"] <= 1023:
            return "IODC", f"IODC {rec['iodc']:.0f} outside 0-1023"
        if int(rec["iodc"]) % 256 != int(rec["iode"]):
            return "IODE", (f"IODE {rec['iode']:.0f} differs from the 8 low bits of IODC "
                            f"{rec['iodc']:.0f} ({int(rec['iodc']) % 256})")
    if rec["health"] < 0:
        return "SV health", f"negative health {rec['health']:.0f}"
    if toc_week is not None and abs(rec["week"] - toc_week) > 1:
        return "week", (f"week {rec['week']:.0f} (GPS scale) disagrees with the record epoch "
                        f"(GPS week {toc_week})")
    return None


def _gpst_text(t_abs: float) -> str:
    import datetime as _dt

    from ..time import GPS_EPOCH
    return (GPS_EPOCH + _dt.timedelta(seconds=float(t_abs))).strftime("%Y-%m-%d %H:%M:%S")


def check_coverage(nav, week, sow, nav_path, obs_path) -> int:
    """Number of epochs (GPST ``week`` (E,), ``sow`` (E,)) inside the fit interval of a
    usable record of ``nav`` (a :class:`~deepnav.gnss.ephemeris.NavigationData`).

    Raises :class:`~deepnav.gnss.errors.FormatError` naming the navigation file when
    none is: ``"no ephemeris covers the observation epochs (nav span ..., obs span
    ...)"`` with both spans in GPST -- a navigation file of another day."""
    import os

    import numpy as np

    from .errors import FormatError
    t = np.asarray(week, dtype=float) * 604800.0 + np.asarray(sow, dtype=float)
    u = np.asarray(nav.usable, dtype=bool)
    if t.size == 0:
        return 0
    toe = nav.toe_week[u] * 604800.0 + nav.toe_sow[u]
    half = 0.5 * nav.fit_interval_s[u]
    lo, hi = np.sort(toe - half), np.sort(toe + half)
    if lo.size:
        # epoch covered if some window [lo_j, hi_j] contains it: windows started before
        # minus windows ended before
        started = np.searchsorted(lo, t, side="right")
        ended = np.searchsorted(hi, t, side="left")
        n = int(np.count_nonzero(started > ended))
    else:
        n = 0
    if n == 0:
        span = (f"{_gpst_text(lo.min())} - {_gpst_text(hi.max())}" if lo.size else "empty")
        raise FormatError(nav_path, None, None,
                          f"no ephemeris covers the observation epochs of "
                          f"{os.path.basename(str(obs_path))} (nav span {span}, obs span "
                          f"{_gpst_text(t.min())} - {_gpst_text(t.max())} GPST)")
    return n
