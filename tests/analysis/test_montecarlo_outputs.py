"""`deepnav montecarlo` outputs: statistics in the scenario's own windows (no paper
window for a short scenario), the paper's claims only for the paper's scenarios, each
run's seed, and the per-run error series, equal to `deepnav run --seed` of that seed."""
import json
import re
from types import SimpleNamespace

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from deepnav.analysis.claims import claims_apply, extends_chain
from deepnav.analysis.montecarlo import MonteCarloResult, Window, scenario_windows
from deepnav.cli.main import app
from deepnav.scenarios.config import load_scenario

runner = CliRunner()

SHORT60 = ('extends = "paper"\n[scenario]\nname = "short60"\nduration = "60 s"\n'
           '[trajectory.ballistic]\nduration = "60 s"\n[gnss]\nrate = "10 Hz"\n'
           '[[events.outage]]\nstart = "20 s"\nduration = "10 s"\n')


@pytest.fixture(scope="module")
def mc60(tmp_path_factory):
    d = tmp_path_factory.mktemp("mc60")
    sc = d / "short60.toml"
    sc.write_text(SHORT60)
    r = runner.invoke(app, ["montecarlo", str(sc), "--runs", "2", "--workers", "1", "--seed", "7",
                            "--no-figures", "-o", str(d / "mc")])
    assert r.exit_code == 0, (r.stdout, r.stderr)
    return SimpleNamespace(dir=d, sc=sc, out=d / "mc", stdout=r.stdout)


def test_60s_scenario_reports_only_its_own_windows(mc60):
    s = json.loads((mc60.out / "summary.json").read_text())
    assert "claims" not in s and "600 s" in s["claims_note"]
    w = {x["kind"]: (x["start_s"], x["end_s"]) for x in s["windows"]}
    assert w == {"run": (0.0, 60.0), "steady": (30.0, 60.0), "outage": (20.0, 30.0)}
    assert all(x["end_s"] <= 60.0 for x in s["windows"])             # no t >= 100 s window
    assert not re.search(r"t ?>= ?100|100 s|\b100-", mc60.stdout) and "claims" not in mc60.stdout
    assert "whole run 0-60" in mc60.stdout and "outage 1 20-30" in mc60.stdout
    assert s["base_seed"] == 7 and s["seeds"] == [7, 8]
    # the statistics: the outage window's position error exceeds the steady state's
    row = {x["kind"]: x for x in s["windows"]}
    assert row["outage"]["pos_rms"] > row["steady"]["pos_rms"] > 0
    assert (mc60.out / "windows.csv").read_text().count("\n") == 4


def test_runs_parquet_has_each_seed_and_error_series(mc60):
    runs = pq.read_table(mc60.out / "runs.parquet").to_pydict()
    assert runs["run"] == [0, 1] and runs["seed"] == [7, 8]
    assert not any(k.startswith("pos") or k.startswith("accel") for k in runs)   # no claim columns
    e = {k: np.asarray(v) for k, v in pq.read_table(mc60.out / "errors_runs.parquet").to_pydict().items()}
    assert sorted(set(e["run"].tolist())) == [0, 1]
    assert np.all(e["seed"] == 7 + e["run"])
    n0, n1 = (e["run"] == 0).sum(), (e["run"] == 1).sum()
    assert n0 == n1 > 50
    for lab in ("dr_x", "dv_z", "phi_y", "b_x", "s_x", "k2_x", "cdt"):
        assert f"err_{lab}" in e and np.all(e[f"sigma_{lab}"] > 0)
    assert all(np.isfinite(v).all() for k, v in e.items() if k.startswith("err_"))


def test_nees_per_block_in_the_summary(mc60):
    """summary.json and nees_blocks.csv: navigation 9, accelerometer 15, gyro 12 and the 27
    instrument states; the instrument block's t = 0 value is the truth's draw, i.e. the sum
    of the accelerometer and gyro draws, and the per-block time-means add up the same way."""
    s = json.loads((mc60.out / "summary.json").read_text())
    b = {r["block"]: r for r in s["nees_blocks"]}
    assert [b[k]["dof"] for k in ("navigation", "accelerometer", "gyro", "instruments")] == [9, 15, 12, 27]
    assert b["instruments"]["t0"] == pytest.approx(b["accelerometer"]["t0"] + b["gyro"]["t0"], rel=1e-9)
    assert b["instruments"]["mean"] == pytest.approx(s["nees_instr_mean"])
    assert b["navigation"]["mean"] == pytest.approx(s["nees_nav_mean"])
    assert b["gyro"]["adjusted_applies"] and (mc60.out / "nees_blocks.csv").exists()
    assert "NEES per block" in mc60.stdout
    runs = pq.read_table(mc60.out / "runs.parquet").to_pydict()
    assert len(runs["mean_nees_accel"]) == 2 and len(runs["nees_instr_t0"]) == 2


