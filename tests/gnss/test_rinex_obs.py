"""RINEX observation reader: the real station file (2.10), synthetic 2.11 and 3.04
files with continuation lines, missing values and events, and refusals that name
file, line and field."""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from deepnav.gnss.errors import FormatError
from deepnav.gnss.rinex_obs import read_rinex_obs

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION = DATA / "station-0759-2005-04-02"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared real data not available: {path}")
    return path


def _h(text: str, label: str) -> str:
    return f"{text:<60}{label}"


def _o(v=None, lli=" ", ssi=" "):
    return " " * 16 if v is None else f"{v:14.3f}{lli}{ssi}"


# ----------------------------------------------------------------------- real file
def test_station_file():
    p = need(STATION / "07590920.05o")
    t = time.perf_counter()
    o = read_rinex_obs(p)
    assert time.perf_counter() - t < 1.0
    assert o.version == 2.10 and o.marker == "0759"
    np.testing.assert_array_equal(o.approx_pos_e, [-3976219.5082, 3382372.5671, 3652512.9849])
    assert o.interval_s == 30.0
    assert o.obs_types["G"] == ("L1", "C1", "L2", "P2")
    assert o.n_epochs == 120                       # the trailing event (flag 4) is skipped
    assert o.week[0] == 1316 and o.sow[0] == 518400.0
    assert o.sow[-1] == pytest.approx(518400.0 + 119 * 30 + 0.005, abs=1e-9)   # tag as written
    assert np.all(o.flag == 0)
    assert o.sats == ("G01", "G03", "G04", "G07", "G08", "G11", "G19", "G20", "G23", "G24", "G28")
    j = o.sat_index("G03")
    assert o.obs["L1"][0, j] == 55923622.160
    assert o.obs["C1"][0, j] == 24767686.375
    assert o.obs["L2"][0, j] == 43647388.242 and o.lli["L2"][0, j] == 4   # AS flag (bit 2)
    assert o.obs["P2"][0, j] == 24767684.822
    assert np.isnan(o.obs["C1"][0, o.sat_index("G01")])   # G01 not in the first epoch
    pr = o.pseudorange_l1()
    assert np.array_equal(np.isfinite(pr), np.isfinite(o.obs["C1"]))
    assert np.all(np.isnan(o.doppler_l1()))


# ----------------------------------------------------------------------- synthetic 2.11
def _rinex2(n_sats=13, bad_value=False, bad_month=False, truncate=False):
    types = ["C1", "L1", "D1", "S1", "P2", "L2"]
    lines = [
        _h("     2.11           OBSERVATION DATA    M (MIXED)", "RINEX VERSION / TYPE"),
        _h("TEST", "MARKER NAME"),
        _h("  1000000.0000  2000000.0000  3000000.0000", "APPROX POSITION XYZ"),
        _h(f"{len(types):6d}" + "".join(f"{t:>6}" for t in types), "# / TYPES OF OBSERV"),
        _h("  2010     7     1     0     0    0.0000000     GPS", "TIME OF FIRST OBS"),
        _h("", "END OF HEADER"),
    ]
    sats = [f"G{k + 1:2d}" for k in range(n_sats - 1)] + ["R 5"]
    for e, sec in enumerate((0.0, 1.0)):
        mo = 13 if (bad_month and e == 1) else 7
        head = f" 10 {mo:2d}  1  0  0{sec:11.7f}  0{len(sats):3d}"
        s = "".join(sats)
        first = head + s[:36]
        first = f"{first:<68}{-0.000123456:12.9f}"
        lines.append(first)
        rest = s[36:]
        while rest:
            lines.append(" " * 32 + rest[:36])
            rest = rest[36:]
        for k, sat in enumerate(sats):
            c1 = 2.0e7 + 1000.0 * k + e
            vals = [_o(c1), _o(1.05e8 + k, "1", "7"), _o(-1234.5 + k), _o(45.0),
                    _o(None), _o(8.2e7 + k)]
            if bad_value and e == 1 and k == 2:
                vals[0] = "  2000x000.000  "
            lines.append("".join(vals[:5]))
            lines.append("".join(vals[5:]))
    # an event epoch with two header records, to be skipped
    lines.append(" 10  7  1  0  0  2.0000000  4  2")
    lines.append(_h("COMMENT IN EVENT", "COMMENT"))
    lines.append(_h("ANOTHER", "COMMENT"))
    if truncate:
        lines = lines[:-8]
    return "\n".join(lines) + "\n"


def test_rinex2_continuation_lines_and_values(tmp_path):
    p = tmp_path / "test.10o"
    p.write_text(_rinex2())
    o = read_rinex_obs(p)
    assert o.n_epochs == 2 and len(o.sats) == 13
    assert o.sats[-1] == "R05" and o.sats[0] == "G01"
    assert o.week[0] == 1590 and o.sow[1] - o.sow[0] == 1.0
    assert o.rx_clock_s[0] == pytest.approx(-0.000123456)
    j = o.sat_index("G03")
    assert o.obs["C1"][1, j] == 2.0e7 + 2000.0 + 1
    assert o.obs["D1"][0, j] == -1232.5 and o.obs["S1"][0, j] == 45.0
    assert o.lli["L1"][0, j] == 1 and o.ssi["L1"][0, j] == 7
    assert np.isnan(o.obs["P2"]).all() and o.obs["L2"][0, j] == 8.2e7 + 2
    assert o.doppler_l1()[0, j] == -1232.5


