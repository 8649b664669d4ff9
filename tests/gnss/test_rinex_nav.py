"""RINEX navigation reader: every example file parses, every invalid one is refused
with a message naming file, line and field; header and record values as written."""
from __future__ import annotations

import os
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from deepnav.gnss.errors import FormatError
from deepnav.gnss.rinex_nav import read_rinex_nav

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
EX = DATA / "rinex-nav-examples"
BRDC = DATA / "orbits-2010-07-01" / "brdc1820.10n"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared real data not available: {path}")
    return path


VALID = [
    ("Example_Beidou_Rinex302.n", 2, {"C"}),
    ("Example_Beidou_Rinex304.n", 1, {"C"}),
    ("Example_Beidou_Rinex400.n", 4, {"C"}),      # D1 x2, D2 x2; CNV1/2/3 skipped
    ("Example_GPS_Rinex301.n", 2, {"G"}),
    ("Example_GPS_Rinex304.n", 3, {"G"}),
    ("Example_GPS_Rinex400.n", 2, {"G"}),         # LNAV x2; CNAV/CNV2 skipped
    ("Example_Galileo_Rinex302.n", 6, {"E"}),
    ("Example_Galileo_Rinex304.n", 2, {"E"}),
    ("Example_Mixed_Rinex304.n", 4, {"C", "G"}),  # GLONASS skipped
    ("Example_Mixed_Rinex305.n", 2, {"G"}),
    ("multi-gnss-2023-03-14/BRDM00DLR_S_20230730000_01D_MN.rnx", 18, {"G", "E", "C"}),
    ("multi-gnss-2023-03-14/BRDC00WRD_S_20230730000_01D_MN.rnx", 46, {"G", "E", "C"}),
]


@pytest.mark.parametrize("name,count,systems", VALID)
def test_valid_examples_parse(name, count, systems):
    nav = read_rinex_nav(need(EX / name))
    assert len(nav) == count
    assert set(nav.system) == systems
    assert np.all((nav.sqrt_a > 5000) & (nav.sqrt_a < 6600))
    assert np.all((nav.toe_sow >= 0) & (nav.toe_sow < 604800))


INVALID = [
    ("unknown-key-header.n", 4, "header label", "unknown header label 'UNKNOWN'"),
    ("unknown-rinex-version.n", 1, "version", "unsupported RINEX version 9.99"),
    ("wrong-format.n", 4, "BDSA coefficient 0", "expected a number, got 'XXXXXXXXXX'"),
    ("wrong-type-Beidou.n", 12, "message type",
     "unknown navigation message type 'XXXX' for BeiDou"),
    ("wrong-type-GPS.n", 11, "message type", "unknown navigation message type 'XXXX' for GPS"),
]


@pytest.mark.parametrize("name,line,field,text", INVALID)
def test_invalid_examples_refused(name, line, field, text):
    with pytest.raises(FormatError) as ei:
        read_rinex_nav(need(EX / "invalid" / name))
    err = ei.value
    assert err.file == name and err.line == line and err.field == field
    assert str(err).startswith(f"{name}, line {line}, field '{field}': ")
    assert text in str(err)


def test_every_invalid_file_is_covered():
    d = need(EX / "invalid")
    assert sorted(p.name for p in d.iterdir()) == sorted(n for n, *_ in INVALID)


def test_rinex2_header_and_record_values():
    nav = read_rinex_nav(need(BRDC), screen=False)
    np.testing.assert_allclose(nav.iono["GPSA"], [0.4657e-08, 0.1490e-07, -0.5960e-07, -0.1192e-06])
    np.testing.assert_allclose(nav.iono["GPSB"], [0.8192e05, 0.8192e05, -0.6554e05, -0.5243e06])
    alpha, beta = nav.klobuchar
    assert alpha.shape == beta.shape == (4,)
    assert nav.leap_seconds == 15 and nav.version == 2.0
    a0, a1, tref, week = nav.time_corr["GPUT"]
    assert a0 == pytest.approx(-0.838190317154e-08) and tref == 503808 and week == 566
    # first record: PRN 1, 2010-07-01 00:00:00 = GPS week 1590, sow 345600 (Thursday)
    k = 0
    assert nav.prn[k] == 1 and nav.toc_week[k] == 1590 and nav.toc_sow[k] == 345600.0
    assert nav.af0[k] == pytest.approx(-0.136290676892e-03)
    assert nav.sqrt_a[k] == pytest.approx(0.515480139732e04)
    assert nav.toe_week[k] == 1590 and nav.toe_sow[k] == 345600.0
    assert nav.health[k] == 63 and nav.iode[k] == 63
    assert nav.tgd[k] == pytest.approx(-0.190921127796e-07)
    assert nav.fit_interval_s[k] == 4 * 3600.0
    assert len(nav.satellites()) == 32


