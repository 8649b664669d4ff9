"""Zero-velocity / zero-angular-rate updates in ``deepnav process`` (process.constraints):
a static IMU at GEONET station 0759 (synthetic CSV in GPS time, real RINEX C1 at 30 s)
with a +5 deg/h bias on the vertical gyro. GNSS alone (pseudoranges every 30 s, a static
receiver) cannot see a vertical gyro bias: the heading error it drives is unobservable
without motion. ZARU (gyro output minus the Earth rate is the gyro error, at the spans
the detector calls static) observes it directly; ZUPT holds the velocity."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.constants import DEG_PER_H, OMEGA_E
from deepnav.earth import ecef_to_geodetic, normal_gravity
from deepnav.estimation.layout import StateLayout
from deepnav.imu.model import PARAM_NAMES
from deepnav.process import load_process_config, process

from .conftest import DATA, station_toml

STATION = (DATA / "station-0759-2005-04-02").resolve()
R_HDR = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
SOW0 = 6 * 86400.0
BIAS_Z = 5.0 * DEG_PER_H


def _run(tmp, zaru: bool):
    obs, nav = STATION / "07590920.05o", STATION / "07590920.05n"
    if not obs.is_file() or not nav.is_file():
        pytest.skip(f"real data not found: {STATION}")
    lat, lon, h = ecef_to_geodetic(R_HDR)
    rate = 50.0
    t = SOW0 - 1.0 + np.arange(1, int(301 * rate) + 1) / rate
    g = normal_gravity(lat, h)
    rng = np.random.default_rng(7)
    w = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)]) + np.array([0.0, 0.0, BIAS_Z])
    arw = 0.05 * np.pi / 180 / 60                                  # 0.05 deg/sqrt(h) in rad/sqrt(s)
    vrw = 0.01 / 60                                                 # 0.01 m/s/sqrt(h)
    gw = w + rng.normal(0, arw * np.sqrt(rate), (t.size, 3))
    fa = np.array([0, 0, -g]) + rng.normal(0, vrw * np.sqrt(rate), (t.size, 3))
    rows = "".join(f"{ti:.3f},{a[0]:.9e},{a[1]:.9e},{a[2]:.9e},{b[0]:.7e},{b[1]:.7e},{b[2]:.7f}\n"
                   for ti, a, b in zip(t, gw, fa))
    (tmp / "imu.csv").write_text("t,gx,gy,gz,ax,ay,az\n" + rows)
    imu = {"gyro_bias": "10 deg/h", "accel_bias": "0.5 mg", "arw": "0.05 deg/sqrt(h)", "vrw": "0.01 m/s/sqrt(h)",
           "gyro_bi": "0.01 deg/h", "accel_bi": "0.001 mg"}
    (tmp / "p.toml").write_text(station_toml(obs, nav, imu=imu, on_bad=None, init="static_bias_prior = false",
                                             filter_=f"zupt = {str(zaru).lower()}\nzaru = {str(zaru).lower()}"))
    return process(load_process_config(tmp / "p.toml"))


@pytest.mark.slow
def test_zaru_observes_vertical_gyro_bias(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    on = _run(tmp_path / "a", True)
    off = _run(tmp_path / "b", False)
    iz = PARAM_NAMES.index("d_z")
    js = StateLayout.preset("bias17").start("gyro_drift") + 2          # its state in the 17-state layout
    est_on, sig_on = on.forward.params[-1, iz], on.forward.sigma[-1, js]
    sig_off = off.forward.sigma[-1, js]
    info = on.stats["init"]
    assert info.get("zaru_epochs", 0) > 1000 and info.get("zupt_epochs", 0) > 1000   # static all along
    # with ZARU: the bias is found (the static mean over 300 s pins it to ~0.05 deg/h)
    assert abs(est_on - BIAS_Z) < 3 * sig_on + 0.2 * DEG_PER_H, (est_on / DEG_PER_H, sig_on / DEG_PER_H)
    assert sig_on < 0.5 * DEG_PER_H
    # without: its sigma stays near the 10 deg/h prior (no information from static GNSS)
    assert sig_off > 5 * DEG_PER_H
    # the position is still held at the survey by the pseudoranges
    assert np.linalg.norm(on.forward.ep_r[-1] - R_HDR) < 5.0
