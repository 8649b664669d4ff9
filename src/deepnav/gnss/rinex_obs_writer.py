"""RINEX 3.05 observation writer for a simulated :class:`~deepnav.gnss.observables.ObservationTable`
(issue 20), so simulated data can be fed to ``deepnav spp`` / ``deepnav process``.

Per satellite system, the signal the simulator models (``deepnav.gnss.carrier_sim``):

======  ======================  ========================
system  signal                  codes written
======  ======================  ========================
G, J    L1 C/A, 1575.42 MHz     ``C1C L1C D1C S1C``
E       E1, 1575.42 MHz         ``C1C L1C D1C S1C``
C       B1I, 1561.098 MHz       ``C2I L2I D2I S2I``
======  ======================  ========================

``C`` = ``pr_m`` (m); ``L`` = ``adr_m / lambda`` (cycles; only when the table has the
phase columns), with the table's ``lli`` as the RINEX LLI (blank for 0); ``D`` =
``-prr_m_s / lambda`` (Hz, positive approaching: ``dL/dt = -D``); ``S`` = ``cn0_dbhz``
(dB-Hz, ``SIGNAL STRENGTH UNIT DBHZ``). Every value also gets the RINEX 3 signal strength
indicator ``SSI = min(max(floor(C/N0 / 6), 1), 9)``. Values F14.3 (1e-3 m, cycles, Hz,
dB-Hz); a value that does not fit (|x| >= 1e10) raises ValueError.

Time tags: the **receiver** time tags ``t0 + t_rx_clock_s`` (the true reception instant
plus the receiver clock bias ``dt_r``), in GPST, F11.7 s (0.1 us), as a receiver writes
them: the pseudorange is then ``c (t_tag - t_transmit)`` as RINEX defines it. The
receiver clock offset field of the epoch line is left blank (not applied). Header:
``APPROX POSITION XYZ`` only when given (optional for moving platforms), ``ANTENNA:
DELTA H/E/N`` zero, ``SYS / PHASE SHIFT`` of each phase code with a blank correction
(the simulated phase has no signal-dependent cycle shift), ``TIME OF FIRST / LAST OBS``
in GPS time. :func:`observation_data` builds the same content in memory as the
:class:`~deepnav.gnss.rinex_obs.ObsData` the reader returns for the file (full
precision instead of the file's 1e-3 and 0.1 us, the reader keeping 1 us).
"""
from __future__ import annotations

import datetime as _dt
import math
import os

import numpy as np

from ..constants import C_LIGHT, SECONDS_PER_WEEK
from ..io.atomic import atomic_write
from ..time import GPS_EPOCH, GpsTime
from .carrier_sim import carrier_frequency_hz
from .rinex_obs import ObsData

__all__ = ["RINEX_CODES", "observation_data", "write_rinex_obs"]

#: system -> (code, phase, Doppler, strength) codes written
RINEX_CODES = {"G": ("C1C", "L1C", "D1C", "S1C"), "E": ("C1C", "L1C", "D1C", "S1C"),
               "J": ("C1C", "L1C", "D1C", "S1C"), "C": ("C2I", "L2I", "D2I", "S2I")}
_SYS_ORDER = "GRECJIS"          # the reader's satellite order


def _epochs(table):
    """(row epoch index (M,), first row of each epoch (E,), receiver time tags (E,) as
    (week, sow)) of a table sorted by epoch."""
    k = np.asarray(table["k"])
    if k.size and np.any(np.diff(k) < 0):
        raise ValueError("observation table not sorted by epoch (column 'k')")
    uk, first, inv = np.unique(k, return_index=True, return_inverse=True)
    t_rx = np.asarray(table["t_rx_clock_s"], dtype=float)[first]
    tags = [GpsTime(table.t0.week, table.t0.sow + float(x)) for x in t_rx]
    return inv, first, tags


def _codes(table, sats) -> dict:
    """system -> the codes written for it (no phase code without phase columns)."""
    phase = "adr_m" in table.columns
    out = {}
    for s in sorted({x[0] for x in sats}, key=_SYS_ORDER.find):
        if s not in RINEX_CODES:
            raise ValueError(f"RINEX writer: system {s!r} ({next(x for x in sats if x[0] == s)}) not "
                             "supported (GPS, Galileo, QZSS, BeiDou)")
        c = RINEX_CODES[s]
        out[s] = c if phase else (c[0], c[2], c[3])
    return out