def test_rinex3_leading_dot_and_fortran_d():
    nav = read_rinex_nav(need(EX / "Example_GPS_Rinex301.n"))
    k = int(np.flatnonzero(nav.prn == 6)[0])
    assert nav.af0[k] == pytest.approx(-0.839701388031e-03)
    assert nav.toc_sow[k] == pytest.approx(4 * 86400 + 17 * 3600 + 51 * 60 + 44)  # Thursday
    assert nav.toe_week[k] == 1025 and nav.toe_sow[k] == 409904.0
    np.testing.assert_allclose(nav.iono["GPSA"], [0.1676e-07, 0.2235e-07, 0.1192e-06, 0.1192e-06])
    assert nav.time_corr["GPUT"][3] == 1025


def test_mixed_headers_iono_per_system():
    nav = read_rinex_nav(need(EX / "multi-gnss-2023-03-14/BRDM00DLR_S_20230730000_01D_MN.rnx"))
    assert nav.iono["GAL"].shape == (3,)
    np.testing.assert_allclose(nav.iono["GAL"], [1.3875e02, 1.2891e-01, 1.8494e-02])
    np.testing.assert_allclose(nav.iono["BDSA"], [3.3528e-08, 6.7055e-08, -1.0133e-06, 1.6093e-06])
    assert {"GPSA", "GPSB", "BDSB", "QZSA"} <= set(nav.iono)
    assert nav.time_corr["GAGP"][2] == 259200 and nav.leap_seconds == 18


def test_beidou_time_conversion_to_gpst():
    nav = read_rinex_nav(need(EX / "Example_Beidou_Rinex304.n"))
    # C19 toe 172800 s of BDT week 790 -> GPST week 2146, 172814 s
    assert nav.toe_sys[0] == 172800.0
    assert nav.toe_week[0] == 790 + 1356 and nav.toe_sow[0] == 172814.0
    assert nav.toc_week[0] == 2146 and nav.toc_sow[0] == 172814.0
    assert nav.tgd[0] == pytest.approx(1.22e-08) and nav.tgd2[0] == pytest.approx(1.22e-08)


def test_galileo_inav_fnav_and_bgd():
    nav = read_rinex_nav(need(EX / "Example_Galileo_Rinex302.n"))
    # data sources 513 (I/NAV, E5b/E1 clock) and 258 (F/NAV, E5a/E1 clock)
    assert list(nav.nav_type[:2]) == ["INAV", "FNAV"]
    assert nav.tgd[0] == pytest.approx(-9.080395102501e-09)   # BGD(E5b, E1)
    assert nav.tgd2[0] == pytest.approx(-7.916241884232e-09)  # BGD(E5a, E1)
    assert nav.tgd[1] == pytest.approx(-7.916241884232e-09)   # F/NAV: BGD(E5a, E1)


def test_rinex4_message_types():
    nav = read_rinex_nav(need(EX / "Example_Beidou_Rinex400.n"))
    assert sorted(nav.nav_type) == ["D1", "D1", "D2", "D2"]
    nav = read_rinex_nav(need(EX / "Example_GPS_Rinex400.n"))
    assert list(nav.nav_type) == ["LNAV", "LNAV"]


