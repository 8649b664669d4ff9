"""IMU logs: the real drive-0708 log (accelerometer g, gyro deg/s, 100 Hz; first 6000
lines for speed) with one sample mutated, read with the layout of
examples/process_drive_0708.toml; and ``deepnav process`` on the GEONET 0759 RINEX files
with a synthetic static IMU carrying one 1e6 m/s^2 spike (the issue's 1.67e6 m case).

Policy: ``on_spike='error'`` -> InputError naming file, line, column and time;
``'exclude'`` (the default under ``on_bad='bridge'``) -> the channel bridged by
interpolation, flagged, reported with line and time, ImuQualityWarning."""
from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from deepnav.io.errors import InputError
from deepnav.io.imu_readers import ImuQualityWarning, read_imu_csv

N_LINES = 6000
K = 3000                       # 0-based data row mutated (line K + 1)


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    from deepnav.process.config import load_process_config
    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    src = root / ".." / "shared" / "data" / "drive-0708" / "imu_1934.csv"
    if not src.is_file():
        pytest.skip(f"real data absent: {src}")
    lay = load_process_config(root / "examples" / "process_drive_0708.toml").imu.layout
    lay = dataclasses.replace(lay, time_scale="rel")           # no .tag needed for the reader
    with open(src) as f:
        lines = [next(f).rstrip("\n") for _ in range(N_LINES)]
    d = tmp_path_factory.mktemp("drive")
    ref = read_imu_csv(_write(d, "ref.csv", lines), lay, on_bad="bridge")
    return lines, lay, ref, d


def _write(d, name, lines):
    p = d / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _mutate(lines, row, col, value):
    out = list(lines)
    f = out[row].split(",")
    f[col] = value
    out[row] = ",".join(f)
    return out


# (case, column, value, issue kind, body channel reported)
BRIDGED = [
    ("accel-1e5g", 2, "1.0e5", "implausible", "accel z"),
    ("accel-spike-200g", 2, "200", "spike", "accel z"),
    ("accel-spike-neg", 0, "-50", "spike", "accel x"),
    ("gyro-spike-3000dps", 5, "3000", "spike", "gyro z"),
    ("accel-beyond-physical", 1, "1e4", "implausible", "accel y"),
    ("gyro-beyond-physical", 3, "1e5", "implausible", "gyro x"),
]


@pytest.mark.parametrize("case,col,value,kind,chan", BRIDGED, ids=[c[0] for c in BRIDGED])
def test_sample_bridged_and_reported(drive, case, col, value, kind, chan):
    lines, lay, ref, d = drive
    p = _write(d, f"{case}.csv", _mutate(lines, K, col, value))
    with pytest.warns(ImuQualityWarning, match=rf"{p.name}: 1 {kind} IMU sample\(s\) bridged .*"
                                               rf"line {K + 1}, t=.* column '{chan}'"):
        log = read_imu_csv(p, lay, on_bad="bridge")
    by = {i.kind: i for i in log.quality.issues}
    assert by[kind].count == 1 and by[kind].first_line == K + 1 and by[kind].action == "bridged"
    assert log.quality.flagged[K] and log.quality.flagged.sum() == 1
    # only that sample changed, and it now lies between its neighbours (interpolated)
    x = np.hstack([log.dtheta_b, log.dv_b])
    x0 = np.hstack([ref.dtheta_b, ref.dv_b])
    other = np.ones(len(x), bool)
    other[K] = False
    np.testing.assert_array_equal(x[other], x0[other])
    c = ["gyro x", "gyro y", "gyro z", "accel x", "accel y", "accel z"].index(chan)
    assert x[K, c] == pytest.approx(0.5 * (x0[K - 1, c] + x0[K + 1, c]), rel=1e-9, abs=1e-15)
    with pytest.raises(InputError) as ei:                    # the same under on_spike='error'
        read_imu_csv(p, lay, on_bad="bridge", on_spike="error")
    e = ei.value
    assert (e.file, e.line, e.field) == (p.name, K + 1, chan) and kind in e.reason
    assert f"t={log.t[K]:.6f} s" in e.reason


