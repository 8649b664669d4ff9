"""``deepnav deep [SCENARIO] -o OUTDIR``: the deep-coupling studies (see docs/deep.md).

(1) dynamics on the boost: unaided 3rd-order PLL at a typical bandwidth vs aided narrow
loops -- phase-error histories, lock, the narrowest bandwidth keeping lock;
(2) tracking threshold: C/N0 offset sweep, lowest C/N0 keeping lock on all satellites for
unaided scalar, aided scalar, vector (VDLL + vector FLL) and ultra-tight (20 ms, data bits
estimated / known) tracking, with loss of lock from truth and, separately, from the
detectors (code-lock power detector designed for ``--p-fa``); (3) navigation: the
filter fed by the tracking loops, against the paper's claims, centralized and federated;
(4) federated (Carlson, fusion-reset) against centralized over fusion periods 0.01-10 s;
(5) the receiver oscillator's g-sensitivity on the boost (aided vs vector).
Monte Carlo over ``--seeds`` noise seeds.

``--source samples`` (``--fs``, ``--bits``): the navigation study on sample-level
correlators (deep/samples.py: IF samples generated per 0.1-s block, IF fs/4) and a
model-vs-samples agreement table (deep/compare.py, aided, seed 1, 0-``--agree-s`` s);
the other studies are not run (marked skipped in results.json). ``--source model``
(default) is the correlator-level model, unchanged.

Writes OUTDIR atomically: ``results.json`` (every number of the table), ``dynamics.png``,
``threshold.png``, ``navigation.png``, ``federated.png``, ``gsensitivity.png``. Exit codes: 0 success, 2 bad input (one line on
stderr), 1 internal failure.
"""
from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["app", "deep_command"]

app = typer.Typer(add_completion=False, rich_markup_mode=None, help="Deep coupling: aided tracking loops closed through the filter.")


_AGREE_FROM_S = 4.5        # agreement window start: after pull-in, wide initial loops, C/N0 settling
_SKIPPED = "sample source: not run (hours of CPU at 1-3x real time per run; use --source model)"
_FS_MAX = 50e6             # Hz: correlator cost and block memory grow with fs (0.1-s blocks)


def _ran(results, study) -> bool:
    return study in results and "skipped" not in results[study]


def _sample_source(fs, bits, cfgs):
    """The :class:`~deepnav.deep.samples.SampleSource` of ``--fs`` / ``--bits`` (IF fs/4),
    checked against every run's coherent interval T and aiding interval W (T fs, W fs
    integers, 0.1-s blocks a multiple of W) before anything runs; ValueError otherwise."""
    import math

    from ..deep.samples import SampleSource
    from ..signals.acquisition import GPS_CA
    if not (math.isfinite(fs) and fs > 0.0):
        raise ValueError(f"--fs must be a finite sampling rate > 0 Hz, got {fs}")
    fs_min = 4.0 * GPS_CA.chip_rate      # real IF at fs/4: the main lobe f_IF +/- R_c inside (0, fs/2)
    if not fs_min - 1e-6 <= fs <= _FS_MAX:
        raise ValueError(f"--fs {fs:g} Hz: outside [{fs_min:g}, {_FS_MAX:g}] Hz (real IF at fs/4 needs "
                         f"fs >= 4 R_c for the C/A main lobe)")
    b = str(bits).strip().lower()
    if b in ("0", "float", "none"):
        q = None
    else:
        try:
            q = int(b)
        except ValueError:
            q = -1
        if q not in (1, 2, 4, 8, 16):
            raise ValueError(f"--bits: expected 1, 2, 4, 8, 16 or 0/float (unquantised), got {bits!r}")
    block_s = 0.1
    for c in cfgs:
        T, W = c.T_s, 1.0 / c.rate_hz
        ns, nw, nb = T * fs, W * fs, block_s * fs
        if (abs(ns - round(ns)) > 1e-6 or abs(nw - round(nw)) > 1e-6 or abs(nb - round(nb)) > 1e-6
                or round(nb) % round(nw)):
            raise ValueError(f"--fs {fs:g} Hz: T fs and W fs must be integers (mode {c.mode}: T = {T:g} s, "
                             f"W = {W:g} s, T fs = {ns:.6g}, W fs = {nw:.6g})")
    return SampleSource(fs=float(fs), fif=0.25 * float(fs), bits=q, block_s=block_s)


