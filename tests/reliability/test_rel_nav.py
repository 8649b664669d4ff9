"""RINEX navigation: one field of the real GEONET 0759 nav file (RINEX 2.10, 162 GPS
records) mutated at a time. Per-record damage -> the record dropped, counted, warned
(file and line); file-level damage -> FormatError naming file/line/field, and through
``deepnav spp``: exit 2, one error line, nothing written."""
from __future__ import annotations

import warnings

import pytest

from deepnav.gnss.errors import EphemerisScreeningWarning, FormatError
from deepnav.gnss.rinex_nav import read_rinex_nav

NAV = "07590920.05n"
OBS = "07590920.05o"
REC = 5           # the record mutated (0-based among records)

# (case id, line offset in the record, field index, text, field expected in the report)
PER_RECORD = [
    ("iode-inf", 1, 0, "inf", "IODE"),
    ("iode-1e300", 1, 0, "1.0D+300", "IODE"),
    ("iode-256", 1, 0, "2.560000000000D+02", "IODE"),
    ("iode-vs-iodc", 1, 0, "1.700000000000D+01", "IODE"),
    ("crs-nan", 1, 1, "nan", "Crs"),
    ("crs-1e5", 1, 1, "1.0D+05", "Crs"),
    ("deltan-big", 1, 2, "1.0D-06", "delta_n"),
    ("m0-nan", 1, 3, "nan", "M0"),
    ("m0-10rad", 1, 3, "1.0D+01", "M0"),
    ("cuc-big", 2, 0, "1.0D-02", "Cuc"),
    ("e-negative", 2, 1, "-1.0D-03", "e"),
    ("e-0.5", 2, 1, "5.0D-01", "e"),
    ("cus-big", 2, 2, "1.0D-02", "Cus"),
    ("sqrta-1e300", 2, 3, "1.0D+300", "sqrtA"),
    ("sqrta-leo", 2, 3, "2.65D+03", "sqrtA"),
    ("sqrta-geo", 2, 3, "6.49D+03", "sqrtA"),
    ("toe-1e7", 3, 0, "1.0D+07", "toe"),
    ("cic-big", 3, 1, "1.0D-02", "Cic"),
    ("omega0-inf", 3, 2, "inf", "OMEGA0"),
    ("i0-nan", 4, 0, "nan", "i0"),
    ("i0-zero", 4, 0, "0.0D+00", "i0"),
    ("crc-1e5", 4, 1, "1.0D+05", "Crc"),
    ("omegadot-big", 4, 3, "1.0D-03", "OMEGA_DOT"),
    ("idot-big", 5, 0, "1.0D-06", "IDOT"),
    ("week-9999", 5, 2, "9.999D+03", "GPS week"),
    ("week-0", 5, 2, "0.0D+00", "GPS week"),
    ("health-inf", 6, 1, "inf", "SV health"),
    ("health-half", 6, 1, "5.0D-01", "SV health"),
    ("tgd-big", 6, 2, "1.0D-03", "TGD"),
    ("iodc-2000", 6, 3, "2.0D+03", "IODC"),
    ("af0-inf", 0, 1, "inf", "af0"),
    ("af0-0.5s", 0, 1, "5.0D-01", "af0"),
    ("af1-big", 0, 2, "1.0D-03", "af1"),
    ("af2-big", 0, 3, "1.0D-06", "af2"),
]


def _read_one_drop(p, line, field):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        nav = read_rinex_nav(p)
    assert len(nav) == 161 and len(nav.rejected) == 1, nav.rejected
    ln, sat, fld, reason = nav.rejected[0]
    assert (ln, fld) == (line, field), nav.rejected[0]
    msgs = [str(x.message) for x in w if issubclass(x.category, EphemerisScreeningWarning)
            and "implausible" in str(x.message)]
    assert len(msgs) == 1 and msgs[0].startswith(f"{p.name}: 1 of 162 ephemeris records dropped")
    assert f"line {line} {sat} field '{field}'" in msgs[0]
    return nav


@pytest.mark.parametrize("case,off,k,text,field", PER_RECORD, ids=[c[0] for c in PER_RECORD])
def test_record_dropped_counted_reported(tmp_path, rel, case, off, k, text, field):
    lines = rel.lines_of(rel.STATION / NAV)
    r0 = rel.nav2_records(lines)[REC]
    line = rel.set_nav2_field(lines, r0, off, k, text)
    _read_one_drop(rel.write(tmp_path, NAV, lines), line, field)


@pytest.mark.parametrize("prn", ["0", "99", "33"])
def test_prn_out_of_range_dropped(tmp_path, rel, prn):
    lines = rel.lines_of(rel.STATION / NAV)
    r0 = rel.nav2_records(lines)[REC]
    lines[r0] = prn.rjust(2) + lines[r0][2:]
    _read_one_drop(rel.write(tmp_path, NAV, lines), r0 + 1, "PRN")


