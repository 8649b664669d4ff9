"""Issue 14: value ranges are part of the schema (scenario files and processing configs),
and ``extends`` is resolved as a chain.

Generated cases: one bad value per key; each asserts exit 2, exactly one ``error:`` line
naming the file and the key, no traceback, nothing written. All are refused while the
file is loaded, before anything is allocated (the 1e12 s flight included), so the whole
file runs in seconds."""
from __future__ import annotations

import os
import time

import pytest
from typer.testing import CliRunner

from deepnav.cli.main import app
from deepnav.scenarios.config import ScenarioError, load_scenario

runner = CliRunner()


def _refused(argv, tmp_path, *words):
    out = tmp_path / "out"
    before = sorted(os.listdir(tmp_path))
    t0 = time.perf_counter()
    r = runner.invoke(app, [str(a) for a in argv] + ["-o", str(out)])
    dt = time.perf_counter() - t0
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    lines = [ln for ln in err if ln.startswith("error:")]
    assert r.exit_code == 2, (r.exit_code, r.stderr, r.stdout, r.exception)
    assert len(lines) == 1 and not any("Traceback" in ln for ln in err), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not out.exists() and sorted(os.listdir(tmp_path)) == before
    assert dt < 10, dt                      # refused up front, never after a long run
    return lines[0]


# ----------------------------------------------------------------------------- scenario files
# (table header, key, bad TOML value); the error must name the table and the key
SCENARIO_CASES = [
    ("[gnss]", "pr_sigma", "-3"), ("[gnss]", "pr_sigma", "0"), ("[gnss]", "pr_sigma", "1e-12"),
    ("[gnss]", "pr_sigma", "1e300"), ("[gnss]", "pr_sigma", "nan"), ("[gnss]", "prr_sigma", "-0.1"),
    ("[gnss]", "prr_sigma", "0"), ("[gnss]", "prr_sigma", "inf"), ("[gnss]", "el_mask", '"100 deg"'),
    ("[gnss]", "multipath_tau_s", "0"), ("[gnss]", "sat_clock_sigma_m", "-1"), ("[gnss]", "rate", "0"),
    ("[gnss]", "multipath_sigma0_m", "-2"),
    ("[imu]", "arw", "-0.1"), ("[imu]", "vrw", "nan"), ("[imu]", "gyro_drift", '"-3 deg/h"'),
    ("[imu]", "accel_bias", "-1e-3"), ("[imu]", "gyro_bi_tau", "0"), ("[imu]", "accel_sf", "inf"),
    ("[filter]", "pos_sigma", "0"), ("[filter]", "pos_sigma", "-10"), ("[filter]", "pos_sigma", "1e200"),
    ("[filter]", "vel_sigma", "0"), ("[filter]", "att_sigma", '["1 arcmin", 0, "1 arcmin"]'),
    ("[filter]", "clk_sigma", "[0, 1]"), ("[filter]", "gate", "-1"), ("[filter]", "instrument_rw", "-1"),
    ("[filter]", "clk_h0", "-2e-19"), ("[filter]", "clk_h0", "0"), ("[filter]", "clk_hm2", "-1e-20"),
    ("[filter]", "cov_rate", "0"),
    ("[scenario]", "seed", "-1"), ("[scenario]", "duration", "-5"), ("[scenario]", "duration", "nan"),
    ("[montecarlo]", "runs", "0"), ("[montecarlo]", "runs", "-3"), ("[montecarlo]", "workers", "0"),
]


@pytest.mark.parametrize("table, key, value", SCENARIO_CASES,
                         ids=[f"{t[1:-1]}.{k}={v}" for t, k, v in SCENARIO_CASES])
def test_scenario_value_out_of_range(table, key, value, tmp_path):
    p = tmp_path / "probe.toml"
    p.write_text(f'extends = "paper"\n{table}\n{key} = {value}\n')
    _refused(["run", p], tmp_path, "probe.toml", f"{table}", f"'{key}'")


