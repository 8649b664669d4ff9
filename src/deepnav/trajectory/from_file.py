"""Truth from a user's position/attitude time series (CSV or Parquet).

File format
-----------
One row per epoch, columns by name (order free, extra columns ignored):

=================  =========================================================
``t``              time, s (strictly increasing; aliases ``time``, ``t_s``)
``lat_deg``        geodetic latitude, deg   } either geodetic position
``lon_deg``        longitude, deg           }  (aliases ``lat``, ``lon``,
``h_m``            ellipsoidal height, m    }  ``h``, ``height``)
``x_m y_m z_m``    or ECEF position, m (aliases ``x_e y_e z_e``)
``roll_deg``       NED roll, deg            } attitude of the body in local
``pitch_deg``      NED pitch, deg           } NED (aerospace z-y-x, see
``yaw_deg``        NED yaw (heading), deg   } attitude.dcm_nb_from_euler)
=================  =========================================================

CSV: one header line, comma separated, ``#`` starts a comment line.

Named formats (``fmt``): ``"columns"`` (default, the header above) or ``"groves"``,
the headerless CSV of P. D. Groves' book software (*Principles of GNSS, Inertial,
and Multisensor Integrated Navigation Systems*, 2nd ed., 2013, e.g. Profile_1.csv):
ten columns ``t`` (s), latitude, longitude (deg), height (m), north, east, down
velocity (m/s), roll, pitch, yaw (deg, NED). The velocity columns are not used
(velocity comes from the position spline like any file).
Errors name the file, the line (CSV, 1-based, counting the header) or the row
(Parquet, 0-based) and the column.

Method
------
The processing clock starts at the first record (``t = 0`` there; the file's
first time is kept in ``meta["t0_file"]``), and the run's ECI and launch frame
are those of the first record (origin at the first position, azimuth = first
yaw). The position (relative to the first point, in the east-north-up axes
there) and the unwrapped Euler angles are fitted with quintic splines (``scipy.interpolate.UnivariateSpline``,
``k = 5``; smoothing ``s = n sigma^2`` per axis from ``pos_sigma_m`` and
``att_sigma_deg``, the per-axis noise levels; 0 = interpolation), so velocity, acceleration and body rate are analytic
derivatives of one continuous model and stay mutually consistent::

    a_i (in e) = r_e'' + 2 w_ie x r_e' + w_ie x (w_ie x r_e),  f_b = C_be (a_i - G(r_e))
    w_ib_b = C_be w_ie_e + C_bn w_en_n + w_nb_b

with ``w_en_n = [lon' cos(lat), -lat', -lon' sin(lat)]`` (``lat' = v_N / (R_N + h)``,
``lon' = v_E / ((R_E + h) cos(lat))``) and ``w_nb_b`` from the Euler-angle rates.
Increments are Gauss-Legendre quadratures of these functions with intervals
split at the spline knots. Euler angles are singular at pitch = +-90 deg: the
file's attitude must stay away from it.
"""
from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np
from scipy.interpolate import UnivariateSpline

from ..attitude import dcm_nb_from_euler, euler_from_dcm_nb
from ..constants import DEG, OMEGA_E
from ..earth import dcm_en_enu, dcm_en_ned, ecef_to_geodetic, geodetic_to_ecef, gravitation, radii_of_curvature
from ..frames import LaunchFrame, dcm_ei
from ._quadrature import euler_lb_rates_to_w_b, integrate_intervals
from .base import Truth

__all__ = ["TrajectoryFileError", "read_trajectory_table", "truth_from_file",
           "truth_from_table", "write_trajectory"]

_ALIASES = {
    "t": ("t", "time", "t_s"),
    "lat_deg": ("lat_deg", "lat"),
    "lon_deg": ("lon_deg", "lon"),
    "h_m": ("h_m", "h", "height"),
    "x_m": ("x_m", "x_e"),
    "y_m": ("y_m", "y_e"),
    "z_m": ("z_m", "z_e"),
    "roll_deg": ("roll_deg", "roll"),
    "pitch_deg": ("pitch_deg", "pitch"),
    "yaw_deg": ("yaw_deg", "yaw"),
}


