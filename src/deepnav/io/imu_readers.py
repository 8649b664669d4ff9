"""Recorded IMU data -> :class:`ImuLog` (angle and velocity increments in the body frame).

Conventions
-----------
* ``ImuLog.t[k]`` (s, in the time scale named by ``ImuLog.time_scale``, e.g.
  ``'gps_sow'`` = GPS seconds of week, or ``'rel'`` = seconds from the start of
  the record) is the **end** of the k-th sample interval.
* ``dtheta_b[k]`` (rad) and ``dv_b[k]`` (m/s) are the angle and velocity
  increments over ``[t[k-1], t[k]]``, resolved in the body frame ``b``
  (the axes chosen by :attr:`ImuLayout.axes`; for the readers of this package
  that is forward-right-down unless stated otherwise).
* The first sample's interval starts at ``t[0] - 1/rate_hz`` (nominal).
* A *rate* sample at ``t[k]`` (gyro rad/s, accelerometer m/s^2) represents the
  mean rate over ``[t[k-1], t[k]]``: increment = rate * (t[k] - t[k-1]),
  with the actual dt (first sample: the nominal dt).

Quality checks (:class:`QualityReport`)
---------------------------------------
In this order, on the rows as read:

1. ``nan`` / ``inf``: a row with a NaN (or empty field), or an infinite value, in
   time or any of the six channels.
2. ``saturated``: a channel with ``|raw| >= limit`` (limits in the declared units
   of the raw column, :attr:`ImuLayout.gyro_saturation`, ``accel_saturation``).
3. ``duplicate`` (dt == 0) and ``non_increasing`` (dt < 0) time stamps, against
   the last kept time stamp.
4. ``implausible``: a channel beyond the physical limit of any strapdown IMU
   (:data:`PHYSICAL_LIMITS`: 100 rad/s, 5000 m/s^2 as a rate; for increments the
   limit times the nominal dt).
5. ``spike``: an isolated one-sample excursion, per axis, by a robust test on the
   sample rate ``x_k`` (rate data as is, increments / nominal dt): with
   ``r_k = x_k - (x_{k-1} + x_{k+1}) / 2`` and ``sigma = 1.4826 MAD(r)`` over the
   file, sample k is a spike when ``|r_k| > max(SPIKE_N_SIGMA sigma, floor)`` (floor
   :data:`SPIKE_FLOOR`: 10 rad/s gyro, 100 m/s^2 accelerometer: no real motion
   jumps that much and back in one sample) and ``|r_k|`` exceeds both neighbours'
   (a jump of A gives ``r_k = A``, ``r_{k+-1} = -A/2``).
6. ``gap``: dt > 1.5 / rate_hz between kept samples.

Policy ``on_bad``:

* ``'error'`` (default): any issue raises :class:`InputError` naming the file,
  the line of its first occurrence and the column; the message gives the count.
* ``'bridge'``: NaN rows and duplicate / non-increasing rows are **dropped**
  (their increments are lost; for a true duplicate that loses nothing).
  Saturated samples are **kept** as recorded and flagged. For a gap, the sample
  that ends the gap is **kept as-is and flagged** (``quality.flagged[k]``):
  for increment data whose stamps show lost samples (:func:`lost_samples`: the
  tracked sample grid resumes n intervals late) its increments are multiplied by 1 + n,
  i.e. its mean rate is held over the lost samples (a late stamp or jitter, whose
  increments are complete, is left as recorded); for rate data its rate is held
  over the whole gap (increment = rate * actual dt). Dropped NaN rows
  produce a gap that is reported and flagged like any other.

Policy ``on_spike`` for saturated, implausible and spike samples (default: 'error'
under ``on_bad='error'``, 'exclude' under 'bridge'):

* ``'error'``: an :class:`InputError` naming file, line, column and time.
* ``'exclude'``: the affected channel of the sample is **bridged** by linear
  interpolation in time between the nearest unaffected samples of that channel
  (rate data: the rate, increment data: the increment), flagged, reported with
  action 'bridged', and one :class:`ImuQualityWarning` per kind gives the count and
  the first line and time.

Each issue is reported with its count and first location (0-based row among
the data rows, 1-based file line, time).
"""
from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..constants import ARCSEC, DEG, DEG_PER_H, G0, MG
from .errors import InputError
from .imu_screening import PHYSICAL_LIMITS, SPIKE_FLOOR, SPIKE_N_SIGMA, ImuQualityWarning, bridge_channels, spikes
from .table import read_table

