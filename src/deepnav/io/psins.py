"""Readers for PSINS-toolbox data: the compact ``.imu`` text format and the
tightly coupled demo set ``insgpseo_tc.mat``.

Axes and attitude
-----------------
PSINS mounts the IMU "X-Right, Y-Forward, Z-Up" (RFU) and expresses attitude in
ENU as ``att = [pitch, roll, yaw]`` with ``C_enu,rfu = Rz(yaw) Rx(pitch) Ry(roll)``
(active rotations; yaw positive counter-clockwise, i.e. from north towards west).
deepnav works in NED with forward-right-down bodies, so by default (``body='frd'``)
the readers map ``v_frd = [v_y, v_x, -v_z]_rfu`` (axes ``['y', 'x', '-z']``) and
:meth:`PsinsHeader.dcm_nb0` gives ``C_nb = P C_enu,rfu P`` with
``P = [[0,1,0],[1,0,0],[0,0,-1]]`` (P maps ENU->NED and RFU->FRD alike). For
small tilts NED roll = PSINS roll, NED pitch = PSINS pitch and
**NED yaw (heading, clockwise from north) = -PSINS yaw**; so the header's
yaw -90.6 deg is a heading of +90.6 deg (the forward axis points east).
``body='rfu'`` keeps the raw PSINS axes.

``.imu`` format (as described in its own comment header)
--------------------------------------------------------
Lines starting with ``%`` are comments. Then three header rows:
(1) pitch, roll, yaw (deg), VE, VN, VU (m/s) - approximate;
(2) latitude, longitude (deg), height (m), t0 (s), sampling interval (ms), g (m/s^2);
(3) gyro scale factors x, y, z (arcsec/count), accelerometer scale factors
(micro-g * s / count). Then rows of six integer counts (gyro x, y, z angle
increments, accelerometer x, y, z velocity increments), optionally a seventh
column: a timing correction in microseconds.

The micro-g of the accelerometer scale is ``1e-6 * g`` with the g of header row 2
(9.780327, PSINS's ``glv.g0``), not the standard 9.80665: with it the mean specific
force of ``lasergyro.imu`` is 9.7955 m/s^2, equal to WGS-84 normal gravity at
34.246 N, 380 m (9.7955); with 9.80665 it would be 0.27 % too large.

Time: sample k (0-based) ends at ``t0 + (k + 1) dt [+ correction_k * 1e-6]``;
its increments cover ``[t_{k-1}, t_k]`` (the first from t0).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..attitude import euler_from_dcm_nb
from ..constants import ARCSEC, C_LIGHT, DEG, F_L1
from .errors import InputError
from .imu_readers import ImuLog, axes_matrix, build_imu_log

__all__ = ["PsinsHeader", "read_psins_imu", "psins_att_to_dcm_nb", "GnssObsTable",
           "PsinsTcData", "read_psins_tc_mat", "EPHS_COLUMNS", "body_axes"]

P_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def body_axes(body: str, file="<psins>"):
    if body == "frd":
        return ("y", "x", "-z")
    if body == "rfu":
        return ("x", "y", "z")
    raise InputError(file, None, "body", f"expected 'frd' or 'rfu', got {body!r}")


def psins_att_to_dcm_nb(pitch, roll, yaw) -> np.ndarray:
    """PSINS ENU attitude (rad) -> ``C_nb`` (3,3), n = NED, b = FRD (module docstring)."""
    si, ci = math.sin(pitch), math.cos(pitch)
    sj, cj = math.sin(roll), math.cos(roll)
    sk, ck = math.sin(yaw), math.cos(yaw)
    Rz = np.array([[ck, -sk, 0], [sk, ck, 0], [0, 0, 1.0]])
    Rx = np.array([[1.0, 0, 0], [0, ci, -si], [0, si, ci]])
    Ry = np.array([[cj, 0, sj], [0, 1.0, 0], [-sj, 0, cj]])
    return P_ENU_NED @ (Rz @ Rx @ Ry) @ P_ENU_NED


@dataclass(frozen=True)
class PsinsHeader:
    """Header of a PSINS ``.imu`` file, in SI.

    ``att0_psins``: (pitch, roll, yaw) rad in the PSINS ENU convention;
    ``vel0_enu`` (3,) m/s; ``lat``, ``lon`` rad, ``h`` m; ``t0`` s; ``dt`` s;
    ``g`` m/s^2 (the g of the micro-g unit); ``gyro_scale`` (3,) rad/count;
    ``accel_scale`` (3,) (m/s)/count; ``has_timing`` whether a 7th column was present.
    """

    att0_psins: tuple
    vel0_enu: tuple
    lat: float
    lon: float
    h: float
    t0: float
    dt: float
    g: float
    gyro_scale: tuple
    accel_scale: tuple
    has_timing: bool = False

    def dcm_nb0(self) -> np.ndarray:
        """Initial ``C_nb`` (NED, FRD body) from the header attitude."""
        return psins_att_to_dcm_nb(*self.att0_psins)

    def euler_ned0(self) -> tuple[float, float, float]:
        """Initial (roll, pitch, yaw) rad in NED / FRD (yaw ~ -PSINS yaw)."""
        r, p, y = euler_from_dcm_nb(self.dcm_nb0())
        return float(r), float(p), float(y)

    @property
    def vel0_ned(self) -> np.ndarray:
        e, n, u = self.vel0_enu
        return np.array([n, e, -u])


def _num(fname, lineno, field, s):
    try:
        return float(s)
    except ValueError:
        raise InputError(fname, lineno, field, f"expected a number, got {s!r}") from None


_HDR_FIELDS = (
    ("pitch0_deg", "roll0_deg", "yaw0_deg", "VE0", "VN0", "VU0"),
    ("lat0_deg", "lon0_deg", "h0_m", "t0_s", "dt_ms", "g"),
    ("gf_x", "gf_y", "gf_z", "af_x", "af_y", "af_z"),
)
_DATA_FIELDS = ("gx", "gy", "gz", "ax", "ay", "az", "t_corr_us")


def read_psins_imu(path, *, body: str = "frd", on_bad: str = "error",
                   gyro_saturation: float | None = None, accel_saturation: float | None = None
                   ) -> tuple[ImuLog, PsinsHeader]:
    """Read a PSINS ``.imu`` file -> (ImuLog, PsinsHeader).

    ``ImuLog.t`` is in seconds on the file's clock (t0 from header row 2,
    ``time_scale='psins_t0'``); increments in rad and m/s in ``body`` axes
    ('frd' default or 'rfu'). Saturation limits are in counts.
    Raises :class:`InputError` for a bad header (wrong number of values, text,
    non-positive interval or scale, latitude out of range), a row whose column
    count is not 6 or 7 (or differs from the first row's), a non-integer count.
    """
    fname = os.path.basename(str(path))
    axes = body_axes(body, fname)
    try:
        fh = open(path, "r", encoding="utf-8", errors="replace")
    except OSError as e:
        raise InputError(fname, None, None, f"cannot open: {e.strerror or e}") from None
    hdr = []
    hdr_lines = []
    rows = []
    lines = []
    ncol = None
    lineno = 0
    with fh:
        for lineno, raw in enumerate(fh, start=1):
            s = raw.strip()
            if not s or s.startswith("%"):
                continue
            parts = s.split()
            if len(hdr) < 3:
                names = _HDR_FIELDS[len(hdr)]
                if len(parts) != 6:
                    fld = names[min(len(parts), 5)]
                    raise InputError(fname, lineno, fld,
                                     f"header row {len(hdr) + 1} needs 6 values, got {len(parts)}")
                hdr.append([_num(fname, lineno, n, p) for n, p in zip(names, parts)])
                hdr_lines.append(lineno)
                continue
            if ncol is None:
                if len(parts) not in (6, 7):
                    fld = _DATA_FIELDS[min(len(parts), 6)]
                    raise InputError(fname, lineno, fld, f"expected 6 or 7 columns, got {len(parts)}")
                ncol = len(parts)
            if len(parts) != ncol:
                fld = _DATA_FIELDS[min(len(parts), ncol - 1)] if len(parts) < ncol else f"#{ncol + 1}"
                raise InputError(fname, lineno, fld, f"expected {ncol} columns, got {len(parts)}")
            try:
                rows.append([int(p) for p in parts])
            except ValueError:
                for n, p in zip(_DATA_FIELDS, parts):
                    try:
                        int(p)
                    except ValueError:
                        what = "an integer count" if n != "t_corr_us" else "an integer (us)"
                        try:
                            float(p)
                            got = f"the non-integer {p!r}"
                        except ValueError:
                            got = repr(p)
                        raise InputError(fname, lineno, n, f"expected {what}, got {got}") from None
            lines.append(lineno)
    if len(hdr) < 3:
        raise InputError(fname, lineno + 1, _HDR_FIELDS[len(hdr)][0],
                         f"file ends after {len(hdr)} of 3 header rows (truncated?)")
    if not rows:
        raise InputError(fname, lineno + 1, "gx", "no data rows after the header (truncated?)")
    (p0, r0, y0, ve, vn, vu), (lat, lon, h, t0, dt_ms, g), sf = hdr
    if not (dt_ms > 0):
        raise InputError(fname, hdr_lines[1], "dt_ms", f"sampling interval must be > 0 ms, got {dt_ms}")
    if not (-90 <= lat <= 90):
        raise InputError(fname, hdr_lines[1], "lat0_deg", f"latitude {lat} deg out of [-90, 90]")
    if not (9.7 < g < 9.9):
        raise InputError(fname, hdr_lines[1], "g", f"expected a gravity value near 9.8 m/s^2, got {g}")
    for n, v in zip(_HDR_FIELDS[2], sf):
        if not (v > 0):
            raise InputError(fname, hdr_lines[2], n, f"scale factor must be > 0, got {v}")
    dt = dt_ms * 1e-3
    gyro_scale = tuple(v * ARCSEC for v in sf[:3])
    accel_scale = tuple(v * 1e-6 * g for v in sf[3:])
    header = PsinsHeader((p0 * DEG, r0 * DEG, y0 * DEG), (ve, vn, vu), lat * DEG, lon * DEG, h,
                         t0, dt, g, gyro_scale, accel_scale, ncol == 7)
    counts = np.asarray(rows, dtype=np.int64)
    n = len(counts)
    t = t0 + dt * np.arange(1, n + 1)
    if ncol == 7:
        t = t + counts[:, 6] * 1e-6
    M = axes_matrix(axes, fname)
    graw = counts[:, 0:3].astype(float)
    araw = counts[:, 3:6].astype(float)
    log = build_imu_log(t, (graw * np.array(gyro_scale)) @ M.T, (araw * np.array(accel_scale)) @ M.T,
                        kind="increment", rate_hz=1.0 / dt, on_bad=on_bad, lines=np.asarray(lines),
                        gyro_raw=graw, accel_raw=araw, gyro_saturation=gyro_saturation,
                        accel_saturation=accel_saturation, time_scale="psins_t0", body=body,
                        source=path)
    return log, header


# ----------------------------------------------------------------------------- insgpseo_tc.mat
#: Column names of the PSINS ``ephs`` rows (0-based order), verified on
#: insgpseo_tc.mat: sqrt_A 5153.6-5153.7, e 0.002-0.014, i0 0.93-0.97 rad,
#: toc = toe = 187200 (multiple of 16 s, = 2 h epoch), IODE 22-181, week 2183,
#: TGD ~ -1e-8 s, Omega_dot ~ -8e-9 rad/s, delta_n ~ 4e-9 rad/s. Columns 22..30
#: follow the RINEX 2 broadcast-orbit order after i_dot; codes_L2, L2P_flag,
#: health, IODC, t_transmit and fit_interval are 0 in this file, accuracy NaN.
EPHS_COLUMNS = (
    "prn", "toc", "af0", "af1", "af2", "iode", "crs", "delta_n", "m0", "cuc", "e", "cus",
    "sqrt_a", "toe", "cic", "omega0", "cis", "i0", "crc", "omega", "omega_dot", "i_dot",
    "codes_l2", "week", "l2p_flag", "accuracy", "health", "tgd", "iodc", "t_transmit",
    "fit_interval",
)
EPHS_UNITS = {
    "prn": "-", "toc": "s of GPS week", "af0": "s", "af1": "s/s", "af2": "s/s^2", "iode": "-",
    "crs": "m", "delta_n": "rad/s", "m0": "rad", "cuc": "rad", "e": "-", "cus": "rad",
    "sqrt_a": "m^0.5", "toe": "s of GPS week", "cic": "rad", "omega0": "rad", "cis": "rad",
    "i0": "rad", "crc": "m", "omega": "rad", "omega_dot": "rad/s", "i_dot": "rad/s",
    "week": "GPS week", "tgd": "s",
}


@dataclass(frozen=True, eq=False)
class GnssObsTable:
    """GNSS observations as parallel (M,) arrays, one row per (epoch, satellite).

    ``sow`` GPS seconds of week; ``prn`` int; ``pseudorange_m`` (C1);
    ``doppler_hz`` L1 Doppler (positive when the range shrinks);
    ``pseudorange_rate_m_s = -doppler_hz * C_LIGHT / F_L1`` (= d(pseudorange)/dt);
    ``range2_m`` the file's second range column; ``accuracy`` its small
    accuracy-like column (units not documented by the source).
    """

    sow: np.ndarray
    prn: np.ndarray
    pseudorange_m: np.ndarray
    doppler_hz: np.ndarray
    pseudorange_rate_m_s: np.ndarray
    range2_m: np.ndarray
    accuracy: np.ndarray

    def __len__(self):
        return len(self.sow)


@dataclass(frozen=True, eq=False)
class PsinsTcData:
    """``insgpseo_tc.mat``: ``imu`` (ImuLog, t in GPS seconds of week), ``obs``,
    ``eph`` (dict name -> (n_sat,) array, names :data:`EPHS_COLUMNS`, only rows
    with data), ``t0`` (GPS sow of the IMU start)."""

    imu: ImuLog
    obs: GnssObsTable
    eph: dict
    t0: float


def _check_doppler(fname, o):
    """Verify that column 6 is -d(C1)/dt in m/s (see :func:`read_psins_tc_mat`)."""
    idx = np.lexsort((o[:, 0], o[:, 1]))
    a = o[idx]
    same = (np.diff(a[:, 1]) == 0) & (np.abs(np.diff(a[:, 0]) - 1.0) < 1e-6)
    if same.sum() < 10:
        return
    rate = np.diff(a[:, 2])[same]
    d = 0.5 * (a[1:, 5] + a[:-1, 5])[same]
    scale = float(np.median(np.abs(d)))
    if scale == 0.0:
        return
    res = float(np.median(np.abs(rate + d)))
    if res > 0.05 * scale:
        flipped = float(np.median(np.abs(rate - d))) < 0.05 * scale
        hz = float(np.median(np.abs(rate + d * C_LIGHT / F_L1))) < 0.05 * scale
        hint = ("it has the opposite sign (+d(C1)/dt)" if flipped else
                "it looks like Hz" if hz else "it does not follow the pseudorange")
        r = int(idx[1:][same][0])
        raise InputError(fname, r + 1, "obss.doppler",
                         f"expected -d(C1)/dt in m/s (median mismatch {res:.3g} m/s for a median "
                         f"|value| of {scale:.3g}); {hint}")


def read_psins_tc_mat(path, *, axes=("-x", "y", "-z"), body: str = "frd", on_bad: str = "bridge",
                      check_doppler: bool = True) -> PsinsTcData:
    """Read PSINS's tightly coupled demo ``.mat`` (MATLAB v5, ``scipy.io.loadmat``).

    ``imu`` (N,7): gyro angle increments (rad), accelerometer velocity increments
    (m/s), x, y, z in PSINS RFU axes (mapped to ``body``), time from ``t0`` (s);
    ``ImuLog.t = t0 + imu[:, 6]`` (GPS sow).

    **Axes.** The data contradict PSINS's usual right-forward-up mounting; the
    stored axes are back-right-up. Checked on the file: (1) over 1 s windows the
    stored y specific force follows the yaw rate (correlation 0.93; x: 0.07) with
    ``f_y = -v w_z``, v = 2.7 to 6 m/s, so y is lateral; (2) the speed from a
    Doppler least-squares velocity (broadcast ephemerides of this file, 136
    epochs) changes as ``d|v|/dt = -0.99 f_x`` (correlation -0.86; y and z
    below 0.06), so the vehicle moves along -x. The default
    ``axes=('-x', 'y', '-z')`` therefore gives forward-right-down
    (``body='frd'``); pass ``axes=('x', 'y', 'z'), body='raw'`` for the stored axes.
    ``axes`` is a signed permutation as in :func:`~deepnav.io.imu_readers.axes_matrix`.

    The record has a few late samples
    (dt 0.008 s then 0.002 s at 200 Hz), so the default policy is 'bridge'
    (flagged, increments kept as recorded).

    ``obss`` (M,6): sow, PRN, C1 (m), second range (m), accuracy, Doppler.
    The Doppler column is stored **in m/s, with the Doppler sign** (positive for a
    shrinking range): ``d(C1)/dt + col6`` is a few mm/s in median for every
    satellite, while reading it as Hz would give rates 5.25 x too small. So
    ``pseudorange_rate_m_s = -col6`` and ``doppler_hz = col6 * F_L1 / C_LIGHT``
    (then ``pseudorange_rate = -doppler_hz * C_LIGHT / F_L1``). The second range
    column changes at the same rate as C1 and differs from it by a constant of
    tens of km (to a few m over 30 min): an accumulated carrier-phase range with
    an arbitrary offset, returned as ``range2_m`` and not otherwise used.

    With ``check_doppler`` the reader verifies this on the data (consecutive 1 s
    epochs of each satellite) and raises :class:`InputError` when the column
    is not -d(C1)/dt in m/s (e.g. stored in Hz, or with the other sign).

    ``ephs`` (32,31): one LNAV row per PRN (rows of zeros for absent satellites
    are dropped), columns :data:`EPHS_COLUMNS`.

    Errors name the file, the variable (``imu``, ``obss.C1``...) and, as
    ``line``, the 1-based matrix row where there is one.
    """
    import scipy.io

    fname = os.path.basename(str(path))
    try:
        m = scipy.io.loadmat(path)
    except Exception as e:  # scipy raises MatReadError, ValueError, OSError, TypeError...
        raise InputError(fname, None, None, f"cannot read as a MATLAB v5 file: {e}") from None
    for k, nc in (("imu", 7), ("obss", 6), ("ephs", 31), ("t0", 1)):
        if k not in m:
            raise InputError(fname, None, k, "variable missing")
        a = np.asarray(m[k])
        if a.ndim != 2 or a.shape[1] != nc:
            raise InputError(fname, None, k, f"expected an (N, {nc}) array, got shape {a.shape}")
    t0 = float(np.asarray(m["t0"]).ravel()[0])
    try:
        imu = np.asarray(m["imu"], dtype=float)
    except (TypeError, ValueError):
        raise InputError(fname, None, "imu", "expected a numeric array") from None
    M = axes_matrix(axes, fname)
    if not np.issubdtype(imu.dtype, np.number):
        raise InputError(fname, None, "imu", f"expected a numeric array, got dtype {imu.dtype}")
    # 200 Hz (the demo file), unless the stamps say otherwise (a decimated copy)
    dts = np.diff(imu[:, 6])
    med = float(np.median(dts[np.isfinite(dts) & (dts > 0)])) if np.any(np.isfinite(dts) & (dts > 0)) else 0.005
    rate = 200.0 if abs(med * 200.0 - 1.0) < 0.01 else 1.0 / med
    log = build_imu_log(t0 + imu[:, 6], imu[:, 0:3] @ M.T, imu[:, 3:6] @ M.T, kind="increment",
                        rate_hz=rate, on_bad=on_bad, time_scale="gps_sow", body=body,
                        source=path, lines=np.arange(1, len(imu) + 1), gyro_raw=imu[:, 0:3],
                        accel_raw=imu[:, 3:6],
                        field_names={"time": "imu.t", "gx": "imu.gx", "gy": "imu.gy", "gz": "imu.gz",
                                     "ax": "imu.ax", "ay": "imu.ay", "az": "imu.az"})
    o = np.asarray(m["obss"], dtype=float)
    bad = ~np.isfinite(o[:, [0, 1, 2, 5]])
    if bad.any():
        r = int(np.flatnonzero(bad.any(1))[0])
        c = ("sow", "prn", "C1", "doppler")[int(np.argmax(bad[r]))]
        raise InputError(fname, r + 1, f"obss.{c}", "not a finite number")
    if check_doppler:
        _check_doppler(fname, o)
    col6 = o[:, 5]
    lam = C_LIGHT / F_L1
    obs = GnssObsTable(o[:, 0].copy(), o[:, 1].astype(np.int64), o[:, 2].copy(), col6 / lam,
                       -col6.copy(), o[:, 3].copy(), o[:, 4].copy())
    e = np.asarray(m["ephs"], dtype=float)
    keep = (e[:, 0] > 0) & (e[:, 12] != 0)      # absent satellites: sqrt(A) 0 (NaN is kept: refused later)
    rows = np.flatnonzero(keep) + 1
    e = e[keep]
    eph = {name: e[:, j].copy() for j, name in enumerate(EPHS_COLUMNS)}
    eph["prn"] = eph["prn"].astype(np.int64)
    eph["row"] = rows                            # 1-based row of ``ephs`` (for messages)
    return PsinsTcData(log, obs, eph, t0)
