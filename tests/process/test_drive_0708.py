"""drive-0708 (real car, MEMS IMU logged by RTKLIB with a .tag, RTK .pos): loose coupling from
the .pos with the data README's 11 outage windows, ``examples/process_drive_0708.toml``.

Targets (issue 11) and the data author's own loosely coupled filter (README): forward (causal)
mean horizontal error at the window ends 6.3 m as configured, 4.8 m with its non-holonomic
constraint; corrected backwards 0.07 m at the same points; 0.054 m rms outside the windows."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from deepnav.process import load_process_config, process, write_outputs

from .conftest import DATA

DRIVE = (DATA / "drive-0708").resolve()
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "process_drive_0708.toml"


@pytest.fixture(scope="module")
def drive():
    if not (DRIVE / "imu_1934.csv").is_file() or not (DRIVE / "gnss_1934_sf.pos").is_file():
        pytest.skip(f"real data absent: {DRIVE}")
    cfg = load_process_config(EXAMPLE)
    return process(dataclasses.replace(cfg, plots=False))


@pytest.fixture(scope="module")
def drive_no_nhc(drive):
    cfg = load_process_config(EXAMPLE)
    return process(dataclasses.replace(cfg, plots=False, filter=dataclasses.replace(cfg.filter, nhc=False)))


def test_drive_0708_timing(drive):
    info = drive.stats["init"]
    assert info["tag"]["crlf_restored"] and info["tag"]["lines_received"] == 54860
    assert info["tag_fit"]["resid_p99_s"] - info["tag_fit"]["resid_p01_s"] < 0.02
    assert info["mode"] == "static" and info["epochs_withheld"] == 660      # 11 x 60 epochs (4 Hz, both ends of 14.75 s)


def test_drive_0708_mounting_and_no_nhc(drive_no_nhc):
    """Without the NHC the body axes are free of the constraint: the README mounting (roll 180,
    yaw 180 + pitch -6.79, yaw +5.35 deg) leaves under 1 deg of sideslip and of climb along
    body x in the smoothed body-frame velocity (measured: +0.44 / -0.09 deg here, -0.24 / +0.10
    deg with a 0.06 s different time offset; the other Euler convention leaves 13.6 deg of
    climb): the README angles hold to a few tenths of a degree; the filter has no mounting
    state, it does not refine them. The causal coasting error is then that of the author's
    filter as configured (6.3 m): the NHC is what brings it under 3 m."""
    mc = drive_no_nhc.stats["mounting_check"]
    assert abs(mc["sideslip_median_deg"]) < 1.0 and abs(mc["climb_median_deg"]) < 1.0
    o = drive_no_nhc.stats["outage"]
    assert o["forward_mean_h_m"] < 6.3 and o["smoothed_mean_h_m"] < 0.3 and o["outside"]["rms_h_m"] < 0.06


def test_drive_0708_outages(drive):
    o = drive.stats["outage"]
    assert len(o["windows"]) == 11 and o["forward_n_windows"] == 11
    rec = drive.forward
    assert not np.isfinite(rec.innov[drive.withheld]).any()                # GNSS withheld in the windows
    # issue target 3 m (the author's filter: 6.3 m as configured, 4.8 m with its NHC)
    assert o["forward_mean_h_m"] < 3.0
    assert o["smoothed_mean_h_m"] < 0.3 and max(w["smoothed_h_m"] for w in o["windows"]) < 0.3
    assert o["smoothed_max_mid_h_m"] < 1.0                                 # bridged inside the windows too
    assert o["outside"]["rms_h_m"] < 0.06                                  # author: 0.054 m


def test_drive_0708_outputs(drive, tmp_path):
    import pyarrow.parquet as pq

    from deepnav.io.reference import read_rtklib_pos
    out = tmp_path / "out"
    files = write_outputs(drive, out)
    assert {"solution.parquet", "smoothed.parquet", "innovations.parquet", "solution.pos",
            "smoothed.pos", "summary.json"} <= set(files)
    sol = pq.read_table(out / "solution.parquet")
    assert "gps_sow" in sol.column_names
    inn = pq.read_table(out / "innovations.parquet")
    s = np.asarray(inn["gps_sow"])
    for a, b in drive.config.outage.all_windows():
        assert not np.any((s >= a) & (s <= b)), (a, b)                      # no update inside a window
    assert set(np.asarray(inn["kind"])) == {"pos"}
    pos = read_rtklib_pos(out / "solution.pos")
    assert len(pos) == drive.forward.meas_idx.size                          # the GNSS epochs
    q = pos.extra["Q"]
    assert np.sum(q == 5) == 660                                            # coasting epochs flagged