__all__ = [
    "ImuLayout", "ImuLog", "QualityIssue", "QualityReport", "read_imu_csv",
    "axes_matrix", "GYRO_RATE_UNITS", "GYRO_INCREMENT_UNITS", "ACCEL_RATE_UNITS",
    "ACCEL_INCREMENT_UNITS", "build_imu_log", "TIME_SCALES", "ImuQualityWarning",
    "PHYSICAL_LIMITS", "SPIKE_FLOOR", "SPIKE_N_SIGMA",
]

# unit name -> multiplier to SI. Accelerometer 'g' units use ImuLayout.g_unit (default G0).
GYRO_RATE_UNITS = {"rad/s": 1.0, "deg/s": DEG, "deg/h": DEG_PER_H}
GYRO_INCREMENT_UNITS = {"rad": 1.0, "deg": DEG, "arcsec": ARCSEC}
ACCEL_RATE_UNITS = {"m/s^2": 1.0, "g": G0, "mg": MG}
ACCEL_INCREMENT_UNITS = {"m/s": 1.0, "g*s": G0, "ug*s": 1e-6 * G0}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
TIME_SCALES = ("rel", "gps_sow", "gps_week_sow", "gpst_unix", "utc_unix", "tag")
CHANNELS = ("gx", "gy", "gz", "ax", "ay", "az")


def axes_matrix(axes: Sequence[str], file="<ImuLayout>") -> np.ndarray:
    """Signed permutation ``M`` with ``v_b = M @ v_sensor`` from e.g. ``['y', 'x', '-z']``.

    ``axes[i]`` names the sensor axis (with an optional sign) that becomes body
    axis i: ``['y', 'x', '-z']`` maps right-forward-up sensor axes to
    forward-right-down body axes. Both frames are right-handed, so ``M`` must be a
    rotation (``det M = +1``): a left-handed mapping such as ``['x', 'y', '-z']`` or
    ``['y', 'x', 'z']`` (a mirror: it would flip the sense of every rotation the
    gyros measure) is refused with an :class:`InputError`. For a general mounting
    (any roll/pitch/yaw) see ``[imu] mount_rpy`` of ``deepnav process``.
    """
    if len(axes) != 3:
        raise InputError(file, None, "axes", f"expected 3 entries like ['y','x','-z'], got {list(axes)!r}")
    M = np.zeros((3, 3))
    used = set()
    for i, a in enumerate(axes):
        m = re.fullmatch(r"\s*([+-]?)\s*([xyzXYZ])\s*", str(a))
        if not m:
            raise InputError(file, None, "axes", f"entry {a!r} is not one of x, y, z with an optional sign")
        k = "xyz".index(m.group(2).lower())
        if k in used:
            raise InputError(file, None, "axes", f"sensor axis {m.group(2)!r} used twice in {list(axes)!r}")
        used.add(k)
        M[i, k] = -1.0 if m.group(1) == "-" else 1.0
    if np.linalg.det(M) < 0:
        raise InputError(file, None, "axes", f"{list(axes)!r} is a left-handed mapping (determinant -1: a "
                         "mirror, not a rotation); one axis sign is wrong, e.g. "
                         f"{_fix_hint(axes)!r} is the right-handed one with the same first two axes")
    return M


def _fix_hint(axes):
    a = [str(x).strip() for x in axes]
    last = a[2]
    a[2] = last[1:] if last.startswith("-") else "-" + last.lstrip("+")
    return a


