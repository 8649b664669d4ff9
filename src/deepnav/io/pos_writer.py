"""RTKLIB ``.pos`` solution files (the RTKPOST / RNX2RTKP text output, demo5 columns).

One line per epoch, time GPST as ``yyyy/mm/dd hh:mm:ss.sss`` (rounded to the
millisecond before the calendar conversion, as RTKLIB's ``time2str``), fields
separated by one blank, the C formats of RTKLIB ``solution.c`` (``outpos`` /
``outecef``)::

    llh: lat lon (%14.9f deg)  h (%10.4f m)  Q ns (%3d)
         sdn sde sdu sdne sdeu sdun (%8.4f m)  age (%6.2f s)  ratio (%6.1f)
         [vn ve vu (%10.5f m/s)  sdvn (%9.5f) sdve sdvu sdvne sdveu sdvun (%8.5f m/s)]
    xyz: x y z (%14.4f m)  Q ns  sdx sdy sdz sdxy sdyz sdzx  age ratio
         [vx vy vz (%10.5f)  sdvx (%9.5f) sdvy sdvz sdvxy sdvyz sdvzx (%8.5f)]

Covariances: ``cov_e`` (N,3,3) of the ECEF position (m^2) is rotated to local
ENU, ``Q_enu = C^T P C`` with ``C = C_e,enu`` at the solution's geodetic position;
``sdn = sqrt(Q_nn)``, ``sde = sqrt(Q_ee)``, ``sdu = sqrt(Q_uu)`` and the cross
terms are RTKLIB's signed square roots ``sdne = sgn(Q_en) sqrt|Q_en|``, ``sdeu``
from ``Q_eu``, ``sdun`` from ``Q_un``. Velocity ``v_e`` (N,3) ECEF m/s is written as
north, east, **up** (``vu`` positive upwards) with ``cov_v`` treated likewise.
Without a covariance the sigma columns are 0, as RTKLIB writes them. Epochs whose
position is not finite are skipped (RTKLIB writes no line for an epoch without a
solution). Quality ``q``: 1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP.

The header mirrors RTKLIB's: ``% program : ...``, caller lines, the legend line
and the column line ``%  GPST  latitude(deg) longitude(deg) height(m) Q ns
sdn(m) ...`` that :func:`deepnav.io.reference.read_rtklib_pos` (and RTKPLOT,
POS2KML) key on. The file is written atomically.
"""
from __future__ import annotations

import numpy as np

from .._fmt import fixed as _fixed
from ..earth import dcm_en_enu, ecef_to_geodetic
from .atomic import atomic_write

__all__ = ["write_pos", "Q_FIX", "Q_FLOAT", "Q_SBAS", "Q_DGPS", "Q_SINGLE", "Q_PPP"]

Q_FIX, Q_FLOAT, Q_SBAS, Q_DGPS, Q_SINGLE, Q_PPP = 1, 2, 3, 4, 5, 6

_LEGEND = {
    "llh": "% (lat/lon/height=WGS84/ellipsoidal,Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp,"
           "ns=# of satellites)",
    "xyz": "% (x/y/z-ecef=WGS84,Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp,ns=# of satellites)",
}


def _sqvar(x):
    """RTKLIB's signed square root of a covariance term."""
    return np.sign(x) * np.sqrt(np.abs(x))


def _sig6(cov, C=None):
    """(N,6) [s11, s22, s33, s12, s23, s31] in RTKLIB's order (NEU: n, e, u, ne, eu, un;
    xyz: x, y, z, xy, yz, zx)."""
    n = cov.shape[0]
    out = np.zeros((n, 6))
    ok = np.all(np.isfinite(cov.reshape(n, -1)), axis=1)
    if C is not None:
        Q = np.einsum("nji,njk,nkl->nil", C, cov, C)     # C^T P C, ENU order
        # e=0, n=1, u=2  ->  n, e, u, ne, eu, un
        idx = ((1, 1), (0, 0), (2, 2), (1, 0), (0, 2), (2, 1))
    else:
        Q = cov
        idx = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (2, 0))
    for k, (a, b) in enumerate(idx):
        v = Q[:, a, b]
        out[:, k] = np.sqrt(np.clip(v, 0.0, None)) if a == b else _sqvar(v)
    out[~ok] = 0.0
    return out


