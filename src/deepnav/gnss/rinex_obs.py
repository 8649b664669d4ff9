"""RINEX observation reader: versions 2.10/2.11, 3.0x and 4.00-4.02.

Result (:class:`ObsData`): epochs (receiver time tags converted to GPST, integer
week + float seconds of week), epoch flags, the receiver clock offset if written,
and per observation code a dense ``(n_epochs, n_sats)`` float array (NaN where
absent), with loss-of-lock and signal-strength indicators alongside.

* RINEX 2: codes as in the header (``C1 P1 P2 L1 L2 D1 S1 ...``), one list for
  every system; satellite ids normalized to ``'G05'`` (a blank system is GPS).
* RINEX 3: codes per system (``C1C L1C D1C S1C ...``); a code not observed by a
  system is NaN for its satellites.

Units as written: pseudorange m, phase cycles, Doppler Hz, signal strength dB-Hz
(RINEX 3 ``S``) or receiver units (RINEX 2). Events (flags 2-5) are skipped with
their special records; flag 6 (cycle-slip records) is skipped; flags 0 and 1 are
observation epochs (``flag`` keeps the value). Malformed input raises
:class:`~deepnav.gnss.errors.FormatError` naming file, line and field.

Plausibility after parsing (issue 14): the epoch second must be in [0, 61), the flag
in 0-6 (7 and above are undefined), the version one of :data:`SUPPORTED_VERSIONS`;
epochs must increase: an epoch earlier than the previous one is a FormatError, a
repeated time tag is dropped (its records ignored) with one
:class:`ObservationWarning` giving the count and the first line; epochs outside
``TIME OF FIRST OBS`` / ``TIME OF LAST OBS`` (when the header gives them, 1 s
tolerance) are a FormatError, and so is an observation value written as ``nan`` or
``inf``, and a loss-of-lock indicator (LLI, column 15 of a field) that is neither blank
nor a digit 0-7 (RINEX 2/3/4 define bits 0-2 only: 0 loss of lock / cycle slip
possible, 1 half-cycle ambiguity (RINEX 2: opposite wavelength factor), 2 BOC
tracking / anti-spoofing).

Carrier phase ``L`` is in cycles, as written: RINEX 3.05 section 5.2 defines it with
the sign of the range (it grows as the range grows), so ``lambda (L_k - L_{k-1})``
follows ``-lambda D dt`` (:mod:`deepnav.gnss.cycle_slips` checks this on data).
"""
from __future__ import annotations

import datetime as _dt
import math
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..constants import SECONDS_PER_WEEK
from ..io.compressed import read_text
from ..time import GPS_EPOCH, GpsTime
from .errors import FormatError

__all__ = ["ObsData", "ObservationWarning", "read_rinex_obs", "SUPPORTED_VERSIONS"]

#: RINEX observation versions read (2.0x/2.1x, 3.00-3.05, 4.00-4.02: the version 4
#: observation body and the header records read here are those of 3.05)
SUPPORTED_VERSIONS = (2.0, 2.01, 2.1, 2.11, 3.0, 3.01, 3.02, 3.03, 3.04, 3.05, 4.0, 4.01, 4.02)


class ObservationWarning(UserWarning):
    """Observation epochs dropped by the reader (a repeated epoch), counted."""