def _run_samples(results, sc, src, seeds, modes, nav_s, agree_s, sk, task):
    """``--source samples``: the navigation study with ``src`` in every run, the
    model-vs-samples agreement (deep/compare.py), the other studies marked skipped."""
    import numpy as np

    from .. import deep as dp
    from ..deep.compare import error_rms, source_agreement
    results["source"] = {"kind": "samples", "fs_hz": src.fs, "fif_hz": src.fif, "bits": src.bits,
                         "block_s": src.block_s}
    for st in ("dynamics", "threshold", "federated", "gsens"):
        results[st] = {"skipped": _SKIPPED}
    runs = None
    if "navigation" not in sk:
        span = f"0-{nav_s:g} s" if nav_s is not None else "the flight"
        nav, runs = dp.navigation_study(sc, n_seeds=seeds, modes=modes, t_end=nav_s, source=src,
                                        progress=task(f"[1/2] navigation on IF samples, {span} (runs)",
                                                      seeds * len(modes)))
        for m, rr in runs.items():                      # span-independent errors (claims need 600 s)
            t_end = float(rr[0].errors["t"][-1])
            t_from = min(100.0, 0.5 * t_end)
            ev = np.array([error_rms(r, t_from) for r in rr])
            nav["modes"][m].update({"errors_from_s": t_from, "pos_err_rms_m": float(np.mean(ev[:, 0])),
                                    "vel_err_rms_m_s": float(np.mean(ev[:, 1]))})
        results["navigation"] = nav
    results["agreement"] = source_agreement(sc, src, mode="aided", seed=1, t_end=agree_s, t_from=_AGREE_FROM_S,
                                            progress=task(f"[2/2] agreement model vs samples, aided, "
                                                          f"0-{agree_s:g} s (runs)", 2))
    return runs


def _print_samples(con, results):
    """Stdout tables of ``--source samples``: navigation (span-independent errors and, if
    the span covers them, the claims) and the model-vs-samples agreement."""
    import numpy as np
    from rich.table import Table

    from ..analysis.claims import CLAIMS
    so = results["source"]
    q = "float" if so["bits"] is None else f"{so['bits']}-bit"
    if "navigation" in results:
        n = Table(title=f"navigation on IF samples ({so['fs_hz'] / 1e6:g} MHz, {q}, IF {so['fif_hz'] / 1e6:g} MHz), "
                        f"{results['seeds']} seed(s): mean over seeds")
        for c in ("variant", "errors from (s)", "pos rms (m)", "vel rms (m/s)", "pr err rms (m)",
                  "prr err rms (m/s)", "used", "reacq/slips", "wall (s)"):
            n.add_column(c)
        for m, v in results["navigation"]["modes"].items():
            rr = v["runs"]
            n.add_row(m, f"{v['errors_from_s']:g}", f"{v['pos_err_rms_m']:.3f}", f"{v['vel_err_rms_m_s']:.4f}",
                      f"{np.mean([r['pr_err_rms_m'] for r in rr]):.3f}",
                      f"{np.mean([r['prr_err_rms_m_s'] for r in rr]):.4f}",
                      f"{np.mean([r['used_fraction'] for r in rr]):.3f}",
                      f"{sum(r['reacq'] for r in rr)}/{sum(r['slips'] for r in rr)}",
                      f"{sum(r['wall_s'] for r in rr):.1f}")
        con.print(n)
        modes = results["navigation"]["modes"]
        if all(v["summary"][c.key]["pass"] is not None for v in modes.values() for c in CLAIMS):
            c_t = Table(title="navigation on IF samples: paper claims (p95 over seeds)")
            c_t.add_column("claim")
            c_t.add_column("bound")
            for m in modes:
                c_t.add_column(f"{m} p95 / pass")
            for c in CLAIMS:
                c_t.add_row(c.short, f"{c.bound:g} {c.unit}",
                            *[f"{v['summary'][c.key]['p95'] * c.scale:.3g} "
                              f"{'yes' if v['summary'][c.key]['pass'] else 'NO'}" for v in modes.values()])
            con.print(c_t)
        else:
            con.print("paper claims: not evaluated (the span does not cover their windows, 600 s)")
    a = results["agreement"]
    g = Table(title=f"model vs samples, {a['mode']}, seed {a['seed']}, t = {a['window_s'][0]:g}-{a['window_s'][1]:g} s: "
                    f"C/N0 samples - model against predicted -(MAI + {a['quantisation_loss_db']:g} dB quantisation)")
    for c in ("satellite", "model C/N0 (dB-Hz)", "samples - model (dB)", "predicted (dB)", "phase jitter ratio"):
        g.add_column(c)
    for k, v in a["satellites"].items():
        g.add_row(k, f"{v['cn0_model_dbhz']:.2f}", f"{v['diff_db']:+.2f}", f"{v['predicted_diff_db']:+.2f}",
                  f"{v['phase_jitter_ratio']:.2f}")
    g.add_row("mean / all", "", f"{a['cn0_diff_mean_db']:+.2f}", f"{a['predicted_diff_mean_db']:+.2f}",
              f"{a['phase_jitter']['ratio']:.2f}")
    con.print(g)
    con.print(f"jitter ratio samples/model: phase {a['phase_jitter']['ratio']:.2f}, pseudorange "
              f"{a['pr_jitter']['ratio']:.2f}, range rate {a['prr_jitter']['ratio']:.2f}; "
              f"same channel allocation: {a['same_allocation']}")