def _time_strings(week, sow):
    """``yyyy/mm/dd hh:mm:ss.sss`` of GPST (week, sow) arrays, rounded to the millisecond
    first (RTKLIB's ``time2str``): one NumPy datetime64 conversion for all epochs (the
    calendar is proleptic Gregorian, as :mod:`datetime`'s)."""
    week = np.asarray(week, dtype=np.int64)
    sow = np.asarray(sow, dtype=float)
    ms = np.round((week.astype(float) * 604800.0 + sow) * 1000.0).astype(np.int64)
    t = np.datetime64("1980-01-06T00:00:00", "ms") + ms.astype("timedelta64[ms]")
    return [x.replace("-", "/").replace("T", " ") for x in np.datetime_as_string(t, unit="ms").tolist()]


def _rows(ts, fields, fmt, values):
    """The data lines: ``ts`` (n,) time strings, ``fields`` [(width, decimals or None)],
    ``values`` (n, len(fields)) float (integer columns hold integers). One NumPy pass
    builds the text (:func:`_fixed`); a row with a field it cannot render exactly is
    written by ``fmt % (ts, *row)`` as before (the reference: tests/io/test_pos_writer.py)."""
    n = len(ts)
    if n == 0:
        return []
    tb = np.frombuffer("".join(ts).encode("ascii"), np.uint8)
    if any(len(t) != 23 for t in ts) or tb.size != 23 * n:
        return [fmt % (t, *row) for t, row in zip(ts, values.tolist())]
    parts = [tb.reshape(n, 23)]
    bad = np.zeros(n, bool)
    sp = np.full((n, 1), 32, np.uint8)
    for j, (w, d) in enumerate(fields):
        a, b = _fixed(values[:, j], w, d)
        parts += [sp, a]
        bad |= b
    text = np.concatenate(parts, axis=1).tobytes().decode("ascii")
    L = len(text) // n
    lines = [text[i:i + L] for i in range(0, len(text), L)]
    for i in np.flatnonzero(bad).tolist():
        row = values[i].tolist()
        for j, (_, d) in enumerate(fields):
            if d is None:
                row[j] = int(values[i, j])
        lines[i] = fmt % (ts[i], *row)
    return lines


def _col(x, n, name, dtype=float):
    a = np.asarray(x, dtype=dtype)
    if a.ndim == 0:
        a = np.full(n, a)
    if a.shape != (n,):
        raise ValueError(f"write_pos: {name} must be a scalar or ({n},), got {a.shape}")
    return a