@dataclass(frozen=True)
class ImuLayout:
    """Declared layout of a CSV / whitespace text IMU log.

    Columns (``time``, ``gx`` ... ``az``) are given by header name (str) or by
    0-based index (int). When names are used, the last of ``header_rows``
    non-comment lines holds them; a header name may carry its unit as
    ``gx[deg/s]`` or ``gx (deg/s)``, which must then agree with the declared unit.

    ``kind``: ``'rate'`` (gyro rad/s-like, accel m/s^2-like) or ``'increment'``
    (gyro rad-like, accel m/s-like). Units: gyro rate {'rad/s','deg/s','deg/h'},
    gyro increment {'rad','deg','arcsec'}, accel rate {'m/s^2','g','mg'}, accel
    increment {'m/s','g*s','ug*s'}; 'g' means ``g_unit`` m/s^2 (default G0).
    ``time_unit`` in {'s','ms','us','ns'}; ``time_scale`` one of :data:`TIME_SCALES`
    (what the time column counts, carried into :class:`ImuLog`): ``'rel'`` seconds
    from an arbitrary origin (``deepnav process``: plus ``[imu] time_offset`` = the GPS
    second of week of that origin), ``'gps_sow'`` GPS seconds of week, ``'gps_week_sow'``
    seconds of week with the GPS week in column ``week``, ``'gpst_unix'`` GPST counted
    as Unix seconds (RTKLIB ``gtime_t``), ``'utc_unix'`` UTC Unix seconds (leap
    seconds from the navigation header or the built-in table), ``'tag'`` the IMU's own
    tick, mapped to GPST through the RTKLIB ``.tag`` file of the stream
    (:mod:`deepnav.io.timetag`). The readers do not convert: ``deepnav process`` does.
    ``axes``: see :func:`axes_matrix`. Saturation limits are in the raw declared
    units (None: no check). ``rate_hz`` None: nominal rate = 1 / median dt.
    ``delimiter`` None splits on whitespace.
    """

    kind: str = "rate"
    gyro_unit: str = "rad/s"
    accel_unit: str = "m/s^2"
    time: str | int = "time"
    gx: str | int = "gx"
    gy: str | int = "gy"
    gz: str | int = "gz"
    ax: str | int = "ax"
    ay: str | int = "ay"
    az: str | int = "az"
    delimiter: str | None = ","
    header_rows: int = 1
    comment: str | None = "#"
    time_unit: str = "s"
    time_scale: str = "rel"
    axes: tuple = ("x", "y", "z")
    gyro_saturation: float | None = None
    accel_saturation: float | None = None
    rate_hz: float | None = None
    g_unit: float = G0
    week: str | int | None = None

    def __post_init__(self):
        object.__setattr__(self, "axes", tuple(self.axes))
        self.validate("<ImuLayout>")

    def validate(self, file) -> None:
        """Raise :class:`InputError` (field = the layout field) for an inconsistent layout."""
        if self.kind not in ("rate", "increment"):
            raise InputError(file, None, "kind", f"expected 'rate' or 'increment', got {self.kind!r}")
        g_ok, a_ok = ((GYRO_RATE_UNITS, ACCEL_RATE_UNITS) if self.kind == "rate"
                      else (GYRO_INCREMENT_UNITS, ACCEL_INCREMENT_UNITS))
        g_other, a_other = ((GYRO_INCREMENT_UNITS, ACCEL_INCREMENT_UNITS) if self.kind == "rate"
                            else (GYRO_RATE_UNITS, ACCEL_RATE_UNITS))
        for fld, unit, ok, other in (("gyro_unit", self.gyro_unit, g_ok, g_other),
                                     ("accel_unit", self.accel_unit, a_ok, a_other)):
            if unit in other:
                raise InputError(file, None, fld, f"unit {unit!r} is not valid for kind={self.kind!r}; "
                                 f"expected one of {sorted(ok)}")
            if unit not in ok:
                raise InputError(file, None, fld, f"unknown unit {unit!r}; expected one of {sorted(ok)}")
        if self.time_scale not in TIME_SCALES:
            raise InputError(file, None, "time_scale",
                             f"unknown time scale {self.time_scale!r}; expected one of {', '.join(TIME_SCALES)}")
        if (self.week is None) != (self.time_scale != "gps_week_sow"):
            raise InputError(file, None, "week", "a week column is needed with time_scale = 'gps_week_sow' "
                             "and only then")
        if self.time_unit not in TIME_UNITS:
            raise InputError(file, None, "time_unit",
                             f"unknown unit {self.time_unit!r}; expected one of {sorted(TIME_UNITS)}")
        axes_matrix(self.axes, file)
        if self.rate_hz is not None and not (self.rate_hz > 0):
            raise InputError(file, None, "rate_hz", f"must be > 0, got {self.rate_hz!r}")
        if self.header_rows < 0:
            raise InputError(file, None, "header_rows", f"must be >= 0, got {self.header_rows!r}")
        cols = self.columns()
        named = [c for c in cols.values() if isinstance(c, str)]
        if named and self.header_rows == 0:
            raise InputError(file, None, "header_rows", "columns given by name need a header row")

    def columns(self) -> dict:
        c = {k: getattr(self, k) for k in ("time",) + CHANNELS}
        if self.week is not None:
            c["week"] = self.week
        return c

    def scales(self) -> tuple[float, float]:
        """(gyro, accel) multipliers from the declared units to SI."""
        if self.kind == "rate":
            g = GYRO_RATE_UNITS[self.gyro_unit]
            a = ACCEL_RATE_UNITS[self.accel_unit]
        else:
            g = GYRO_INCREMENT_UNITS[self.gyro_unit]
            a = ACCEL_INCREMENT_UNITS[self.accel_unit]
        if "g" in self.accel_unit and self.accel_unit != "m/s^2":
            a *= self.g_unit / G0
        return g, a


