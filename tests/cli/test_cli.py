"""The command line: outputs, summaries and the exit-2 contract for bad input."""
import json

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from deepnav.cli.main import app

runner = CliRunner()


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory):
    d = tmp_path_factory.mktemp("sc")
    p = d / "short.toml"
    p.write_text('extends = "paper"\n[scenario]\nname = "short"\nduration = "60 s"\n'
                 '[trajectory.ballistic]\nduration = "60 s"\n[gnss]\nrate = "10 Hz"\n')
    return p


def test_scenarios_lists_presets():
    r = runner.invoke(app, ["scenarios", "--keys"])
    assert r.exit_code == 0
    assert "paper" in r.stdout and "gyro_drift" in r.stdout


def test_simulate_writes_documented_tables(short_scenario, tmp_path):
    out = tmp_path / "sim"
    r = runner.invoke(app, ["simulate", str(short_scenario), "-o", str(out)])
    assert r.exit_code == 0, r.stdout
    truth = pq.read_table(out / "truth.parquet")
    imu = pq.read_table(out / "imu.parquet")
    gnss = pq.read_table(out / "gnss.parquet")
    assert truth.num_rows == 60 * 200 + 1 and imu.num_rows == 60 * 200
    assert {"r_x_l_m", "q_lb_0", "f_x_b_m_s2", "w_z_ib_b_rad_s"} <= set(truth.column_names)
    assert {"pr_m", "prr_m_s", "cn0_dbhz", "el_rad", "sat"} <= set(gnss.column_names)
    assert (out / "acceleration.png").exists() or any(out.glob("*.png"))
    s = json.loads((out / "summary.json").read_text())
    assert s["peak_g"] > 1.0 and "60" in r.stdout


def test_run_writes_solution_and_errors(short_scenario, tmp_path):
    out = tmp_path / "run"
    r = runner.invoke(app, ["run", str(short_scenario), "-o", str(out), "--no-figures"])
    assert r.exit_code == 0, r.stdout
    sol = pq.read_table(out / "solution.parquet")
    err = pq.read_table(out / "errors.parquet")
    inn = pq.read_table(out / "innovations.parquet")
    assert "sigma_k2_x" in sol.column_names and "k2_x" in sol.column_names
    assert "err_b_x" in err.column_names
    assert set(inn.column("kind").to_pylist()) == {"pr", "prr"}
    s = json.loads((out / "summary.json").read_text())
    assert s["final_pos_err_m"] < 5.0


def test_bad_scenario_exit_2_and_nothing_written(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "paper"\n[imu]\ngyro_drfit = "0.1 deg/h"\n')
    out = tmp_path / "never"
    r = runner.invoke(app, ["run", str(bad), "-o", str(out)])
    assert r.exit_code == 2
    assert "error:" in r.stderr and "gyro_drfit" in r.stderr and "bad.toml" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_missing_file_exit_2(tmp_path):
    r = runner.invoke(app, ["simulate", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and "nope.toml" in r.stderr


@pytest.mark.slow
def test_paper_command_end_to_end(tmp_path):
    """The main job: claims table on stdout, results.json with every figure, the figures."""
    out = tmp_path / "paper"
    r = runner.invoke(app, ["paper", "-o", str(out), "--runs", "2", "--workers", "1"])
    assert r.exit_code == 0, r.stdout
    assert "PASS" in r.stdout and "k2_x" in r.stdout and "runs above" in r.stdout
    res = json.loads((out / "results.json").read_text())
    keys = {c["claim"] for c in res["claims"]}
    assert keys == {"pos", "vel", "att_pitch_roll", "att_yaw", "accel_bias_x", "accel_sf_x", "accel_k2_x"}
    for c in res["claims"]:
        assert {"single_run", "mc_p95", "mc_mean_sigma3", "pass", "mc_runs_above_bound", "sigma3_below_bound"} <= set(c)
        assert c["pass"] == (c["mc_p95"] < c["bound"] / c["display_scale"])
        assert c["mc_runs_above_bound"] == round(c["mc_runs"] * (1 - c["mc_fraction_below_bound"]))
        assert c["sigma3_below_bound"] == (c["mc_mean_sigma3"] < c["bound"] / c["display_scale"])
    assert res["k2_unit"] == "1/(m/s^2)"
    for f in ("nav_errors.png", "attitude_errors.png", "params/b_x.png", "params/s_x.png", "params/k2_x.png",
              "fig2_acceleration.png", "fig3_jerk.png", "observability.png"):
        assert (out / "figures" / f).stat().st_size > 1000, f
    assert (out / "montecarlo" / "runs.parquet").exists()


@pytest.mark.parametrize("cmd", ["simulate", "run", "montecarlo", "paper", "observability", "compare", "deep",
                                 "spp", "process", "acquire", "design"])
def test_every_command_offers_force(cmd):
    """One output policy: every command that writes OUT has --force (tests/reliability
    checks what it does)."""
    r = runner.invoke(app, [cmd, "--help"])
    assert r.exit_code == 0 and "--force" in r.stdout, r.stdout


def test_second_run_replaces_own_output_but_not_user_files(short_scenario, tmp_path):
    out = tmp_path / "sim"
    assert runner.invoke(app, ["simulate", str(short_scenario), "-o", str(out)]).exit_code == 0
    assert (out / ".deepnav-output").is_file()
    assert runner.invoke(app, ["simulate", str(short_scenario), "-o", str(out)]).exit_code == 0
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    r = runner.invoke(app, ["simulate", str(short_scenario), "-o", str(mine)])
    assert r.exit_code == 2 and "not written by deepnav" in r.stderr
    assert (mine / "notes.txt").read_text() == "keep" and sorted(p.name for p in tmp_path.iterdir()) == ["mine", "sim"]
