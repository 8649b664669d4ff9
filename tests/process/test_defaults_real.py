"""No per-file tuning: every real recording of ``../shared/data`` processed with the
config shipped in ``examples/describe/`` — one that only describes the data (format,
columns, units, time scale, mounting and lever arm from its README, the outage protocol)
plus ``platform`` and ``grade`` — ends at exit 0 (no WARNING), never worse than SPP, and
drive-0708's 11 outages end at <= 3 m mean horizontal error (the hand-tuned
examples/process_drive_0708.toml gives 1.90 m; the data author's own filter 6.3 m)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from deepnav.cli.process import process_warnings
from deepnav.process import load_process_config, process, summary_text

from .conftest import DATA

ROOT = Path(__file__).resolve().parents[2]
DESCRIBE = ROOT / "examples" / "describe"


def _copy(name: str, tmp_path: Path, repl: dict | None = None) -> Path:
    """The shipped config with its relative data paths made absolute (the test runs in a
    temporary folder) and the figures off."""
    txt = (DESCRIBE / name).read_text().replace("../../../shared/data", str(DATA.resolve()))
    for a, b in (repl or {}).items():
        txt = txt.replace(a, b)
    txt = txt.replace("[run]\n", "[run]\nplots = false\n", 1)
    p = tmp_path / name
    p.write_text(txt)
    return p


def _need(*paths):
    for p in paths:
        if not Path(p).exists():
            pytest.skip(f"real data not found: {p} (../shared/data absent)")


def _ok(res):
    w = process_warnings(res)
    assert w == [], w
    inv = res.stats["spp_invariant"]
    assert inv["ok"], inv
    assert not any(ln.startswith("WARNING") for ln in summary_text(res).splitlines())


@pytest.mark.slow
def test_drive_0708_described_meets_the_outage_target(tmp_path):
    _need(DATA / "drive-0708" / "imu_1934.csv")
    res = process(load_process_config(_copy("drive_0708.toml", tmp_path)))
    _ok(res)
    o = res.stats["outage"]
    assert len(o["windows"]) == 11
    print(f"drive-0708 described: outage mean {o['forward_mean_h_m']:.2f} m (max {o['forward_max_h_m']:.2f}), "
          f"smoothed {o.get('smoothed_mean_h_m', float('nan')):.3f} m, outside {o['outside']['rms_h_m']:.3f} m")
    assert o["forward_mean_h_m"] <= 3.0
    assert res.stats["init"]["presets"]["grade"]["value"] == "consumer"
    # nothing tuned: the time offset and the .pos velocity lag come from the data
    d = res.stats["init"]["time_offset"]
    assert abs(d["applied_s"] + 0.26) < 0.02 and d.get("vel_lag_applied_s") is not None


def test_psins_vehicle_described(tmp_path):
    _need(DATA / "psins-vehicle" / "insgpseo_tc.mat")
    res = process(load_process_config(_copy("psins_vehicle.toml", tmp_path)))
    _ok(res)
    assert res.stats["init"]["integrity"]["n_divergence"] == 0
    assert res.stats["init"]["presets"]["grade"]["source"] == "inferred"


def test_station_0759_described(tmp_path):
    obs = DATA / "station-0759-2005-04-02" / "07590920.05o"
    _need(obs)
    spec = importlib.util.spec_from_file_location("make_static_station_imu", ROOT / "examples"
                                                  / "make_static_station_imu.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    gen.make_station_imu(tmp_path / "imu.csv", seed=1, grade="tactical", seconds=600.0)
    res = process(load_process_config(_copy("station_0759.toml", tmp_path,
                                            {'path = "../out/station_0759_imu.csv"': 'path = "imu.csv"'})))
    _ok(res)
    import numpy as np
    r_hdr = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
    assert np.linalg.norm(res.forward.ep_r[-1] - r_hdr) < 1.5        # the surveyed position (data README)


def test_ubx_walk_consumer_described(tmp_path):
    ubx = DATA / "ubx-2025-08-28" / "gnss_1730.ubx"
    _need(ubx)
    spec = importlib.util.spec_from_file_location("make_synthetic_walk_imu", ROOT / "examples"
                                                  / "make_synthetic_walk_imu.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    gen.make_consumer_walk(ubx, tmp_path / "imu.csv", seed=1)
    res = process(load_process_config(_copy("ubx_walk_consumer.toml", tmp_path,
                                            {'path = "../out/consumer_walk_imu.csv"': 'path = "imu.csv"'})))
    _ok(res)
    assert res.stats["init"]["integrity"]["n_divergence"] == 0
