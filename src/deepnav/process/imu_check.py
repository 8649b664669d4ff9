"""Plausibility of the IMU log's declared units (run before any processing).

A unit mistake in the layout (deg/s declared as rad/s, g declared as m/s^2) is not a
format error: every line parses, and the filter then fails in a way that looks like
bad data or bad tuning (drive-0708 with its deg/s gyros declared rad/s: 150 km off,
noise inflated to the limit, exit 0). Two physical facts catch it before the filter:

* **Specific force.** Any vehicle on or near the Earth's surface measures, over a whole
  recording, a specific force whose median magnitude is close to gravity:
  ``median_k |f_k| in [G_LO g0, G_HI g0]`` (0.5 .. 2 g0, g0 = 9.80665 m/s^2; ``f_k =
  dv_k / dt_k`` in m/s^2). g declared as m/s^2 gives ~1 m/s^2 (x 1/9.81), m/s^2 declared
  as g gives ~96 m/s^2, mg declared as g ~ 9.6 km/s^2.
* **Angular rate while quiet.** In the 10 % of 1-s windows where the accelerometers are
  quietest (smallest ``|std_k f|``; a car's stops and straight stretches, a hand-held
  device's pauses), the mean rate ``|mean_k w|`` is the gyro bias plus the Earth rate
  plus slow turns; its median over those windows must stay below ``W_QUIET_MAX`` =
  0.1 rad/s (5.7 deg/s, above the zero-rate offset of any MEMS gyro data sheet, 0.5-5
  deg/s). deg/s declared as rad/s multiplies it by 57.3 (drive-0708: 0.0032 -> 0.18
  rad/s).

Both raise :class:`~deepnav.io.errors.InputError` naming the IMU file and the layout
key (CSV) or the format (PSINS files, whose units are fixed), with the measured value
and the likely cause. Units: SI inside (rad/s, m/s^2)."""
from __future__ import annotations

import numpy as np

from ..io.errors import InputError

__all__ = ["check_imu_units", "G0", "G_LO", "G_HI", "W_QUIET_MAX"]

G0 = 9.80665
G_LO, G_HI = 0.5, 2.0
W_QUIET_MAX = 0.1        # rad/s


def _windows(log):
    """Per 1-s window (about ``rate_hz`` samples): |mean f|, |std f| (vector norms) and
    |mean w| (m/s^2, m/s^2, rad/s)."""
    dt = np.asarray(log.intervals, float)
    ok = np.isfinite(dt) & (dt > 0)
    f = np.where(ok[:, None], log.dv_b / np.where(ok, dt, 1.0)[:, None], np.nan)
    w = np.where(ok[:, None], log.dtheta_b / np.where(ok, dt, 1.0)[:, None], np.nan)
    n = max(int(round(float(log.rate_hz))), 1)
    K = len(dt) // n
    if K < 1:
        return f, None, None
    fw, ww = f[:K * n].reshape(K, n, 3), w[:K * n].reshape(K, n, 3)
    with np.errstate(invalid="ignore"):
        fs = np.linalg.norm(np.nanstd(fw, axis=1), axis=1)
        wm = np.linalg.norm(np.nanmean(ww, axis=1), axis=1)
    return f, fs, wm


def check_imu_units(log, src) -> dict:
    """Check the declared units of ``log`` (an ``ImuLog``, increments in rad and m/s)
    read from ``src`` (the ``[imu]`` :class:`ImuSource`); returns the measured figures
    (``median_f_m_s2``, ``quiet_rate_rad_s``) or raises ``InputError``."""
    f, fs, wm = _windows(log)
    csv = src.format == "csv"
    fa = "imu.layout.accel_unit" if csv else "imu.format"
    fg = "imu.layout.gyro_unit" if csv else "imu.format"
    with np.errstate(invalid="ignore"):
        fmag = np.linalg.norm(f, axis=1)
    fmed = float(np.nanmedian(fmag)) if np.isfinite(fmag).any() else float("nan")
    out = {"median_f_m_s2": fmed}
    unit_a = getattr(src.layout, "accel_unit", None) if csv else src.format
    if np.isfinite(fmed) and not (G_LO * G0 <= fmed <= G_HI * G0):
        hint = ""
        if fmed < G_LO * G0 and fmed > 0:
            hint = f" (x {G0 / fmed:.3g} would be gravity: g declared as m/s^2?)"
        elif fmed > G_HI * G0:
            hint = f" (/ {fmed / G0:.3g} would be gravity: m/s^2 or mg declared as g?)"
        raise InputError(src.path, None, fa,
                         f"median specific force {fmed:.4g} m/s^2 over the log, not near gravity "
                         f"({G_LO:g} .. {G_HI:g} g): the accelerometer unit {unit_a!r} is wrong{hint} "
                         f"(set [imu] unit_check = false if these values are right)")
    if wm is not None and np.isfinite(fs).sum() >= 3:
        good = np.isfinite(fs) & np.isfinite(wm)
        idx = np.flatnonzero(good)
        q = idx[np.argsort(fs[idx])[:max(3, idx.size // 10)]]
        wq = float(np.median(wm[q]))
        out["quiet_rate_rad_s"] = wq
        if wq > W_QUIET_MAX:
            unit_g = getattr(src.layout, "gyro_unit", None) if csv else src.format
            raise InputError(src.path, None, fg,
                             f"while the accelerometers are quietest ({q.size} 1-s windows) the gyros read "
                             f"{wq:.4g} rad/s = {np.degrees(wq):.4g} deg/s, more than any gyro bias "
                             f"({np.degrees(W_QUIET_MAX):.3g} deg/s): the gyro unit {unit_g!r} is wrong "
                             f"(deg/s read as rad/s is x 57.3)? (a turntable or spinning rig: set [imu] "
                             f"unit_check = false)")
    return out