class TrajectoryFileError(ValueError):
    """A trajectory file is malformed; the message names file, line/row and column."""


def _resolve_columns(names, where):
    lower = {n.strip().lower(): n for n in names}
    found = {}
    for key, al in _ALIASES.items():
        for a in al:
            if a in lower:
                found[key] = lower[a]
                break
    missing = []
    if "t" not in found:
        missing.append("t")
    geo = all(k in found for k in ("lat_deg", "lon_deg", "h_m"))
    ecef = all(k in found for k in ("x_m", "y_m", "z_m"))
    if not (geo or ecef):
        missing.append("lat_deg/lon_deg/h_m (or x_m/y_m/z_m)")
    for k in ("roll_deg", "pitch_deg", "yaw_deg"):
        if k not in found:
            missing.append(k)
    if missing:
        raise TrajectoryFileError(f"{where}: missing column(s) {', '.join(missing)} "
                                  f"(columns present: {', '.join(names)})")
    pos = ("lat_deg", "lon_deg", "h_m") if geo else ("x_m", "y_m", "z_m")
    return found, pos


GROVES_COLUMNS = ("t", "lat_deg", "lon_deg", "h_m", "vn_m_s", "ve_m_s", "vd_m_s", "roll_deg",
                  "pitch_deg", "yaw_deg")
FORMATS = ("columns", "groves")


def _read_csv(path, fmt="columns"):
    where = str(path)
    with open(path, newline="") as fh:
        rows = []
        header = list(GROVES_COLUMNS) if fmt == "groves" else None
        header_line = 0
        for lineno, rec in enumerate(csv.reader(fh), start=1):
            if not rec or (rec[0].lstrip().startswith("#")) or all(not c.strip() for c in rec):
                continue
            if header is None:
                header, header_line = [c.strip() for c in rec], lineno
                continue
            if fmt == "groves" and not rows:
                try:
                    float(rec[0])
                except ValueError:
                    raise TrajectoryFileError(f"{where}, line {lineno}: format 'groves' has no header "
                                              f"line, got {rec[0].strip()!r} as the time") from None
            rows.append((lineno, rec))
    if header is None:
        raise TrajectoryFileError(f"{where}: empty file (no header line)")
    found, pos = _resolve_columns(header, where)
    keys = ["t", *pos, "roll_deg", "pitch_deg", "yaw_deg"]
    idx = [header.index(found[k]) for k in keys]
    data = np.empty((len(rows), len(keys)))
    lines = np.empty(len(rows), dtype=int)
    for i, (lineno, rec) in enumerate(rows):
        lines[i] = lineno
        if len(rec) != len(header):
            raise TrajectoryFileError(
                f"{where}, line {lineno}: {len(rec)} fields, " +
                (f"format 'groves' has {len(header)}" if fmt == "groves"
                 else f"the header (line {header_line}) has {len(header)}"))
        for j, c in enumerate(idx):
            s = rec[c].strip()
            try:
                v = float(s)
            except ValueError:
                raise TrajectoryFileError(f"{where}, line {lineno}, column '{header[c]}': "
                                          f"{s!r} is not a number") from None
            if not math.isfinite(v):
                raise TrajectoryFileError(f"{where}, line {lineno}, column '{header[c]}': "
                                          f"{s!r} is not finite")
            data[i, j] = v
    return data, pos, [f"line {n}" for n in lines], [found[k] for k in keys]