def test_e_cus_swapped_one_record_dropped(tmp_path, rel):
    lines = rel.lines_of(rel.STATION / NAV)
    r0 = rel.nav2_records(lines)[REC]
    ln = lines[r0 + 2]
    e, cus = ln[22:41], ln[41:60]
    lines[r0 + 2] = ln[:22] + cus + e + ln[60:]
    cus_val = float(cus.replace("D", "E"))
    _read_one_drop(rel.write(tmp_path, NAV, lines), r0 + 3, "e" if cus_val < 0 else "Cus")


def test_year_typo_in_one_record_dropped(tmp_path, rel):
    lines = rel.lines_of(rel.STATION / NAV)
    r0 = rel.nav2_records(lines)[REC]
    lines[r0] = lines[r0][:2] + " 06" + lines[r0][5:]          # 2005 -> 2006
    nav = _read_one_drop(rel.write(tmp_path, NAV, lines), r0 + 6, "GPS week")
    assert "disagrees with the record epoch" in nav.rejected[0][3]


def test_per_record_damage_through_spp_still_solves(tmp_path, rel):
    """The CLI run survives a dropped record: exit 0, every epoch solved."""
    lines = rel.lines_of(rel.STATION / NAV)
    for r0 in rel.nav2_records(lines)[:6]:
        rel.set_nav2_field(lines, r0, 1, 0, "inf")             # IODE inf in 6 records
    nav = rel.write(tmp_path, NAV, lines)
    code, err, out = rel.spp_cli(rel.need(rel.STATION / OBS), nav, tmp_path / "out")
    assert code == 0, err
    assert "120/120 epochs solved" in out and (tmp_path / "out" / "spp.parquet").is_file()


# ---------------------------------------------------------------- file-level: exit 2
EPOCH_SECOND = [("sec-inf", "  inf"), ("sec-1e300", "1e300"), ("sec-99", " 99.0"),
                ("sec-neg", " -1.0"), ("sec-nan", "  nan")]


@pytest.mark.parametrize("case,text", EPOCH_SECOND, ids=[c[0] for c in EPOCH_SECOND])
def test_epoch_second_refused(tmp_path, rel, case, text):
    lines = rel.lines_of(rel.STATION / NAV)
    r0 = rel.nav2_records(lines)[REC]
    lines[r0] = lines[r0][:17] + text + lines[r0][22:]
    p = rel.write(tmp_path, NAV, lines)
    with pytest.raises(FormatError) as ei:
        read_rinex_nav(p)
    assert (ei.value.file, ei.value.line, ei.value.field) == (NAV, r0 + 1, "epoch second")
    code, err, _ = rel.spp_cli(rel.need(rel.STATION / OBS), p, tmp_path / "out")
    rel.assert_refused(code, err, tmp_path / "out", NAV, f"line {r0 + 1}", "epoch second")


def _all_records(lines, rel, fn):
    for r0 in rel.nav2_records(lines):
        fn(r0)


FILE_LEVEL = ["e-cus-swapped-everywhere", "prn99-everywhere", "header-only", "all-unhealthy",
              "i0-nan-everywhere"]


@pytest.mark.parametrize("case", FILE_LEVEL)
def test_no_usable_ephemeris_refused(tmp_path, rel, case):
    lines = rel.lines_of(rel.STATION / NAV)
    recs = rel.nav2_records(lines)
    if case == "header-only":
        lines = lines[:recs[0]]
        words = ["no GPS, Galileo or BeiDou ephemeris record"]
    elif case == "all-unhealthy":
        for r0 in recs:
            rel.set_nav2_field(lines, r0, 6, 1, "1.0D+00")
        words = ["unhealthy"]
    else:
        for r0 in recs:
            if case == "prn99-everywhere":
                lines[r0] = "99" + lines[r0][2:]
            elif case == "i0-nan-everywhere":
                rel.set_nav2_field(lines, r0, 4, 0, "nan")
            else:
                ln = lines[r0 + 2]
                lines[r0 + 2] = ln[:22] + ln[41:60] + ln[22:41] + ln[60:]
        words = ["no usable ephemeris", "all 162", "line "]
    p = rel.write(tmp_path, NAV, lines)
    with pytest.raises(FormatError):
        read_rinex_nav(p)
    code, err, _ = rel.spp_cli(rel.need(rel.STATION / OBS), p, tmp_path / "out")
    rel.assert_refused(code, err, tmp_path / "out", NAV, *words)


def test_wrong_day_nav_refused(tmp_path, rel):
    """brdc1820.10n (2010-07-01) with the 2005-04-02 observations: nothing covers."""
    code, err, _ = rel.spp_cli(rel.need(rel.STATION / OBS), rel.need(rel.ORBITS / "brdc1820.10n"),
                               tmp_path / "out")
    rel.assert_refused(code, err, tmp_path / "out", "brdc1820.10n", "no ephemeris covers",
                       "nav span 2010-06-30", "obs span 2005-04-02 00:00:00 - 2005-04-02 00:59:30")


