"""RINEX clock file reader (versions 2.00-3.04, satellite 'AS' records).

Each ``AS`` record gives a satellite clock bias (s) at an epoch, optionally its sigma
and rate; values beyond the second are on a continuation line (read and ignored).
Other record types (AR, CR, DR, MS) are skipped. Epochs are converted to GPST using
the header ``TIME SYSTEM ID`` (GPS and GAL = GPST, BDT = GPST - 14 s, UTC = GPST -
leap s); IGS clocks have no relativistic eccentricity correction (a user adds
``dtr = F e sqrtA sin E``, or compares with a broadcast clock from which it is
removed).

:meth:`ClockFile.interpolate` interpolates linearly between the two samples around
each query epoch::

    dt(t) = dt_k + (t - t_k) (dt_{k+1} - dt_k) / (t_{k+1} - t_k)

and returns NaN outside the sample span and across gaps longer than ``max_gap_s``
(default 2.5 nominal intervals).

Plausibility after parsing (issue 14), each a :class:`FormatError` naming the line:
a bias that is not finite or exceeds 1e-2 s (GPS af0 range), an epoch second
outside [0, 61), a PRN outside its system's range. A record repeating a
(satellite, epoch) is dropped when the bias is identical and refused when it
conflicts (naming both lines).

Coverage (issue 21 item 10): a file with no ``AS`` record after its header is a
:class:`FormatError` (the SP3 reader refuses the same); a file whose last epoch holds
fewer satellites than the epoch before it (a file cut inside its last epoch block: the
satellites after the cut keep one sample fewer) gives one :class:`ClockFileWarning`
naming the file, the last line and the count.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass

import numpy as np

from ..constants import GPS_BDT_OFFSET_S, SECONDS_PER_WEEK
from ..io.compressed import read_text
from ..time import GPS_EPOCH, leap_seconds
from .errors import FormatError
from .prn import check_prn

_MAX_BIAS_S = 1e-2


class ClockFileWarning(UserWarning):
    """A RINEX clock file that looks cut short (its last epoch incomplete)."""


@dataclass(frozen=True, eq=False)
class ClockFile:
    """Satellite clock samples: ``clk[sat] = (week (K,) int, sow (K,) float GPST,
    bias (K,) s)`` sorted by time; ``version``, ``time_system``, ``leap_seconds``."""

    clk: dict
    version: float
    time_system: str = "GPS"
    leap_seconds: int | None = None
    source: str = ""

    def satellites(self) -> list[str]:
        return sorted(self.clk)

    def interval_s(self, sat: str) -> float:
        w, s, _ = self.clk[sat]
        t = (w - w[0]) * float(SECONDS_PER_WEEK) + s
        return float(np.median(np.diff(t))) if len(t) > 1 else float("nan")

    def interpolate(self, sat: str, week: int, sow, max_gap_s: float | None = None):
        """Clock bias (N,) s of ``sat`` at GPST (week, sow (N,)); NaN where unavailable."""
        if sat not in self.clk:
            raise KeyError(f"satellite {sat!r} not in clock file {self.source!r}")
        w, s, b = self.clk[sat]
        tq = np.atleast_1d(np.asarray(sow, dtype=np.float64))
        t = (w - int(week)) * float(SECONDS_PER_WEEK) + s
        out = np.full(tq.shape, np.nan)
        if len(t) < 2:
            if len(t) == 1:
                out[np.abs(tq - t[0]) < 1e-6] = b[0]
            return out
        gap = 2.5 * self.interval_s(sat) if max_gap_s is None else max_gap_s
        i = np.clip(np.searchsorted(t, tq), 1, len(t) - 1)
        t0, t1 = t[i - 1], t[i]
        wgt = (tq - t0) / (t1 - t0)
        val = b[i - 1] * (1.0 - wgt) + b[i] * wgt
        ok = (tq >= t[0] - 1e-9) & (tq <= t[-1] + 1e-9) & ((t1 - t0) <= gap + 1e-9)
        out[ok] = val[ok]
        return out


def _gpst(t: _dt.datetime, sec: float, tsys: str, leap) -> tuple[int, float]:
    if tsys == "BDT":
        t += _dt.timedelta(seconds=GPS_BDT_OFFSET_S)
    elif tsys == "UTC":
        t += _dt.timedelta(seconds=leap if leap is not None else leap_seconds(t))
    elif tsys == "TAI":
        t -= _dt.timedelta(seconds=19)
    d = t - GPS_EPOCH
    secs = d.days * 86400 + d.seconds
    wk, s = divmod(secs, SECONDS_PER_WEEK)
    return int(wk), float(s) + sec


def read_clock_file(path) -> ClockFile:
    """Read the AS records of a RINEX clock file. Raises :class:`FormatError`."""
    lines = read_text(path).splitlines()
    if not lines or lines[0][60:80].strip() != "RINEX VERSION / TYPE":
        raise FormatError(path, 1, "RINEX VERSION / TYPE", "not a RINEX file: first line lacks "
                          "the RINEX VERSION / TYPE label")
    try:
        version = float(lines[0][0:9])
    except ValueError:
        raise FormatError(path, 1, "version", f"expected a number, got "
                          f"{lines[0][0:9].strip()!r}") from None
    if lines[0][20:21] != "C":
        raise FormatError(path, 1, "file type", f"expected 'C' (clock data), got "
                          f"{lines[0][20:21]!r}")
    if not (2.0 <= version < 3.1):
        raise FormatError(path, 1, "version", f"unsupported RINEX clock version {version}")
    tsys = "GPS"
    leap = None
    end = None
    for i, line in enumerate(lines[1:], start=2):
        label = line[60:80].strip()
        if label == "END OF HEADER":
            end = i
            break
        if label == "TIME SYSTEM ID":
            tsys = line[3:6].strip() or "GPS"
        elif label == "LEAP SECONDS":
            try:
                leap = int(line[0:6])
            except ValueError:
                raise FormatError(path, i, "LEAP SECONDS", f"expected an integer, got "
                                  f"{line[0:6].strip()!r}") from None
    if end is None:
        raise FormatError(path, len(lines), "END OF HEADER", "header has no END OF HEADER line")
    acc: dict[str, list] = {}
    i = end
    n = len(lines)
    while i < n:
        line = lines[i]
        ln = i + 1
        i += 1
        if not line.strip():
            continue
        tok = line.split()
        rtype = tok[0]
        if rtype not in ("AS", "AR", "CR", "DR", "MS"):
            raise FormatError(path, ln, "record type", f"unknown clock record type {rtype!r}")
        if len(tok) < 10:
            raise FormatError(path, ln, "record", f"{rtype} record needs at least 10 fields, "
                              f"got {len(tok)}")
        try:
            nval = int(tok[8])
        except ValueError:
            raise FormatError(path, ln, "number of values", f"expected an integer, got "
                              f"{tok[8]!r}") from None
        if nval > 2:
            i += 1  # continuation line with values 3..6
        if rtype != "AS":
            continue
        sat = tok[1]
        try:
            y, mo, d, hh, mi = (int(x) for x in tok[2:7])
            sec = float(tok[7])
            t = _dt.datetime(y, mo, d, hh, mi)
            if not 0.0 <= sec < 61.0:
                raise ValueError
        except ValueError:
            raise FormatError(path, ln, "epoch", f"bad epoch {' '.join(tok[2:8])!r}") from None
        try:
            bias = float(tok[9].replace("D", "E"))
        except ValueError:
            raise FormatError(path, ln, "clock bias", f"expected a number, got {tok[9]!r}") \
                from None
        if not (np.isfinite(bias) and abs(bias) <= _MAX_BIAS_S):
            raise FormatError(path, ln, "clock bias", f"{sat} bias {tok[9]!r} s is not a finite "
                              f"number within +-{_MAX_BIAS_S:g} s")
        if len(sat) >= 2 and sat[1:].isdigit():
            sat = sat[0] + f"{int(sat[1:]):02d}"
            check_prn(sat, path, ln)
        wk, s = _gpst(t, sec, tsys, leap)
        acc.setdefault(sat, []).append((wk, s, bias, ln))
    clk = {}
    for sat, rows in acc.items():
        a = np.array(rows, dtype=np.float64)
        w = a[:, 0].astype(np.int64)
        order = np.lexsort((a[:, 1], w))
        a, w = a[order], w[order]
        same = np.flatnonzero((w[1:] == w[:-1]) & (np.abs(a[1:, 1] - a[:-1, 1]) < 1e-6))
        if same.size:
            conflict = same[a[same + 1, 2] != a[same, 2]]
            if conflict.size:
                j = int(conflict[0])
                l1, l2 = sorted((int(a[j, 3]), int(a[j + 1, 3])))
                raise FormatError(path, l2, "clock bias", f"{sat}: conflicting repeated epoch "
                                  f"(line {l1} gives {a[j, 2]!r} s, line {l2} {a[j + 1, 2]!r} s)")
            keep = np.ones(len(a), bool)
            keep[same + 1] = False        # exact repeats: dropped
            a, w = a[keep], w[keep]
        clk[sat] = (w, a[:, 1], a[:, 2])
    _check_coverage(path, clk, acc, len(lines))
    return ClockFile(clk, version, tsys, leap, str(path))


def _check_coverage(path, clk, acc, n_lines) -> None:
    """No satellite record: FormatError; the last epoch with fewer satellites than the
    one before: one ClockFileWarning (module doc)."""
    import os
    import warnings
    if not clk:
        raise FormatError(path, n_lines, "AS record", "no satellite clock (AS) record after the header "
                          "(header only or truncated)")
    t = {s: v[0] * float(SECONDS_PER_WEEK) + v[1] for s, v in clk.items()}
    epochs = np.unique(np.concatenate(list(t.values())))
    if epochs.size < 2:
        return
    last = [s for s, v in t.items() if np.any(np.abs(v - epochs[-1]) < 1e-6)]
    prev = [s for s, v in t.items() if np.any(np.abs(v - epochs[-2]) < 1e-6)]
    missing = sorted(set(prev) - set(last))
    if missing:
        ln = max(int(r[3]) for rows in acc.values() for r in rows)
        warnings.warn(f"{os.path.basename(str(path))}: line {ln}: the last epoch holds {len(last)} satellites, "
                      f"the one before {len(prev)} ({', '.join(missing[:6])}{' ...' if len(missing) > 6 else ''} "
                      f"missing): file truncated? those satellites end one sample early",
                      ClockFileWarning, stacklevel=3)
