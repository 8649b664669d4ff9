"""Write a synthetic static IMU log for GEONET station 0759 (the shared RINEX hour of
2005-04-02 has no IMU), so that ``deepnav process`` can run the station's real C1
pseudoranges with an inertial sensor of a stated class.

    python examples/make_static_station_imu.py [OUT.csv] [--seed N] [--grade tactical] [--seconds 600]

(default ``examples/out/station_0759_imu.csv``, the path
``examples/describe/station_0759.toml`` reads). The IMU sits at the RINEX header position,
level, its x axis 30 deg east of north (body forward-right-down), from 2005-04-02 00:00:00
GPST (GPS second of week 518400) for ``--seconds``; 50 Hz; truth: Earth rate and the
reaction to normal gravity in body axes; errors drawn from the grade's 1-sigma model of
:mod:`deepnav.process.presets` (constant biases, white noise ARW / VRW). Output: one
header line ``t,gx,gy,gz,ax,ay,az``, ``t`` GPS seconds of week (end of the interval), gyro
rad/s, accelerometer m/s^2 (mean over the interval).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

R_HDR = (-3976219.5082, 3382372.5671, 3652512.9849)
SOW0 = 6 * 86400.0
HEADING_DEG = 30.0


def make_station_imu(out_csv, seed: int = 1, grade: str = "tactical", seconds: float = 600.0, rate: float = 50.0):
    """Write the CSV (module doc). Returns dict(t, heading_rad, gyro_bias, accel_bias)."""
    from deepnav.attitude import dcm_nb_from_euler
    from deepnav.constants import OMEGA_E
    from deepnav.earth import ecef_to_geodetic, normal_gravity
    from deepnav.process.presets import GRADES
    g = GRADES[grade]
    rng = np.random.default_rng([seed, 759])
    lat, lon, h = ecef_to_geodetic(np.asarray(R_HDR))
    t = SOW0 + np.arange(1, int(seconds * rate) + 1) / rate
    C_nb = dcm_nb_from_euler(0.0, 0.0, np.radians(HEADING_DEG))
    w_b = C_nb.T @ (OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)]))
    f_b = C_nb.T @ np.array([0.0, 0.0, -normal_gravity(lat, h)])
    bg = g.gyro_bias * rng.standard_normal(3)
    ba = g.accel_bias * rng.standard_normal(3)
    n = t.size
    gy = w_b + bg + g.arw * np.sqrt(rate) * rng.standard_normal((n, 3))
    ac = f_b + ba + g.vrw * np.sqrt(rate) * rng.standard_normal((n, 3))
    out_csv = Path(out_csv)
    out_csv.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_csv.with_suffix(out_csv.suffix + ".tmp")
    np.savetxt(tmp, np.column_stack([t, gy, ac]), fmt=["%.3f"] + ["%.9e"] * 6, delimiter=",",
               header="t,gx,gy,gz,ax,ay,az", comments="")
    tmp.replace(out_csv)
    return {"t": t, "heading_rad": np.radians(HEADING_DEG), "gyro_bias": bg, "accel_bias": ba}


def main(argv=None):
    here = Path(__file__).resolve().parent
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", nargs="?", default=str(here / "out" / "station_0759_imu.csv"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--grade", default="tactical")
    ap.add_argument("--seconds", type=float, default=600.0)
    a = ap.parse_args(argv)
    r = make_station_imu(a.out, a.seed, a.grade, a.seconds)
    print(f"wrote {a.out}: {r['t'].size} samples ({a.grade}), GPS sow {r['t'][0]:.3f} .. {r['t'][-1]:.3f}")


if __name__ == "__main__":
    main()
