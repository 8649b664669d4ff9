"""A new user's variations of ``examples/process_drive_0708.toml`` on the real drive (helper
H16): what a user gets when the IMU file is copied without its ``.tag``, gets a header line,
the wrong week, or is re-stamped in GPST Unix seconds from the ``.tag`` line. Bad input: one
``error:`` line naming the file and the key/line, exit 2, nothing written, no traceback.
Skips when ../shared/data is absent."""
import json
import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from deepnav.cli.main import app

ROOT = Path(__file__).resolve().parents[2]
DRIVE = ROOT / ".." / "shared" / "data" / "drive-0708"
EXAMPLE = ROOT / "examples" / "process_drive_0708.toml"
GPS_UNIX = 315964800.0   # Unix time of the GPS epoch 1980-01-06
runner = CliRunner()


def _need_data():
    if not (DRIVE / "imu_1934.csv.tag").exists() or not EXAMPLE.exists():
        pytest.skip(f"real test data not available: {DRIVE} (expected ../shared/data beside the project)")


def _config(tmp_path, imu_csv=None, gpst_unix=False, extra_imu=""):
    txt = EXAMPLE.read_text().replace("../../shared/data/drive-0708", str(DRIVE.resolve()))
    txt = txt.replace("[run]\n", "[run]\nplots = false\n", 1)
    if imu_csv is not None:
        txt = txt.replace(f'path = "{DRIVE.resolve()}/imu_1934.csv"', f'path = "{imu_csv}"')
    if gpst_unix:
        txt = txt.replace('time_scale = "tag"', 'time_scale = "gpst_unix"').replace('time_unit = "ms"\n', "")
    if extra_imu:
        txt = txt.replace('on_bad = "bridge"', 'on_bad = "bridge"\n' + extra_imu)
    p = tmp_path / "drive.toml"
    p.write_text(txt)
    return p


def _run(cfg, out):
    r = runner.invoke(app, ["process", str(cfg), "-o", str(out)])
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    return r, lines


def _one_error(r, lines, out):
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert not out.exists()
    return lines[0]


def test_csv_copied_without_its_tag(tmp_path):
    _need_data()
    csv = tmp_path / "imu.csv"
    shutil.copy(DRIVE / "imu_1934.csv", csv)
    out = tmp_path / "o"
    msg = _one_error(*_run(_config(tmp_path, csv), out), out)
    assert msg == "error: imu.csv.tag: file not found"


def test_header_line_not_declared(tmp_path):
    """A CSV whose first line names the columns, with the example's header_rows = 0: the
    error names the file, line 1 and the time column."""
    _need_data()
    csv = tmp_path / "imu.csv"
    csv.write_text("ax,ay,az,gx,gy,gz,tick\n" + (DRIVE / "imu_1934.csv").read_text())
    shutil.copy(DRIVE / "imu_1934.csv.tag", tmp_path / "imu.csv.tag")
    out = tmp_path / "o"
    msg = _one_error(*_run(_config(tmp_path, csv), out), out)
    assert msg.startswith("error: imu.csv, line 1, column ") and "expected a number" in msg


def _gpst_unix_csv(tmp_path, fit, keep_every=1):
    """The drive's IMU re-stamped with the .tag line of a first run (a_gps_s is GPS seconds
    since 1980; + the GPS epoch in Unix seconds gives GPST Unix seconds)."""
    a, b, ref = fit["a_gps_s"], 1.0 + fit["rate_ppm"] * 1e-6, fit["tick_ref_s"]
    rows = []
    for ln in (DRIVE / "imu_1934.csv").read_text().splitlines()[::keep_every]:
        p = ln.split(",")
        rows.append(",".join(p[:6]) + f",{a + GPS_UNIX + b * (float(p[6]) / 1000.0 - ref):.4f}")
    csv = tmp_path / "imu_gpst.csv"
    csv.write_text("\n".join(rows) + "\n")
    return csv


def test_week_that_disagrees_with_the_gnss(tmp_path):
    _need_data()
    fit = {"a_gps_s": 1436038736.2920864, "rate_ppm": 13.1667, "tick_ref_s": 536.202}
    csv = _gpst_unix_csv(tmp_path, fit, keep_every=50)
    out = tmp_path / "o"
    msg = _one_error(*_run(_config(tmp_path, csv, gpst_unix=True, extra_imu="week = 2373"), out), out)
    assert msg == "error: imu_gpst.csv, column 'imu.week': week 2373 differs from the GNSS week 2374"


def _outage_mean(lines):
    m = [re.search(r"mean forward ([0-9.]+) m", ln) for ln in lines]
    return [float(x.group(1)) for x in m if x][0]


@pytest.mark.slow
def test_gpst_unix_restamp_equals_the_tag_run(tmp_path):
    """Two time paths, one answer: the example (tick through the .tag) and the same samples
    stamped in GPST Unix seconds from that run's fitted line give the same outage figures
    (1.90 m forward mean; stamps rounded to 0.1 ms) and neither warns."""
    _need_data()
    out1 = tmp_path / "tag"
    r1, l1 = _run(_config(tmp_path), out1)
    assert r1.exit_code == 0, r1.output
    fit = json.loads((out1 / "summary.json").read_text())["init"]["tag_fit"]
    csv = _gpst_unix_csv(tmp_path, fit)
    out2 = tmp_path / "gpst"
    r2, l2 = _run(_config(tmp_path, csv, gpst_unix=True), out2)
    assert r2.exit_code == 0, r2.output
    assert not any("WARNING" in ln for ln in l1 + l2)
    assert abs(_outage_mean(l1) - _outage_mean(l2)) < 0.05
