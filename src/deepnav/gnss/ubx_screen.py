"""Screening of u-blox RXM-RAWX epochs and measurements (issue 21 items 3-4).

A checksum only proves that a frame arrived as sent, not that its content is sane. The
reader (:func:`deepnav.gnss.ubx.read_ubx`) therefore drops, counts and reports with its
byte offset:

* an epoch whose receiver time (week, rcvTow) is not finite, repeats the previous
  epoch's, goes back before the previous kept epoch, or **jumps ahead**: later than both
  of the next two epochs (a lone epoch stamped into the future; the next epochs continue
  from the previous one), or -- the last epoch, with no successor to compare -- more than
  ``max(MIN_JUMP_S, JUMP_FACTOR x median interval)`` after the previous kept epoch
  (1 s / 20 intervals: 5 s at 4 Hz). A real gap (a receiver restart) is kept: the epochs
  after it go on from its time.
* a measurement whose valid flag is set (trkStat prValid / cpValid; Doppler always) but
  whose value is not finite (NaN/inf): the cell is left empty and counted.
* a carrier phase flagged valid with ``|cpMes| > CP_MAX_CYCLES`` (1e10 cycles: more than
  a RINEX ``F14.3`` field holds, and ~5e4 times the phase of a 2e7 m range): left empty
  and counted (``stats['phase_out_of_range']``).
* a lock time that contradicts the epoch times (:func:`lock_time_inconsistent`): the
  lock time of a signal decreased to more than the time elapsed since its previous
  epoch (a reset between the epochs leaves at most the elapsed time), or grew by more
  than the elapsed time (below the 64500 ms cap). The phase is kept but its arc is
  restarted (LLI bit 0, loss of lock) and the cells are counted
  (``stats['lock_time_inconsistent']``): a phase after such a lock time is never
  taken as continuous.

The counts go to ``stats['epochs_dropped']`` (reason -> count), ``stats['epochs_dropped_at']``
(the first few (byte offset, reason)), ``stats['non_finite']`` (field -> count) and the two
phase counters above, and one
:class:`UbxScreeningWarning` (``warning:`` line in the CLI) states them.
"""
from __future__ import annotations

import numpy as np

__all__ = ["screen_epochs", "count_non_finite", "UbxScreeningWarning", "warning_text",
           "MIN_JUMP_S", "JUMP_FACTOR", "CP_MAX_CYCLES", "LOCK_MAX_MS", "lock_time_inconsistent",
           "phase_out_of_range"]

MIN_JUMP_S = 1.0
JUMP_FACTOR = 20.0
CP_MAX_CYCLES = 1e10
LOCK_MAX_MS = 64500.0   # u-blox RAWX locktime saturates here (u2 ms)
_LOCK_TOL_MS = 1.0      # lock time and epoch time both ms-quantized
_T_EQ = 1e-6            # two receiver times within 1 us are the same epoch
_N_AT = 5               # offsets listed per log


class UbxScreeningWarning(UserWarning):
    """RXM-RAWX epochs or measurements of a checksum-valid u-blox log dropped."""


def screen_epochs(t: np.ndarray, offsets) -> tuple[np.ndarray, list]:
    """Keep mask (E,) of epochs with receiver time ``t`` (E,) (GPST s, week * 604800 +
    tow) and the list of dropped ``(byte offset, reason)``; rules in the module doc."""
    t = np.asarray(t, float)
    n = t.size
    keep = np.zeros(n, bool)
    dropped = []
    fin = np.isfinite(t)
    dt = np.diff(t[fin])
    dt = dt[dt > _T_EQ]
    med = float(np.median(dt)) if dt.size else 1.0
    bound = max(MIN_JUMP_S, JUMP_FACTOR * med)
    last = -np.inf
    for k in range(n):
        tk = t[k]
        if not fin[k]:
            why = "receiver time not finite"
        elif abs(tk - last) <= _T_EQ:
            why = "same receiver time as the previous epoch"
        elif tk < last:
            why = f"receiver time {last - tk:.3f} s before the previous epoch"
        elif k + 1 < n and _ahead_of(t, k):
            why = f"receiver time {tk - t[k + 1]:.3f} s after the next epoch"
        elif k + 1 == n and np.isfinite(last) and tk - last > bound:
            why = f"last epoch {tk - last:.3f} s after the previous one (bound {bound:.3g} s)"
        else:
            keep[k] = True
            last = tk
            continue
        dropped.append((int(offsets[k]), why))
    return keep, dropped


