"""RINEX + CSV path end to end: a synthetic ideal static IMU (written as a CSV log in GPS
time) at GEONET station 0759, with the station's real RINEX 2.10 C1 pseudoranges (no
Doppler in the file) and its navigation file. Static start, gyrocompass heading."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.constants import OMEGA_E
from deepnav.earth import ecef_to_geodetic, normal_gravity
from deepnav.process import load_process_config, process

from .conftest import DATA, station_toml

STATION = (DATA / "station-0759-2005-04-02").resolve()
R_HDR = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
SOW0 = 6 * 86400.0            # 2005-04-02 00:00:00 GPST, Saturday


@pytest.fixture(scope="module")
def rinex_case(tmp_path_factory):
    obs, nav = STATION / "07590920.05o", STATION / "07590920.05n"
    if not obs.is_file() or not nav.is_file():
        pytest.skip(f"real data not found: {STATION}")
    d = tmp_path_factory.mktemp("rinex")
    lat, lon, h = ecef_to_geodetic(R_HDR)
    rate = 50.0
    t = SOW0 - 1.0 + np.arange(1, int(301 * rate) + 1) / rate          # sample end times
    g = normal_gravity(lat, h)
    w = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)])          # FRD = NED (heading north, level)
    rows = "".join(f"{ti:.3f},{w[0]:.9e},{w[1]:.9e},{w[2]:.9e},0,0,{-g:.6f}\n" for ti in t)
    (d / "imu.csv").write_text("t,gx,gy,gz,ax,ay,az\n" + rows)
    (d / "p.toml").write_text(station_toml(obs, nav))
    cfg = load_process_config(d / "p.toml")
    return process(cfg)


def test_rinex_static_gyrocompass(rinex_case):
    res = rinex_case
    info = res.stats["init"]
    assert info["mode"] == "static" and info["heading_source"].startswith("gyrocompass")
    assert abs(info["heading_deg"]) < 0.5                      # ideal IMU facing north
    assert info["rates_missing"] > 0                           # no Doppler: pseudoranges only
    rec = res.forward
    assert rec.meas_idx.size == 11                            # 30 s epochs over 300 s
    assert np.all(rec.nmeas >= 5)
    assert np.all(np.isnan(rec.innov[..., 1]))                # no rate rows
    d = np.linalg.norm(rec.ep_r[-1] - R_HDR)
    assert d < 5.0, d                                          # SPP-level agreement with the survey
    sppd = res.stats["spp_minus_filter_post"]
    assert sppd["rms_h_m"] < 5.0