def test_saturation_declared_bridged_or_refused(drive):
    lines, lay, ref, d = drive
    lay8 = dataclasses.replace(lay, accel_saturation=8.0)      # +-8 g part
    p = _write(d, "sat.csv", _mutate(lines, K, 2, "8.000"))
    with pytest.warns(ImuQualityWarning, match=rf"1 saturated IMU sample\(s\).*line {K + 1}"):
        log = read_imu_csv(p, lay8, on_bad="bridge")
    assert [i.kind for i in log.quality.issues] == ["saturated"] and log.quality.flagged[K]
    assert np.all(np.abs(log.dv_b[K] / 0.01) < 3 * 9.81)       # bridged, not 8 g
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, lay8)
    assert (ei.value.line, ei.value.field) == (K + 1, "az") and "saturated" in str(ei.value)


@pytest.mark.parametrize("value,kind", [("inf", "inf"), ("-inf", "inf"), ("nan", "nan")])
def test_nonfinite_reported_as_such(drive, value, kind):
    lines, lay, ref, d = drive
    p = _write(d, f"{kind}.csv", _mutate(lines, K, 4, value))
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, lay)
    assert (ei.value.line, ei.value.field) == (K + 1, "gy")
    assert f"1 {kind} sample(s)" in str(ei.value)
    log = read_imu_csv(p, lay, on_bad="bridge")
    assert [(i.kind, i.first_line) for i in log.quality.issues if i.kind != "gap"] == [(kind, K + 1)]


def test_real_logs_have_no_spike(drive):
    """No false alarm on the real logs of the shared data (the largest test statistic is
    a factor 5 below its threshold there)."""
    from deepnav.io.psins import read_psins_imu, read_psins_tc_mat
    lines, lay, ref, d = drive
    data = __import__("pathlib").Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
    logs = [ref]
    if (data / "psins-lasergyro-static" / "lasergyro.imu").is_file():
        logs.append(read_psins_imu(data / "psins-lasergyro-static" / "lasergyro.imu")[0])
    if (data / "psins-vehicle" / "insgpseo_tc.mat").is_file():
        logs.append(read_psins_tc_mat(data / "psins-vehicle" / "insgpseo_tc.mat").imu)
    for log in logs:
        kinds = {i.kind for i in log.quality.issues}
        assert not kinds & {"spike", "implausible", "saturated"}, log.quality.summary()


# ---------------------------------------------------------------- deepnav process
R_HDR = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
SOW0 = 6 * 86400.0


def _process_case(tmp_path, rel, on_bad, spike_row):
    from deepnav.constants import OMEGA_E
    from deepnav.earth import ecef_to_geodetic, normal_gravity
    obs, nav = rel.need(rel.STATION / "07590920.05o"), rel.need(rel.STATION / "07590920.05n")
    lat, lon, h = ecef_to_geodetic(R_HDR)
    rate = 50.0
    t = SOW0 - 1.0 + np.arange(1, int(241 * rate) + 1) / rate
    g = float(normal_gravity(lat, h))
    w = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    rows = [f"{ti:.3f},{w[0]:.9e},{w[1]:.9e},{w[2]:.9e},0,0,{-g:.6f}" for ti in t]
    f = rows[spike_row].split(",")
    f[4] = "1.0e6"                                             # ax: one 1e6 m/s^2 sample
    rows[spike_row] = ",".join(f)
    (tmp_path / "imu.csv").write_text("t,gx,gy,gz,ax,ay,az\n" + "\n".join(rows) + "\n")
    cfg = tmp_path / "p.toml"
    cfg.write_text(rel.station_toml(obs, nav, on_bad=on_bad))
    return cfg


def test_process_spike_refused_under_error_policy(tmp_path, rel, capsys):
    from deepnav.cli.process import process_command
    row = 150 * 50                                             # 150 s into the run
    cfg = _process_case(tmp_path, rel, "error", row)
    code = process_command(cfg, tmp_path / "out")
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    rel.assert_refused(code, err, tmp_path / "out", "imu.csv", f"line {row + 2}", "'accel x'",
                       "1 implausible sample(s)")


def test_process_spike_bridged_under_bridge_policy(tmp_path, rel):
    """The 1e6 m/s^2 sample bridged: the filter ends at the surveyed position (the issue
    measured 1.67e6 m and 69 of 77 pseudoranges rejected with the sample kept)."""
    from deepnav.process import load_process_config, process
    cfg = _process_case(tmp_path, rel, "bridge", 150 * 50)
    with pytest.warns(ImuQualityWarning, match=r"1 implausible IMU sample\(s\) bridged .*line 7502"):
        res = process(load_process_config(cfg))
    rec = res.forward
    assert np.linalg.norm(rec.ep_r[-1] - R_HDR) < 5.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert np.all(rec.nmeas >= 5)                          # no epoch lost its pseudoranges