@dataclass(frozen=True)
class QualityIssue:
    """One kind of defect: ``kind`` in {'nan','inf','saturated','duplicate','non_increasing',
    'implausible','spike','gap'}.

    ``first_row``: 0-based index among the data rows as read; ``first_line``:
    1-based file line (None when not from a text file); ``first_time`` in the
    log's time scale (s); ``action``: 'dropped', 'flagged' or 'bridged'.
    """

    kind: str
    count: int
    first_row: int
    first_line: int | None
    first_time: float
    field: str
    action: str

    def __str__(self):
        where = f"line {self.first_line}" if self.first_line is not None else f"row {self.first_row}"
        return (f"{self.count} {self.kind} (first at {where}, t={self.first_time:.6f} s, "
                f"column '{self.field}'), {self.action}")


@dataclass(frozen=True, eq=False)
class QualityReport:
    """What the checks found. ``flagged`` (N,) bool marks kept samples that end a
    gap or carry a saturated value; ``n_read`` rows read, ``n_kept`` in the log."""

    n_read: int
    n_kept: int
    issues: tuple = ()
    flagged: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    max_dt: float = math.nan

    @property
    def ok(self) -> bool:
        return not self.issues

    def summary(self) -> str:
        if not self.issues:
            return f"{self.n_read} rows read, {self.n_kept} kept, no issues"
        return f"{self.n_read} rows read, {self.n_kept} kept; " + "; ".join(str(i) for i in self.issues)


@dataclass(frozen=True, eq=False)
class ImuLog:
    """Body-frame increments. ``t`` (N,) s; ``dtheta_b`` (N,3) rad; ``dv_b`` (N,3) m/s over
    ``[t[k-1], t[k]]`` (module docstring). ``rate_hz`` nominal; ``time_scale`` label
    of ``t``; ``body`` names the body axes (e.g. 'frd'); ``source`` the file."""

    t: np.ndarray
    dtheta_b: np.ndarray
    dv_b: np.ndarray
    rate_hz: float
    time_scale: str = "rel"
    quality: QualityReport | None = None
    body: str = "frd"
    source: str = ""

    def __post_init__(self):
        n = len(self.t)
        if self.t.shape != (n,) or self.dtheta_b.shape != (n, 3) or self.dv_b.shape != (n, 3):
            raise ValueError(f"ImuLog shapes: t {self.t.shape}, dtheta_b {self.dtheta_b.shape}, "
                             f"dv_b {self.dv_b.shape}; expected (N,), (N,3), (N,3)")

    def __len__(self):
        return len(self.t)

    @property
    def intervals(self) -> np.ndarray:
        """(N,) s: each sample's own interval ``t_k - t_(k-1)``, the first one nominal
        (``1 / rate_hz``). (``dt`` names a nominal step, a float, everywhere else.)"""
        return np.diff(self.t, prepend=self.t[0] - 1.0 / self.rate_hz)

    def slice(self, start: int, stop: int | None = None) -> "ImuLog":
        """Samples ``start:stop`` (quality report kept as is)."""
        s = slice(start, stop)
        return ImuLog(self.t[s], self.dtheta_b[s], self.dv_b[s], self.rate_hz, self.time_scale,
                      self.quality, self.body, self.source)


