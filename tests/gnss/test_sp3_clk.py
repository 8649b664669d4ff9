"""SP3 and RINEX clock readers: values and units as written, Lagrange interpolation
against withheld samples, its derivative against finite differences, linear clock
interpolation, malformed input refused."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from deepnav.gnss.clock_file import read_clock_file
from deepnav.gnss.errors import FormatError
from deepnav.gnss.sp3 import read_sp3

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
ORB = DATA / "orbits-2010-07-01"
MGX = DATA / "rinex-nav-examples" / "multi-gnss-2023-03-14"
WEEK, DAY0 = 1590, 345600.0


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared real data not available: {path}")
    return path


@pytest.fixture(scope="module")
def sp3():
    return read_sp3(need(ORB / "igs15904.sp3"))


def test_sp3c_header_units_missing(sp3):
    assert sp3.version == "c" and sp3.frame == "IGS05" and sp3.time_system == "GPS"
    assert len(sp3.sats) == 32 and sp3.pos_e.shape == (32, 96, 3)
    assert sp3.week[0] == WEEK and sp3.sow[0] == DAY0 and sp3.interval_s == 900.0
    i = sp3.sats.index("G02")
    np.testing.assert_allclose(sp3.pos_e[i, 0], [-14889160.729, -5131952.946, -21416801.336],
                               atol=1e-6)
    assert sp3.clk_s[i, 0] == pytest.approx(269.108429e-6, abs=1e-15)
    g01 = sp3.sats.index("G01")
    assert np.all(np.isnan(sp3.clk_s[g01]))          # 999999.999999 all day
    assert np.all(np.isfinite(sp3.pos_e[g01]))
    assert sp3.sow[-1] == DAY0 + 23.75 * 3600


def test_sp3_at_nodes_returns_samples(sp3):
    i = sp3.sats.index("G05")
    p, c = sp3.interpolate("G05", WEEK, sp3.sow[10:20])
    np.testing.assert_allclose(p, sp3.pos_e[i, 10:20], atol=1e-6)
    np.testing.assert_allclose(c, sp3.clk_s[i, 10:20], atol=1e-18)


def test_lagrange_against_withheld_samples(sp3):
    # keep every other epoch (30 min spacing) and predict the withheld ones
    half = dataclasses.replace(sp3, week=sp3.week[::2], sow=sp3.sow[::2],
                               pos_e=sp3.pos_e[:, ::2], clk_s=sp3.clk_s[:, ::2])
    q = sp3.sow[1:-1:2]
    worst = 0.0
    for sat in ["G02", "G11", "G23"]:
        p, _ = half.interpolate(sat, WEEK, q[4:-4], order=10)
        ref = sp3.pos_e[sp3.sats.index(sat), 1:-1:2][4:-4]
        worst = max(worst, np.abs(p - ref).max())
    # measured at 30-min spacing: 3.4 km (order 3), 0.94 m (8), 5.6 cm (10), 6 mm (12)
    assert worst < 0.1, worst
    # a low order is measurably worse: the test can tell orders apart
    p3, _ = half.interpolate("G02", WEEK, q[4:-4], order=3)
    ref = sp3.pos_e[sp3.sats.index("G02"), 1:-1:2][4:-4]
    assert np.abs(p3 - ref).max() > 10 * worst


def test_lagrange_velocity_vs_finite_difference(sp3):
    t = DAY0 + np.arange(2000.0, 80000.0, 777.0)
    st = sp3.state("G17", WEEK, t)
    h = 0.5
    pp, _ = sp3.interpolate("G17", WEEK, t + h)
    pm, _ = sp3.interpolate("G17", WEEK, t - h)
    fd = (pp - pm) / (2 * h)
    assert np.abs(st.vel_e - fd).max() < 1e-4        # window switches excepted below
    speed = np.linalg.norm(st.vel_e, axis=1)
    assert np.all((speed > 2.5e3) & (speed < 4.2e3))


def test_sp3_outside_span_is_nan(sp3):
    p, c = sp3.interpolate("G02", WEEK, np.array([DAY0 - 1.0, DAY0 + 86400.0]))
    assert np.all(np.isnan(p)) and np.all(np.isnan(c))
    st = sp3.state("G02", WEEK, np.array([DAY0 - 1.0]))
    assert not st.valid[0]
    with pytest.raises(KeyError, match="G33"):
        sp3.interpolate("G33", WEEK, np.array([DAY0]))


def test_sp3d_multignss():
    s = read_sp3(need(MGX / "COD0OPSRAP_20230730000_01D_05M_ORB.SP3"))
    assert s.version == "c" and s.frame == "IGS20" and len(s.sats) == 78
    assert "E01" in s.sats and "R01" in s.sats and len(s.sow) == 3
    p, _ = s.interpolate("E01", int(s.week[0]), np.array([s.sow[0] + 150.0]))  # 3 samples
    assert abs(np.linalg.norm(p) - 29600e3) < 200e3


def test_sp3_malformed(tmp_path, sp3):
    lines = need(ORB / "igs15904.sp3").read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("PG03"))
    lines[k] = lines[k][:4] + "   x3137.79367" + lines[k][18:]
    p = tmp_path / "bad.sp3"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError) as ei:
        read_sp3(p)
    assert str(ei.value).startswith(f"bad.sp3, line {k + 1}, field 'x': expected a number")
    q = tmp_path / "notsp3.sp3"
    q.write_text("hello\n")
    with pytest.raises(FormatError, match="not an SP3 file"):
        read_sp3(q)


# ------------------------------------------------------------------ clock files
@pytest.fixture(scope="module")
def clk():
    return read_clock_file(need(ORB / "igs15904.clk"))


def test_clock_file_values(clk):
    assert clk.version == 3.0 and clk.leap_seconds == 15
    assert len(clk.satellites()) == 30 and "G01" not in clk.satellites()
    w, s, b = clk.clk["G02"]
    assert w[0] == WEEK and s[0] == DAY0 and len(s) == 12 and clk.interval_s("G02") == 300.0
    assert b[0] == pytest.approx(2.691084288582e-04, abs=1e-16)


def test_clock_linear_interpolation(clk):
    w, s, b = clk.clk["G30"]
    mid = 0.5 * (s[:-1] + s[1:])
    got = clk.interpolate("G30", WEEK, mid)
    np.testing.assert_allclose(got, 0.5 * (b[:-1] + b[1:]), atol=1e-18)
    q = s[3] + 75.0
    assert clk.interpolate("G30", WEEK, np.array([q]))[0] == pytest.approx(
        b[3] + 0.25 * (b[4] - b[3]), abs=1e-18)
    assert np.isnan(clk.interpolate("G30", WEEK, np.array([s[-1] + 1.0]))[0])
    # across a gap longer than max_gap_s: NaN
    assert np.isnan(clk.interpolate("G30", WEEK, np.array([mid[0]]), max_gap_s=100.0)[0])


def test_clock_vs_sp3_clock(clk, sp3):
    # the IGS final clock and the SP3 clock of the same combination agree to < 0.1 ns
    t = DAY0 + np.arange(0.0, 3301.0, 900.0)
    _, c_sp3 = sp3.interpolate("G12", WEEK, t)
    c_clk = clk.interpolate("G12", WEEK, t)
    assert np.abs(c_sp3 - c_clk).max() < 1e-10


def test_multignss_clock_file():
    c = read_clock_file(need(MGX / "COD0OPSRAP_20230730000_01D_30S_CLK.CLK"))
    assert "E01" in c.satellites() and "G01" in c.satellites()
    w, s, b = c.clk["E01"]                  # the excerpt holds one epoch (00:00:00)
    assert len(s) == 1 and w[0] == 2253 and s[0] == 172800.0
    got = c.interpolate("E01", 2253, np.array([172800.0, 172830.0]))
    assert got[0] == b[0] and np.isnan(got[1])


def test_clock_file_malformed(tmp_path):
    lines = need(ORB / "igs15904.clk").read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("AS G05"))
    lines[k] = lines[k].replace("e-0", "q-0", 1)
    p = tmp_path / "bad.clk"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=rf"bad.clk, line {k + 1}, field 'clock bias'"):
        read_clock_file(p)


def test_sp3a_ids_without_system_letter(tmp_path):
    txt = "\n".join([
        "#a  2010  7  1  0  0  0.00000000      2 ORBIT IGS05 HLM  IGS",
        "## 1590 345600.00000000   900.00000000 55378 0.0000000000000",
        "+    2    1  2  0  0  0  0  0  0  0  0  0  0  0  0  0  0  0",
        "++         0  2  0  0  0  0  0  0  0  0  0  0  0  0  0  0  0",
        "%c cc cc ccc ccc cccc cccc cccc cccc ccccc ccccc ccccc ccccc",
        "*  2010  7  1  0  0  0.00000000",
        "P  1  18392.619117   7490.690408 -17846.346485 999999.999999",
        "P  2 -14889.160729  -5131.952946 -21416.801336    269.108429",
        "*  2010  7  1  0 15  0.00000000",
        "P  1      0.000000      0.000000      0.000000 999999.999999",
        "P  2 -14889.160729  -5131.952946 -21416.801336    269.108429",
        "EOF", ""])
    p = tmp_path / "a.sp3"
    p.write_text(txt)
    s = read_sp3(p)
    assert s.version == "a" and s.sats == ("G01", "G02")
    assert np.all(np.isnan(s.pos_e[0, 1])) and np.isnan(s.clk_s[0, 0])   # 0.0 = missing
    assert s.sow[1] == DAY0 + 900.0