EVENT_CASES = [
    ("outage", "start = \"100 s\"\nduration = \"-60 s\"", "duration"),
    ("outage", "start = \"-1 s\"\nduration = \"60 s\"", "start"),
    ("outage", "start = nan\nduration = \"60 s\"", "start"),
    ("few_satellites", "start = \"100 s\"\nduration = \"60 s\"\ncount = -1", "count"),
    ("few_satellites", "start = \"100 s\"\nduration = \"60 s\"\ncount = 0", "count"),
]


def test_shortened_preset_keeps_its_events(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text('extends = "walk"\n[scenario]\nduration = "20 s"\n')
    assert load_scenario(p).few_satellites              # events after the end: accepted


@pytest.mark.parametrize("kind, body, key", EVENT_CASES)
def test_event_out_of_range(kind, body, key, tmp_path):
    p = tmp_path / "ev.toml"
    p.write_text(f'extends = "paper"\n[[events.{kind}]]\n{body}\n')
    _refused(["run", p], tmp_path, "ev.toml", f"[events.{kind}][0]", f"'{key}'")


@pytest.mark.parametrize("body", [
    '[scenario]\nduration = 1e12\n',
    '[scenario]\nduration = "1e7 s"\n[trajectory.ballistic]\nduration = "1e7 s"\n',
    '[trajectory]\nrate = "1e9 Hz"\n',
])
@pytest.mark.parametrize("cmd", ["simulate", "run", "observability"])
def test_size_refused_with_the_estimate_before_allocating(body, cmd, tmp_path):
    p = tmp_path / "huge.toml"
    p.write_text('extends = "paper"\n' + body)
    line = _refused([cmd, p], tmp_path, "huge.toml", "'duration'", "'rate'", "IMU samples", "available")
    assert "B of memory" in line


def test_size_limits_leave_the_presets_alone():
    from deepnav.scenarios.config import preset_names
    for name in preset_names():
        load_scenario(name)                    # no preset is refused


# ----------------------------------------------------------------------------- extends chain
def test_extends_chain_keeps_the_preset_settings(tmp_path):
    """A user file extending a user file extending a preset that itself extends 'paper'
    used to lose paper's settings (seed 2015 -> 1, iono/tropo off -> on, att_sigma)."""
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "mid.toml").write_text('extends = "paper-excited"\n[scenario]\nname = "mid"\n')
    (tmp_path / "top.toml").write_text('extends = "base/mid.toml"\n[scenario]\nname = "top"\n')
    ref = load_scenario("paper-excited")
    for f in (tmp_path / "base" / "mid.toml", tmp_path / "top.toml"):
        s = load_scenario(f)
        assert s.seed == ref.seed == load_scenario("paper").seed
        assert s.gnss.errors.iono is False and s.gnss.errors.tropo is False
        assert s.filter.att_sigma == ref.filter.att_sigma and s.ballistic == ref.ballistic
    assert load_scenario(tmp_path / "top.toml").name == "top"


def test_extends_cycle_and_missing_file(tmp_path):
    """The loader names the cycle as the reason, with the chain of files; the assertions
    are on the reason (after ``key 'extends': ``), never on a bare word, which pytest's
    temporary folder (named after this test) would contain."""
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(ScenarioError) as ei:
        load_scenario(tmp_path / "a.toml")
    fa, fb = (str((tmp_path / n).resolve()) for n in ("a.toml", "b.toml"))
    assert str(ei.value) == f"{fb}: key 'extends': cycle ({fa} -> {fb} -> {fa})"
    (tmp_path / "self.toml").write_text('extends = "self.toml"\n')
    fs = str((tmp_path / "self.toml").resolve())
    line = _refused(["run", tmp_path / "self.toml"], tmp_path, "self.toml")
    assert line.endswith(f"key 'extends': cycle ({fs} -> {fs})"), line
    (tmp_path / "m.toml").write_text('extends = "gone.toml"\n')
    _refused(["run", tmp_path / "m.toml"], tmp_path, "m.toml", "'extends'", "gone.toml")
    (tmp_path / "p.toml").write_text('extends = "nope"\n')
    _refused(["run", tmp_path / "p.toml"], tmp_path, "p.toml", "'extends'", "unknown preset 'nope'")


