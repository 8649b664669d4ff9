"""Result tables written by ``deepnav run`` / ``deepnav process`` (Parquet, atomic).

``solution.parquet`` columns (one row per filter output epoch)::

    t_s                 s      processing time since the run epoch
    r_{x,y,z}_m         m      position in the nav frame (l: launch-inertial, e: ECEF)
    v_{x,y,z}_m_s       m/s    velocity (l: inertial; e: Earth-relative)
    roll/pitch/yaw      rad    attitude: l frame -> launch-frame Euler angles
                               (pitch_rad, yaw_rad, roll_rad of attitude.euler_from_dcm_lb);
                               e frame -> NED roll_rad, pitch_rad, yaw_rad
    cdt_m, cddt_m_s            receiver clock bias (m) and drift (m/s)
    <param>                    every estimated instrument error (names of imu.model,
                               SI: m/s^2, -, rad, 1/(m/s^2), rad/s)
    sigma_<state>              filter 1-sigma of every error state (layout labels)

``errors.parquet``: ``t_s``, ``err_r_{x,y,z}_m``, ``err_v_..._m_s``, ``err_phi_{x,y,z}_rad``
(attitude error phi with C_hat = (I - [phi x]) C), ``err_<param>`` (estimate minus
truth), ``err_cdt_m``, ``err_cddt_m_s``.

``innovations.parquet``: one row per (epoch, satellite, kind): ``t_s``, ``sat``,
``kind`` (``pr`` or ``prr``), ``residual`` (m or m/s), ``variance``, ``normalized``
(residual / sqrt(variance)), ``accepted``.
"""
from __future__ import annotations

import numpy as np

from ..imu.model import PARAM_NAMES
from .atomic import atomic_write

__all__ = ["solution_table", "errors_table", "innovations_table", "write_parquet"]


def write_parquet(table, path) -> None:
    import pyarrow.parquet as pq
    with atomic_write(path, "wb") as f:
        pq.write_table(table, f)


def solution_table(res, t_offset: float = 0.0):
    import pyarrow as pa

    from ..attitude import euler_from_dcm_lb, euler_from_dcm_nb
    cols = {"t_s": res.t + t_offset}
    for i, a in enumerate("xyz"):
        cols[f"r_{a}_m"] = res.r[:, i]
    for i, a in enumerate("xyz"):
        cols[f"v_{a}_m_s"] = res.v[:, i]
    if res.frame == "l":
        p, y, r = euler_from_dcm_lb(res.C_nb)
        cols.update(pitch_rad=p, yaw_rad=y, roll_rad=r)
    else:
        from ..earth import dcm_en_ned, ecef_to_geodetic
        lat, lon, h = ecef_to_geodetic(res.r)
        C_nb = np.swapaxes(dcm_en_ned(lat, lon), 1, 2) @ res.C_nb
        r_, p_, y_ = euler_from_dcm_nb(C_nb)
        cols.update(lat_rad=lat, lon_rad=lon, h_m=h, roll_rad=r_, pitch_rad=p_, yaw_rad=y_)
    cols["cdt_m"] = res.clk[:, 0]
    cols["cddt_m_s"] = res.clk[:, 1]
    for k, name in enumerate(PARAM_NAMES):
        if res.layout.param_index[k] >= 0:
            cols[name] = res.params[:, k]
    for i, lab in enumerate(res.layout.labels):
        cols[f"sigma_{lab}"] = res.sigma[:, i]
    t = pa.table(cols)
    return t.replace_schema_metadata({b"frame": res.frame.encode(), b"layout": ",".join(res.layout.blocks).encode()})


def errors_table(err: dict, layout, t_offset: float = 0.0):
    import pyarrow as pa
    cols = {"t_s": err["t"] + t_offset}
    for key, unit, pre in (("pos", "m", "err_r"), ("vel", "m_s", "err_v"), ("att", "rad", "err_phi")):
        for i, a in enumerate("xyz"):
            cols[f"{pre}_{a}_{unit}"] = err[key][:, i]
    for k, name in enumerate(PARAM_NAMES):
        if layout.param_index[k] >= 0:
            cols[f"err_{name}"] = err["params"][:, k]
    if "clock" in err:
        cols["err_cdt_m"] = err["clock"][:, 0]
        cols["err_cddt_m_s"] = err["clock"][:, 1]
    return pa.table(cols)


def innovations_table(res, dt: float, sats=(), t_offset: float = 0.0):
    import pyarrow as pa
    K, M, _ = res.innov.shape
    kk, mm, ss = np.nonzero(np.isfinite(res.innov))
    sats = list(sats) if len(sats) == M else [f"ch{m}" for m in range(M)]
    v = res.innov_var[kk, mm, ss]
    r = res.innov[kk, mm, ss]
    return pa.table({
        "t_s": res.meas_idx[kk] * dt + t_offset,
        "sat": np.array(sats, dtype=object)[mm].astype(str),
        "kind": np.where(ss == 0, "pr", "prr"),
        "residual": r, "variance": v, "normalized": r / np.sqrt(v),
        "accepted": res.accepted[kk, mm, ss],
    })