# ----------------------------------------------------------------------------- quality + build
def lost_samples(t, dt_nom: float, k, alpha: float = 0.05) -> np.ndarray:
    """Number of samples lost before each gap-ending sample ``k`` (int array) of an
    increment log with stamps ``t`` (s) and nominal interval ``T = dt_nom`` (s).

    The sample grid is tracked through the log: ``m_j = round((t_j - p) / T)`` grid steps
    from the tracked grid time ``p`` of the previous sample (clipped at 0), then ``p <-
    p + m_j T + alpha (t_j - p - m_j T)`` (a slow phase follower, alpha = 0.05: stamp
    jitter below T/2 never changes m, a clock rate error is followed). ``m_j - 1`` samples
    are lost before sample j; a late stamp followed by an early one (m = 2 then 0: the
    8 ms / 2 ms pair at 200 Hz of the PSINS file, complete increments) cancels within 4
    samples. Returns the count at each ``k`` (0 where none is lost)."""
    t = np.asarray(t, float)
    n = len(t)
    lost = np.zeros(n, int)
    if n < 2:
        return np.zeros(len(np.atleast_1d(k)), int)
    p = t[0]
    for j in range(1, n):
        m = max(0, int(round((t[j] - p) / dt_nom)))
        pred = p + m * dt_nom
        p = pred + alpha * (t[j] - pred)
        lost[j] = m - 1
    for j in np.flatnonzero(lost < 0):          # an early sample after a late one: no loss
        for i in range(j - 1, max(0, j - 4), -1):
            if lost[i] > 0:
                lost[i] -= 1
                break
    return np.maximum(lost[np.asarray(k, int)], 0)