def test_mc_run_equals_deepnav_run_of_its_seed_bit_for_bit(mc60):
    """Run 1 of `montecarlo --seed 7` is `deepnav run --seed 8`: the error series written by
    both commands agree exactly at the Monte Carlo's epochs."""
    r = runner.invoke(app, ["run", str(mc60.sc), "--seed", "8", "--no-figures", "-o", str(mc60.dir / "run8")])
    assert r.exit_code == 0, r.stderr
    ref = {k: np.asarray(v) for k, v in pq.read_table(mc60.dir / "run8" / "errors.parquet").to_pydict().items()}
    allmc = {k: np.asarray(v) for k, v in pq.read_table(mc60.out / "errors_runs.parquet").to_pydict().items()}
    mc = {k: v[allmc["run"] == 1] for k, v in allmc.items()}
    t_ref, t_mc = ref["t_s"], mc["t_s"]
    j = np.searchsorted(t_ref, t_mc - 1e-9)
    assert np.all(np.abs(t_ref[j] - t_mc) < 1e-9)
    pairs = [("err_r_x_m", "err_dr_x"), ("err_r_z_m", "err_dr_z"), ("err_v_y_m_s", "err_dv_y"),
             ("err_phi_y_rad", "err_phi_y"), ("err_b_x", "err_b_x"), ("err_s_x", "err_s_x"),
             ("err_k2_x", "err_k2_x"), ("err_cdt_m", "err_cdt")]
    for a, b in pairs:
        assert np.array_equal(ref[a][j], mc[b]), (a, b)
    # and a different seed is a different run
    assert not np.array_equal(ref["err_r_x_m"][j], allmc["err_dr_x"][allmc["run"] == 0])


def test_claims_only_for_the_paper_and_its_extensions(tmp_path):
    assert claims_apply(load_scenario("paper"))[0]
    assert claims_apply(load_scenario("paper-excited"))[0]
    assert claims_apply(load_scenario("paper-outage"))[0]
    ok, why = claims_apply(load_scenario("walk"))
    assert not ok and "not the paper" in why
    # a chain of user files ending in the paper preset
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "base.toml").write_text('extends = "paper"\n[scenario]\nname = "base"\n')
    (tmp_path / "top.toml").write_text('extends = "lib/base.toml"\n[scenario]\nname = "top"\n')
    top = load_scenario(tmp_path / "top.toml")
    assert extends_chain(top)[-1] == "preset:paper" and len(extends_chain(top)) == 3
    assert claims_apply(top)[0]
    # a file that does not extend the paper, and a paper extension too short for its windows
    (tmp_path / "own.toml").write_text('extends = "aircraft"\n[scenario]\nname = "own"\n')
    assert not claims_apply(load_scenario(tmp_path / "own.toml"))[0]
    (tmp_path / "s.toml").write_text(SHORT60)
    ok, why = claims_apply(load_scenario(tmp_path / "s.toml"))
    assert not ok and "60 s" in why


def test_paper_command_refuses_a_scenario_that_is_not_the_papers(tmp_path):
    r = runner.invoke(app, ["paper", "--scenario", "walk", "--runs", "1", "-o", str(tmp_path / "p")])
    assert r.exit_code == 2 and "not the paper preset" in r.stderr
    assert not (tmp_path / "p").exists()


def test_window_stats_closed_form():
    """Two runs, constant errors: run 0 position error (3, 4, 0) m, run 1 (6, 8, 0) m;
    rms over runs = sqrt((25 + 100) / 2), p95 of the per-run maxima (5, 10) = 9.75."""
    labels = ("dr_x", "dr_y", "dr_z", "dv_x", "dv_y", "dv_z", "phi_x", "phi_y", "phi_z", "b_x")
    t = np.arange(11.0)
    runs = []
    for k, f in enumerate((1.0, 2.0)):
        e = np.zeros((11, 10))
        e[:, 0], e[:, 1] = 3 * f, 4 * f
        runs.append(SimpleNamespace(index=k, seed=k, t=t, err=e, sig=np.full((11, 10), 1.0),
                                    nees_nav=np.full(11, 9.0), nees_instr=np.full(11, 1.0), labels=labels,
                                    filled=(True,) * 10))
    sc = SimpleNamespace(duration=10.0, outages=(), few_satellites=())
    mc = MonteCarloResult(runs, "syn", 0, tuple(scenario_windows(sc)))
    w = {x["kind"]: x for x in mc.window_stats()}
    assert w["steady"]["start_s"] == 5.0 and w["steady"]["epochs"] == 6
    assert w["run"]["pos_rms"] == pytest.approx(np.sqrt(62.5))
    assert w["run"]["pos_p95_max"] == pytest.approx(9.75)
    assert w["run"]["pos_sigma3"] == pytest.approx(3 * np.sqrt(3))
    assert w["run"]["vel_rms"] == 0 and w["run"]["nees_nav_mean"] == 9.0
    assert mc.window_stats() == mc.window_stats()
    # instrument errors are written estimate minus truth (error_state holds truth - estimate)
    runs[0].err[:, 9] = 2e-5
    cols = mc.error_series()
    assert np.all(cols["err_b_x"][cols["run"] == 0] == -2e-5) and np.all(cols["err_dr_x"][:11] == 3.0)


def test_scenario_windows_from_events():
    from deepnav.scenarios.config import EventWindow
    sc = SimpleNamespace(duration=100.0, outages=(EventWindow(30.0, 20.0), EventWindow(120.0, 5.0)),
                         few_satellites=(EventWindow(90.0, 30.0, 3),))
    w = scenario_windows(sc)
    assert [(x.kind, x.start, x.end) for x in w] == [
        ("run", 0.0, 100.0), ("steady", 50.0, 100.0), ("outage", 30.0, 50.0), ("few_satellites", 90.0, 100.0)]
    assert isinstance(w[0], Window)
