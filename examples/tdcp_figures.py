"""Figures of the TDCP Monte Carlo presets (issue 20), for the README and
docs/carrier_phase.md:

    .venv/bin/python examples/tdcp_figures.py docs/figures

* ``tdcp_velocity.png``: velocity error (3-D, m/s) against time of the tight filter with
  and without the TDCP rows, with each filter's own 3-sigma, seed 1 of
  ``car-consumer-tdcp`` and of ``walk-consumer-tdcp``;
* ``tdcp_slips.png``: the simulated cycle slips of ``car-consumer-tdcp`` seed 1 per
  satellite (the truth: 1 and 1/2 cycle) and where they were found (the receiver-side
  flags or the filter's slip screen).
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from deepnav import pipeline as P
from deepnav.analysis.slips import slip_grid
from deepnav.estimation.layout import StateLayout
from deepnav.scenarios.config import load_scenario


def _runs(name, seed=1):
    sc = load_scenario(name)
    L0 = StateLayout(tuple(b for b in sc.filter.layout.blocks if b != "clone"))
    sim = P.simulate(sc, seed)
    res_d, _ = P.estimate(sim, seed, cfg=dataclasses.replace(sc.filter, layout=L0))
    res_t, meas = P.estimate(sim, seed)
    return sc, sim, res_d, res_t, meas


def velocity_figure(path):
    fig = Figure(figsize=(10, 6))
    for i, name in enumerate(("car-consumer-tdcp", "walk-consumer-tdcp")):
        sc, sim, res_d, res_t, _ = _runs(name)
        ax = fig.add_subplot(2, 1, i + 1)
        for res, lab, c in ((res_d, "Doppler only", "tab:blue"), (res_t, "with TDCP", "tab:red")):
            e = P.compute_errors(sim, res)
            ev = np.linalg.norm(e["vel"], axis=1)
            s3 = 3 * np.sqrt(np.sum(res.sigma[:, res.layout.vel] ** 2, axis=1))
            ax.semilogy(res.t, ev, lw=0.6, color=c, label=f"{lab}: |error|")
            ax.semilogy(res.t, s3, "--", lw=0.8, color=c, label=f"{lab}: filter 3-sigma (3-D)")
        ax.set_title(f"{name} (seed 1): velocity error", fontsize=9)
        ax.set_ylabel("m/s")
        ax.set_ylim(1e-4, 1.0)
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize=7, ncol=2, loc="upper right")
    ax.set_xlabel("time [s]")
    FigureCanvasAgg(fig).print_png(str(path))


def slips_figure(path):
    sc, sim, _, res, meas = _runs("car-consumer-tdcp")
    g = slip_grid(sim, res, meas)
    slip, cont, rej, t, sats = g.slip, g.cont, g.rejected, g.t, g.sats
    fig = Figure(figsize=(10, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    for size, mk in ((1.0, "o"), (0.5, "s")):
        e, m = np.nonzero(np.abs(slip) == size)
        ax.plot(t[e], m, mk, mfc="none", mec="k", ms=7, label=f"simulated slip, {size:g} cycle")
    e, m = np.nonzero(rej)
    ax.plot(t[e], m, "x", color="tab:red", ms=5, label="found by the filter's slip screen")
    e, m = np.nonzero(~cont)
    ax.plot(t[e], m, "+", color="tab:blue", ms=6, label="receiver flag (LLI, arc start)")
    ax.set_yticks(range(len(sats)))
    ax.set_yticklabels(sats, fontsize=7)
    ax.set_xlabel("time [s]")
    ax.set_title("car-consumer-tdcp (seed 1): silent cycle slips and where they were found", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right", ncol=2)
    FigureCanvasAgg(fig).print_png(str(path))


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/figures")
    out.mkdir(parents=True, exist_ok=True)
    velocity_figure(out / "tdcp_velocity.png")
    slips_figure(out / "tdcp_slips.png")
    print(f"wrote {out / 'tdcp_velocity.png'}, {out / 'tdcp_slips.png'}")
