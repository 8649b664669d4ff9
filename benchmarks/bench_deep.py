"""Speed of the closed deep-coupling loop (not a test).

Twelve channels, 1-ms correlator intervals (1 kHz), aiding / tracking output / filter
epochs at 100 Hz, over the paper's 800-s flight: the full loop of deepnav.deep.run_deep
(prediction from the filter state, aiding, signal truth interpolation, the compiled
tracking kernel, GnssEpochs, FilterSession.advance with the 38-state filter).
Spec: < 60 s on one core. The signal-table simulation is timed separately.

    .venv/bin/python benchmarks/bench_deep.py [--span 800] [--mode aided] [--T 1e-3] [--filter centralized]
    .venv/bin/python benchmarks/bench_deep.py --mode ultra --T 0      # 20 ms, 50-Hz epochs
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np


def run(span: float = 800.0, mode: str = "aided", T: float | None = 1e-3, filt: str = "centralized") -> dict:
    """One timed closed-loop run (compile excluded). Returns the figures."""
    from deepnav import deep
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario("paper")
    t0 = time.perf_counter()
    sim = deep.simulate_deep(sc, 1, t_end=span)
    t_sim = time.perf_counter() - t0
    deep.run_deep(sim, deep.DeepConfig(mode=mode, T=T, t_end=2.0, filter=filt), seed=1)   # compile
    cfg = deep.DeepConfig(mode=mode, T=T, t_end=span, filter=filt)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    r = deep.run_deep(sim, cfg, seed=1)
    t_loop = time.perf_counter() - t0
    n = r.stats["epochs"] * r.stats["channels"] * round(1.0 / (cfg.rate_hz * cfg.T_s))
    return {"span": span, "mode": mode, "T": cfg.T_s, "W": 1.0 / cfg.rate_hz, "filter": filt, "sim_s": t_sim, "loop_s": t_loop,
            "epochs": r.stats["epochs"], "channels": r.stats["channels"], "channel_intervals": n,
            "lock_kept": r.lock_kept, "pos_err_m": float(np.linalg.norm(r.errors["pos"][-1])), "load": load0}


def report(f: dict) -> None:
    print(f"load average {f['load']:.2f} (2-core machine shared with other jobs)")
    print(f"signal table + truth + IMU simulation: {f['sim_s']:.1f} s")
    print(f"closed loop ({f['mode']}, {f['filter']}, T = {f['T'] * 1e3:g} ms, {f['channels']} channels, "
          f"{f['epochs']} epochs of {f['W'] * 1e3:g} ms, {f['channel_intervals'] / 1e6:.2f} M channel-intervals): "
          f"{f['loop_s']:.1f} s ({f['loop_s'] / f['epochs'] * 1e6:.0f} us per epoch)")
    print(f"lock kept: {f['lock_kept']}, final position error {f['pos_err_m']:.3f} m")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--span", type=float, default=800.0)
    ap.add_argument("--mode", default="aided")
    ap.add_argument("--T", type=float, default=1e-3, help="coherent interval, s (0: the mode's default, e.g. 20 ms ultra)")
    ap.add_argument("--filter", default="centralized", help="centralized | federated (4 locals, 1-s fusion)")
    a = ap.parse_args()
    report(run(a.span, a.mode, a.T or None, a.filter))


if __name__ == "__main__":
    main()
