"""Runs that complete but must not be taken at face value (issue 14: "a nav file that yields
no usable ephemeris, or a run that accepts no measurement, is an error (or an explicit,
loud warning with exit 3), never exit 0 with NaN").

The policy (docs/reliability.md, "Exit codes"):

* **exit 2, nothing written** when the input cannot give the asked-for result: a
  navigation file covering none of the observation epochs (``spp`` and now ``process``,
  the same line), SPP with no epoch solved, a coupled ``run`` whose receiver sees no
  satellite;
* **exit 3, outputs kept and marked** (one ``WARNING:`` line per problem on stderr, the
  same lines under ``warnings`` in ``summary.json``) when the run completed but the
  filter accepted no GNSS measurement (it ran as pure INS) or the solution holds NaN/inf;
* exit 0 otherwise (also a ``--mode none`` run: no measurement by request).

The NaN cases inject one non-finite value into the real result of a real run (the
plausibility checks upstream leave no natural way to produce one) and check that the CLI
detects it, names where, and keeps the outputs; the clean result of the same run is
checked to raise no warning."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from deepnav.cli.main import app

runner = CliRunner()
OBS, NAV = "07590920.05o", "07590920.05n"
R_HDR = np.array([-3976219.5082, 3382372.5671, 3652512.9849])   # 0759 header position (ECEF, m)
SOW0 = 6 * 86400.0                                                # 2005-04-02 00:00:00 GPST


def _process_case(tmp_path, rel, nav=None, filter_="", run=""):
    """Static 241-s 50-Hz ideal IMU at the 0759 header position (FRD = NED, heading north)
    + the station's real RINEX; returns the config path."""
    from deepnav.constants import OMEGA_E
    from deepnav.earth import ecef_to_geodetic, normal_gravity
    obs = rel.need(rel.STATION / OBS)
    nav = rel.need(nav if nav is not None else rel.STATION / NAV)
    lat, lon, h = ecef_to_geodetic(R_HDR)
    t = SOW0 - 1.0 + np.arange(1, int(241 * 50) + 1) / 50.0
    g = float(normal_gravity(lat, h))
    w = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    (tmp_path / "imu.csv").write_text("t,gx,gy,gz,ax,ay,az\n" + "".join(
        f"{ti:.3f},{w[0]:.9e},{w[1]:.9e},{w[2]:.9e},0,0,{-g:.6f}\n" for ti in t))
    cfg = tmp_path / "p.toml"
    cfg.write_text(rel.station_toml(obs, nav, filter_=filter_, run=run))
    return cfg


def _cli(args):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = runner.invoke(app, [str(a) for a in args], prog_name="deepnav")
    return r.exit_code, [ln for ln in r.stderr.splitlines() if ln.strip()], r.stdout


def _assert_loud(code, err, out: Path, *words):
    """Exit 3, WARNING lines containing ``words``, no error line, no traceback, OUT written."""
    assert code == 3, (code, err)
    warns = [ln for ln in err if ln.startswith("WARNING: ")]
    assert warns, err
    assert not any(ln.startswith("error:") or "Traceback" in ln for ln in err), err
    for wd in words:
        assert any(wd in ln for ln in warns), (wd, warns)
    assert out.is_dir() and (out / ".deepnav-output").exists()
    return [ln[len("WARNING: "):] for ln in warns]


# ----------------------------------------------------------------------------- process
def test_process_wrong_day_nav_same_line_as_spp(tmp_path, rel):
    """The 2010 broadcast file with the 2005 observations through a process config: was
    unchecked (the run went on with no usable ephemeris); now refused with spp's line."""
    brdc = rel.ORBITS / "brdc1820.10n"
    cfg = _process_case(tmp_path, rel, nav=brdc)
    code, err, _ = _cli(["process", cfg, "-o", tmp_path / "out"])
    rel.assert_refused(code, err, tmp_path / "out", "brdc1820.10n", "no ephemeris covers", OBS,
                       "nav span 2010-06-30", "obs span 2005-04-02 00:00:00 - 2005-04-02 00:59:30")
    code_s, err_s, _ = rel.spp_cli(rel.STATION / OBS, brdc, tmp_path / "spp")
    assert code_s == 2
    assert [ln for ln in err if ln.startswith("error:")] == [ln for ln in err_s if ln.startswith("error:")]