def _fmt(x, f="{:.3g}"):
    try:
        return f.format(x)
    except (TypeError, ValueError):
        return str(x)


def deep_command(scenario: str | None, out: Path, seeds: int = 3, boost_s: float = 150.0,
                 nav_s: float | None = None, nav_modes: str = "aided,vector,vector_pll,aided-federated",
                 skip: str = "", overwrite: bool = True, fed_s: float = 200.0,
                 fed_periods: str = "0.01,0.1,1,10", force: bool = False, p_fa: float = 1e-3,
                 source: str = "model", fs: float = 5e6, bits: str = "2", agree_s: float = 20.0) -> int:
    """Run the three studies and write OUTDIR; returns the exit code. OUTDIR follows
    :func:`deepnav.io.atomic.atomic_output_dir` (``force``: replace a directory not
    written by deepnav; ``overwrite`` is ignored)."""
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from .. import deep as dp
    from ..analysis.claims import CLAIMS
    from ..io.atomic import atomic_output_dir, check_output_dir
    from ..plots import deep as pdp
    from ..scenarios.config import ScenarioError, load_scenario
    from .common import progress as _progress
    from .common import write_json as _write_json
    err = Console(stderr=True, soft_wrap=True)   # one error line, never wrapped
    con = Console(width=120, markup=False, highlight=False)   # literal: [gnss] in a path stays text
    try:
        if seeds < 1:
            raise ValueError("--seeds must be >= 1")
        if not 0.0 < p_fa < 0.5:
            raise ValueError(f"--p-fa must be in (0, 0.5), got {p_fa}")
        if boost_s <= 2.0:
            raise ValueError("--boost-s must be > 2 s")
        if fed_s <= 110.0:
            raise ValueError("--fed-s must be > 110 s (errors are compared from 100 s on)")
        try:
            periods = tuple(float(x) for x in fed_periods.split(",") if x.strip())
        except ValueError:
            raise ValueError(f"--fed-periods: expected comma-separated seconds, got {fed_periods!r}") from None
        if not periods or min(periods) < 0.01:
            raise ValueError("--fed-periods: at least one fusion period, each >= 0.01 s (one aiding interval)")
        if source not in ("model", "samples"):
            raise ValueError(f"--source: expected 'model' or 'samples', got {source!r}")
        if source == "model" and nav_s is not None and nav_s < 600.0:
            raise ValueError("--nav-s must be >= 600 s (the claims' windows reach 600 s)")
        modes = tuple(m.strip() for m in nav_modes.split(",") if m.strip())
        for m in modes:
            try:
                dp.variant_config(m)
            except ValueError:
                raise ValueError(f"--nav-modes: unknown variant {m!r} (one of {', '.join(dp.MODES)}, "
                                 "or MODE-federated)") from None
        # --fs / --bits checked with either source (ignored by the model, but a bad value is an error)
        src = _sample_source(fs, bits, [dp.variant_config(m) for m in modes] + [dp.DeepConfig(mode="aided")])
        if source == "model":
            src = None
        else:
            if nav_s is not None and not (np.isfinite(nav_s) and nav_s >= 2.0):
                raise ValueError(f"--nav-s must be >= 2 s with --source samples (measurements are withheld "
                                 f"for the first second), got {nav_s}")
            if not (np.isfinite(agree_s) and agree_s >= _AGREE_FROM_S + 1.0):
                raise ValueError(f"--agree-s must be >= {_AGREE_FROM_S + 1.0:g} s (compared from "
                                 f"{_AGREE_FROM_S:g} s on), got {agree_s}")
        sk = {s.strip() for s in skip.split(",") if s.strip()}
        bad = sk - {"dynamics", "threshold", "navigation", "federated", "gsens"}
        if bad:
            raise ValueError(f"--skip: unknown study {sorted(bad)[0]!r}")
        sc = load_scenario(scenario or "paper")
        check_output_dir(out, force)
    except (ScenarioError, ValueError, FileNotFoundError, FileExistsError) as e:
        err.print(f"error: {' '.join(str(e).split())}", highlight=False, markup=False)
        return 2
    try:
        results = {"scenario": sc.name, "seeds": seeds}
        hist = runs = gs_hist = None
        with _progress() as prog:
            def task(desc, total):
                tid = prog.add_task(desc, total=total)
                return lambda: prog.advance(tid)
            if src is not None:
                runs = _run_samples(results, sc, src, seeds, modes, nav_s, agree_s, sk, task)
            elif "dynamics" not in sk:
                dyn, hist = dp.dynamics_study(sc, n_seeds=seeds, t_end=boost_s,
                                              progress=task(f"[1/5] dynamics, boost 0-{boost_s:g} s", 3))
                results["dynamics"] = dyn
            if src is None and "threshold" not in sk:
                ubn = 20.0
                if "dynamics" in results and np.isfinite(results["dynamics"]["lowest_bn_hz"]["unaided"]):
                    ubn = max(15.0, results["dynamics"]["lowest_bn_hz"]["unaided"])
                results["threshold"] = dp.threshold_study(
                    sc, n_seeds=seeds, t_end=boost_s, unaided_bn=ubn, p_fa=p_fa,
                    progress=task("[2/5] tracking threshold (variants x verdicts)", 2 * len(dp.THRESHOLD_VARIANTS)))
            if src is None and "navigation" not in sk:
                nav, runs = dp.navigation_study(sc, n_seeds=seeds, modes=modes, t_end=nav_s,
                                                progress=task("[3/5] navigation (runs)", seeds * len(modes)))
                results["navigation"] = nav
            if src is None and "federated" not in sk:
                results["federated"] = dp.federated_study(
                    sc, n_seeds=seeds, t_end=fed_s, periods=periods,
                    progress=task(f"[4/5] federated vs centralized, 0-{fed_s:g} s (runs)",
                                  seeds * (2 + len(periods))))
            if src is None and "gsens" not in sk:
                gams = (1e-10, 3e-10, 1e-9)
                results["gsens"], gs_hist = dp.gsensitivity_study(
                    sc, n_seeds=seeds, gammas=gams, t_end=boost_s,
                    progress=task(f"[5/5] oscillator g-sensitivity, boost 0-{boost_s:g} s", len(gams)))
        with atomic_output_dir(out, force=force) as d:
            _write_json(d / "results.json", results)
            if hist:
                pdp.phase_error_figure(hist, d / "dynamics.png")
            if _ran(results, "threshold"):
                pdp.threshold_figure(results["threshold"], d / "threshold.png")
            if runs:
                pdp.navigation_figure(runs, d / "navigation.png")
            if _ran(results, "federated"):
                pdp.federated_figure(results["federated"], d / "federated.png")
            if gs_hist:
                pdp.gsensitivity_figure(gs_hist, d / "gsensitivity.png")
    except (ScenarioError, ValueError) as e:
        err.print(f"error: {' '.join(str(e).split())}", highlight=False, markup=False)
        return 2
    except KeyboardInterrupt:
        err.print("error: interrupted (nothing written)", highlight=False, markup=False)
        return 130
    except Exception as e:  # noqa: BLE001 - our failure, reported as such
        err.print(f"error: internal failure: {type(e).__name__}: {' '.join(str(e).split())}", highlight=False,
                  markup=False)
        return 1
    if src is not None:
        _print_samples(con, results)
        con.print(f"wrote {out}")
        return 0
    t = Table(title=f"deepnav deep: {sc.name}, {seeds} seed(s)")
    for c in ("study", "quantity", "unaided", "aided", "vector"):
        t.add_column(c)
    if "dynamics" in results:
        dy = results["dynamics"]
        t.add_row("dynamics", "nominal PLL Bn (Hz)", _fmt(dy["nominal_bn_hz"]["unaided"]),
                  _fmt(dy["nominal_bn_hz"]["aided"]), "-")
        t.add_row("", "lock kept at nominal (losses/slips)",
                  *[f"{dy['nominal_lock_kept'][m]} ({dy['nominal_reacq'][m]}/{dy['nominal_slips'][m]})"
                    for m in ("unaided", "aided")], "-")
        t.add_row("", "rms phase error at nominal (deg)", *[_fmt(dy["nominal_rms_dphi_deg"][m])
                                                          for m in ("unaided", "aided")], "-")
        t.add_row("", "lowest Bn keeping lock (Hz)", _fmt(dy["lowest_bn_hz"]["unaided"]),
                  _fmt(dy["lowest_bn_hz"]["aided"]), "-")
    if "dynamics" in results:
        con.print(t)
    if "threshold" in results:
        con.print(_threshold_table(results["threshold"]))
    if "navigation" in results:
        n = Table(title="navigation with tracking-loop measurements: paper claims (p95 over seeds; filter 3-sigma max)")
        n.add_column("claim")
        n.add_column("bound")
        for m in results["navigation"]["modes"]:
            n.add_column(f"{m} p95")
            n.add_column(f"{m} 3-sigma")
            n.add_column(f"{m} pass")
        for c in CLAIMS:
            row = [c.short, f"{c.bound:g} {c.unit}"]
            for m, v in results["navigation"]["modes"].items():
                s = v["summary"][c.key]
                row += [f"{s['p95'] * c.scale:.3g}", f"{s['filter_3sigma_max'] * c.scale:.3g}",
                        "yes" if s["pass"] else "NO"]
            n.add_row(*row)
        row = ["NEES/dof, t>=100 s", "1 = consistent"]
        for m, v in results["navigation"]["modes"].items():
            row += [f"nav {v['nees_nav_per_dof']:.2f}", f"instr {v['nees_instr_per_dof']:.2f}", ""]
        n.add_row(*row)
        con.print(n)
    if "federated" in results:
        fd = results["federated"]
        f = Table(title=f"federated ({fd['groups']} local filters, fusion-reset) vs centralized, {fd['mode']} mode, "
                        f"t >= 100 s, {fd['n_seeds']} seed(s)")
        for c in ("filter", "pos rms (m)", "vel rms (m/s)", "pos NEES/dof", "sigma / centralized",
                  "losses", "wall (s)"):
            f.add_column(c)
        for name, v in fd["variants"].items():
            f.add_row(name, f"{v['pos_rms_m']:.3f}", f"{v['vel_rms_m_s']:.4f}", f"{v['pos_nees_per_dof']:.2f}",
                      f"{v['pos_sigma_ratio']:.3f}", str(v["losses"]), f"{v['wall_s']:.1f}")
        con.print(f)
    if "gsens" in results:
        gs = results["gsens"]
        g = Table(title=f"oscillator g-sensitivity along body {gs['axis']} (truth only), boost 0-{gs['t_end_s']:g} s, "
                        f"{gs['n_seeds']} seed(s)")
        for c in ("gamma (1/g)", "drift swing (m/s)", "aided 3 Hz kept", "narrowest aided Bn (Hz)",
                  "aided max |dphi| (cyc)", "vector kept", "vector max |df| (Hz)"):
            g.add_column(c)
        for k, v in gs["cases"].items():
            g.add_row(k, f"{v['clock_drift_swing_m_s']:.2f}", str(v["aided_kept"]), _fmt(v["aided_lowest_bn_hz"]),
                      f"{v['aided_max_abs_dphi_cyc']:.3f}", str(v["vector_kept"]), f"{v['vector_max_abs_df_hz']:.2f}")
        con.print(g)
    con.print(f"wrote {out}")
    return 0