# ---------------------------------------------------------------- other entry points
BRDC = "brdc1820.10n"


def _brdc_bad_second(tmp_path, rel):
    lines = rel.lines_of(rel.ORBITS / BRDC)
    r0 = rel.nav2_records(lines)[REC]
    lines[r0] = lines[r0][:17] + "1e300" + lines[r0][22:]
    return rel.write(tmp_path, BRDC, lines), r0 + 1


def test_scenario_source_bad_nav_refused(tmp_path, rel):
    """``deepnav simulate`` of a scenario whose ``[gnss] source`` is the damaged file
    (used to be an OverflowError traceback)."""
    from typer.testing import CliRunner

    from deepnav.cli.main import app
    nav, line = _brdc_bad_second(tmp_path, rel)
    (tmp_path / "s.toml").write_text(f"""
[scenario]
name = "rel"
duration = "5 s"
[trajectory]
kind = "ballistic"
rate = "100 Hz"
[gnss]
start = "2010-07-01T02:00:00"
rate = "1 Hz"
source = "{nav.name}"
systems = "G"
""")
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = CliRunner().invoke(app, ["simulate", str(tmp_path / "s.toml"), "-o", str(out)])
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    rel.assert_refused(r.exit_code, err, out, BRDC, f"line {line}", "epoch second")


def test_process_bad_nav_refused(tmp_path, rel, capsys):
    """``deepnav process`` reading the damaged station nav file."""
    from deepnav.cli.process import process_command
    lines = rel.lines_of(rel.STATION / NAV)
    r0 = rel.nav2_records(lines)[REC]
    lines[r0] = lines[r0][:17] + "  inf" + lines[r0][22:]
    nav = rel.write(tmp_path, NAV, lines)
    rows = [f"{518400.0 + 0.02 * i:.2f},0,0,0,0,0,-9.8" for i in range(1, 2001)]
    (tmp_path / "imu.csv").write_text("t,gx,gy,gz,ax,ay,az\n" + "\n".join(rows) + "\n")
    (tmp_path / "p.toml").write_text(f"""
[run]
plots = false
[imu]
format = "csv"
path = "imu.csv"
[imu.layout]
kind = "rate"
time = "t"
time_scale = "gps_sow"
rate_hz = "50 Hz"
[gnss]
format = "rinex"
obs = "{rel.need(rel.STATION / OBS)}"
nav = "{nav}"
""")
    code = process_command(tmp_path / "p.toml", tmp_path / "out")
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    rel.assert_refused(code, err, tmp_path / "out", NAV, f"line {r0 + 1}", "epoch second")


# ---------------------------------------------------------------- RINEX 3, Galileo / BeiDou
MGX = "BRDC00WRD_S_20230730000_01D_MN.rnx"
R3_CASES = [
    # (case, system, line offset, field index, text, field name reported)
    ("gal-iodnav-2000", "E", 1, 0, "2.000000000000E+03", "IODnav"),
    ("gal-sqrta-gps", "E", 2, 3, "5.153600000000E+03", "sqrtA"),
    ("gal-e-0.3", "E", 2, 1, "3.000000000000E-01", "e"),
    ("gal-week-9999", "E", 5, 2, "9.999000000000E+03", "GAL week"),
    ("gal-data-sources-inf", "E", 5, 1, "inf", "data sources"),
    ("bds-aode-inf", "C", 1, 0, "inf", "AODE"),
    ("bds-sqrta-between", "C", 2, 3, "5.800000000000E+03", "sqrtA"),
    ("bds-week-9999", "C", 5, 2, "9.999000000000E+03", "BDT week"),
    ("bds-sath1-nan", "C", 6, 1, "nan", "SatH1"),
    ("bds-tgd1-big", "C", 6, 2, "1.000000000000E-03", "TGD1 B1/B3"),
]


@pytest.mark.parametrize("case,sys_,off,k,text,field", R3_CASES, ids=[c[0] for c in R3_CASES])
def test_rinex3_record_dropped(tmp_path, rel, case, sys_, off, k, text, field):
    src = rel.DATA.resolve() / "rinex-nav-examples" / "multi-gnss-2023-03-14" / MGX
    lines = rel.lines_of(src)
    end = next(i for i, ln in enumerate(lines) if "END OF HEADER" in ln)
    r0 = next(i for i in range(end + 1, len(lines)) if lines[i].startswith(sys_))
    i = r0 + off
    c0 = 4 + 19 * k
    ln = lines[i].ljust(80)
    lines[i] = ln[:c0] + text.rjust(19) + ln[c0 + 19:]
    p = rel.write(tmp_path, MGX, lines)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        nav = read_rinex_nav(p)
    assert len(nav) == 45 and len(nav.rejected) == 1
    ln_, sat, fld, _ = nav.rejected[0]
    assert (ln_, sat[0], fld) == (i + 1, sys_, field), nav.rejected[0]
    assert any("1 of 46 ephemeris records dropped" in str(x.message) for x in w)