def write_pos(path, week, sow, r_e, *, q, ns, cov_e=None, v_e=None, cov_v=None,
              program: str = "deepnav", header_lines=(), age=0.0, ratio=0.0,
              form: str = "llh") -> int:
    """Write an RTKLIB ``.pos`` file (see the module doc); returns the lines written.

    week (N,) or scalar GPST week; sow (N,) GPST seconds of ``week`` (may exceed a
    week); r_e (N,3) ECEF m; q, ns scalar or (N,) (solution quality, satellites used);
    cov_e (N,3,3) ECEF position covariance m^2; v_e (N,3) ECEF velocity m/s (adds the
    velocity columns); cov_v (N,3,3) (m/s)^2; age (s), ratio scalar or (N,);
    header_lines extra ``%`` comment lines (without the ``%``); form 'llh' or 'xyz'."""
    if form not in ("llh", "xyz"):
        raise ValueError(f"write_pos: form must be 'llh' or 'xyz', got {form!r}")
    r_e = np.asarray(r_e, dtype=float).reshape(-1, 3)
    n = r_e.shape[0]
    sow = _col(sow, n, "sow")
    week = _col(week, n, "week", np.int64)
    q, ns = _col(q, n, "q", np.int64), _col(ns, n, "ns", np.int64)
    age, ratio = _col(age, n, "age"), _col(ratio, n, "ratio")
    keep = np.all(np.isfinite(r_e), axis=1) & np.isfinite(sow)
    lat, lon, h = ecef_to_geodetic(np.where(keep[:, None], r_e, [6378137.0, 0.0, 0.0]))
    C = dcm_en_enu(lat, lon) if form == "llh" else None
    cov_e = np.zeros((n, 3, 3)) if cov_e is None else np.asarray(cov_e, float).reshape(n, 3, 3)
    sp = _sig6(cov_e, C)
    with_v = v_e is not None
    if with_v:
        v_e = np.asarray(v_e, dtype=float).reshape(n, 3)
        cov_v = np.zeros((n, 3, 3)) if cov_v is None else np.asarray(cov_v, float).reshape(n, 3, 3)
        sv = _sig6(cov_v, C)
        if form == "llh":
            enu = np.einsum("nji,nj->ni", C, v_e)
            vel = np.c_[enu[:, 1], enu[:, 0], enu[:, 2]]
        else:
            vel = v_e
        vel = np.where(np.isfinite(vel), vel, 0.0)
    if form == "llh":
        cols = ("latitude(deg)", "longitude(deg)", "height(m)")
        sig = ("sdn(m)", "sde(m)", "sdu(m)", "sdne(m)", "sdeu(m)", "sdun(m)")
        vcols = ("vn(m/s)", "ve(m/s)", "vu(m/s)", "sdvn", "sdve", "sdvu", "sdvne", "sdveu",
                 "sdvun")
    else:
        cols = ("x-ecef(m)", "y-ecef(m)", "z-ecef(m)")
        sig = ("sdx(m)", "sdy(m)", "sdz(m)", "sdxy(m)", "sdyz(m)", "sdzx(m)")
        vcols = ("vx-ecef(m/s)", "vy-ecef(m/s)", "vz-ecef(m/s)", "sdvx", "sdvy", "sdvz",
                 "sdvxy", "sdvyz", "sdvzx")
    pw = 14
    head = (f"%  {'GPST':<21}" + " ".join(f"{c:>{pw}}" for c in cols[:2]) + f" {cols[2]:>10}"
            + f" {'Q':>3} {'ns':>3} " + " ".join(f"{c:>8}" for c in sig)
            + f" {'age(s)':>6} {'ratio':>6}")
    if with_v:
        head += (" " + " ".join(f"{c:>10}" for c in vcols[:3]) + f" {vcols[3]:>9} "
                 + " ".join(f"{c:>8}" for c in vcols[4:]))
    lines = [f"% program   : {program}"]
    lines += [f"% {s}" for s in header_lines]
    lines += ["%", _LEGEND[form], "%", head]
    idx = np.flatnonzero(keep)
    ts = _time_strings(week[idx], sow[idx])
    if form == "llh":
        pos = np.c_[np.rad2deg(lat), np.rad2deg(lon), h]
        fields = [(14, 9), (14, 9), (10, 4)]
    else:
        pos = r_e
        fields = [(14, 4)] * 3
    fields += [(3, None), (3, None)] + [(8, 4)] * 6 + [(6, 2), (6, 1)]
    cols = [pos, q[:, None], ns[:, None], sp, age[:, None], ratio[:, None]]
    if with_v:
        fields += [(10, 5)] * 3 + [(9, 5)] + [(8, 5)] * 5
        cols += [vel, sv]
    fmt = "%s" + "".join(f" %{w}d" if d is None else f" %{w}.{d}f" for w, d in fields)
    num = np.concatenate([np.asarray(c, float) for c in cols], axis=1)[idx]
    if np.all(np.abs(q[idx]) < 2 ** 53) and np.all(np.abs(ns[idx]) < 2 ** 53):
        lines += _rows(ts, fields, fmt, num)       # the integers exact in the float table
    else:
        q_, ns_ = q[idx].tolist(), ns[idx].tolist()
        for k, row in enumerate(num.tolist()):
            row[3], row[4] = q_[k], ns_[k]        # %3d of the integers as given
            lines.append(fmt % (ts[k], *row))
    nout = len(idx)
    with atomic_write(path, "w", newline="\n") as f:
        f.write("\n".join(lines) + "\n")
    return nout