def _read_parquet(path):
    import pyarrow.parquet as pq
    where = str(path)
    tab = pq.read_table(path)
    found, pos = _resolve_columns(tab.column_names, where)
    keys = ["t", *pos, "roll_deg", "pitch_deg", "yaw_deg"]
    data = np.empty((tab.num_rows, len(keys)))
    for j, k in enumerate(keys):
        col = tab.column(found[k])
        try:
            arr = np.asarray(col.to_numpy(zero_copy_only=False), dtype=float)
        except (ValueError, TypeError):
            vals = col.to_pylist()
            for r, v in enumerate(vals):
                try:
                    float(v)
                except (TypeError, ValueError):
                    raise TrajectoryFileError(f"{where}, row {r}, column '{found[k]}': {v!r} "
                                              f"is not a number") from None
            arr = np.asarray(vals, dtype=float)
        bad = ~np.isfinite(arr)
        if bad.any():
            r = int(np.argmax(bad))
            raise TrajectoryFileError(f"{where}, row {r}, column '{found[k]}': value "
                                      f"{float(arr[r])!r} "
                                      f"is missing or not finite")
        data[:, j] = arr
    return data, pos, [f"row {r}" for r in range(tab.num_rows)], [found[k] for k in keys]


def read_trajectory_table(path, fmt: str = "columns"):
    """Read and validate a trajectory file (``fmt``: a named format, module doc).
    Returns a dict of float arrays (file units):
    ``t`` (s), ``r_e`` (n, 3) m (converted from geodetic if needed), ``roll_deg``,
    ``pitch_deg``, ``yaw_deg``."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such trajectory file")
    if fmt not in FORMATS:
        raise TrajectoryFileError(f"{path}: unknown trajectory format {fmt!r} (known: {', '.join(FORMATS)})")
    if fmt == "groves":
        data, pos, locs, cols = _read_csv(path, fmt)
    elif path.suffix.lower() in (".parquet", ".pq"):
        data, pos, locs, cols = _read_parquet(path)
    else:
        data, pos, locs, cols = _read_csv(path)
    if data.shape[0] < 6:
        raise TrajectoryFileError(f"{path}: {data.shape[0]} records, at least 6 are needed "
                                  f"for a quintic spline")
    t = data[:, 0]
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0)) + 1
        raise TrajectoryFileError(f"{path}, {locs[i]}, column '{cols[0]}': time {float(t[i])!r} "
                                  f"is not after the previous record's {float(t[i - 1])!r} "
                                  f"(time must increase strictly)")
    if pos[0] == "lat_deg":
        for j, lim in ((1, 90.0), (2, 360.0)):
            bad = np.abs(data[:, j]) > lim
            if bad.any():
                i = int(np.argmax(bad))
                raise TrajectoryFileError(f"{path}, {locs[i]}, column '{cols[j]}': "
                                          f"{float(data[i, j])} deg is out of range")
        r_e = geodetic_to_ecef(data[:, 1] * DEG, data[:, 2] * DEG, data[:, 3])
    else:
        r_e = data[:, 1:4].copy()
    bad = np.abs(data[:, 5]) >= 89.9
    if bad.any():
        i = int(np.argmax(bad))
        raise TrajectoryFileError(f"{path}, {locs[i]}, column '{cols[5]}': pitch "
                                  f"{float(data[i, 5])} deg "
                                  f"is too close to +-90 deg (Euler singularity)")
    return dict(t=t, r_e=r_e, roll_deg=data[:, 4], pitch_deg=data[:, 5], yaw_deg=data[:, 6],
                path=str(path))


class _SplineModel:
    def __init__(self, t, r_e, roll, pitch, yaw, pos_sigma_m, att_sigma_rad):
        self.r0 = r_e[0].copy()
        lat0, lon0, _ = ecef_to_geodetic(self.r0)
        self.C_eg = dcm_en_enu(lat0, lon0)          # fit axes: east, north, up at the start
        n = t.size
        s_pos = n * pos_sigma_m ** 2
        s_att = n * att_sigma_rad ** 2
        d_g = (r_e - self.r0) @ self.C_eg           # C_ge (r_e - r0)
        self.pos = [UnivariateSpline(t, d_g[:, j], k=5, s=s_pos) for j in range(3)]
        ang = np.stack([np.unwrap(roll), pitch, np.unwrap(yaw)], axis=1)
        self.att = [UnivariateSpline(t, ang[:, j], k=5, s=s_att) for j in range(3)]
        knots = np.concatenate([sp.get_knots() for sp in self.pos + self.att])
        self.breakpoints = np.unique(knots)
        self.w = np.array([0.0, 0.0, OMEGA_E])

    def _pos(self, ts, nu=0):
        return np.stack([sp(ts, nu) for sp in self.pos], -1) @ self.C_eg.T

    def position(self, ts):
        return self.r0 + self._pos(ts)

    def attitude_angles(self, ts):
        return np.stack([sp(ts) for sp in self.att], -1)

    def full(self, ts):
        """r_e, v_e, a_i (in e), C_eb, w_ib_b, f_b at times ts (file clock)."""
        r_e = self.position(ts)
        v_e = self._pos(ts, 1)
        a_e = self._pos(ts, 2)
        w = self.w
        a_i = a_e + 2.0 * np.cross(w, v_e) + np.cross(w, np.cross(w, r_e))
        f_e = a_i - gravitation(r_e)
        lat, lon, h = ecef_to_geodetic(r_e)
        C_en = dcm_en_ned(lat, lon)
        v_n = np.einsum("nji,nj->ni", C_en, v_e)
        RN, RE = radii_of_curvature(lat)
        dlat = v_n[:, 0] / (RN + h)
        dlon = v_n[:, 1] / ((RE + h) * np.cos(lat))
        w_en_n = np.stack([dlon * np.cos(lat), -dlat, -dlon * np.sin(lat)], -1)
        roll, pitch, yaw = (sp(ts) for sp in self.att)
        droll, dpitch, dyaw = (sp(ts, 1) for sp in self.att)
        C_nb = dcm_nb_from_euler(roll, pitch, yaw)
        C_eb = C_en @ C_nb
        w_nb_b = euler_lb_rates_to_w_b(yaw, pitch, roll, dyaw, dpitch, droll)   # z-y-x order
        w_in_n = np.einsum("nji,j->ni", C_en, w) + w_en_n
        w_ib_b = np.einsum("nji,nj->ni", C_nb, w_in_n) + w_nb_b
        f_b = np.einsum("nji,nj->ni", C_eb, f_e)
        return r_e, v_e, a_i, C_eb, w_ib_b, f_b


def truth_from_table(t, r_e, roll, pitch, yaw, rate_hz=200.0, pos_sigma_m=0.0,
                     att_sigma_deg=0.0, name="from_file", n_nodes=4, source="") -> Truth:
    """Truth from arrays: times ``t`` (n,) s, ECEF positions ``r_e`` (n, 3) m, NED Euler
    angles ``roll, pitch, yaw`` (n,) rad. See :func:`truth_from_file`."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 6 or np.any(np.diff(t) <= 0):
        raise ValueError("truth_from_table: t must be 1-D, strictly increasing, >= 6 samples")
    model = _SplineModel(t, np.asarray(r_e, dtype=float), np.asarray(roll, dtype=float),
                         np.asarray(pitch, dtype=float), np.asarray(yaw, dtype=float),
                         pos_sigma_m, att_sigma_deg * DEG)
    t0 = float(t[0])
    dt = 1.0 / rate_hz
    n = int(math.floor((t[-1] - t0) * rate_hz + 1e-9))
    if n < 1:
        raise ValueError("truth_from_table: the time span is shorter than one sample")
    tg = np.arange(n + 1) * dt                       # processing clock: 0 at the first record

    def full(ts):
        return model.full(np.asarray(ts) + t0)

    r_e_g, v_e_g, a_i_g, C_eb, w_ib_b, f_b = full(tg)
    lat0, lon0, h0 = ecef_to_geodetic(model.r0)
    yaw0 = float(model.att[2](t0))
    frame = LaunchFrame(float(lat0), float(lon0), float(h0), yaw0)
    r_l, v_l = frame.from_ecef(tg, r_e_g, v_e_g)
    C_li_ie = frame.C_li @ np.swapaxes(dcm_ei(tg), -1, -2)
    C_lb = C_li_ie @ C_eb
    a_l = np.einsum("nij,nj->ni", C_li_ie, a_i_g)
    inc = integrate_intervals(lambda s: np.concatenate(full(s)[4:], axis=1), tg, n_nodes,
                              model.breakpoints - t0)
    meta = dict(t0_file=t0, source=source, pos_sigma_m=pos_sigma_m,
                att_sigma_deg=att_sigma_deg, breakpoints=model.breakpoints - t0)
    return Truth(frame, tg, r_l, v_l, C_lb, f_b, w_ib_b, inc[:, :3].copy(), inc[:, 3:].copy(),
                 a_l, name=name, meta=meta)