def _ssi(cn0) -> np.ndarray:
    c = np.asarray(cn0, dtype=float)
    return np.where(np.isfinite(c), np.clip(np.floor(np.nan_to_num(c) / 6.0), 1, 9), -1).astype(np.int8)


def _values(table) -> tuple:
    """(values, lli, ssi): per row, observation kind ('C', 'L', 'D', 'S') -> value (M,)
    for the row's system; lli (M,) int8 of the phase (-1 blank); ssi (M,) int8."""
    sat = np.asarray(table["sat"]).astype(str)
    lam = np.array([C_LIGHT / carrier_frequency_hz(s) for s in sat]) if sat.size else np.zeros(0)
    v = {"C": np.asarray(table["pr_m"], dtype=float), "D": -np.asarray(table["prr_m_s"], dtype=float) / lam,
         "S": np.asarray(table["cn0_dbhz"], dtype=float)}
    lli = np.full(sat.size, -1, np.int8)
    if "adr_m" in table.columns:
        v["L"] = np.asarray(table["adr_m"], dtype=float) / lam
        ll = np.asarray(table["lli"]).astype(np.int8)
        lli = np.where(ll > 0, ll, -1).astype(np.int8)
    return v, lli, _ssi(table["cn0_dbhz"])


def observation_data(table, marker: str = "SIM") -> ObsData:
    """The :class:`~deepnav.gnss.rinex_obs.ObsData` of the file :func:`write_rinex_obs`
    writes, at full precision (module doc): ``week``/``sow`` the receiver time tags
    (GPST), satellites in the reader's order, one (E, S) array per code."""
    sat = np.asarray(table["sat"]).astype(str)
    inv, first, tags = _epochs(table)
    sats = tuple(sorted(set(sat.tolist()), key=lambda s: (_SYS_ORDER.find(s[0]), s)))
    codes = _codes(table, sats)
    E, S = len(first), len(sats)
    col = {s: j for j, s in enumerate(sats)}
    j = np.array([col[s] for s in sat], dtype=np.int64)
    vals, lli, ssi = _values(table)
    all_codes = sorted({c for cs in codes.values() for c in cs})
    obs = {c: np.full((E, S), np.nan) for c in all_codes}
    llis = {c: np.full((E, S), -1, np.int8) for c in all_codes}
    ssis = {c: np.full((E, S), -1, np.int8) for c in all_codes}
    sysv = np.array([s[0] for s in sat])
    for s, cs in codes.items():
        m = sysv == s
        for c in cs:
            obs[c][inv[m], j[m]] = vals[c[0]][m]
            ssis[c][inv[m], j[m]] = ssi[m]
            if c[0] == "L":
                llis[c][inv[m], j[m]] = lli[m]
    interval = _interval(table, first)
    return ObsData(version=3.05, marker=marker, approx_pos_e=np.full(3, np.nan), interval_s=interval,
                   obs_types={s: tuple(c) for s, c in codes.items()}, time_system="GPS",
                   week=np.array([t.week for t in tags], dtype=np.int64),
                   sow=np.array([t.sow for t in tags], dtype=float), flag=np.zeros(E, np.int64),
                   rx_clock_s=np.full(E, np.nan), sats=sats, obs=obs, lli=llis, ssi=ssis,
                   source="<simulation>")


def _interval(table, first) -> float | None:
    t = np.asarray(table["t_s"], dtype=float)[first]
    return float(np.median(np.diff(t))) if t.size > 1 else None


def _calendar(t: GpsTime) -> tuple:
    """(year, month, day, hour, minute, second) of a GPST instant, the second rounded
    to 0.1 us without ever reaching 60 (integer ticks)."""
    ticks = int(round(t.sow * 1e7)) + t.week * int(SECONDS_PER_WEEK) * 10 ** 7
    days, rem = divmod(ticks, 86400 * 10 ** 7)
    d = GPS_EPOCH + _dt.timedelta(days=days)
    h, rem = divmod(rem, 3600 * 10 ** 7)
    mi, rem = divmod(rem, 60 * 10 ** 7)
    return d.year, d.month, d.day, h, mi, rem / 1e7


def _hl(content: str, label: str) -> str:
    if len(content) > 60:
        raise ValueError(f"RINEX header {label!r}: {content!r} longer than 60 characters")
    return f"{content:<60}{label}"


def _span(label: str, t: GpsTime) -> str:
    y, mo, d, h, mi, sec = _calendar(t)
    return _hl(f"{y:6d}{mo:6d}{d:6d}{h:6d}{mi:6d}{sec:13.7f}     GPS", label)