def test_rinex2_errors_name_file_line_field(tmp_path):
    p = tmp_path / "bad.10o"
    p.write_text(_rinex2(bad_value=True))
    with pytest.raises(FormatError) as ei:
        read_rinex_obs(p)
    e = ei.value
    assert e.field == "C1" and e.file == "bad.10o"
    line = p.read_text().splitlines()[e.line - 1]
    assert "2000x000.000" in line
    assert "bad.10o, line" in str(e)

    p.write_text(_rinex2(bad_month=True))
    with pytest.raises(FormatError, match="field 'epoch'"):
        read_rinex_obs(p)
    p.write_text(_rinex2(truncate=True))
    with pytest.raises(FormatError, match="file ends"):
        read_rinex_obs(p)
    p.write_text("\n".join(_rinex2().splitlines()[:5]) + "\n")
    with pytest.raises(FormatError, match="END OF HEADER"):
        read_rinex_obs(p)


def test_navigation_file_is_refused(tmp_path):
    p = tmp_path / "x.10n"
    p.write_text(_h("     2.10           N: GPS NAV DATA", "RINEX VERSION / TYPE") + "\n")
    with pytest.raises(FormatError, match="not an observation file"):
        read_rinex_obs(p)
    p.write_text("garbage\n")
    with pytest.raises(FormatError, match="line 1"):
        read_rinex_obs(p)


# ----------------------------------------------------------------------- synthetic 3.04
def _rinex3(bad_sat=False):
    lines = [
        _h("     3.04           OBSERVATION DATA    M (MIXED)", "RINEX VERSION / TYPE"),
        _h("MARK3", "MARKER NAME"),
        _h("  -3976219.5082  3382372.5671  3652512.9849"[1:], "APPROX POSITION XYZ"),
        _h("G    4 C1C L1C D1C S1C", "SYS / # / OBS TYPES"),
        _h("E   14 C1C L1C D1C S1C C5Q L5Q D5Q S5Q C7Q L7Q D7Q S7Q C8Q", "SYS / # / OBS TYPES"),
        _h("       L8Q", "SYS / # / OBS TYPES"),
        _h("     1.000", "INTERVAL"),
        _h("  2023     3    14     0     0    0.0000000     GPS", "TIME OF FIRST OBS"),
        _h("", "END OF HEADER"),
    ]
    for e in range(3):
        flag = 0
        lines.append(f"> 2023 03 14 00 00{float(e):11.7f}  {flag}{3:3d}{'':6}{1e-9 * e:15.12f}")
        lines.append("G05" + _o(2.1e7 + e) + _o(1.1e8, "0", "8") + _o(-500.25) + _o(48.0))
        sat = "X12" if (bad_sat and e == 2) else "G12"
        lines.append(sat + _o(2.2e7 + e) + _o(None) + _o(None) + _o(41.5))
        lines.append("E11" + "".join(_o(2.3e7 + q) for q in range(13)) + _o(1.0))
    return "\n".join(lines) + "\n"


def test_rinex3_values_per_system(tmp_path):
    p = tmp_path / "TEST00XXX_R_20230730000_01H_01S_MO.rnx"
    p.write_text(_rinex3())
    o = read_rinex_obs(p)
    assert o.version == 3.04 and o.marker == "MARK3"
    assert o.obs_types["E"][-1] == "L8Q" and len(o.obs_types["E"]) == 14
    assert o.sats == ("G05", "G12", "E11")
    assert o.n_epochs == 3 and o.interval_s == 1.0
    g5, g12, e11 = (o.sat_index(s) for s in o.sats)
    assert o.obs["C1C"][2, g5] == 2.1e7 + 2
    assert o.obs["D1C"][0, g5] == -500.25 and o.ssi["L1C"][0, g5] == 8 and o.lli["L1C"][0, g5] == 0
    assert np.isnan(o.obs["L1C"][0, g12]) and o.obs["S1C"][1, g12] == 41.5
    assert o.obs["L8Q"][0, e11] == 1.0 and np.isnan(o.obs["C5Q"][0, g5])
    assert o.rx_clock_s[2] == pytest.approx(2e-9)
    pr = o.pseudorange_l1()
    assert pr[0, e11] == 2.3e7 and pr[1, g12] == 2.2e7 + 1


def test_rinex3_bad_satellite_named(tmp_path):
    p = tmp_path / "bad.rnx"
    p.write_text(_rinex3(bad_sat=True))
    with pytest.raises(FormatError) as ei:
        read_rinex_obs(p)
    assert ei.value.field == "satellite"
    assert p.read_text().splitlines()[ei.value.line - 1].startswith("X12")