def build_imu_log(t, gyro, accel, *, kind, rate_hz=None, on_bad="error", lines=None,
                  gyro_raw=None, accel_raw=None, gyro_saturation=None, accel_saturation=None,
                  time_scale="rel", body="frd", source="<array>", field_names=None,
                  on_spike=None) -> ImuLog:
    """Quality checks and rate -> increment conversion on arrays already in SI and body axes.

    ``t`` (N,) s; ``gyro``, ``accel`` (N,3): rates (rad/s, m/s^2) if ``kind ==
    'rate'`` else increments (rad, m/s). ``gyro_raw`` / ``accel_raw`` (N,3) are
    the raw values the saturation limits apply to (default: the given arrays).
    ``lines`` (N,) file lines for the report. See the module docstring.
    """
    if on_bad not in ("error", "bridge"):
        raise ValueError(f"on_bad must be 'error' or 'bridge', got {on_bad!r}")
    if on_spike is None:
        on_spike = "error" if on_bad == "error" else "exclude"
    if on_spike not in ("error", "exclude"):
        raise ValueError(f"on_spike must be 'error' or 'exclude', got {on_spike!r}")
    fname = os.path.basename(str(source))
    names = field_names or {"time": "time", **{c: c for c in CHANNELS}}
    t = np.asarray(t, dtype=float)
    gyro = np.asarray(gyro, dtype=float).reshape(-1, 3)
    accel = np.asarray(accel, dtype=float).reshape(-1, 3)
    n = len(t)
    lines = None if lines is None else np.asarray(lines)
    issues = []

    def line_of(r):
        return None if lines is None else int(lines[r])

    def report(kind_, mask_rows, fld, action, detail=""):
        r = int(mask_rows[0])
        iss = QualityIssue(kind_, int(len(mask_rows)), r, line_of(r), float(t[r]), fld, action)
        if action == "bridged":
            if on_spike == "error":
                raise InputError(fname, iss.first_line, fld,
                                 f"{iss.count} {kind_} sample(s), first at t={iss.first_time:.6f} s"
                                 f" (row {r}{detail}); pass on_spike='exclude' to bridge them")
            warnings.warn(f"{fname}: {iss.count} {kind_} IMU sample(s) bridged by interpolation, "
                          f"first at {'line ' + str(iss.first_line) if iss.first_line else 'row ' + str(r)}"
                          f", t={iss.first_time:.6f} s, column '{fld}'{detail}",
                          ImuQualityWarning, stacklevel=3)
            issues.append(iss)
            return
        if on_bad == "error":
            raise InputError(fname, iss.first_line, fld,
                             f"{iss.count} {kind_.replace('_', '-')} sample(s), first at t={iss.first_time:.6f} s"
                             f" (row {r}); pass on_bad='bridge' to drop/flag them")
        issues.append(iss)

    # 1. NaN rows
    # on the raw columns (the axis permutation would smear a NaN over all three axes)
    allv = np.column_stack([t, gyro if gyro_raw is None else gyro_raw,
                            accel if accel_raw is None else accel_raw])
    nanm = ~np.isfinite(allv)
    for kind_, m in (("nan", np.isnan(allv)), ("inf", np.isinf(allv))):
        if m.any():
            bad = np.flatnonzero(m.any(axis=1))
            col = int(np.argmax(m[bad[0]]))
            report(kind_, bad, list(names.values())[col], "dropped")
    keep = ~nanm.any(axis=1)
    # 2. saturation (on the raw values)
    sat = np.zeros(n, bool)
    bridge_raw = np.zeros((n, 6), bool)      # channels to bridge, sensor order
    for raw, lim, off in ((gyro if gyro_raw is None else gyro_raw, gyro_saturation, 1),
                          (accel if accel_raw is None else accel_raw, accel_saturation, 4)):
        if lim is None:
            continue
        with np.errstate(invalid="ignore"):
            m = (np.abs(np.asarray(raw, float)) >= lim) & keep[:, None]
        if m.any():
            bad = np.flatnonzero(m.any(axis=1))
            col = int(np.argmax(m[bad[0]]))
            report("saturated", bad, list(names.values())[off + col], "bridged")
            sat |= m.any(axis=1)
            bridge_raw[:, off - 1:off + 2] |= m
    # 3. time order against the last kept stamp
    kept_idx = np.flatnonzero(keep)
    tk = t[kept_idx]
    runmax = np.maximum.accumulate(tk)
    prev = np.concatenate([[-np.inf], runmax[:-1]])
    dup = tk == prev
    back = tk < prev
    if dup.any():
        report("duplicate", kept_idx[dup], names["time"], "dropped")
    if back.any():
        report("non_increasing", kept_idx[back], names["time"], "dropped")
    keep[kept_idx[dup | back]] = False
    kept_idx = np.flatnonzero(keep)
    if len(kept_idx) < 2:
        raise InputError(fname, line_of(0) if n else None, names["time"],
                         f"fewer than 2 usable samples ({len(kept_idx)} of {n})")
    tk = t[kept_idx]
    dt = np.diff(tk)
    if rate_hz is None:
        rate_hz = 1.0 / float(np.median(dt))
    dt_nom = 1.0 / rate_hz
    g, a = gyro[kept_idx].copy(), accel[kept_idx].copy()
    if kind not in ("rate", "increment"):
        raise ValueError(f"kind must be 'rate' or 'increment', got {kind!r}")
    # 4.-5. implausible values and spikes (body axes; saturation found on the raw axes)
    br = np.zeros((len(kept_idx), 6), bool)
    # a saturated raw channel may land on any body axis: bridge the whole sensor triad
    br[:, 0:3] = bridge_raw[kept_idx, 0:3].any(axis=1)[:, None]
    br[:, 3:6] = bridge_raw[kept_idx, 3:6].any(axis=1)[:, None]
    x = np.column_stack([g, a])
    if kind == "increment":
        x = x / dt_nom
    lim = np.repeat(PHYSICAL_LIMITS, 3)
    body_names = ["gyro x", "gyro y", "gyro z", "accel x", "accel y", "accel z"]
    imp = (np.abs(x) > lim) & ~br
    if imp.any():
        rows = np.flatnonzero(imp.any(axis=1))
        c = int(np.argmax(imp[rows[0]]))
        report("implausible", kept_idx[rows], body_names[c], "bridged",
               f", |{x[rows[0], c]:.4g}| {'rad/s' if c < 3 else 'm/s^2'} beyond "
               f"{lim[c]:g}")
        br |= imp
    spk = spikes(x, np.repeat(SPIKE_FLOOR, 3)) & ~br
    if spk.any():
        rows = np.flatnonzero(spk.any(axis=1))
        c = int(np.argmax(spk[rows[0]]))
        report("spike", kept_idx[rows], body_names[c], "bridged",
               f", {x[rows[0], c]:.4g} {'rad/s' if c < 3 else 'm/s^2'}")
        br |= spk
    if br.any():
        g, a = bridge_channels(tk, np.column_stack([g, a]), br, fname, line_of(kept_idx[0]), body_names)
    # 6. gaps
    gap = np.concatenate([[False], dt > 1.5 * dt_nom])
    if gap.any():
        report("gap", kept_idx[gap], names["time"], "flagged")
    flagged = gap | sat[kept_idx] | br.any(axis=1)
    if kind == "increment" and gap.any() and float(np.median(dt)) <= 1.5 * dt_nom:
        # (when most intervals are 'gaps' the nominal rate is not the log's: nothing lost)
        # samples lost before a gap-ending sample: hold its rate over them (as for rate
        # data), else the lost increments are a free fall (3 s: 44 m of gravity missing)
        n_lost = lost_samples(tk, dt_nom, np.flatnonzero(gap))
        k = np.flatnonzero(gap)[n_lost > 0]
        if k.size:
            fac = (1.0 + n_lost[n_lost > 0])[:, None]
            g[k] = g[k] * fac
            a[k] = a[k] * fac
    if kind == "rate":
        dts = np.concatenate([[dt_nom], dt])
        g = g * dts[:, None]
        a = a * dts[:, None]
    q = QualityReport(n, len(kept_idx), tuple(issues), flagged, float(dt.max()))
    return ImuLog(tk.copy(), np.ascontiguousarray(g), np.ascontiguousarray(a), float(rate_hz),
                  time_scale, q, body, str(source))


