"""SP3 precise orbit reader (SP3-a, -c, -d) and Lagrange interpolation.

Positions are read in km and returned in m (ECEF of the product's frame, e.g. IGS05,
IGS20 -- satellite centre of mass); clocks in microseconds are returned in s.
``999999.999999`` (clock) and ``0.000000`` / ``999999.999999`` (coordinates) mark
missing values and become NaN. Epochs are converted to GPST from the file's time
system (GPS, GAL = GPST; BDT = GPST - 14 s; TAI = GPST + 19 s; UTC = GPST - leap s).

Interpolation (:meth:`Sp3Orbit.interpolate`): for each query epoch a window of
``order + 1`` consecutive samples centred on it (shifted inwards at the ends of the
file) gives the Lagrange polynomial of degree ``order``::

    p(t) = sum_j p_j l_j(t),   l_j(t) = prod_{m != j} (t - t_m) / (t_j - t_m)
    p'(t) = sum_j p_j l_j'(t), l_j'(t) = sum_{k != j} 1/(t_j - t_k)
                                          prod_{m != j,k} (t - t_m) / (t_j - t_m)

Clocks are interpolated linearly between the neighbouring samples (clock noise
makes high-degree polynomials overshoot). Queries outside the sample span, or whose
window holds a missing sample, are NaN. Positions are in the ECEF frame at the
query epoch (no Sagnac or light-time handling here).

Plausibility after parsing (issue 14), each a :class:`FormatError` naming line and
field: a coordinate or clock that is not a finite number, a satellite distance from
the geocentre outside 6 000-60 000 km (non-missing values), a clock beyond
+-1e5 us, an epoch second outside [0, 61), epochs that go backwards, a satellite not
in the header list or with a PRN outside its system's range, a file without the
``EOF`` line (truncated). A repeated epoch block or position record is dropped when
it repeats the values exactly and refused (naming both lines) when it conflicts.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass

import numpy as np

from ..constants import GPS_BDT_OFFSET_S, SECONDS_PER_WEEK
from ..io.compressed import read_text
from ..time import GPS_EPOCH, leap_seconds
from .errors import FormatError
from .prn import PRN_RANGE, check_prn  # noqa: F401  (PRN_RANGE re-exported: its old home)

_MISSING_CLK_US = 999999.0
_R_MIN_KM, _R_MAX_KM = 6000.0, 60000.0


def _f(text, path, lineno, field):
    t = text.strip()
    try:
        return float(t)
    except ValueError:
        raise FormatError(path, lineno, field, f"expected a number, got {t!r}") from None


def _i(text, path, lineno, field):
    t = text.strip()
    try:
        return int(t)
    except ValueError:
        raise FormatError(path, lineno, field, f"expected an integer, got {t!r}") from None


@dataclass(frozen=True)
class Sp3State:
    """pos_e (N,3) m, vel_e (N,3) m/s, clk_s (N,) s, valid (N,) bool (position)."""

    pos_e: np.ndarray
    vel_e: np.ndarray
    clk_s: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True, eq=False)
class Sp3Orbit:
    """Precise orbit samples. ``sats`` (S,) ids like 'G01'; ``week`` (K,) int and
    ``sow`` (K,) float GPST of each epoch; ``pos_e`` (S, K, 3) m; ``clk_s`` (S, K) s
    (NaN = missing); ``version`` ('a', 'c', 'd'); ``frame`` (coordinate system label);
    ``time_system`` (as written in the file)."""

    sats: tuple
    week: np.ndarray
    sow: np.ndarray
    pos_e: np.ndarray
    clk_s: np.ndarray
    version: str = "c"
    frame: str = ""
    time_system: str = "GPS"
    source: str = ""

    def __post_init__(self):
        object.__setattr__(self, "_index", {s: i for i, s in enumerate(self.sats)})

    @property
    def interval_s(self) -> float:
        """Median sample interval (s)."""
        t = self._t(int(self.week[0]))
        return float(np.median(np.diff(t))) if len(t) > 1 else float("nan")

    def _t(self, week: int) -> np.ndarray:
        return (self.week - week) * float(SECONDS_PER_WEEK) + self.sow

    def _row(self, sat: str) -> int:
        try:
            return self._index[sat]
        except KeyError:
            raise KeyError(f"satellite {sat!r} not in SP3 file {self.source!r}") from None

    def interpolate(self, sat: str, week: int, sow, order: int = 10):
        """Position (N,3) m and clock (N,) s of ``sat`` at GPST (week, sow (N,))."""
        st = self.state(sat, week, sow, order=order, velocity=False)
        return st.pos_e, st.clk_s

    def state(self, sat: str, week: int, sow, order: int = 10,
              velocity: bool = True) -> Sp3State:
        """Position, velocity (derivative of the Lagrange polynomial) and clock."""
        row = self._row(sat)
        tq = np.atleast_1d(np.asarray(sow, dtype=np.float64))
        t = self._t(int(week))
        K = len(t)
        npts = min(order + 1, K)
        pos = np.full((tq.size, 3), np.nan)
        vel = np.full((tq.size, 3), np.nan)
        inside = (tq >= t[0] - 1e-9) & (tq <= t[-1] + 1e-9)
        if npts >= 2 and inside.any():
            q = tq[inside]
            i = np.searchsorted(t, q)  # t[i-1] < q <= t[i]
            start = np.clip(i - (npts // 2), 0, K - npts)
            win = start[:, None] + np.arange(npts)[None, :]          # (n, p)
            tw = t[win]
            h = self.interval_s
            x = (q[:, None] - tw) / h                                  # (n, p) scaled
            dj = (tw[:, :, None] - tw[:, None, :]) / h                 # (n, p, p)
            eye = np.eye(npts, dtype=bool)[None]
            dj = np.where(eye, 1.0, dj)
            num = np.where(eye, 1.0, x[:, None, :])                    # (n, p, p): row j, col m
            ratio = num / dj
            basis = np.prod(ratio, axis=2)                             # l_j(t)
            pw = self.pos_e[row][win]                                  # (n, p, 3)
            p_int = np.einsum("np,npk->nk", basis, pw)
            ok = np.all(np.isfinite(pw), axis=(1, 2))
            p_int[~ok] = np.nan
            pos[inside] = p_int
            if velocity:
                dbasis = np.zeros_like(basis)
                for k in range(npts):
                    # terms with m = k removed from the product, times 1/(t_j - t_k)
                    r2 = ratio.copy()
                    r2[:, :, k] = 1.0
                    term = np.prod(r2, axis=2) / dj[:, :, k]
                    term[:, k] = 0.0
                    dbasis += term
                v_int = np.einsum("np,npk->nk", dbasis, pw) / h
                v_int[~ok] = np.nan
                vel[inside] = v_int
        clk = self._clock(row, t, tq)
        return Sp3State(pos, vel, clk, np.all(np.isfinite(pos), axis=1))

    def _clock(self, row, t, tq):
        c = self.clk_s[row]
        out = np.full(tq.shape, np.nan)
        if len(t) < 2:
            return out
        i = np.clip(np.searchsorted(t, tq), 1, len(t) - 1)
        t0, t1 = t[i - 1], t[i]
        w = (tq - t0) / (t1 - t0)
        val = c[i - 1] * (1.0 - w) + c[i] * w
        ok = (tq >= t[0] - 1e-9) & (tq <= t[-1] + 1e-9)
        out[ok] = val[ok]
        return out


def _epoch_gpst(fields, path, lineno, tsys: str, ) -> tuple[int, float]:
    y = _i(fields[0], path, lineno, "epoch year")
    mo = _i(fields[1], path, lineno, "epoch month")
    d = _i(fields[2], path, lineno, "epoch day")
    hh = _i(fields[3], path, lineno, "epoch hour")
    mi = _i(fields[4], path, lineno, "epoch minute")
    sec = _f(fields[5], path, lineno, "epoch second")
    if not 0.0 <= sec < 61.0:
        raise FormatError(path, lineno, "epoch second", f"second {fields[5]!r} outside [0, 61)")
    try:
        t = _dt.datetime(y, mo, d, hh, mi)
    except ValueError as exc:
        raise FormatError(path, lineno, "epoch", f"invalid date: {exc}") from None
    if tsys == "BDT":
        t += _dt.timedelta(seconds=GPS_BDT_OFFSET_S)
    elif tsys == "TAI":
        t -= _dt.timedelta(seconds=19)
    elif tsys == "UTC":
        t += _dt.timedelta(seconds=leap_seconds(t))
    dd = t - GPS_EPOCH
    secs = dd.days * 86400 + dd.seconds
    w, s = divmod(secs, SECONDS_PER_WEEK)
    return int(w), float(s) + sec


def read_sp3(path) -> Sp3Orbit:
    """Read an SP3-a/c/d file. Raises :class:`FormatError` on malformed input."""
    lines = read_text(path).splitlines()
    if not lines or not lines[0].startswith("#") or len(lines[0]) < 3 \
            or lines[0][1] not in "abcd":
        raise FormatError(path, 1, "version", "not an SP3 file: first line must start with "
                          "'#a', '#b', '#c' or '#d'")
    version = lines[0][1]
    frame = lines[0][46:51].strip()
    tsys = "GPS"
    sats: list[str] = []
    n_sats = None
    epochs: list[tuple[int, float]] = []
    epoch_lines: list[int] = []
    data: dict[str, dict[int, tuple]] = {}
    rec_line: dict[tuple, int] = {}
    dup_of = None        # index of the epoch a repeated epoch block repeats
    seen_eof = False
    in_header = True
    seen_pc = False
    for ln, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        if in_header:
            if line.startswith("+ ") and not line.startswith("++"):
                if n_sats is None:
                    n_sats = _i(line[3:6], path, ln, "number of satellites")
                for k in range(17):
                    sid = line[9 + 3 * k:12 + 3 * k]
                    if sid.strip() and sid.strip() != "0" and len(sats) < n_sats:
                        sid = ("G" + sid[1:]) if sid[0] == " " else sid   # SP3-a: GPS
                        try:
                            sats.append(sid[0] + f"{int(sid[1:]):02d}")
                        except ValueError:
                            raise FormatError(path, ln, "satellite list",
                                              f"bad satellite id {sid!r}") from None
                        check_prn(sats[-1], path, ln, "satellite list")
                continue
            if line.startswith("%c") and not seen_pc:
                seen_pc = True
                ts = line[9:12].strip()
                if ts and ts != "ccc":
                    tsys = ts
                continue
            if line.startswith(("#", "++", "%", "/*")):
                continue
            in_header = False
        if line.startswith("*"):
            parts = line[1:].split()
            if len(parts) < 6:
                raise FormatError(path, ln, "epoch", f"epoch line needs 6 fields: {line!r}")
            ep = _epoch_gpst(parts, path, ln, tsys)
            dup_of = None
            if epochs:
                dt = (ep[0] - epochs[-1][0]) * float(SECONDS_PER_WEEK) + ep[1] - epochs[-1][1]
                if abs(dt) < 1e-6:
                    dup_of = len(epochs) - 1     # repeated block: compared record by record
                    continue
                if dt < 0:
                    raise FormatError(path, ln, "epoch", f"epoch goes backwards by {-dt:.3f} s "
                                      f"(previous epoch at line {epoch_lines[-1]})")
            epochs.append(ep)
            epoch_lines.append(ln)
        elif line.startswith("P"):
            if not epochs:
                raise FormatError(path, ln, "record", "position record before the first epoch")
            sid = line[1:4]
            if len(sid) < 3 or len(line) < 46:
                raise FormatError(path, ln, "record", f"position record too short "
                                  f"({len(line)} characters, at least 46 needed): truncated?")
            sid = ("G" + sid[1:]) if sid[0] == " " else sid
            try:
                sid = sid[0] + f"{int(sid[1:]):02d}"
            except ValueError:
                raise FormatError(path, ln, "satellite", f"bad satellite id {line[1:4]!r}") \
                    from None
            check_prn(sid, path, ln)
            if n_sats is not None and sid not in sats:
                raise FormatError(path, ln, "satellite", f"satellite {sid} is not in the header "
                                  f"satellite list ({len(sats)} satellites)")
            vals = []
            for fld, a, b in (("x", 4, 18), ("y", 18, 32), ("z", 32, 46)):
                v = _f(line[a:b], path, ln, fld)
                if not np.isfinite(v):
                    raise FormatError(path, ln, fld, f"coordinate {line[a:b].strip()!r} is not "
                                      "a finite number")
                vals.append(v)
            c = _f(line[46:60], path, ln, "clock") if line[46:60].strip() else _MISSING_CLK_US + 1
            if not np.isfinite(c):
                raise FormatError(path, ln, "clock", f"clock {line[46:60].strip()!r} is not a "
                                  "finite number")
            x, y, z = vals
            # missing: all three 0.0, or the 999999.999999 marker in a coordinate
            missing = (x == 0.0 and y == 0.0 and z == 0.0) or \
                any(999999.0 <= abs(v) < 1e6 for v in vals)
            r = (x * x + y * y + z * z) ** 0.5
            if not missing and not _R_MIN_KM <= r <= _R_MAX_KM:
                raise FormatError(path, ln, "x", f"satellite {sid} at {r:.1f} km from the geocentre "
                                  f"(expected {_R_MIN_KM:.0f}-{_R_MAX_KM:.0f} km)")
            if not _MISSING_CLK_US <= abs(c) < 1e6 + 1 and abs(c) > 1e5:
                raise FormatError(path, ln, "clock", f"clock {c} us beyond +-1e5 us")
            k = len(epochs) - 1
            old = data.get(sid, {}).get(k)
            if old is not None:
                if old != (x, y, z, c):
                    raise FormatError(path, ln, sid, f"conflicting repeated record: epoch of line "
                                      f"{epoch_lines[k]} already has {sid} at line "
                                      f"{rec_line[(sid, k)]} with other values")
                continue                      # exact repeat: dropped
            if dup_of is not None:
                raise FormatError(path, ln, sid, f"repeated epoch block (epoch of line "
                                  f"{epoch_lines[k]}) adds {sid}, absent from the first block")
            data.setdefault(sid, {})[k] = (x, y, z, c)
            rec_line[(sid, k)] = ln
        elif line.startswith("EOF"):
            seen_eof = True
            break
        elif line.startswith(("V", "EP", "EV", "/*")):
            continue
        else:
            raise FormatError(path, ln, "record", f"unexpected line {line[:20]!r}")
    if not epochs:
        raise FormatError(path, None, None, "no epochs in SP3 file")
    if not seen_eof:
        raise FormatError(path, len(lines), "EOF", "file ends without the EOF line (truncated?)")
    for s in data:
        if s not in sats:
            sats.append(s)
    K = len(epochs)
    pos = np.full((len(sats), K, 3), np.nan)
    clk = np.full((len(sats), K), np.nan)
    for si, s in enumerate(sats):
        for k, (x, y, z, c) in data.get(s, {}).items():
            if not (x == 0.0 and y == 0.0 and z == 0.0) and max(abs(x), abs(y), abs(z)) < 999999.0:
                pos[si, k] = (x * 1e3, y * 1e3, z * 1e3)
            if abs(c) < _MISSING_CLK_US:
                clk[si, k] = c * 1e-6
    week = np.array([e[0] for e in epochs], dtype=np.int64)
    sow = np.array([e[1] for e in epochs], dtype=np.float64)
    return Sp3Orbit(tuple(sats), week, sow, pos, clk, version=version, frame=frame,
                    time_system=tsys, source=str(path))