def _corrupt(tmp_path, src: Path, lineno: int, col: slice, text: str, name=None) -> Path:
    lines = src.read_text().splitlines()
    ln = lines[lineno - 1]
    lines[lineno - 1] = ln[:col.start] + text.rjust(col.stop - col.start) + ln[col.stop:]
    out = tmp_path / (name or src.name)
    out.write_text("\n".join(lines) + "\n")
    return out


def test_bad_number_names_file_line_field(tmp_path):
    # record 1 starts at line 9; sqrtA is the 4th field of its 3rd line (line 11)
    p = _corrupt(tmp_path, need(BRDC), 11, slice(60, 79), "abc")
    with pytest.raises(FormatError) as ei:
        read_rinex_nav(p)
    assert str(ei.value) == "brdc1820.10n, line 11, field 'sqrtA': expected a number, got 'abc'"


def test_truncated_record_refused(tmp_path):
    lines = need(BRDC).read_text().splitlines()
    p = tmp_path / "cut.10n"
    p.write_text("\n".join(lines[:8 + 8 + 5]) + "\n")  # header + 1 record + 5 lines
    msg = r"cut.10n, line 21, field 'record': G02 record starting at line 17 has 5 lines"
    with pytest.raises(FormatError, match=msg):
        read_rinex_nav(p)


def test_missing_end_of_header_and_wrong_file_type(tmp_path):
    lines = need(BRDC).read_text().splitlines()
    p = tmp_path / "noend.10n"
    p.write_text("\n".join(lines[:7]) + "\n")
    with pytest.raises(FormatError, match="END OF HEADER"):
        read_rinex_nav(p)
    obs = tmp_path / "obs.10o"
    obs.write_text(lines[0][:20] + "O" + lines[0][21:] + "\n" + "\n".join(lines[1:30]) + "\n")
    with pytest.raises(FormatError, match="line 1, field 'file type'.*observation"):
        read_rinex_nav(obs)


def test_day_file_reads_fast():
    p = need(BRDC)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter()
        nav = read_rinex_nav(p)
        dt = time.perf_counter() - t
    assert len(nav) == 421
    assert dt < 1.0, f"reading {p.name} took {dt:.2f} s"


# ---------------------------------------------------------------- plausibility (issue 14)
REAL_NAV = [EX / n for n, _, _ in VALID] + [BRDC, DATA / "station-0759-2005-04-02" / "07590920.05n",
                                             DATA / "if-flight-2012-01-26" / "sxnsr_flight.12n"]


@pytest.mark.parametrize("path", REAL_NAV, ids=[p.name for p in REAL_NAV])
def test_real_files_pass_the_plausibility_checks(path):
    """No false alarm: every record of every real navigation file is plausible."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        nav = read_rinex_nav(need(path))
    assert nav.rejected == ()
    assert not any("implausible" in str(x.message) for x in w)


def test_plausibility_bounds_cover_the_real_values():
    """The bounds sit well outside the values real records carry (here brdc1820.10n:
    421 GPS records) and inside the ICD word ranges."""
    from deepnav.gnss import nav_plausibility as npl
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nav = read_rinex_nav(need(BRDC))
    for key, _, bound, _ in npl._ABS:
        assert np.abs(getattr(nav, key)).max() < 0.7 * bound, key
    assert np.abs(nav.cus).max() < 2 ** 15 * 2.0 ** -29 < npl._C_MAX  # ICD: 16 bits x 2^-29 rad
    assert nav.e.max() < 0.03 and 5150 < nav.sqrt_a.min() and nav.sqrt_a.max() < 5160


def test_coverage_check_counts_and_refuses():
    from deepnav.gnss.nav_plausibility import check_coverage
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nav = read_rinex_nav(need(BRDC))
    t0 = float(nav.toe_sow[nav.usable].min())
    wk = int(nav.toe_week[nav.usable].min())
    sow = t0 + np.array([-3 * 86400.0, 0.0, 3600.0, 10 * 86400.0])
    assert check_coverage(nav, np.full(4, wk), sow, BRDC, "x.o") == 2
    with pytest.raises(FormatError, match="brdc1820.10n: no ephemeris covers the observation "
                                          "epochs of x.o"):
        check_coverage(nav, np.full(2, wk), sow[[0, 3]], BRDC, "x.o")