def read_imu_csv(path, layout: ImuLayout, *, on_bad: str = "error", body: str = "b",
                 on_spike: str | None = None) -> ImuLog:
    """Read a CSV / text IMU log declared by ``layout`` -> :class:`ImuLog`.

    Converts units with the declared multipliers, applies the signed axis
    permutation (``v_b = M v_sensor``), converts rates to increments with the
    actual dt, and runs the quality checks with policy ``on_bad`` (module doc).
    ``body`` is a label stored in the log (e.g. 'frd' when ``layout.axes`` maps to
    forward-right-down). Raises :class:`InputError` (file, line, column).
    """
    fname = os.path.basename(str(path))
    layout.validate(fname)
    cols = layout.columns()
    vals, lines, header = read_table(path, cols, delimiter=layout.delimiter,
                                     header_rows=layout.header_rows, comment=layout.comment)
    # units written in the header must agree with the declared layout
    for k, u in header["units"].items():
        if u is None:
            continue
        if k == "time":
            declared, fld, known = layout.time_unit, "time_unit", TIME_UNITS
        elif k.startswith("g"):
            declared, fld = layout.gyro_unit, "gyro_unit"
            known = {**GYRO_RATE_UNITS, **GYRO_INCREMENT_UNITS}
        else:
            declared, fld = layout.accel_unit, "accel_unit"
            known = {**ACCEL_RATE_UNITS, **ACCEL_INCREMENT_UNITS}
        if u not in known:
            raise InputError(fname, header["line"], k, f"unknown unit {u!r} in the header "
                             f"(layout {fld}={declared!r})")
        if u != declared:
            raise InputError(fname, header["line"], k, f"header unit {u!r} disagrees with the "
                             f"declared {fld}={declared!r}")
    gs, as_ = layout.scales()
    M = axes_matrix(layout.axes, fname)
    graw = np.column_stack([vals["gx"], vals["gy"], vals["gz"]])
    araw = np.column_stack([vals["ax"], vals["ay"], vals["az"]])
    t = vals["time"] * TIME_UNITS[layout.time_unit]
    if layout.week is not None:        # GPS seconds since the GPS epoch (float: ~0.2 us resolution)
        t = vals["week"] * 604800.0 + t
        cols = {k: v for k, v in cols.items() if k != "week"}
    names = {k: (v if isinstance(v, str) else k) for k, v in cols.items()}
    return build_imu_log(t, (graw * gs) @ M.T, (araw * as_) @ M.T, kind=layout.kind,
                         rate_hz=layout.rate_hz, on_bad=on_bad, lines=lines, gyro_raw=graw,
                         accel_raw=araw, gyro_saturation=layout.gyro_saturation,
                         accel_saturation=layout.accel_saturation, time_scale=layout.time_scale,
                         body=body, source=path, field_names=names, on_spike=on_spike)