def _header(codes, tags, interval, marker, approx_pos_e, created, comment) -> list:
    systems = list(codes)
    sysc = systems[0] if len(systems) == 1 else "M"
    name = {"G": "GPS", "E": "GALILEO", "C": "BEIDOU", "J": "QZSS", "M": "MIXED"}[sysc]
    created = created or _dt.datetime.now(_dt.timezone.utc).replace(tzinfo=None)
    from .. import __version__
    h = [_hl(f"{'3.05':>9}{'':11}{'OBSERVATION DATA':<20}{sysc}: {name}", "RINEX VERSION / TYPE"),
         _hl(f"{'deepnav ' + __version__:<20}{'deepnav':<20}{created:%Y%m%d %H%M%S} UTC", "PGM / RUN BY / DATE")]
    for line in comment:
        h.append(_hl(line[:60], "COMMENT"))
    h += [_hl(marker[:60], "MARKER NAME"), _hl("NON_GEODETIC", "MARKER TYPE"),
          _hl(f"{'deepnav':<20}{'simulation':<40}", "OBSERVER / AGENCY"),
          _hl(f"{'0':<20}{'DEEPNAV SIMULATOR':<20}{__version__:<20}", "REC # / TYPE / VERS"),
          _hl(f"{'0':<20}{'NONE':<20}", "ANT # / TYPE")]
    if approx_pos_e is not None:
        h.append(_hl("".join(f"{float(x):14.4f}" for x in approx_pos_e), "APPROX POSITION XYZ"))
    h.append(_hl(f"{0.0:14.4f}{0.0:14.4f}{0.0:14.4f}", "ANTENNA: DELTA H/E/N"))
    for s, cs in codes.items():
        h.append(_hl(f"{s}  {len(cs):3d}" + "".join(f" {c}" for c in cs), "SYS / # / OBS TYPES"))
    h.append(_hl("DBHZ", "SIGNAL STRENGTH UNIT"))
    if interval is not None:
        h.append(_hl(f"{interval:10.3f}", "INTERVAL"))
    h += [_span("TIME OF FIRST OBS", tags[0]), _span("TIME OF LAST OBS", tags[-1])]
    for s, cs in codes.items():
        for c in cs:
            if c[0] == "L":
                h.append(_hl(f"{s} {c}", "SYS / PHASE SHIFT"))
    h.append(_hl("", "END OF HEADER"))
    return h


def _field(v: float, lli: int, ssi: int, where) -> str:
    if not math.isfinite(v):
        return " " * 16
    if abs(v) >= 1e10:
        raise ValueError(f"RINEX writer: {where}: value {v!r} does not fit a F14.3 field")
    return f"{v:14.3f}{lli if lli > 0 else ' '}{ssi if ssi > 0 else ' '}"


def write_rinex_obs(table, path, marker: str = "SIM", approx_pos_e=None,
                    created: _dt.datetime | None = None, comment=()) -> None:
    """Write ``table`` (an ObservationTable, rows sorted by epoch) as a RINEX 3.05
    observation file at ``path`` (atomically; module doc for the content).
    ``approx_pos_e`` (3,) m ECEF for ``APPROX POSITION XYZ`` (None: omitted); ``created``
    the UTC date of ``PGM / RUN BY / DATE`` (None: now); ``comment`` lines."""
    if len(table) == 0:
        raise ValueError("RINEX writer: the observation table has no rows")
    sat = np.asarray(table["sat"]).astype(str)
    inv, first, tags = _epochs(table)
    codes = _codes(table, sorted(set(sat.tolist())))
    vals, lli, ssi = _values(table)
    lines = _header(codes, tags, _interval(table, first), marker, approx_pos_e, created,
                    ("simulated by deepnav; epochs = receiver time tags t + dt_r",) + tuple(comment))
    bounds = list(first) + [sat.size]
    for e, tag in enumerate(tags):
        y, mo, d, h, mi, sec = _calendar(tag)
        rows = range(bounds[e], bounds[e + 1])
        lines.append(f"> {y:4d} {mo:02d} {d:02d} {h:02d} {mi:02d}{sec:11.7f}  0{len(rows):3d}")
        for r in rows:
            s = sat[r]
            where = f"{tag.week}/{tag.sow:.3f} {s}"
            fields = "".join(_field(float(vals[c[0]][r]), int(lli[r]) if c[0] == "L" else -1, int(ssi[r]), where)
                             for c in codes[s[0]])
            lines.append((s + fields).rstrip())
    with atomic_write(os.fspath(path), "w") as f:
        f.write("\n".join(lines) + "\n")
