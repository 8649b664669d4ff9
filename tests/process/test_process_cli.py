"""``deepnav process`` CLI: bad inputs give one error line (file/line/field), exit 2, nothing written."""
from __future__ import annotations

import io

import numpy as np
import scipy.io
from typer.testing import CliRunner

from deepnav.cli.process import app, process_command

CSV_CFG = """
[run]
plots = false
[imu]
format = "csv"
path = "{imu}"
on_bad = "error"
[imu.layout]
kind = "rate"
gyro_unit = "{gunit}"
accel_unit = "m/s^2"
time = "t"
time_scale = "gps_sow"
rate_hz = "100 Hz"
[gnss]
format = "rinex"
obs = "obs.o"
nav = "nav.n"
{extra}
"""


def _csv(path, rows, header="t,gx,gy,gz,ax,ay,az"):
    path.write_text(header + "\n" + "".join(r + "\n" for r in rows))
    return path


def _good_rows(n=50):
    return [f"{1000 + 0.01 * i:.2f},0.001,0,0,0,0,-9.8" for i in range(n)]


def _run(tmp_path, capsys, cfg_text):
    cfg = tmp_path / "p.toml"
    cfg.write_text(cfg_text)
    out = tmp_path / "out"
    code = process_command(cfg, out)
    cap = capsys.readouterr()
    return code, cap.err.strip().splitlines(), out


def _assert_bad(code, err, out, *words):
    assert code == 2
    assert len(err) == 1, err
    assert err[0].startswith("error: ")
    for w in words:
        assert w in err[0], (w, err[0])
    assert not out.exists()
    assert not any(p.name.startswith(".out") for p in out.parent.iterdir())   # no temp dir left


def test_missing_imu_file(tmp_path, capsys):
    code, err, out = _run(tmp_path, capsys, CSV_CFG.format(imu="absent.csv", gunit="rad/s", extra=""))
    _assert_bad(code, err, out, "absent.csv", "not found")


def test_wrong_column_count(tmp_path, capsys):
    _csv(tmp_path / "imu.csv", _good_rows() + ["1000.50,0,0,0,0,0"])
    code, err, out = _run(tmp_path, capsys, CSV_CFG.format(imu="imu.csv", gunit="rad/s", extra=""))
    _assert_bad(code, err, out, "imu.csv", "line 52", "expected 7 columns")


def test_text_in_numeric_field(tmp_path, capsys):
    rows = _good_rows()
    rows[10] = "1000.10,0.001,abc,0,0,0,-9.8"
    _csv(tmp_path / "imu.csv", rows)
    code, err, out = _run(tmp_path, capsys, CSV_CFG.format(imu="imu.csv", gunit="rad/s", extra=""))
    _assert_bad(code, err, out, "imu.csv", "line 12", "'gy'", "abc")


def test_truncated_csv(tmp_path, capsys):
    p = _csv(tmp_path / "imu.csv", _good_rows())
    data = p.read_bytes()
    p.write_bytes(data[: len(data) - 9])           # cut inside the last row
    code, err, out = _run(tmp_path, capsys, CSV_CFG.format(imu="imu.csv", gunit="rad/s", extra=""))
    _assert_bad(code, err, out, "imu.csv", "line 51")


def test_wrong_unit_in_header(tmp_path, capsys):
    _csv(tmp_path / "imu.csv", _good_rows(), header="t,gx[deg/s],gy,gz,ax,ay,az")
    code, err, out = _run(tmp_path, capsys, CSV_CFG.format(imu="imu.csv", gunit="rad/s", extra=""))
    _assert_bad(code, err, out, "imu.csv", "line 1", "'gx'", "deg/s")


def test_unknown_unit_in_layout(tmp_path, capsys):
    _csv(tmp_path / "imu.csv", _good_rows())
    code, err, out = _run(tmp_path, capsys, CSV_CFG.format(imu="imu.csv", gunit="furlong/s", extra=""))
    _assert_bad(code, err, out, "p.toml", "gyro_unit")


def test_wrong_unit_in_config(tmp_path, capsys):
    _csv(tmp_path / "imu.csv", _good_rows())
    code, err, out = _run(tmp_path, capsys, CSV_CFG.format(imu="imu.csv", gunit="rad/s",
                                                           extra='pr_sigma = "3 m/s"'))
    _assert_bad(code, err, out, "p.toml", "gnss.pr_sigma", "m/s")


def test_truncated_mat_file(tmp_path, capsys):
    buf = io.BytesIO()
    scipy.io.savemat(buf, {"imu": np.zeros((400, 7)), "obss": np.zeros((50, 6)), "ephs": np.zeros((32, 31)),
                           "t0": np.array([[1.0]])})
    data = buf.getvalue()
    (tmp_path / "tc.mat").write_bytes(data[: len(data) // 2])
    cfg = '[run]\nplots = false\n[imu]\nformat = "psins_mat"\npath = "tc.mat"\n'
    code, err, out = _run(tmp_path, capsys, cfg)
    _assert_bad(code, err, out, "tc.mat")


def test_existing_output_dir_refused(tmp_path, capsys):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("x")
    _csv(tmp_path / "imu.csv", _good_rows())
    code, err, out = _run(tmp_path, capsys, CSV_CFG.format(imu="imu.csv", gunit="rad/s", extra=""))
    assert code == 2 and len(err) == 1 and "exists" in err[0]
    assert (tmp_path / "out" / "keep.txt").read_text() == "x"


def test_typer_app_exit_code(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text(CSV_CFG.format(imu="absent.csv", gunit="rad/s", extra=""))
    r = CliRunner().invoke(app, [str(cfg), "-o", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "absent.csv" in r.output
    assert not (tmp_path / "o").exists()


POS_CFG = """
[run]
plots = false
[imu]
format = "csv"
path = "imu.csv"
[imu.layout]
header_rows = 0
gx = 0
gy = 1
gz = 2
ax = 3
ay = 4
az = 5
time = 6
time_unit = "ms"
time_scale = "tag"
[gnss]
format = "pos"
path = "x.pos"
[filter]
coupling = "loose"
"""


def _pos(path):
    path.write_text("%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)"
                    "  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio\n"
                    "2374 243000.000   40.000000000 -105.000000000  1600.0000   1  12   0.0100   0.0100   0.0100"
                    "   0.0000   0.0000   0.0000   0.00    0.0\n")


def test_tag_not_matching_its_stream(tmp_path, capsys):
    """A .tag whose offsets run past the CSV (another stream's tag): one error line naming
    the tag file and the record, exit 2, nothing written."""
    import struct
    rows = [f"0,0,0,0,0,-9.8,{1000 + 10 * i}" for i in range(50)]
    (tmp_path / "imu.csv").write_text("\n".join(rows) + "\n")
    with open(tmp_path / "imu.csv.tag", "wb") as f:
        f.write(b"TIMETAG RTKLIB demo5".ljust(60, b"\0") + struct.pack("<I", 0) + struct.pack("<Id", 1751760000, 0.5))
        for k in range(40):
            f.write(struct.pack("<II", 10 * k, 100 * (k + 1)))          # to 4000 bytes: the CSV has 1000
    _pos(tmp_path / "x.pos")
    code, err, out = _run(tmp_path, capsys, POS_CFG)
    _assert_bad(code, err, out, "imu.csv.tag", "record 10", "beyond the size of imu.csv")