def _threshold_table(th):
    """The threshold study's table: per variant, both verdicts (truth, detector)."""
    from rich.table import Table
    vs = list(th["T_s"])
    t = Table(title=f"tracking threshold, boost 0-{th['t_end_s']:g} s, {th['n_seeds']} seed(s): weakest tracked "
                    f"satellite's C/N0 (dB-Hz) at the lowest offset keeping lock on all satellites")
    t.add_column("quantity")
    for v in vs:
        t.add_column(v)
    t.add_row("T (ms) / PLL Bn (Hz)", *[f"{th['T_s'][v] * 1e3:g} / {th['pll_bn_hz'][v] or 'FLL open'}" for v in vs])
    t.add_row(f"power detector threshold (dB-Hz), p_fa {th['p_fa_per_second']:g} per s, window (s)",
              *[f"{th['detector_threshold_dbhz'][v]:.1f} / {th['detector_window_s'][v]:g}" for v in vs])
    if "pld_time_constant_s" in th:
        t.add_row("phase-lock indicator time constant (s)",
                  *[_fmt(th["pld_time_constant_s"].get(v), "{:g}") if th["pld_time_constant_s"].get(v) else "-"
                    for v in vs])
    for name, r in th["verdicts"].items():
        t.add_row(f"{name}: threshold (dB-Hz)", *[("<= " if r["at_search_bound"][v] else "")
                                                 + _fmt(r["threshold_cn0_dbhz"][v], "{:.1f}") for v in vs])
        if "gain_over_unaided_db" in r:
            t.add_row(f"{name}: gain over unaided (dB)",
                      *[(">= " if r["at_search_bound"][v] else "") + _fmt(r["gain_over_unaided_db"][v], "{:.1f}")
                        for v in vs])
    return t