def test_process_no_measurement_accepted_exit3(tmp_path, rel):
    """``gate = 1e-30`` (inside the schema's range [0, 1e12]) with ``recover = false``:
    every pseudorange fails the gate; the run used to exit 0 with an INS-only solution."""
    cfg = _process_case(tmp_path, rel, filter_="gate = 1e-30\nrecover = false")
    out = tmp_path / "out"
    code, err, stdout = _cli(["process", cfg, "-o", out])
    warns = _assert_loud(code, err, out, "p.toml: the filter accepted no GNSS measurement",
                         "rejected by the innovation gate ([filter] gate = 1e-30)", "inertial only")
    s = json.loads((out / "summary.json").read_text())
    assert s["warnings"] == warns
    assert s["innov_pr"]["n"] == 0 and s["innov_pr"]["rejected"] > 0
    assert "deepnav process 'p'" in stdout and f"wrote {out}" in stdout   # the summary is still printed
    assert (out / "solution.parquet").is_file()


def test_process_nan_solution_exit3_and_clean_run_silent(tmp_path, rel, monkeypatch):
    """A NaN in the forward position (injected into a real run's result) -> exit 3 naming
    the time; the same run's clean result raises no warning."""
    import deepnav.process as dp
    from deepnav.cli.process import process_warnings
    real = dp.process
    seen = {}

    def poisoned(cfg):
        res = real(cfg)
        seen["clean"] = process_warnings(res)
        res.forward.r[7, 1] = np.nan
        seen["t"] = float(res.forward.t[7])
        return res
    monkeypatch.setattr(dp, "process", poisoned)
    cfg = _process_case(tmp_path, rel)
    out = tmp_path / "out"
    code, err, _ = _cli(["process", cfg, "-o", out])
    assert seen["clean"] == []
    warns = _assert_loud(code, err, out, "p.toml: forward solution (solution.parquet): 1 of",
                         f"the first at t = {seen['t']:.3f} s")
    assert json.loads((out / "summary.json").read_text())["warnings"] == warns


def test_process_never_worse_violated_exit3(tmp_path, rel):
    """A real violation of the never-worse-than-SPP promise: a static IMU at the 0759
    header with an unmodelled vertical accelerometer doublet (+1.5 then -1.5 m/s^2, 30 s
    each, written while GNSS is withheld by an outage window; the case of
    tests/process/test_process_recovery.py) and ``recover = false``: the filter comes back
    kilometres off. Used to print a WARNING line on stdout and exit 0; now exit 3 with the
    line on stderr and in summary.json, outputs kept."""
    from deepnav.constants import OMEGA_E
    from deepnav.earth import ecef_to_geodetic, normal_gravity
    obs = rel.need(rel.STATION / OBS)
    nav = rel.need(rel.STATION / NAV)
    lat, lon, h = ecef_to_geodetic(R_HDR)
    t = SOW0 - 1.0 + np.arange(1, int(301 * 50) + 1) / 50.0
    g = float(normal_gravity(lat, h))
    w = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    tt = t - SOW0
    az = -g + np.where((tt > 100.0) & (tt <= 130.0), 1.5, 0.0) - np.where((tt > 130.0) & (tt <= 160.0), 1.5, 0.0)
    (tmp_path / "imu.csv").write_text("t,gx,gy,gz,ax,ay,az\n" + "".join(
        f"{ti:.3f},{w[0]:.9e},{w[1]:.9e},{w[2]:.9e},0,0,{a:.6f}\n" for ti, a in zip(t, az)))
    cfg = tmp_path / "p.toml"
    cfg.write_text(rel.station_toml(obs, nav, filter_="recover = false\nadapt_noise = false",
                                   extra=f"[outage]\nwindows = [[{SOW0 + 85.0}, {SOW0 + 175.0}]]\n"))
    out = tmp_path / "out"
    code, err, stdout = _cli(["process", cfg, "-o", out])
    warns = _assert_loud(code, err, out, "p.toml: never-worse-than-SPP VIOLATED",
                         "worse than GNSS alone")
    s = json.loads((out / "summary.json").read_text())
    assert s["warnings"] == warns and s["spp_invariant"]["ok"] is False
    assert (out / "solution.parquet").is_file()