def truth_from_file(path, rate_hz=200.0, pos_sigma_m=0.0, att_sigma_deg=0.0,
                    name=None, n_nodes=4, fmt: str = "columns") -> Truth:
    """Truth from a CSV or Parquet trajectory file (format in the module doc).

    rate_hz: output grid rate, Hz (the grid starts at the first record, processing time 0,
        and ends at the last sample not after the last record).
    pos_sigma_m, att_sigma_deg: noise levels of the file's positions (m) and angles (deg)
        setting the spline smoothing (0: interpolating splines).
    Raises :class:`TrajectoryFileError` (a ValueError) naming the file, line/row and column.
    """
    tab = read_trajectory_table(path, fmt)
    return truth_from_table(tab["t"], tab["r_e"], tab["roll_deg"] * DEG, tab["pitch_deg"] * DEG,
                            tab["yaw_deg"] * DEG, rate_hz=rate_hz, pos_sigma_m=pos_sigma_m,
                            att_sigma_deg=att_sigma_deg,
                            name=Path(path).stem if name is None else name,
                            n_nodes=n_nodes, source=str(path))


def write_trajectory(truth: Truth, path, step=1, ecef=False):
    """Write every ``step``-th sample of a truth as a trajectory file (CSV, or Parquet for a
    ``.parquet`` suffix) in the format :func:`truth_from_file` reads: ``t`` (s),
    ``lat_deg, lon_deg, h_m`` (or ``x_m, y_m, z_m`` with ``ecef=True``), and NED
    ``roll_deg, pitch_deg, yaw_deg``. Written atomically (temp file + os.replace)."""
    path = Path(path)
    idx = np.arange(0, truth.n_samples, step)
    r_e, _, C_eb = truth.ecef()
    r_e, C_eb = r_e[idx], C_eb[idx]
    lat, lon, h = ecef_to_geodetic(r_e)
    C_nb = np.swapaxes(dcm_en_ned(lat, lon), -1, -2) @ C_eb
    roll, pitch, yaw = euler_from_dcm_nb(C_nb)
    if ecef:
        cols = {"t": truth.t[idx], "x_m": r_e[:, 0], "y_m": r_e[:, 1], "z_m": r_e[:, 2]}
    else:
        cols = {"t": truth.t[idx], "lat_deg": lat / DEG, "lon_deg": lon / DEG, "h_m": h}
    cols.update(roll_deg=roll / DEG, pitch_deg=pitch / DEG, yaw_deg=yaw / DEG)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            import pyarrow as pa
            import pyarrow.parquet as pq
            pq.write_table(pa.table(cols), tmp)
        else:
            M = np.stack(list(cols.values()), axis=1)
            with open(tmp, "w") as fh:
                fh.write(",".join(cols) + "\n")
                np.savetxt(fh, M, delimiter=",", fmt="%.15g")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
