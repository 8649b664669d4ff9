"""Tables of ``deepnav simulate`` (columns and units documented here, once).

truth.parquet: ``t_s``; ``r_{x,y,z}_l_m`` (launch frame position, m), ``v_{x,y,z}_l_m_s``
(inertial velocity in l), ``q_lb_{0..3}`` (attitude quaternion, scalar first),
``f_{x,y,z}_b_m_s2`` (specific force, body), ``w_{x,y,z}_ib_b_rad_s`` (body rate),
``lat_rad, lon_rad, h_m`` (geodetic).
imu.parquet: ``t_s`` (end of each interval), ``dtheta_{x,y,z}_rad``, ``dv_{x,y,z}_m_s``
(measured increments); the drawn instrument errors are in the schema metadata.
"""
from __future__ import annotations

import json

from ..attitude import dcm_to_quat


def truth_table(tr):
    import pyarrow as pa
    q = dcm_to_quat(tr.C_lb)
    lat, lon, h = tr.geodetic()
    cols = {"t_s": tr.t}
    for i, a in enumerate("xyz"):
        cols[f"r_{a}_l_m"] = tr.r_l[:, i]
    for i, a in enumerate("xyz"):
        cols[f"v_{a}_l_m_s"] = tr.v_l[:, i]
    for i in range(4):
        cols[f"q_lb_{i}"] = q[:, i]
    for i, a in enumerate("xyz"):
        cols[f"f_{a}_b_m_s2"] = tr.f_b[:, i]
    for i, a in enumerate("xyz"):
        cols[f"w_{a}_ib_b_rad_s"] = tr.w_ib_b[:, i]
    cols.update(lat_rad=lat, lon_rad=lon, h_m=h)
    f = tr.frame
    md = {"frame": json.dumps({"lat0_rad": f.lat0, "lon0_rad": f.lon0, "h0_m": f.h0, "azimuth_rad": f.azimuth})}
    return pa.table(cols).replace_schema_metadata({k.encode(): v.encode() for k, v in md.items()})


def imu_table(imu):
    import pyarrow as pa
    cols = {"t_s": imu.t}
    for i, a in enumerate("xyz"):
        cols[f"dtheta_{a}_rad"] = imu.dtheta_b[:, i]
    for i, a in enumerate("xyz"):
        cols[f"dv_{a}_m_s"] = imu.dv_b[:, i]
    md = {"dt_s": repr(imu.dt), "truth_errors_si": json.dumps(imu.errors.as_dict())}
    return pa.table(cols).replace_schema_metadata({k.encode(): v.encode() for k, v in md.items()})