# ----------------------------------------------------------------------------- processing configs
PROC_BASE = '[imu]\nformat = "psins_mat"\npath = "imu.mat"\n'
PROC_CASES = [
    ("gnss", "pr_sigma", "-3"), ("gnss", "pr_sigma", "0"), ("gnss", "pr_sigma", "1e-9"),
    ("gnss", "pr_sigma", "1e300"), ("gnss", "prr_sigma", "nan"), ("gnss", "pr_sigma_el", "-1"),
    ("gnss", "el_mask", "95"), ("gnss", "reduce_to", "-1"), ("gnss", "q_scale", "[1, 0, 10]"),
    ("gnss", "pos_sigma_min", "0"), ("gnss", "max_pos_sigma", "-1"),
    ("imu", "arw", "-0.3"), ("imu", "vrw", "inf"), ("imu", "gyro_bias", '"-6e-4 rad/s"'),
    ("imu", "accel_bi", "-1"), ("imu", "bi_tau", "0"), ("imu", "week", "-1"),
    ("init", "pos_sigma", "0"), ("init", "vel_sigma", "-0.2"), ("init", "att_sigma", "[1, 0, 5]"),
    ("init", "clk_sigma", "[10, -1]"), ("init", "n_course", "0"), ("init", "static_speed", "0"),
    ("init", "min_static", "-10"),
    ("filter", "gate", "-25"), ("filter", "clk_h0", "-2e-19"), ("filter", "clk_h0", "0"),
    ("filter", "instrument_rw", "-1"), ("filter", "nhc_sigma", "0"), ("filter", "nhc_rate", "0"),
    ("filter", "cov_rate", "nan"),
    ("outage", "length", "-60"), ("outage", "count", "-2\nlength = 60\nperiod = 100"),
]


@pytest.mark.parametrize("sec, key, value", PROC_CASES,
                         ids=[f"{s}.{k}={v.splitlines()[0]}" for s, k, v in PROC_CASES])
def test_process_value_out_of_range(sec, key, value, tmp_path):
    p = tmp_path / "proc.toml"
    text = PROC_BASE + f"{key} = {value}\n" if sec == "imu" else PROC_BASE + f"[{sec}]\n{key} = {value}\n"
    p.write_text(text)
    _refused(["process", p], tmp_path, "proc.toml", f"{sec}.{key}")


def test_extends_paths_stay_relative_to_their_file(tmp_path):
    """[gnss] source inherited from a file in another directory is resolved against
    that file's directory, not the extending file's."""
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "brdc.nav").write_text("not read at load time\n")
    (tmp_path / "lib" / "base.toml").write_text('extends = "paper"\n[gnss]\nsource = "brdc.nav"\n')
    (tmp_path / "top.toml").write_text('extends = "lib/base.toml"\n')
    s = load_scenario(tmp_path / "top.toml")
    assert s.gnss.source == str((tmp_path / "lib" / "brdc.nav").resolve())


@pytest.mark.parametrize("cmd", ["montecarlo", "paper"])
def test_parallel_runs_must_fit_memory(cmd, tmp_path):
    """One run fits (30 % of the memory available), four at once do not: refused before
    the campaign starts, naming --workers and the estimate."""
    import math

    from deepnav.scenarios import ranges as R
    avail = R.available_memory_bytes()
    if not math.isfinite(avail):
        pytest.skip("available memory unknown")
    per_s = 200 * R.BYTES_PER_IMU_SAMPLE + 100 * R.BYTES_PER_GNSS_EPOCH   # paper rates
    dur = 0.3 * avail / per_s
    p = tmp_path / "long.toml"
    p.write_text(f'extends = "paper"\n[scenario]\nduration = "{dur:.0f} s"\n')
    load_scenario(p)                                   # a single run is accepted
    argv = (["montecarlo", p, "--runs", "4", "--workers", "4"] if cmd == "montecarlo"
            else ["paper", "--scenario", p, "--runs", "4", "--workers", "4"])
    _refused(argv, tmp_path, "long.toml", "--workers 4", "memory")