@app.callback(invoke_without_command=True, context_settings={"allow_interspersed_args": True})
def deep(scenario: str | None = typer.Argument(None, help="Scenario TOML or preset (default: paper)."),
         out: Path = typer.Option(..., "-o", "--out", help="Output directory (replaced atomically)."),
         seeds: int = typer.Option(3, help="Monte Carlo noise seeds per study."),
         boost_s: float = typer.Option(150.0, "--boost-s", help="Span [0, s] of the dynamics, threshold and g-sensitivity studies."),
         nav_s: float | None = typer.Option(None, "--nav-s", help="Span of the navigation study (default: the flight; "
                                            ">= 600 s with the model, >= 2 s with --source samples, whose claims "
                                            "are evaluated only if the span covers their windows, 600 s)."),
         nav_modes: str = typer.Option("aided,vector,vector_pll,aided-federated",
                                        help="Variants of the navigation study: MODE or MODE-federated."),
         skip: str = typer.Option("", help="Comma list of studies to skip: dynamics,threshold,navigation,federated,gsens."),
         fed_s: float = typer.Option(200.0, "--fed-s", help="Span [0, s] of the federated-vs-centralized study."),
         fed_periods: str = typer.Option("0.01,0.1,1,10", "--fed-periods", help="Fusion periods (s) compared."),
         force: bool = typer.Option(False, "--force", help="Replace OUT even if it holds files not written by deepnav."),
         p_fa: float = typer.Option(1e-3, "--p-fa", help="False-alarm probability per 1-s decision of the "
                                                          "code-lock detector (threshold study)."),
         source: str = typer.Option("model", "--source", help="Correlator source: model (correlator-level, "
                                    "every study) or samples (generated IF samples, 1-3x real time per run: "
                                    "navigation study + model-vs-samples agreement only)."),
         fs: float = typer.Option(5e6, "--fs", help="--source samples: sampling rate (Hz), real IF at fs/4; "
                                  "T fs and W fs must be integers. Not 4.092e6: at exactly 4 samples a chip "
                                  "the sampled E-L discriminator is a staircase (code bias; docs/deep.md)."),
         bits: str = typer.Option("2", "--bits", help="--source samples: quantisation bits 1, 2, 4, 8, 16, "
                                  "or 0 / float (unquantised)."),
         agree_s: float = typer.Option(20.0, "--agree-s", help="--source samples: span [0, s] of the "
                                       "model-vs-samples agreement run (aided, seed 1; compared from 4.5 s; "
                                       "per-satellite C/N0 means need ~15 s: estimator noise).")):
    """Deep coupling: aided vs unaided tracking under the boost, tracking threshold, navigation
    (results.json, dynamics.png, threshold.png, navigation.png in OUTDIR)."""
    raise typer.Exit(deep_command(scenario, out, seeds, boost_s, nav_s, nav_modes, skip, fed_s=fed_s,
                                  fed_periods=fed_periods, force=force, p_fa=p_fa, source=source, fs=fs,
                                  bits=bits, agree_s=agree_s))
