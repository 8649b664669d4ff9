"""``deepnav design [SCENARIO] -o OUTDIR``: excitation design (docs/excitation_design.md).

Searches a declared class of ballistic trajectories (``--pulses`` thrust pulses with
free burn times, levels, growth and coasts, a free pitch programme; with ``--yaw`` a
boost yaw programme, with ``--throttle`` throttled ramps between levels, with
``--systems`` / ``--rates`` the receiver's constellations and GNSS rate among the given
choices; limits on peak specific force, jerk and powered time) for the flight
minimising the filter's 3-sigma of chosen states at chosen times (default: s_x and k2_x
at 100 s against the paper's 2e-5 and 1e-7 1/(m/s^2); ``--claims``: all seven claims of
the paper over their windows), by covariance-only evaluation: differential evolution,
then Powell. Writes OUTDIR atomically:

* ``best.toml``        the best flight as a scenario file (``extends`` the scenario's preset);
* ``history.csv``      every evaluated candidate: design vector, 3-sigmas, peak g, limits;
* ``pareto.png``       peak specific force against s_x 3-sigma at the target time
  (evaluated candidates, their non-dominated set, the scenario's own flight);
* ``sigma.png``        3-sigma histories of the targets, scenario flight vs best;
* ``sensitivity.csv``  the factor table (analysis/design_sensitivity.py) on both flights;
* ``results.json``     every number printed.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import List, Optional

import typer

__all__ = ["design_cli", "parse_target"]


def parse_target(text: str):
    """``LABEL@TIME:BOUND`` or ``LABEL@T0-T1:BOUND`` (the largest 3-sigma over the
    window; times in s, bound in SI), e.g. ``s_x@100:2e-5``, ``att_pitch_roll@100-800:2.9e-4``."""
    from ..analysis.design import Target
    try:
        lab, rest = text.split("@")
        t, b = rest.split(":")
        t0, _, t1 = t.partition("-")
        tg = Target(lab.strip(), float(t0), float(b), float(t1) if t1 else None)
    except ValueError:
        raise ValueError(f"--target {text!r}: expected LABEL@TIME:BOUND or LABEL@T0-T1:BOUND, "
                         f"e.g. s_x@100:2e-5") from None
    vals = (tg.t, tg.bound) + (() if tg.t_end is None else (tg.t_end,))
    if not all(v > 0 and v == v and v != float("inf") for v in vals):
        raise ValueError(f"--target {text!r}: times and bound must be positive numbers")
    if tg.t_end is not None and tg.t_end <= tg.t:
        raise ValueError(f"--target {text!r}: the window must end after it starts")
    return tg


def parse_choices(option: str, text: str | None, kind):
    """A comma-separated list of choices (``--systems G,GE,GEC``, ``--rates 10,100``)."""
    if text is None:
        return ()
    items = [x.strip() for x in text.split(",") if x.strip()]
    try:
        vals = tuple(kind(x) for x in items)
    except ValueError:
        raise ValueError(f"{option} {text!r}: expected a comma-separated list") from None
    if not vals:
        raise ValueError(f"{option} {text!r}: give at least one choice")
    from ..gnss.constellation import embedded_systems_ok
    if kind is str and not all(embedded_systems_ok(v) for v in vals):
        raise ValueError(f"{option} {text!r}: each choice is distinct letters of GEC (embedded constellations)")
    if kind is float and any(not (0 < v <= 1000) for v in vals):
        raise ValueError(f"{option} {text!r}: rates in (0, 1000] Hz")
    return vals


def _write_csv(path, rows):
    from ..io.atomic import atomic_write
    keys = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)


def _plots(d, prob, base_p, best_p, hist, front, tg0, receiver=(None, None)):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..analysis.design import target_series
    key = tg0.key
    feas = [h for h in hist if h.get("violation", 1.0) == 0.0 and key in h]
    fig, ax = plt.subplots(figsize=(7, 5))
    if feas:
        ax.scatter([h["peak_g"] for h in feas], [h[key] for h in feas], s=6, c="0.7", label="evaluated (within limits)")
    if front.size:
        ax.step(front[:, 0], front[:, 1], where="post", color="C0", label="non-dominated")
    b = prob.evaluate_params(base_p)
    e = prob.evaluate_params(best_p, systems=receiver[0], rate=receiver[1])
    ax.plot(b["peak_g"], b[key], "s", color="C3", label="scenario's own flight")
    ax.plot(e["peak_g"], e[key], "*", ms=12, color="C2", label="best")
    ax.axhline(tg0.bound, color="k", ls="--", lw=0.8, label=f"bound {tg0.bound:g}")
    ax.set_yscale("log")
    ax.set_xlabel("peak specific force (g0)")
    ax.set_ylabel(f"{tg0.label} 3-sigma, {tg0.key.split('_3sigma_')[1]}")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(d / "pareto.png", dpi=120)
    plt.close(fig)
    fig, axs = plt.subplots(len(prob.targets) + 1, 1, figsize=(7, 2.4 * (len(prob.targets) + 1)), sharex=True)
    for p, name, c, rx in ((base_p, "scenario", "C3", (None, None)), (best_p, "best", "C2", receiver)):
        ff, cr = prob.covariance(p, systems=rx[0], rate=rx[1])
        axs[0].plot(ff.t[1:], np.linalg.norm(ff.f_b, axis=1) / 9.80665, color=c, label=name)
        for ax, tg in zip(axs[1:], prob.targets):
            ax.semilogy(cr.t, target_series(cr, tg), color=c, label=name)
            ax.axhline(tg.bound, color="k", ls="--", lw=0.8)
            ax.set_ylabel(f"{tg.label} 3-sigma")
    axs[0].set_ylabel("|f_b| (g0)")
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(d / "sigma.png", dpi=120)
    plt.close(fig)


def _problem(sc, o):
    """The DesignProblem of the options ``o`` (a dict of the CLI's values), checked."""
    from ..analysis.design import PAPER_TARGETS, DesignProblem, claim_targets
    from ..trajectory.ballistic_class import ExcitationClass
    if sc.trajectory_kind != "ballistic":
        raise ValueError(f"{sc.source}: design needs a ballistic scenario (trajectory kind {sc.trajectory_kind!r})")
    if sc.filter_mode != "tight" or sc.filter.frame != "l":
        raise ValueError(f"{sc.source}: design needs the tight filter in the launch frame 'l'")
    dt = o["dt"]
    if not (0.01 <= dt <= 1.0):
        raise ValueError("--dt must be in [0.01, 1] s")
    targets = tuple(parse_target(t) for t in o["target"]) if o["target"] else ()
    if o["claims"]:
        targets += claim_targets(sc.duration)
    targets = targets or PAPER_TARGETS
    for tg in targets:
        for t in (tg.t,) if tg.t_end is None else (tg.t, tg.t_end):
            if t > sc.duration:
                raise ValueError(f"--target {tg.label}@{t:g}: time beyond the scenario duration {sc.duration:g} s")
            if abs(round(t / dt) * dt - t) > 1e-9:
                raise ValueError(f"--target {tg.label}@{t:g}: time must be a multiple of --dt {dt:g} s")
    cls = ExcitationClass(n_pulses=o["pulses"], g_max=o["g_max"], jerk_max=o["jerk_max"],
                          t_powered_max=o["t_powered_max"], duration=sc.duration, base=sc.ballistic,
                          yaw_programme=o["yaw"], throttle=o["throttle"],
                          systems=parse_choices("--systems", o["systems"], str),
                          rates=parse_choices("--rates", o["rates"], float))
    return DesignProblem(sc, cls, targets, dt)


def _history_rows(res, cls):
    rows = []
    for i, h in enumerate(res.history):
        row = {"i": i, "phase": "global" if i < res.n_global else "local"}
        row.update({k: v for k, v in h.items() if k != "z"})
        row.update({f"x{j}": float(v) for j, v in enumerate(cls.physical(h["z"]))})
        rows.append(row)
    return rows


def design_cli(scenario: Optional[str] = typer.Argument(None, help="Scenario TOML or preset (default: paper)."),
               out: Path = typer.Option(..., "-o", "--out", help="Output directory (created or replaced atomically)."),
               target: Optional[List[str]] = typer.Option(None, "--target", help="LABEL@TIME:BOUND or "
                                                          "LABEL@T0-T1:BOUND (SI), repeatable; default "
                                                          "s_x@100:2e-5 and k2_x@100:1e-7."),
               claims: bool = typer.Option(False, "--claims", help="Target the paper's seven claims over their "
                                           "windows (analysis/claims.py)."),
               pulses: int = typer.Option(3, help="Thrust pulses of the class."),
               yaw: bool = typer.Option(False, "--yaw", help="Also design a boost yaw programme (a step and a "
                                        "return)."),
               throttle: bool = typer.Option(False, "--throttle", help="Allow throttled ramps between thrust levels "
                                             "(instead of tail-off and re-ignition)."),
               systems: Optional[str] = typer.Option(None, help="Receiver constellation choices, e.g. G,GE,GC,GEC "
                                                     "(default: the scenario's)."),
               rates: Optional[str] = typer.Option(None, help="GNSS rate choices in Hz, e.g. 10,50,100 (default: the "
                                                   "scenario's)."),
               g_max: float = typer.Option(10.0, help="Peak specific force limit (g0)."),
               jerk_max: float = typer.Option(150.0, help="Thrust jerk limit (m/s^3)."),
               t_powered_max: float = typer.Option(150.0, help="Powered flight ends by this time (s)."),
               dt: float = typer.Option(0.5, help="Covariance step of the search (s)."),
               popsize: int = typer.Option(10, help="Differential-evolution population per dimension."),
               maxiter: int = typer.Option(40, help="Differential-evolution generations."),
               local_maxfev: int = typer.Option(400, help="Evaluations of the local (Powell) polish."),
               seed: int = typer.Option(1, help="Seed of the search."),
               name: str = typer.Option("paper-excited", help="Scenario name written into best.toml."),
               sensitivity: bool = typer.Option(True, help="Also write the factor table."),
               force: bool = typer.Option(False, "--force", help="Replace OUT even if it holds files not written by deepnav.")):
    """Design the calibration manoeuvre: search the trajectory class for the flight that
    minimises the chosen 3-sigmas at the chosen times (covariance-only, no Monte Carlo)."""
    import dataclasses
    import time

    from ..analysis.design import COMBINED, pareto_front, run_design, scenario_toml
    from ..analysis.design_sensitivity import sensitivity_table
    from ..io.atomic import atomic_output_dir, atomic_write_text, check_output_dir
    from ..scenarios.config import load_scenario
    from .common import out_console
    from .common import progress as _progress
    from .common import write_json as _write_json
    from .ranges import check_design_options
    check_design_options(pulses, g_max, jerk_max, t_powered_max, dt, popsize, maxiter, local_maxfev)
    sc = load_scenario(scenario)
    check_output_dir(out, force)
    prob = _problem(sc, dict(target=target, claims=claims, pulses=pulses, yaw=yaw, throttle=throttle,
                             systems=systems, rates=rates, g_max=g_max, jerk_max=jerk_max,
                             t_powered_max=t_powered_max, dt=dt))
    cls, targets = prob.cls, prob.targets
    base_m = prob.evaluate_params(sc.ballistic)
    prob.history.clear()
    budget = popsize * cls.dim * (maxiter + 1) + local_maxfev
    t0 = time.perf_counter()
    with _progress() as pg:
        task = pg.add_task("design search", total=budget)
        res = run_design(prob, popsize=popsize, maxiter=maxiter, local_maxfev=local_maxfev, seed=seed,
                         progress=lambda n: pg.update(task, completed=min(n, budget)))
        pg.update(task, completed=budget)
    wall = time.perf_counter() - t0
    rx = cls.receiver(res.z)
    tg0 = targets[0]
    front = pareto_front(res.history, "peak_g", tg0.key)
    meets = res.metrics["violation"] == 0.0 and res.metrics["ratio"] < 1.0
    best_p = dataclasses.replace(res.params, duration=sc.ballistic.duration)
    sens = []
    if sensitivity:
        labels = tuple(dict.fromkeys(t.label for t in targets if t.label not in COMBINED))
        for fl, p, r_x in (("scenario", sc.ballistic, (None, None)), ("best", best_p, rx)):
            for r in sensitivity_table(prob, p, labels, tg0.t, systems=r_x[0], rate=r_x[1]):
                sens.append({"flight": fl, **r})
    with atomic_output_dir(out, force=force) as d:
        desc = (f"Excitation designed by deepnav design: {pulses} pulses, <= {g_max:g} g, jerk <= {jerk_max:g} m/s^3; "
                + ", ".join(f"{t.key} {res.metrics[t.key]:.3g}" for t in targets))
        atomic_write_text(d / "best.toml", scenario_toml(best_p, name, desc, yaw=yaw, systems=rx[0], rate=rx[1]))
        _write_csv(d / "history.csv", _history_rows(res, cls))
        if sens:
            _write_csv(d / "sensitivity.csv", sens)
        _plots(d, prob, sc.ballistic, best_p, res.history, front, tg0, rx)
        _write_json(d / "results.json", {
            "scenario": sc.name, "targets": [dataclasses.asdict(t) for t in targets],
            "class": {k: v for k, v in dataclasses.asdict(cls).items() if k != "base"},
            "scenario_flight": base_m, "best": res.metrics, "best_design": cls.physical(res.z).tolist(),
            "best_receiver": {"systems": rx[0] or sc.gnss.systems, "rate_hz": rx[1] or sc.gnss.rate},
            "meets_all_targets": bool(meets), "evaluations": len(res.history), "n_global": res.n_global,
            "n_local": res.n_local, "wall_s": wall, "pareto": front.tolist(), "sensitivity": sens})
    out_console.print(f"{len(res.history)} flights evaluated in {wall:.1f} s")
    for t in targets:
        out_console.print(f"{t.key}: scenario flight {base_m[t.key]:.3g}, best {res.metrics[t.key]:.3g} "
                          f"(bound {t.bound:g})")
    if cls.systems or cls.rates:
        out_console.print(f"receiver: {rx[0] or sc.gnss.systems} at {rx[1] or sc.gnss.rate:g} Hz")
    out_console.print(f"best: peak {res.metrics['peak_g']:.2f} g, jerk {res.metrics['jerk_peak']:.0f} m/s^3, "
                      f"powered until {res.metrics['t_powered']:.0f} s -> "
                      + ("meets every target" if meets else f"does NOT meet them (worst ratio {res.metrics['ratio']:.2f})"))
    out_console.print(f"wrote {out}/best.toml, history.csv, pareto.png, sigma.png, results.json")