@dataclass(frozen=True, eq=False)
class ObsData:
    """Observations of one RINEX file (see module doc). ``obs[code]`` (E, S) float;
    ``lli[code]``, ``ssi[code]`` (E, S) int8 (-1 = blank); ``sats`` (S,) ids; ``week``
    (E,) int, ``sow`` (E,) float GPST of the receiver time tags; ``flag`` (E,) int;
    ``rx_clock_s`` (E,) s (NaN if absent); ``obs_types`` per system letter."""

    version: float
    marker: str
    approx_pos_e: np.ndarray
    interval_s: float | None
    obs_types: dict
    time_system: str
    week: np.ndarray
    sow: np.ndarray
    flag: np.ndarray
    rx_clock_s: np.ndarray
    sats: tuple
    obs: dict
    lli: dict
    ssi: dict
    source: str = ""
    header: dict = field(default_factory=dict)

    @property
    def n_epochs(self) -> int:
        return int(self.sow.shape[0])

    def sat_index(self, sat: str) -> int:
        return self.sats.index(sat)

    def times(self) -> list[GpsTime]:
        return [GpsTime(int(w), float(s)) for w, s in zip(self.week, self.sow)]

    def first_of(self, codes) -> tuple[np.ndarray, np.ndarray]:
        """(values (E,S), code index (E,S) into ``codes``, -1 none): per cell the first
        of ``codes`` present, e.g. ``('C1C', 'C1', 'P1')`` for the L1 pseudorange."""
        out = np.full((self.n_epochs, len(self.sats)), np.nan)
        which = np.full(out.shape, -1, dtype=np.int8)
        for i, c in enumerate(codes):
            if c in self.obs:
                a = self.obs[c]
                m = np.isnan(out) & np.isfinite(a)
                out[m] = a[m]
                which[m] = i
        return out, which

    def pseudorange_l1(self):
        """L1 code pseudorange (E,S) m: C1C, C1 (C/A), else P1 / C1W / C1P."""
        return self.first_of(("C1C", "C1", "P1", "C1W", "C1P", "C1X"))[0]

    def doppler_l1(self):
        """L1 Doppler (E,S) Hz: D1C or D1 (NaN if none)."""
        return self.first_of(("D1C", "D1", "D1X", "D1W", "D1P"))[0]

    def snr_l1(self):
        """L1 signal strength (E,S): S1C or S1."""
        return self.first_of(("S1C", "S1", "S1X", "S1W", "S1P"))[0]


