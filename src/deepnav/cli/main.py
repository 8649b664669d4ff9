"""The ``deepnav`` command line. Every command writes into an output directory that is
assembled in a temporary sibling and moved into place only on success; bad input gives
one ``error:`` line naming the file/line/key and exit code 2."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Optional

import typer

from .common import (  # exit 2 / exit 3 of `run`  # noqa: F401  (literal consoles; tests read them here)
    OneLineErrors,  # usage errors: one line
    check_gnss_present,
    err_console,
    out_console,
    print_warnings,
    run_warnings,
)
from .errors import _check_scheduler, _out_ok, cli_errors, print_error  # noqa: F401

# numpy, rich and every computing module are imported inside the commands: `deepnav --help` and
# usage errors load typer/click only (tests/cli/test_startup.py)
_APP_SETTINGS = dict(cls=OneLineErrors, add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                     pretty_exceptions_enable=False,
                     help="deepnav: INS/GNSS tight and deep coupling with online instrument-error "
                          "estimation.")


class _Deepnav(typer.Typer):
    """The ``deepnav`` app. A call whose first argument is ``spp`` runs through a group of
    the same settings holding the spp sub-app alone: typer builds the click command of
    every registered command at each call (~10-20 ms, as much as a quarter of a short
    SPP run's start, issue 22), and ``deepnav spp`` needs one. Its help, usage errors,
    output and exit codes are those of the whole group (tests/cli/test_startup.py runs
    both); ``typer.testing.CliRunner`` and every other command use the whole group."""

    def __call__(self, *args, **kwargs):
        argv = kwargs["args"] if "args" in kwargs else (args[0] if args else sys.argv[1:])
        if argv is not None and list(argv[:1]) == ["spp"]:
            # SPP's linear algebra is batches of 4x4 to 7x7 systems: OpenBLAS's thread pool
            # (started at numpy's import, one spinning thread per core) only costs CPU on
            # a shared machine (~40 ms of a station day). A user's setting is kept; the
            # results do not depend on it.
            import os
            os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
            from . import spp as spp_cli
            mini = typer.Typer(**_APP_SETTINGS)
            mini.add_typer(spp_cli.app, name="spp")
            return typer.Typer.__call__(mini, *args, **kwargs)
        return super().__call__(*args, **kwargs)


app = _Deepnav(**_APP_SETTINGS)

OutOpt = typer.Option(..., "-o", "--out", help="Output directory (created, or replaced if empty or written by "
                      "deepnav; assembled in a temporary sibling and moved into place at the end).")
ForceOpt = typer.Option(False, "--force", help="Replace OUT even if it holds files not written by deepnav.")
ScenarioArg = typer.Argument(None, help="Scenario TOML file or preset name (default: the paper preset).")


from .common import progress as _progress  # noqa: E402  (shared with the sub-apps)
from .common import write_json as _write_json  # noqa: E402


# ----------------------------------------------------------------------------- scenarios
@app.command()
@cli_errors
def scenarios(keys: bool = typer.Option(False, "--keys", help="List every key of scenario files and process "
                                                                 "configs (docs/config.md).")):
    """List the built-in scenario presets (and, with --keys, every configuration key:
    section, key, type, unit, default, range, meaning; one line each)."""
    from rich.table import Table

    from ..scenarios.config import load_scenario, preset_names
    t = Table(title="scenario presets")
    t.add_column("preset")
    t.add_column("description")
    for p in preset_names():
        t.add_row(p, load_scenario(p).description)
    out_console.print(t)
    if keys:
        from ..scenarios.schema import key_lines
        for line in key_lines():
            out_console.print(line, markup=False, highlight=False, soft_wrap=True)


# ----------------------------------------------------------------------------- simulate
@app.command()
@cli_errors
def simulate(scenario: Optional[str] = ScenarioArg, out: Path = OutOpt,
             seed: Optional[int] = typer.Option(None, help="Override the scenario seed."),
             force: bool = ForceOpt):
    """Simulate truth, IMU and GNSS measurements; write truth.parquet, imu.parquet,
    gnss.parquet and plots (acceleration, jerk, altitude, ground track, sky plot). With
    [gnss] carrier_phase = true also gnss.rnx: the measurements as a RINEX 3.05
    observation file (C1C L1C D1C S1C; BeiDou C2I L2I D2I S2I; epochs = the receiver's
    time tags) for deepnav spp / deepnav process."""
    from .. import pipeline as P
    from ..gnss.observables import write_observations_parquet
    from ..io.atomic import atomic_output_dir
    from ..io.results import write_parquet
    from ..plots.trajectory import plot_trajectory_overview
    from ..scenarios.config import load_scenario
    from .tables import imu_table, truth_table
    sc = load_scenario(scenario)
    _out_ok(out, force, seed)
    t0 = time.perf_counter()
    with _progress() as prog:
        task = prog.add_task("simulate", total=3)
        sim = P.simulate(sc, seed)
        from .common import check_sim_gnss
        check_sim_gnss(sc, sim)                    # no GNSS measurement: exit 2, as `run`
        prog.advance(task)
        with atomic_output_dir(out, force=force) as d:
            write_parquet(truth_table(sim.truth), d / "truth.parquet")
            write_parquet(imu_table(sim.imu), d / "imu.parquet")
            write_observations_parquet(sim.obs, d / "gnss.parquet")
            if sc.gnss.errors.carrier_phase:
                from ..gnss.rinex_obs_writer import write_rinex_obs
                write_rinex_obs(sim.obs, d / "gnss.rnx", marker=sc.name)
            prog.advance(task)
            plot_trajectory_overview(sim.truth, d)
            _write_json(d / "summary.json", _sim_summary(sim))
            prog.advance(task)
    s = _sim_summary(sim)
    out_console.print(f"{sc.name}: {s['duration_s']:.0f} s at {s['imu_rate_hz']:g} Hz, "
                      f"peak {s['peak_g']:.2f} g, max height {s['max_height_km']:.1f} km; "
                      f"{s['gnss_rows']} GNSS measurements on {s['gnss_satellites']} satellites "
                      f"({s['mean_visible']:.1f} visible on average); written to {out} in "
                      f"{time.perf_counter() - t0:.1f} s")


def _sim_summary(sim):
    import numpy as np
    tr = sim.truth
    lat, lon, h = tr.geodetic()
    sats = np.asarray(sim.obs["sat"])
    k = np.asarray(sim.obs["k"])
    return {"scenario": sim.scenario.name, "duration_s": float(tr.t[-1]), "imu_rate_hz": 1 / tr.dt,
            "peak_g": float(np.linalg.norm(tr.f_b, axis=1).max() / 9.80665),
            "max_height_km": float(h.max() / 1e3), "gnss_rows": int(len(sats)),
            "gnss_satellites": int(len(set(sats.tolist()))),
            "mean_visible": float(len(sats) / max(len(np.unique(k)), 1)),
            "imu_errors": sim.imu.errors.as_dict()}


# ----------------------------------------------------------------------------- run
def _run_outputs(d: Path, rr, figures: bool = True):
    from ..io.results import errors_table, innovations_table, solution_table, write_parquet
    res = rr.result
    write_parquet(solution_table(res), d / "solution.parquet")
    write_parquet(errors_table(rr.errors, res.layout), d / "errors.parquet")
    sats = getattr(rr.epochs, "sats", ())
    write_parquet(innovations_table(res, rr.sim.truth.dt, sats), d / "innovations.parquet")
    if figures:
        from ..plots import filter as F
        f = d / "figures"
        f.mkdir(exist_ok=True)
        F.plot_nav_errors(f / "nav_errors.png", rr.errors, res)
        F.plot_attitude_errors(f / "attitude_errors.png", rr.errors, res)
        F.plot_all_params(f / "instrument_errors.png", rr.errors, res)
        pdir = f / "params"
        pdir.mkdir(exist_ok=True)
        truth = rr.sim.imu.errors.vector
        from ..imu.model import PARAM_NAMES
        for k, n in enumerate(PARAM_NAMES):
            if res.layout.param_index[k] >= 0:
                F.plot_param(pdir / f"{n}.png", n, rr.errors, res, truth[k])


def _run_summary(rr) -> dict:
    import numpy as np
    res, e = rr.result, rr.errors
    acc = res.accepted
    frac = float(acc.sum() / max(np.isfinite(res.innov).sum(), 1))
    nis = res.nis[res.nmeas > 0] / res.nmeas[res.nmeas > 0]
    return {"final_pos_err_m": float(np.linalg.norm(e["pos"][-1])),
            "final_vel_err_m_s": float(np.linalg.norm(e["vel"][-1])),
            "final_att_err_arcmin": (np.abs(e["att"][-1]) / (np.pi / 180 / 60)).tolist(),
            "max_pos_err_m": float(np.linalg.norm(e["pos"], axis=1).max()),
            "accepted_fraction": frac, "mean_nis_per_dof": float(nis.mean()) if nis.size else float("nan")}


@app.command()
@cli_errors
def run(scenario: Optional[str] = ScenarioArg, out: Path = OutOpt,
        seed: Optional[int] = typer.Option(None, help="Override the scenario seed."),
        mode: Optional[str] = typer.Option(None, help="tight, loose or none (default: the scenario's "
                                                      "[filter] coupling)."),
        filter_kind: str = typer.Option("ekf", "--filter", help="ekf, or ukf (the sigma-point variant, tight only)."),
        figures: bool = typer.Option(True, help="Write the figures."), force: bool = ForceOpt):
    """Simulate a scenario and run its filter; write solution.parquet, errors.parquet,
    innovations.parquet, figures and summary.json."""
    from .. import pipeline as P
    from ..io.atomic import atomic_output_dir
    from ..scenarios.config import load_scenario
    sc = load_scenario(scenario)
    if mode not in (None, "tight", "loose", "none"):
        raise ValueError(f"--mode: expected tight, loose or none, got {mode!r}")
    _out_ok(out, force, seed)
    t0 = time.perf_counter()
    with _progress() as prog:
        task = prog.add_task(f"run {sc.name}", total=3)
        sim = P.simulate(sc, seed)
        check_gnss_present(sc, sim, mode)          # a coupled run with no measurement: exit 2
        prog.advance(task)
        res, meas = P.estimate(sim, seed, mode, kind=filter_kind)
        rr = P.RunResult(sim, res, P.compute_errors(sim, res), meas)
        prog.advance(task)
        with atomic_output_dir(out, force=force) as d:
            _run_outputs(d, rr, figures)
            s = _run_summary(rr)
            warns = run_warnings(sc, rr, mode)     # nothing accepted, NaN: exit 3, outputs marked
            if warns:
                s["warnings"] = warns
            _write_json(d / "summary.json", s)
        prog.advance(task)
    out_console.print(f"{sc.name} ({mode or sc.filter_mode}, {res.layout.n} states): final position "
                      f"error {s['final_pos_err_m']:.3f} m, velocity {s['final_vel_err_m_s']:.4f} m/s, "
                      f"NIS/dof {s['mean_nis_per_dof']:.3f}, {100 * s['accepted_fraction']:.1f} % of "
                      f"measurements accepted ({time.perf_counter() - t0:.1f} s) -> {out}")
    if print_warnings(warns):
        raise typer.Exit(3)


# ----------------------------------------------------------------------------- Monte Carlo
def _mc(sc, runs, workers, scheduler, mode=None, label="Monte Carlo"):
    from ..analysis.montecarlo import run_montecarlo
    with _progress() as prog:
        task = prog.add_task(f"{label} ({runs} runs)", total=runs)
        return run_montecarlo(sc, runs, workers, scheduler, lambda i, n: prog.update(task, completed=i), mode)


def _mc_outputs(d: Path, mc, figures=True):
    import numpy as np
    import pyarrow as pa

    from ..io.results import write_parquet
    rows = {"run": [], "seed": [], "wall_s": [], "mean_nees_nav": [], "mean_nees_instr": [], "mean_nees_accel": [],
            "mean_nees_gyro": [], "nees_instr_t0": [], "nis_per_dof": []}
    keys = sorted({k for r in mc.runs for k in r.claims})
    for k in keys:
        rows[f"{k}"] = []
        rows[f"{k}_sigma3"] = []
    for r in mc.runs:
        rows["run"].append(r.index)
        rows["seed"].append(r.seed)
        rows["wall_s"].append(r.wall_s)
        rows["mean_nees_nav"].append(float(np.mean(r.nees_nav)))
        rows["mean_nees_instr"].append(float(np.mean(r.nees_instr)))
        rows["mean_nees_accel"].append(float(np.mean(r.nees_accel)) if r.nees_accel is not None else np.nan)
        rows["mean_nees_gyro"].append(float(np.mean(r.nees_gyro)) if r.nees_gyro is not None else np.nan)
        rows["nees_instr_t0"].append(float(r.nees_instr[0]) if len(r.nees_instr) else np.nan)
        rows["nis_per_dof"].append(float(r.nis_sum.sum() / max(r.nis_dof.sum(), 1)))
        for k in keys:
            rows[k].append(r.claims.get(k, (np.nan, np.nan))[0])
            rows[f"{k}_sigma3"].append(r.claims.get(k, (np.nan, np.nan))[1])
    write_parquet(pa.table(rows), d / "runs.parquet")
    write_parquet(pa.table(mc.error_series()), d / "errors_runs.parquet")
    t, rms, sig = mc.rms_vs_sigma()
    labels = mc.runs[0].labels
    tab = {"t_s": np.repeat(t, len(labels)), "state": np.tile(np.array(labels), len(t)),
           "rms_error": rms.ravel(), "mean_sigma": sig.ravel()}
    write_parquet(pa.table(tab), d / "rms_vs_sigma.parquet")
    tn, nav, ins, bn, bi, ni = mc.nees_stats()
    write_parquet(pa.table({"t_s": tn, "nees_nav": nav, "nees_instr": ins,
                            "nav_lo": np.full_like(tn, bn[0]), "nav_hi": np.full_like(tn, bn[1]),
                            "instr_lo": np.full_like(tn, bi[0]), "instr_hi": np.full_like(tn, bi[1])}),
                  d / "nees.parquet")
    ts, nr, lo, hi = mc.nis_stats()
    write_parquet(pa.table({"t_s": ts, "nis_per_dof": nr, "lo": lo, "hi": hi}), d / "nis.parquet")
    if figures:
        from ..plots import filter as F
        f = d / "figures"
        f.mkdir(exist_ok=True)
        F.plot_mc_rms(f / "mc_rms_nav.png", t, rms, sig, labels, list(range(9)),
                      f"RMS error vs mean filter sigma over {mc.n} runs: navigation")
        instr = [i for i, lab in enumerate(labels) if i >= 9 and lab not in ("cdt", "cddt")]
        if instr:
            F.plot_mc_rms(f / "mc_rms_instruments.png", t, rms, sig, labels, instr,
                          f"RMS error vs mean filter sigma over {mc.n} runs: instruments")
        F.plot_mc_nees(f / "mc_nees.png", tn, nav, ins, bn, bi, ni, mc.n)
        F.plot_mc_nis(f / "mc_nis.png", ts, nr, lo, hi)
    windows = mc.window_stats()
    _write_csv(d / "windows.csv", windows)
    blocks = mc.block_nees()
    _write_csv(d / "nees_blocks.csv", blocks)
    inside_nav = float(np.mean((nav >= bn[0]) & (nav <= bn[1])))
    inside_ins = float(np.mean((ins >= bi[0]) & (ins <= bi[1])))
    nis_all = float(np.nansum([r.nis_sum.sum() for r in mc.runs]) / np.nansum([r.nis_dof.sum() for r in mc.runs]))
    return {"runs": mc.n, "nees_nav_mean": float(nav.mean()), "nees_nav_bounds": list(map(float, bn)),
            "nees_nav_fraction_inside": inside_nav, "nees_instr_mean": float(ins.mean()),
            "nees_instr_dof": ni, "nees_instr_bounds": list(map(float, bi)),
            "nees_instr_fraction_inside": inside_ins, "nis_per_dof": nis_all,
            "nees_blocks": blocks, "seeds": [r.seed for r in mc.runs], "windows": windows}


def _print_blocks(rows, title):
    from rich.table import Table
    t = Table(title=title)
    t.caption = ("t = 0: the truth's draw, before any filtering; change: time-mean - t = 0 (what the filter adds); "
                 "adjusted: mean NEES with the t = 0 NEES as control variate (dof for a consistent filter)")
    for c in ("block", "dof", "t = 0", "time-mean", "95 % band", "inside", "change", "adjusted"):
        t.add_column(c, justify="left" if c == "block" else "right")
    for r in rows:
        adj = f"{r['adjusted']:.2f} +- {r['adjusted_se']:.2f}" if r["adjusted_applies"] else "-"
        t.add_row(r["block"], str(r["dof"]), f"{r['t0']:.2f}", f"{r['mean']:.2f}", f"{r['lo']:.2f}-{r['hi']:.2f}",
                  "yes" if r["inside"] else "no", f"{r['change']:+.2f} +- {r['change_se']:.2f}", adj)
    out_console.print(t)


def _print_windows(rows, title):
    from rich.table import Table

    from ..constants import ARCMIN
    t = Table(title=title)
    t.caption = ("each cell: rms over runs and epochs / 95th percentile over runs of the largest error / "
                 "mean of the filter's largest 3-sigma; NEES: mean (nav 9 dof)")
    for c in ("window (s)", "position (m)", "velocity (m/s)", "attitude (arcmin)", "NEES nav", "NEES instr"):
        t.add_column(c)
    for r in rows:
        t.add_row(f"{r['window']} {r['start_s']:.0f}-{r['end_s']:.0f}",
                  f"{r['pos_rms']:.3g} / {r['pos_p95_max']:.3g} / {r['pos_sigma3']:.3g}",
                  f"{r['vel_rms']:.3g} / {r['vel_p95_max']:.3g} / {r['vel_sigma3']:.3g}",
                  " / ".join(f"{r[k] / ARCMIN:.3g}" for k in ("att_rms", "att_p95_max", "att_sigma3")),
                  f"{r['nees_nav_mean']:.2f}", f"{r['nees_instr_mean']:.2f}")
    out_console.print(t)


@app.command()
@cli_errors
def montecarlo(scenario: Optional[str] = ScenarioArg, out: Path = OutOpt,
               runs: Optional[int] = typer.Option(None, help="Number of runs (default: the scenario's)."),
               workers: Optional[int] = typer.Option(None, help="Local worker processes."),
               scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address, e.g. tcp://host:8786."),
               replay: Optional[int] = typer.Option(None, help="Replay only run I of the campaign (full outputs)."),
               mode: Optional[str] = typer.Option(None, help="tight, loose or none (default: the scenario's "
                                                             "[filter] coupling)."),
               seed: Optional[int] = typer.Option(None, help="Base seed (default: the scenario's); run K uses "
                                                  "seed + K, the same as `deepnav run --seed <seed + K>`."),
               figures: bool = typer.Option(True, help="Write the figures."), force: bool = ForceOpt):
    """Seeded Monte Carlo: RMS error against mean filter sigma per state, NEES and NIS with
    their chi-square 95 % bounds, statistics in the scenario's own windows (whole run,
    second half, events; windows.csv), per-run summaries (runs.parquet, with each run's
    seed) and error/sigma series (errors_runs.parquet); the paper's claims only for the
    paper preset and scenarios extending it."""
    from ..analysis.montecarlo import replay_run
    from ..io.atomic import atomic_output_dir
    from ..scenarios.config import load_scenario
    sc = load_scenario(scenario)
    n = sc.mc_runs if runs is None else runs
    if n < 1:
        raise ValueError(f"--runs: must be at least 1, got {n}")
    if workers is not None and workers < 1:
        raise ValueError(f"--workers: must be at least 1, got {workers}")
    _out_ok(out, force, seed)
    if seed is not None:
        sc = sc.with_seed(seed)
    if replay is not None:
        if not 0 <= replay < n:
            raise ValueError(f"--replay must be in [0, {n - 1}]")
        rr = replay_run(sc, replay, mode)
        with atomic_output_dir(out, force=force) as d:
            _run_outputs(d, rr, figures)
            _write_json(d / "summary.json", {"replayed_run": replay, "seed": sc.seed + replay, **_run_summary(rr)})
        out_console.print(f"replayed run {replay} of {n} (seed {sc.seed + replay}) -> {out}")
        return
    _check_scheduler(scheduler)
    from ..scenarios.ranges import check_parallel_memory
    check_parallel_memory(sc, min(workers or sc.mc_workers, n))
    t0 = time.perf_counter()
    mc = _mc(sc, n, workers or sc.mc_workers, scheduler, mode)
    with atomic_output_dir(out, force=force) as d:
        s = _mc_outputs(d, mc, figures)
        s = {"scenario": sc.name, "base_seed": sc.seed, **s}
        if mc.claims_apply:
            s["claims"] = _claims_json(mc, None)
        else:
            s["claims_note"] = mc.claims_note
        _write_json(d / "summary.json", s)
    _print_windows(s["windows"], f"{sc.name}: errors over {mc.n} runs (seeds {sc.seed}-{sc.seed + mc.n - 1}) "
                                 f"in the scenario's windows")
    _print_blocks(s["nees_blocks"], f"{sc.name}: NEES per block over {mc.n} runs")
    if mc.claims_apply:
        _print_claims(s["claims"], f"The paper's claims over {mc.n} runs")
    out_console.print(f"{mc.n} runs in {time.perf_counter() - t0:.0f} s: NEES nav {s['nees_nav_mean']:.2f} "
                      f"(95 % bounds {s['nees_nav_bounds'][0]:.2f}-{s['nees_nav_bounds'][1]:.2f}), instruments "
                      f"{s['nees_instr_mean']:.2f} ({s['nees_instr_dof']} dof, bounds {s['nees_instr_bounds'][0]:.2f}-"
                      f"{s['nees_instr_bounds'][1]:.2f}), NIS/dof {s['nis_per_dof']:.3f} -> {out}")


# ----------------------------------------------------------------------------- paper
def _claims_json(mc, single):
    import numpy as np

    from ..analysis.claims import CLAIMS
    rows = []
    table = {c.key: (p95, med, s3, vals) for c, p95, med, s3, vals in mc.claim_table()} if mc else {}
    for c in CLAIMS:
        row = {"claim": c.key, "text": c.text, "short": c.short, "bound": c.bound, "unit": c.unit, "display_scale": c.scale,
               "window_s": [c.t_start, c.t_end]}
        if single is not None and c.key in single:
            row["single_run"], row["single_run_sigma3"] = single[c.key]
        if c.key in table:
            p95, med, s3, vals = table[c.key]
            row.update(mc_p95=p95, mc_median=med, mc_mean_sigma3=s3, mc_runs=int(len(vals)),
                       mc_fraction_below_bound=float(np.mean(vals < c.bound_si)),
                       mc_runs_above_bound=int(np.sum(~(vals < c.bound_si))),
                       sigma3_below_bound=bool(s3 < c.bound_si))
            row["pass"] = bool(p95 < c.bound_si)
        rows.append(row)
    return rows


def _print_claims(rows, title):
    import numpy as np
    from rich.table import Table
    t = Table(title=title)
    for c in ("claim", "bound", "single run", "MC p95", "MC median", "runs above", "filter 3-sigma", "result"):
        t.add_column(c, justify="right" if c not in ("claim", "result") else "left")
    for r in rows:
        s = r["display_scale"]
        u = "" if r["unit"] == "-" else f" {r['unit']}"
        f = (lambda v: f"{v * s:.3g}") if r["unit"] not in ("m", "m/s", "arcmin") else (lambda v: f"{v * s:.3f}")
        from rich.text import Text
        res = Text("PASS", style="green") if r.get("pass") else Text("FAIL", style="red") if "pass" in r else "-"
        t.add_row(r["short"], f"< {r['bound']:g}{u}", f(r["single_run"]) if "single_run" in r else "-",
                  f(r.get("mc_p95", np.nan)), f(r.get("mc_median", np.nan)),
                  f"{r['mc_runs_above_bound']}/{r['mc_runs']}" if "mc_runs" in r else "-",
                  f(r.get("mc_mean_sigma3", np.nan)) + ("" if r.get("sigma3_below_bound", True) else " (> bound)"), res)
    out_console.print(t)


@app.command()
@cli_errors
def paper(out: Path = OutOpt, runs: int = typer.Option(20, help="Monte Carlo runs (>= 1)."),
          workers: int = typer.Option(2, help="Local worker processes."),
          scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address."),
          scenario: Optional[str] = typer.Option(None, help="Scenario instead of the paper preset."),
          force: bool = ForceOpt):
    """Reproduce the paper: one run with every figure, a Monte Carlo of RUNS runs, the claims
    table (bound, single run, MC 95th percentile, filter 3-sigma, PASS/FAIL), results.json."""
    from .. import pipeline as P
    from ..analysis.claims import claim_metrics
    from ..analysis.observability import claim_support, observability_table
    from ..io.atomic import atomic_output_dir
    from ..plots.trajectory import plot_acceleration, plot_jerk
    from ..scenarios.config import load_scenario
    if runs < 1:
        raise ValueError(f"--runs: must be at least 1, got {runs}")
    if workers < 1:
        raise ValueError(f"--workers: must be at least 1, got {workers}")
    sc = load_scenario(scenario or "paper")
    _out_ok(out, force)
    _check_scheduler(scheduler)
    from ..analysis.claims import claims_apply
    ok, why = claims_apply(sc)
    if not ok:
        raise ValueError(f"--scenario {scenario}: {why} (use `deepnav montecarlo` for its own windows)")
    from ..scenarios.ranges import check_parallel_memory
    check_parallel_memory(sc, min(workers, runs))
    t0 = time.perf_counter()
    with _progress() as prog:
        task = prog.add_task("single run", total=2)
        rr = P.run(sc)
        prog.advance(task)
    single = claim_metrics(rr.errors, rr.result)
    mc = _mc(sc, runs, workers, scheduler)
    rows = _claims_json(mc, single)
    with atomic_output_dir(out, force=force) as d:
        _run_outputs(d, rr)
        f = d / "figures"
        plot_acceleration(rr.sim.truth, f / "fig2_acceleration.png")
        plot_jerk(rr.sim.truth, f / "fig3_jerk.png")
        mcd = d / "montecarlo"
        mcd.mkdir()
        mcs = _mc_outputs(mcd, mc)
        obs = observability_table(rr.result)
        sup = claim_support(rr.result)
        _write_csv(d / "observability.csv", obs)
        _write_csv(d / "claims.csv", rows)
        from ..plots.filter import plot_observability
        plot_observability(f / "observability.png", rr.result)
        results = {"scenario": sc.name, "seed": sc.seed, "monte_carlo": mcs, "claims": rows,
                   "claim_support": sup, "observability": obs, "single_run": _run_summary(rr),
                   "k2_unit": "1/(m/s^2)", "wall_time_s": time.perf_counter() - t0}
        _write_json(d / "results.json", results)
    _print_claims(rows, f"The paper's claims: single run and Monte Carlo over {mc.n} runs")
    failed = [r for r in rows if r.get("pass") is False]
    if failed:
        out_console.print("Not met: " + "; ".join(
            f"{r['text']} (MC p95 {r['mc_p95'] * r['display_scale']:.3g} vs bound {r['bound']:g})" for r in failed)
            + ". See 'Where the reproduction departs from the paper' in docs/results/paper.md.")
    out_console.print(f"NEES nav {mcs['nees_nav_mean']:.2f} (bounds {mcs['nees_nav_bounds'][0]:.2f}-"
                      f"{mcs['nees_nav_bounds'][1]:.2f}), instruments {mcs['nees_instr_mean']:.2f} "
                      f"({mcs['nees_instr_dof']} dof), NIS/dof {mcs['nis_per_dof']:.3f}; "
                      f"{time.perf_counter() - t0:.0f} s -> {out}")


def _write_csv(path, rows):
    import csv
    import io

    from ..io.atomic import atomic_write_text
    if not rows:
        atomic_write_text(path, "")
        return
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow({k: (json.dumps(v) if isinstance(v, (list, tuple)) else v) for k, v in r.items()})
    atomic_write_text(path, buf.getvalue())


# ----------------------------------------------------------------------------- observability
@app.command()
@cli_errors
def observability(scenario: Optional[str] = ScenarioArg, out: Path = OutOpt, force: bool = ForceOpt):
    """Covariance analysis: for each state, how much and when its sigma drops along the
    trajectory (table and plot), and which claims the trajectory can support."""
    from .. import pipeline as P
    from ..analysis.observability import claim_support, observability_table
    from ..io.atomic import atomic_output_dir
    from ..plots.filter import plot_observability
    from ..scenarios.config import load_scenario
    sc = load_scenario(scenario)
    _out_ok(out, force)
    rr = P.run(sc)
    obs = observability_table(rr.result)
    sup = claim_support(rr.result) if sc.trajectory_kind == "ballistic" else []
    with atomic_output_dir(out, force=force) as d:
        _write_csv(d / "observability.csv", obs)
        _write_csv(d / "claim_support.csv", sup)
        plot_observability(d / "observability.png", rr.result)
    from rich.table import Table
    t = Table(title="sigma / prior sigma along the trajectory")
    cols = [k for k in obs[0] if k.startswith("ratio_at") or k.startswith("t_below")]
    t.add_column("state")
    for c in cols:
        t.add_column(c.replace("ratio_at_", "at ").replace("t_below_", "t(<") + ("" if "ratio" in c else ")"))
    for r in obs:
        t.add_row(r["state"], *[f"{r[c]:.3g}" for c in cols])
    out_console.print(t)
    for s in sup:
        out_console.print(f"{s['claim']}: filter 3-sigma {s['sigma3_at_start']:.3g} at the window start vs bound "
                          f"{s['bound_si']:g} (SI) -> {'supportable' if s['supportable_from_window_start'] else 'NOT supportable'}"
                          f" (3-sigma below bound from t = {s['t_3sigma_below_bound']:.0f} s)")


@app.command()
@cli_errors
def compare(scenario: str = typer.Argument(..., help="Scenario with [[events.*]] windows, e.g. paper-few-sats."),
            out: Path = OutOpt, seed: Optional[int] = typer.Option(None, help="Override the scenario seed."),
            force: bool = ForceOpt):
    """Fewer than four satellites / outages: tight vs loose vs pure INS on the same data
    (error growth in each window, error against the filter's 3-sigma, re-convergence)."""
    from ..analysis.events import event_comparison
    from ..io.atomic import atomic_output_dir
    from ..scenarios.config import load_scenario
    sc = load_scenario(scenario)
    _out_ok(out, force, seed)
    res = event_comparison(sc, seed)
    rows = [{"variant": v, **r} for v, rs in res.items() for r in rs]
    with atomic_output_dir(out, force=force) as d:
        _write_json(d / "events.json", res)
        _write_csv(d / "events.csv", rows)
    from rich.table import Table
    t = Table(title=f"{sc.name}: position error in the event windows")
    for c in ("variant", "window (s)", "kind", "updates", "err at start (m)", "max in window (m)",
              "growth (m)", "max err / 3-sigma", "30 s after (m)"):
        t.add_column(c)
    for r in rows:
        t.add_row(r["variant"], f"{r['window_s'][0]:.0f}-{r['window_s'][1]:.0f}", r["kind"],
                  str(r["updates_in_window"]), f"{r['pos_err_start_m']:.2f}", f"{r['pos_err_max_in_window_m']:.2f}",
                  f"{r['growth_m']:.2f}", f"{r['max_err_over_3sigma']:.2f}", f"{r['pos_err_30s_after_m']:.2f}")
    out_console.print(t)


def _register_subapps():
    from . import deep as deep_cli
    from . import spp as spp_cli
    app.add_typer(spp_cli.app, name="spp")
    app.add_typer(deep_cli.app, name="deep")
    from . import acquire as acquire_cli
    app.add_typer(acquire_cli.app, name="acquire")
    from . import process as process_cli
    app.command("process", help="Process a real IMU log and raw GNSS observations (tight or loose).")(
        process_cli.process_cli)
    from . import warmup as warmup_cli
    app.command("warmup", help="Compile the numba kernels of `deepnav process` into numba's disk cache "
                "(run by `make` after installing; ~40 s once).")(cli_errors(warmup_cli.warmup_cli))
    from . import design as design_cli
    app.command("design", help="Design the calibration manoeuvre (covariance-only search of a trajectory class).")(
        cli_errors(design_cli.design_cli))


_register_subapps()


def main():  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
