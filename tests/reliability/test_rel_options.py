"""Option and key ranges checked before any work, and ``simulate`` refusing what ``run``
refuses (issue 21 items 5-7): ``deepnav spp --pfa 2`` (ran with RAIM failing in every epoch),
``--el-mask nan`` (blamed on the observation file), ``deepnav acquire`` rates; ``deepnav
simulate`` with a navigation file of another day (0 GNSS measurements at exit 0 and a raw
Python warning line); an ``[outage]`` pattern without ``count`` (silently no outage)."""
from __future__ import annotations

import warnings

import pytest


@pytest.mark.parametrize("opt,val,word", [("--pfa", "2", "open interval (0, 1)"), ("--pfa", "0", "(0, 1)"),
                                          ("--pfa", "nan", "finite"), ("--el-mask", "nan", "finite"),
                                          ("--el-mask", "90", "[0, 90)"), ("--el-mask", "-5", "[0, 90)"),
                                          ("--el-mask", "inf", "finite")])
def test_spp_option_ranges(tmp_path, rel, opt, val, word):
    from typer.testing import CliRunner

    from deepnav.cli.spp import app
    obs, nav = rel.need(rel.STATION / "07590920.05o"), rel.need(rel.STATION / "07590920.05n")
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = CliRunner().invoke(app, [str(obs), str(nav), "-o", str(out), "--no-plots", opt, val])
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    rel.assert_refused(r.exit_code, err, out, f"error: {opt}:", word)
    assert obs.name not in err[0]


@pytest.mark.parametrize("opt,val", [("--fs", "0"), ("--fs", "nan"), ("--fif", "-1"), ("--doppler-max", "inf"),
                                     ("--pfa", "1.5"), ("--grid-radius", "-3")])
def test_acquire_option_ranges(tmp_path, rel, opt, val):
    from typer.testing import CliRunner

    from deepnav.cli.acquire import app
    rec = rel.need((rel.DATA / "if-flight-2012-01-26" / "sxnsr_flight.stream").resolve())
    args = [str(rec), "--format", "int2", "--fs", "20.48e6", "--fif", "5499998.47412109", "-o", str(tmp_path / "out")]
    i = args.index(opt) if opt in args else None
    if i is not None:
        args[i + 1] = val
    else:
        args += [opt, val]
    r = CliRunner().invoke(app, args)
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    rel.assert_refused(r.exit_code, err, tmp_path / "out", f"error: {opt}:")


def test_simulate_nav_of_another_day_refused(tmp_path, rel):
    from typer.testing import CliRunner

    from deepnav.cli.main import app
    nav = rel.need(rel.ORBITS / "brdc1820.10n")
    (tmp_path / "day.toml").write_text(f"""
[scenario]
name = "rel"
duration = "5 s"
[trajectory]
kind = "ballistic"
rate = "100 Hz"
[gnss]
start = "2010-07-05T02:00:00"
rate = "1 Hz"
source = "{nav}"
systems = "G"
""")
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["simulate", str(tmp_path / "day.toml"), "-o", str(out)])
    err = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.lstrip().startswith("simulate")]
    rel.assert_refused(r.exit_code, err, out, "error: brdc1820.10n:", "no ephemeris covers", "2010-07-05")
    assert not any("Warning:" in ln or ".py:" in ln for ln in err), err     # no raw Python warning


@pytest.mark.parametrize("missing", ["count", "start"])
def test_outage_pattern_incomplete_refused(tmp_path, rel, capsys, missing):
    from deepnav.cli.process import process_command
    rel.need(rel.STATION / "07590920.05o"), rel.need(rel.STATION / "07590920.05n")   # skip without the data
    from .test_rel_imu import _process_case
    cfg = _process_case(tmp_path, rel, "bridge", 100)
    keys = {"start": '"518500 s"', "length": '"10 s"', "period": '"40 s"', "count": "3"}
    keys.pop(missing)
    cfg.write_text(cfg.read_text() + "\n[outage]\n" + "".join(f"{k} = {v}\n" for k, v in keys.items()))
    code = process_command(cfg, tmp_path / "out")
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    rel.assert_refused(code, err, tmp_path / "out", cfg.name, f"outage.{missing}", "go together")


@pytest.mark.parametrize("opt,val,word", [("--g-max", "nan", "finite"), ("--g-max", "0.5", "exceed 1 g0"),
                                          ("--jerk-max", "-5", "> 0"), ("--pulses", "0", "[1, 8]"),
                                          ("--dt", "inf", "finite"), ("--popsize", "0", "integer")])
def test_design_option_ranges_name_the_option(tmp_path, rel, opt, val, word):
    """``deepnav design`` blamed a bad option on an internal class (``error:
    ExcitationClass: need g_max > min_liftoff_g > 1``); now the option is named, before
    any work, exit 2, nothing written."""
    from typer.testing import CliRunner

    from deepnav.cli.main import app
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = CliRunner().invoke(app, ["design", "-o", str(out), opt, val])
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    rel.assert_refused(r.exit_code, err, out, f"error: {opt}:", word)
    assert "ExcitationClass" not in err[0]