def test_process_still_inconsistent_exit3(tmp_path, rel, monkeypatch):
    """A filter still inconsistent after the noise adaptation (flag set on a real run's
    result: the wiring from ``noise_adaptation.consistent`` to the exit code) -> exit 3."""
    import deepnav.process as dp
    real = dp.process

    def inconsistent(cfg):
        res = real(cfg)
        na = dict(res.stats["init"].get("noise_adaptation") or {"factor": 1.0})
        res.stats["init"]["noise_adaptation"] = dict(na, consistent=False)
        return res
    monkeypatch.setattr(dp, "process", inconsistent)
    cfg = _process_case(tmp_path, rel)
    out = tmp_path / "out"
    code, err, _ = _cli(["process", cfg, "-o", out])
    warns = _assert_loud(code, err, out, "p.toml: the filter is still inconsistent with the noise at its "
                         "bounds", "not trustworthy")
    assert json.loads((out / "summary.json").read_text())["warnings"] == warns


# ----------------------------------------------------------------------------- run
SHORT = ('extends = "paper"\n[scenario]\nname = "short [gnss]"\nduration = "20 s"\n'
         '[trajectory.ballistic]\nduration = "20 s"\n[gnss]\nrate = "5 Hz"\n')


def test_run_no_measurement_accepted_exit3(tmp_path):
    """``[filter] gate = 1e-30``: the tight filter rejects every measurement; used to print
    "NIS/dof nan, 0.0 % of measurements accepted" with exit 0."""
    sc = tmp_path / "g[1].toml"
    sc.write_text(SHORT + "[filter]\ngate = 1e-30\n")
    out = tmp_path / "out"
    code, err, stdout = _cli(["run", sc, "-o", out, "--no-figures"])
    warns = _assert_loud(code, err, out, "g[1].toml: the tight filter accepted none of its",
                         "the solution is pure INS")
    s = json.loads((out / "summary.json").read_text())
    assert s["warnings"] == warns and s["accepted_fraction"] == 0.0
    assert "short [gnss] (tight" in stdout.replace("\n", "")


def test_run_mode_none_is_not_a_warning(tmp_path):
    """The same scenario as pure INS by request (``--mode none``): exit 0, no warning."""
    sc = tmp_path / "g.toml"
    sc.write_text(SHORT + "[filter]\ngate = 1e-30\n")
    out = tmp_path / "out"
    code, err, _ = _cli(["run", sc, "-o", out, "--no-figures", "--mode", "none"])
    assert code == 0, err
    assert not any("WARNING" in ln or ln.startswith("error:") for ln in err), err
    assert "warnings" not in json.loads((out / "summary.json").read_text())


def test_run_no_satellite_refused(tmp_path):
    """``el_mask = 90 deg``: no measurement is simulated; a tight run used to fail with
    numpy's 'array of sample points is empty'. Exit 2, the file named, nothing written."""
    sc = tmp_path / "mask.toml"
    sc.write_text(SHORT + 'el_mask = "90 deg"\n')
    out = tmp_path / "out"
    code, err, _ = _cli(["run", sc, "-o", out, "--no-figures"])
    assert code == 2, err
    errs = [ln for ln in err if ln.startswith("error:")]
    assert errs == [ln for ln in err if "error" in ln.lower()] and len(errs) == 1, err
    assert "mask.toml: no GNSS measurement was simulated" in errs[0] and "el_mask" in errs[0]
    assert not out.exists() and not any(p.name.startswith(".out") for p in tmp_path.iterdir())