def _fnum(s: str, path, lineno, fieldname, default=None):
    t = s.strip()
    if not t:
        if default is not None:
            return default
        raise FormatError(path, lineno, fieldname, "missing value")
    try:
        return float(t.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise FormatError(path, lineno, fieldname, f"expected a number, got {t!r}") from None


def _inum(s: str, path, lineno, fieldname, default=None):
    t = s.strip()
    if not t:
        if default is not None:
            return default
        raise FormatError(path, lineno, fieldname, "missing value")
    try:
        return int(t)
    except ValueError:
        raise FormatError(path, lineno, fieldname, f"expected an integer, got {t!r}") from None


def _to_gpst(t: _dt.datetime, tsys: str) -> tuple[int, float]:
    scale = {"GPS": "gpst", "GAL": "gst", "BDT": "bdt", "UTC": "utc", "GLO": "utc"}.get(tsys, "gpst")
    g = GpsTime.from_datetime(t, scale)
    return g.week, g.sow


def _epoch_dt(y, mo, d, h, mi, sec, path, lineno) -> _dt.datetime:
    if not 0.0 <= sec < 61.0:
        raise FormatError(path, lineno, "epoch second", f"second {sec!r} outside [0, 61)")
    try:
        whole = math.floor(sec)
        frac = sec - whole
        return _dt.datetime(y, mo, d, h, mi) + _dt.timedelta(seconds=whole, microseconds=round(frac * 1e6))
    except (ValueError, OverflowError) as exc:
        raise FormatError(path, lineno, "epoch", f"invalid date/time ({exc})") from None


_SAT_CACHE: dict = {}


def _norm_sat(s: str, path, lineno) -> str:
    v = _SAT_CACHE.get(s)
    if v is not None:
        return v
    v = _norm_sat_parse(s, path, lineno)
    _SAT_CACHE[s] = v
    return v


def _norm_sat_parse(s: str, path, lineno) -> str:
    s3 = s.rjust(3)
    sysc = s3[0] if s3[0] != " " else "G"
    num = s3[1:].strip()
    if not num.isdigit() or sysc not in "GRESCJIM":
        raise FormatError(path, lineno, "satellite", f"bad satellite id {s!r}")
    sid = f"{sysc}{int(num):02d}"
    from .prn import check_prn  # G 1-37, R 1-30, E 1-36, C 1-63, J 1-10 (as SP3)
    check_prn(sid, path, lineno)
    return sid


def _parse_obs_fields(text: str, n: int, path, lineno: int, codes):
    """n 16-character fields of text -> (values, lli, ssi) lists."""
    vals, llis, ssis = [], [], []
    for j in range(n):
        f = text[16 * j:16 * j + 16]
        v = f[:14].strip()
        if v:
            try:
                vals.append(float(v))
            except ValueError:
                raise FormatError(path, lineno, codes[j], f"expected a number, got {v!r}") from None
        else:
            vals.append(math.nan)
        c1 = f[14:15] if len(f) > 14 else " "
        c2 = f[15:16] if len(f) > 15 else " "
        llis.append(int(c1) if c1.isdigit() else -1)
        ssis.append(int(c2) if c2.isdigit() else -1)
    return vals, llis, ssis


def _bulk_parse(texts, nt: int, path, linenos, codes):
    """Parse N records of nt 16-character fields at once -> (vals (N,nt), lli, ssi).

    Fixed-width bytes are viewed as an (N, nt, 16) array; the 14-character values are
    converted by NumPy (blank -> NaN), the LLI/SSI digits by table. A record NumPy
    cannot convert is re-parsed alone by :func:`_parse_obs_fields`, which raises the
    :class:`FormatError` naming its line and field."""
    n = len(texts)
    w = 16 * nt
    if n == 0:
        return np.zeros((0, nt)), np.zeros((0, nt), np.int8), np.zeros((0, nt), np.int8)
    buf = "".join(t[:w].ljust(w) for t in texts).encode("ascii", "replace")
    u = np.frombuffer(buf, np.uint8).reshape(n, nt, 16)
    num = np.ascontiguousarray(u[:, :, :14])
    blank = np.all(num == 32, axis=2)
    sv = num.view("S14").reshape(n, nt)
    sv = np.where(blank, b"nan", sv)
    try:
        vals = sv.astype(float)
    except ValueError:
        for t, ln in zip(texts, linenos):
            _parse_obs_fields(t, nt, path, ln, codes)
        raise FormatError(path, None, "observations", "unparseable observation value") from None
    nonfinite = ~np.isfinite(vals) & ~blank
    if nonfinite.any():
        r, c = (int(v[0]) for v in np.nonzero(nonfinite))
        raise FormatError(path, int(linenos[r]), codes[c], f"observation {sv[r, c].decode().strip()!r} "
                          "is not a finite number")

    def digit(col):
        c = u[:, :, col].astype(np.int16) - 48
        return np.where((c >= 0) & (c <= 9), c, -1).astype(np.int8)
    lli = digit(14)
    bad = (lli > 7) | ((lli < 0) & (u[:, :, 14] != 32))
    if bad.any():
        r, c = (int(v[0]) for v in np.nonzero(bad))
        raise FormatError(path, int(linenos[r]), codes[c], f"loss-of-lock indicator "
                          f"{chr(u[r, c, 14])!r} is not blank or 0-7")
    return vals, lli, digit(15)


class _Builder:
    """Collects epochs and, per observation-type list, the raw record texts."""

    def __init__(self):
        self.times = []      # (week, sow)
        self.flags = []
        self.clk = []
        self.sat_col = {}
        self.groups = {}     # codes tuple -> lists (texts, epochs, satcols, linenos)
        self.dups = []       # lines of dropped repeated epochs
        self.last, self.last_line = -math.inf, None

    def add_epoch(self, t_gpst, flag, clk, path, lineno):
        """Append an epoch; None (dropped) for a repeated time tag. Raises FormatError for
        an epoch before the previous one."""
        tsec = t_gpst[0] * 604800.0 + t_gpst[1]
        if self.times:
            dt = tsec - self.last
            if abs(dt) < 1e-7:
                self.dups.append(lineno)
                return None
            if dt < 0:
                raise FormatError(path, lineno, "epoch", f"epoch goes backwards by {-dt:.3f} s "
                                  f"(previous epoch at line {self.last_line})")
        self.last, self.last_line = tsec, lineno
        self.times.append(t_gpst)
        self.flags.append(flag)
        self.clk.append(clk)
        return len(self.times) - 1

    def col(self, sat):
        c = self.sat_col.get(sat)
        if c is None:
            c = self.sat_col[sat] = len(self.sat_col)
        return c

    def add_text(self, e, sat, codes, text, lineno):
        g = self.groups.get(codes)
        if g is None:
            g = self.groups[codes] = ([], [], [], [])
        g[0].append(text)
        g[1].append(e)
        g[2].append(self.col(sat))
        g[3].append(lineno)

    def build(self, path, all_codes=()):
        order = sorted(self.sat_col, key=lambda s: ("GRECJIS".find(s[0]), s))
        remap = np.array([0] * len(order), dtype=np.int64)
        for new, s in enumerate(order):
            remap[self.sat_col[s]] = new
        E, S = len(self.times), len(order)
        obs, lli, ssi = {}, {}, {}

        def arrays(code):
            if code not in obs:
                obs[code] = np.full((E, S), np.nan)
                lli[code] = np.full((E, S), -1, dtype=np.int8)
                ssi[code] = np.full((E, S), -1, dtype=np.int8)
            return obs[code], lli[code], ssi[code]
        for codes, (texts, eps, cols, lns) in self.groups.items():
            vals, ll, ss = _bulk_parse(texts, len(codes), path, lns, codes)
            ei = np.asarray(eps, dtype=np.int64)
            si = remap[np.asarray(cols, dtype=np.int64)]
            for k, code in enumerate(codes):
                a, la, sa = arrays(code)
                a[ei, si] = vals[:, k]
                la[ei, si] = ll[:, k]
                sa[ei, si] = ss[:, k]
        for c in all_codes:
            arrays(c)
        wk = np.array([w for w, _ in self.times], dtype=np.int64)
        sw = np.array([s for _, s in self.times], dtype=float)
        return (wk, sw, np.array(self.flags, dtype=np.int64), np.array(self.clk, dtype=float),
                tuple(order), obs, lli, ssi)


def _header(lines, path):
    if not lines:
        raise FormatError(path, 1, "RINEX VERSION / TYPE", "empty file")
    first = lines[0]
    if first[60:80].strip() != "RINEX VERSION / TYPE":
        raise FormatError(path, 1, "RINEX VERSION / TYPE", "first line is not a RINEX version line")
    version = _fnum(first[0:9], path, 1, "version")
    ftype = first[20:21]
    if ftype != "O":
        raise FormatError(path, 1, "file type", f"not an observation file (type {ftype!r})")
    if not any(abs(version - v) < 1e-6 for v in SUPPORTED_VERSIONS):
        raise FormatError(path, 1, "version", f"unsupported RINEX version {first[0:9].strip()}; "
                          "expected 2.00-2.11, 3.00-3.05 or 4.00-4.02")
    file_sys = first[40:41].strip() or "G"
    hdr = {"marker": "", "approx": np.full(3, np.nan), "interval": None, "types": {},
           "tsys": {"G": "GPS", "R": "GLO", "E": "GAL", "C": "BDT", "J": "GPS"}.get(file_sys, "GPS")}
    types2: list[str] = []
    n2 = None
    types_line = None
    i = 1
    cur3 = None
    while i < len(lines):
        ln = lines[i]
        label = ln[60:80].strip()
        lineno = i + 1
        if label == "END OF HEADER":
            break
        if label == "MARKER NAME":
            hdr["marker"] = ln[0:60].strip()
        elif label == "APPROX POSITION XYZ":
            hdr["approx"] = np.array([_fnum(ln[14 * k:14 * k + 14], path, lineno, f"APPROX POSITION XYZ[{k}]")
                                      for k in range(3)])
        elif label == "INTERVAL":
            hdr["interval"] = _fnum(ln[0:10], path, lineno, "INTERVAL")
        elif label == "# / TYPES OF OBSERV":
            types_line = lineno
            if n2 is None:
                n2 = _inum(ln[0:6], path, lineno, "# / TYPES OF OBSERV")
            for k in range(9):
                t = ln[6 + 6 * k:12 + 6 * k].strip()
                if t and len(types2) < n2:
                    types2.append(t)
        elif label == "SYS / # / OBS TYPES":
            types_line = lineno
            if ln[0] != " ":
                cur3 = ln[0]
                n3 = _inum(ln[3:6], path, lineno, "SYS / # / OBS TYPES")
                hdr["types"][cur3] = []
                hdr.setdefault("ntypes", {})[cur3] = n3
            elif cur3 is None:
                raise FormatError(path, lineno, "SYS / # / OBS TYPES", "continuation line without a system")
            for k in range(13):
                t = ln[7 + 4 * k:10 + 4 * k].strip()
                if t and len(hdr["types"][cur3]) < hdr["ntypes"][cur3]:
                    hdr["types"][cur3].append(t)
        elif label == "TIME OF FIRST OBS":
            ts = ln[48:51].strip()
            if ts:
                hdr["tsys"] = ts
            hdr["first_obs"] = (_span_time(ln, path, lineno, label), lineno)
        elif label == "TIME OF LAST OBS":
            hdr["last_obs"] = (_span_time(ln, path, lineno, label), lineno)
        i += 1
    else:
        raise FormatError(path, len(lines), "END OF HEADER", "header has no END OF HEADER line")
    if version < 3.0:
        if n2 is None:
            raise FormatError(path, i + 1, "# / TYPES OF OBSERV", "no observation types in the header")
        if len(types2) != n2:
            raise FormatError(path, types_line, "# / TYPES OF OBSERV",
                              f"header announces {n2} types but lists {len(types2)}")
        hdr["types"] = {s: list(types2) for s in "GRESCJI"}
    else:
        if not hdr["types"]:
            raise FormatError(path, i + 1, "SYS / # / OBS TYPES", "no observation types in the header")
        for s, n3 in hdr.get("ntypes", {}).items():
            if len(hdr["types"][s]) != n3:
                raise FormatError(path, types_line, "SYS / # / OBS TYPES",
                                  f"system {s}: {n3} types announced, {len(hdr['types'][s])} listed")
    return version, hdr, i + 1


def _span_time(ln, path, lineno, label) -> _dt.datetime:
    vals = [_inum(ln[6 * k:6 * k + 6], path, lineno, label) for k in range(5)]
    sec = _fnum(ln[30:43], path, lineno, label)
    return _epoch_dt(*vals, sec, path, lineno)


def _check_flag(flag, path, lineno):
    if not 0 <= flag <= 6:
        raise FormatError(path, lineno, "epoch flag", f"epoch flag {flag} is undefined "
                          "(RINEX defines 0-6)")


def _body_v2(lines, start, path, hdr, b: _Builder):
    types = hdr["types"]["G"]
    tkey = tuple(types)
    nt = len(types)
    nlines_per = (nt + 4) // 5
    i = start
    N = len(lines)
    while i < N:
        ln = lines[i]
        lineno = i + 1
        if not ln.strip():
            i += 1
            continue
        if len(ln) < 29:
            raise FormatError(path, lineno, "epoch", f"epoch line too short: {ln!r}")
        flag = _inum(ln[26:29], path, lineno, "epoch flag", default=0)
        nsat = _inum(ln[29:32], path, lineno, "number of satellites", default=0)
        _check_flag(flag, path, lineno)
        if flag > 1:
            if flag == 6:
                # cycle-slip records: the same layout as an epoch, skipped
                nsl = (nsat + 11) // 12
                i += nsl + nsat * nlines_per
            else:
                i += 1 + nsat
            continue
        y = _inum(ln[0:3], path, lineno, "epoch year")
        y += 2000 if y < 80 else 1900 if y < 100 else 0
        mo = _inum(ln[3:6], path, lineno, "epoch month")
        d = _inum(ln[6:9], path, lineno, "epoch day")
        h = _inum(ln[9:12], path, lineno, "epoch hour")
        mi = _inum(ln[12:15], path, lineno, "epoch minute")
        sec = _fnum(ln[15:26], path, lineno, "epoch second")
        t = _epoch_dt(y, mo, d, h, mi, sec, path, lineno)
        clk = _fnum(ln[68:80], path, lineno, "receiver clock offset", default=math.nan) if len(ln) > 68 else math.nan
        sats = []
        sl = ln
        j = 0
        k = i
        while len(sats) < nsat:
            if j == 12:
                k += 1
                if k >= N:
                    raise FormatError(path, k, "satellite list", "file ends inside the satellite list")
                sl = lines[k]
                j = 0
            s = sl[32 + 3 * j:35 + 3 * j]
            if not s.strip():
                raise FormatError(path, k + 1, "satellite list", f"expected {nsat} satellites")
            sats.append(_norm_sat(s, path, k + 1))
            j += 1
        i = k + 1
        _check_span(t, hdr, path, lineno)
        e = b.add_epoch(_to_gpst(t, hdr["tsys"]), flag, clk, path, lineno)
        for sat in sats:
            if i + nlines_per > N:
                raise FormatError(path, N, "observations", f"file ends inside the records of {sat}")
            if e is not None:
                text = lines[i] if nlines_per == 1 else \
                    "".join(lines[i + q][:80].ljust(80) for q in range(nlines_per))
                b.add_text(e, sat, tkey, text, i + 1)
            i += nlines_per


class _Irregular(Exception):
    """Raised inside a fast path: the file needs the careful parser (which then raises,
    warns or reads it as before)."""


_GPS_ORD = _dt.date(1980, 1, 6).toordinal()
_US = 1_000_000
# file time system -> offset to GPST (s); the others (UTC, GLONASS) take the careful path
_FAST_TSYS = {"GPS": 0, "GAL": 0, "BDT": 14}


def _fast_times(fields, hdr, path):
    """(week (E,), sow (E,), tsec (E,)) GPST of epoch fields [(y, mo, d, h, mi, sec)], the
    arithmetic of :func:`_epoch_dt` + :func:`_to_gpst` in integer microseconds (so the
    same floats); raises :class:`_Irregular` for anything the careful path would refuse
    or warn about (invalid date, second outside [0, 61), outside TIME OF FIRST/LAST OBS,
    a repeated or earlier epoch) or treat with leap seconds (UTC time tags)."""
    off = _FAST_TSYS.get(hdr["tsys"])
    if off is None or not fields:
        raise _Irregular
    day_ord = {}
    days = []
    for y, mo, d, *_ in fields:
        k = (y, mo, d)
        o = day_ord.get(k)
        if o is None:
            try:
                o = day_ord[k] = _dt.date(y, mo, d).toordinal() - _GPS_ORD
            except (ValueError, OverflowError):
                raise _Irregular from None
        days.append(o)
    a = np.array([f[3:5] for f in fields], dtype=np.int64)
    sec = np.array([f[5] for f in fields], dtype=float)
    h, mi = a[:, 0], a[:, 1]
    if not (np.all((h >= 0) & (h < 24) & (mi >= 0) & (mi < 60)) and np.all((sec >= 0.0) & (sec < 61.0))):
        raise _Irregular
    whole = np.floor(sec)
    us = np.round((sec - whole) * 1e6).astype(np.int64)        # round(frac * 1e6), half to even
    t_us = ((np.asarray(days, np.int64) * 86400 + h * 3600 + mi * 60 + whole.astype(np.int64))
            * _US + us)                                           # file time scale, from GPS epoch
    for key, bad in (("first_obs", lambda t, lim: t < lim - _US), ("last_obs", lambda t, lim: t > lim + _US)):
        if key in hdr:
            lim = (hdr[key][0] - GPS_EPOCH) // _dt.timedelta(microseconds=1)
            if np.any(bad(t_us, lim)):
                raise _Irregular
    g_us = t_us + off * _US
    secs = g_us // _US
    week = secs // SECONDS_PER_WEEK
    sow = (secs % SECONDS_PER_WEEK).astype(float) + (g_us % _US).astype(float) * 1e-6
    tsec = week * 604800.0 + sow
    if tsec.size > 1:
        dt = np.diff(tsec)
        if np.any((np.abs(dt) < 1e-7) | (dt < 0)):
            raise _Irregular
    return week, sow


def _fast_body_v2(lines, start, path, hdr, b: _Builder) -> bool:
    """The RINEX 2 body of a regular file (observation epochs with flags 0/1, increasing,
    inside the header's span, GPS/GAL/BDT time tags) in one pass with no per-satellite
    calls: the records of an epoch are taken as one slice of lines, the satellite list
    is normalized once per distinct list, and the epoch times are converted all at once
    (:func:`_fast_times`); events (flags 2-6) are skipped as there. Fills ``b`` as
    :func:`_body_v2` would and returns True; returns False, with ``b`` untouched, at the
    first irregularity (an undefined flag, a blank satellite, a short line, a bad
    number, a repeated epoch...), and the caller uses :func:`_body_v2`, which reads,
    warns or refuses the file as before."""
    types = hdr["types"]["G"]
    tkey = tuple(types)
    nlines_per = (len(types) + 4) // 5
    N = len(lines)
    fields, flags, clks = [], [], []
    texts, eps, cols, lns = [], [], [], []
    sat_col = {}
    lists = {}          # satellite-list text -> builder columns
    i = start
    e = 0
    try:
        while i < N:
            ln = lines[i]
            if len(ln) < 32:
                if not ln.strip():
                    i += 1
                    continue
                raise _Irregular
            f, n = ln[26:29], ln[29:32]
            flag = int(f) if f.strip() else 0
            nsat = int(n) if n.strip() else 0
            if 1 < flag <= 6 and nsat >= 0:            # an event: skipped as _body_v2 does
                i += (nsat + 11) // 12 + nsat * nlines_per if flag == 6 else 1 + nsat
                continue
            if not 0 <= flag <= 1 or nsat <= 0:
                raise _Irregular
            y = int(ln[0:3])
            y += 2000 if y < 80 else 1900 if y < 100 else 0
            fields.append((y, int(ln[3:6]), int(ln[6:9]), int(ln[9:12]), int(ln[12:15]),
                           float(ln[15:26])))
            clks.append(_fnum(ln[68:80], path, i + 1, "receiver clock offset", default=math.nan)
                        if len(ln) > 68 else math.nan)
            flags.append(flag)
            nsl = (nsat + 11) // 12
            if i + nsl > N:
                raise _Irregular
            key = ln[32:68] if nsl == 1 else "".join(lines[i + q][32:68].ljust(36) for q in range(nsl))
            key = key[:3 * nsat]
            c = lists.get(key)
            if c is None:
                if len(key) != 3 * nsat:
                    raise _Irregular
                c = []
                for j in range(nsat):
                    s = key[3 * j:3 * j + 3]
                    if not s.strip():
                        raise _Irregular
                    sat = _norm_sat(s, path, i + 1)
                    c.append(sat_col.setdefault(sat, len(sat_col)))
                c = lists[key] = tuple(c)
            i += nsl
            if i + nsat * nlines_per > N:
                raise _Irregular
            if nlines_per == 1:
                texts += lines[i:i + nsat]
                lns += range(i + 1, i + 1 + nsat)
            else:
                for q in range(nsat):
                    k = i + q * nlines_per
                    texts.append("".join(lines[k + r][:80].ljust(80) for r in range(nlines_per)))
                    lns.append(k + 1)
            eps += [e] * nsat
            cols += c
            i += nsat * nlines_per
            e += 1
        week, sow = _fast_times(fields, hdr, path)
    except (_Irregular, ValueError, IndexError):        # FormatError is a ValueError
        return False
    b.times = list(zip(week.tolist(), sow.tolist()))
    b.flags, b.clk, b.sat_col = flags, clks, sat_col
    b.groups = {tkey: (texts, eps, cols, lns)} if texts else {}
    return True


def _body_v3(lines, start, path, hdr, b: _Builder):
    i = start
    N = len(lines)
    tmap = {k: tuple(v) for k, v in hdr["types"].items()}
    while i < N:
        ln = lines[i]
        lineno = i + 1
        if not ln.strip():
            i += 1
            continue
        if not ln.startswith(">"):
            raise FormatError(path, lineno, "epoch", f"expected an epoch line starting with '>', got {ln[:20]!r}")
        flag = _inum(ln[29:32], path, lineno, "epoch flag", default=0)
        nsat = _inum(ln[32:35], path, lineno, "number of satellites", default=0)
        _check_flag(flag, path, lineno)
        if flag > 1:
            i += 1 + nsat
            continue
        y = _inum(ln[2:6], path, lineno, "epoch year")
        mo = _inum(ln[6:9], path, lineno, "epoch month")
        d = _inum(ln[9:12], path, lineno, "epoch day")
        h = _inum(ln[12:15], path, lineno, "epoch hour")
        mi = _inum(ln[15:18], path, lineno, "epoch minute")
        sec = _fnum(ln[18:29], path, lineno, "epoch second")
        t = _epoch_dt(y, mo, d, h, mi, sec, path, lineno)
        clk = _fnum(ln[41:56], path, lineno, "receiver clock offset", default=math.nan) if len(ln) > 41 else math.nan
        _check_span(t, hdr, path, lineno)
        e = b.add_epoch(_to_gpst(t, hdr["tsys"]), flag, clk, path, lineno)
        i += 1
        for _ in range(nsat):
            if i >= N:
                raise FormatError(path, N, "observations", "file ends inside an epoch")
            sl = lines[i]
            sat = _norm_sat(sl[0:3], path, i + 1)
            codes = tmap.get(sat[0])
            if codes is None:
                raise FormatError(path, i + 1, "satellite", f"system {sat[0]} has no SYS / # / OBS TYPES")
            if e is not None:
                b.add_text(e, sat, codes, sl[3:], i + 1)
            i += 1


def _check_span(t, hdr, path, lineno):
    """Epoch ``t`` (datetime, file time system) inside TIME OF FIRST/LAST OBS (+-1 s)."""
    tol = _dt.timedelta(seconds=1)
    if "first_obs" in hdr and t < hdr["first_obs"][0] - tol:
        raise FormatError(path, lineno, "epoch", f"epoch {t:%Y-%m-%d %H:%M:%S} is before TIME OF "
                          f"FIRST OBS {hdr['first_obs'][0]:%Y-%m-%d %H:%M:%S} (line "
                          f"{hdr['first_obs'][1]})")
    if "last_obs" in hdr and t > hdr["last_obs"][0] + tol:
        raise FormatError(path, lineno, "epoch", f"epoch {t:%Y-%m-%d %H:%M:%S} is after TIME OF "
                          f"LAST OBS {hdr['last_obs'][0]:%Y-%m-%d %H:%M:%S} (line "
                          f"{hdr['last_obs'][1]})")


def read_rinex_obs(path) -> ObsData:
    """Read a RINEX 2.10/2.11 or 3.0x observation file (see module doc).

    Raises :class:`FormatError` (file, line, field) on malformed content and
    OSError if the file cannot be read."""
    lines = read_text(path).splitlines()
    version, hdr, start = _header(lines, path)
    b = _Builder()
    if version < 3.0:
        if not _fast_body_v2(lines, start, path, hdr, b):
            _body_v2(lines, start, path, hdr, b)
    else:
        _body_v3(lines, start, path, hdr, b)
    if b.dups:
        warnings.warn(f"{os.path.basename(str(path))}: {len(b.dups)} repeated epoch(s) dropped "
                      f"(first at line {b.dups[0]}; the first occurrence is kept)",
                      ObservationWarning, stacklevel=2)
    wk, sw, fl, clk, sats, obs, lli, ssi = b.build(
        path, sorted({c for v in hdr["types"].values() for c in v}))
    types = {k: tuple(v) for k, v in hdr["types"].items()}
    return ObsData(version, hdr["marker"], hdr["approx"], hdr["interval"], types, hdr["tsys"],
                   wk, sw, fl, clk, sats, obs, lli, ssi, str(path),
                   {k: v for k, v in hdr.items() if k not in ("types", "ntypes")})