def _ahead_of(t, k) -> bool:
    """Epoch k later than the next epoch and than the one after it (if any)."""
    nxt = t[k + 1: k + 3]
    nxt = nxt[np.isfinite(nxt)]
    return bool(nxt.size) and bool(np.all(nxt < t[k] - _T_EQ))


def count_non_finite(meas) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
    """Non-finite values with their valid flag set in RAWX blocks ``meas``: (counts by
    field, bad pr mask, bad cp mask, bad Doppler mask)."""
    ts = meas["trkStat"]
    pr = ((ts & 1) > 0) & ~np.isfinite(meas["prMes"])
    cp = ((ts & 2) > 0) & ~np.isfinite(meas["cpMes"])
    do = ~np.isfinite(meas["doMes"])
    counts = {k: int(v.sum()) for k, v in (("pseudorange", pr), ("carrier phase", cp), ("Doppler", do))
              if v.any()}
    return counts, pr, cp, do


def phase_out_of_range(meas) -> np.ndarray:
    """Mask of RAWX blocks with cpValid set and a finite ``|cpMes| > CP_MAX_CYCLES``."""
    cp = meas["cpMes"]
    with np.errstate(invalid="ignore"):
        return ((meas["trkStat"] & 2) > 0) & np.isfinite(cp) & (np.abs(cp) > CP_MAX_CYCLES)


def lock_time_inconsistent(lock_ms: np.ndarray, lock_prev_ms: np.ndarray,
                           elapsed_ms: np.ndarray) -> np.ndarray:
    """Cells whose lock time ``lock_ms`` (ms) contradicts the previous lock time of the same
    signal ``lock_prev_ms`` (ms, NaN = no previous epoch) ``elapsed_ms`` earlier:
    ``prev - tol > lock > elapsed + tol`` (went back without a reset) or
    ``lock > prev + elapsed + tol`` with ``prev < LOCK_MAX_MS`` (grew faster than time);
    tol = 1 ms. A reset (``lock <= elapsed``) is a loss of lock, not an inconsistency."""
    with np.errstate(invalid="ignore"):
        back = (lock_ms < lock_prev_ms - _LOCK_TOL_MS) & (lock_ms > elapsed_ms + _LOCK_TOL_MS)
        fast = (lock_ms > lock_prev_ms + elapsed_ms + _LOCK_TOL_MS) & (lock_prev_ms < LOCK_MAX_MS)
    return np.isfinite(lock_prev_ms) & (back | fast)


def warning_text(name: str, stats: dict) -> str | None:
    """The one warning line of a log's screening, or None if nothing was dropped."""
    parts = []
    drop = stats.get("epochs_dropped") or {}
    if drop:
        at = "; ".join(f"byte {o}: {w}" for o, w in stats.get("epochs_dropped_at", [])[:_N_AT])
        parts.append(f"{sum(drop.values())} RXM-RAWX epoch(s) dropped for their time tag ({at})")
    nf = stats.get("non_finite") or {}
    if nf:
        parts.append("non-finite measurements dropped: " + ", ".join(f"{v} {k}" for k, v in nf.items())
                     + (f" (first in the epoch at byte {stats['non_finite_first_offset']})"
                        if stats.get("non_finite_first_offset") is not None else ""))
    if stats.get("phase_out_of_range"):
        parts.append(f"{stats['phase_out_of_range']} carrier phase(s) beyond {CP_MAX_CYCLES:.0e} "
                     f"cycles dropped (first in the epoch at byte {stats['phase_out_of_range_offset']})")
    lk = stats.get("lock_time_inconsistent")
    if lk:
        parts.append(f"{lk} lock time(s) inconsistent with the epoch times (went back without a "
                     f"reset or grew faster than time; first at GPST {stats['lock_time_inconsistent_at']}"
                     f" s, {stats['lock_time_inconsistent_sig']}): phase arcs restarted there")
    return f"{name}: " + "; ".join(parts) if parts else None