@pytest.mark.parametrize("cmd", [["montecarlo", "--runs", "1", "--no-figures"], ["observability"]])
def test_filter_commands_no_satellite_refused(tmp_path, cmd):
    """The same no-satellite scenario through the other commands that run the filter:
    they too used to stop on numpy's 'array of sample points is empty' (exit 2 without
    the file or the cause); now the check sits in ``pipeline.estimate``, the one place
    every command's filter run passes."""
    sc = tmp_path / "mask.toml"
    sc.write_text(SHORT + 'el_mask = "90 deg"\n')
    out = tmp_path / "out"
    code, err, _ = _cli([cmd[0], sc, "-o", out] + cmd[1:])
    assert code == 2, err
    errs = [ln for ln in err if ln.startswith("error:")]
    assert len(errs) == 1 and "mask.toml: no GNSS measurement was simulated" in errs[0], err
    assert not out.exists() and not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_run_nan_errors_exit3(tmp_path, monkeypatch):
    """A NaN in the position error series (injected after the real computation): exit 3."""
    import deepnav.pipeline as P
    real = P.compute_errors

    def poisoned(sim, res):
        e = real(sim, res)
        e["pos"][-3:, 0] = np.nan
        return e
    monkeypatch.setattr(P, "compute_errors", poisoned)
    sc = tmp_path / "s.toml"
    sc.write_text(SHORT)
    out = tmp_path / "out"
    code, err, _ = _cli(["run", sc, "-o", out, "--no-figures"])
    warns = _assert_loud(code, err, out, "s.toml: solution and errors", "3 of", "NaN/inf")
    assert len(warns) == 1                          # the measurements were accepted: one warning
    assert json.loads((out / "summary.json").read_text())["warnings"] == warns


# ----------------------------------------------------------------------------- spp
def test_spp_no_epoch_solved_refused(tmp_path, rel):
    """``--el-mask 89.9``: no satellite above the mask, 0 of 120 epochs: exit 2."""
    from typer.testing import CliRunner as _R

    from deepnav.cli.spp import app as spp_app
    out = tmp_path / "out"
    r = _R().invoke(spp_app, [str(rel.need(rel.STATION / OBS)), str(rel.STATION / NAV), "-o", str(out),
                              "--no-plots", "--el-mask", "89.9"])
    rel.assert_refused(r.exit_code, [ln for ln in r.stderr.splitlines() if ln.strip()], out,
                       OBS, "no epoch solved (0 of 120")


def test_spp_nan_solution_exit3(tmp_path, rel, monkeypatch):
    """A solved epoch with a NaN coordinate (injected into the real solution): written,
    WARNING naming the epoch (GPS seconds of week), exit 3."""
    import deepnav.gnss.spp as S
    real = S.solve_spp_obs
    seen = {}

    def poisoned(*a, **k):
        sol = real(*a, **k)
        j = int(np.flatnonzero(sol.valid)[4])
        sol.r_e[j, 2] = np.inf
        seen["sow"] = float(sol.sow[j])
        return sol
    monkeypatch.setattr(S, "solve_spp_obs", poisoned)
    out = tmp_path / "out"
    code, err, stdout = rel.spp_cli(rel.need(rel.STATION / OBS), rel.STATION / NAV, out)
    _assert_loud(code, err, out, f"{OBS}: solved epochs (spp.parquet): 1 of 120",
                 f"t = {seen['sow']:.3f} s")
    assert "120/120 epochs solved" in stdout and (out / "spp.parquet").is_file()
