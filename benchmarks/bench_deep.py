"""Speed of the closed deep-coupling loop (not a test).

Twelve channels, 1-ms correlator intervals (1 kHz), aiding / tracking output / filter
epochs at 100 Hz, over the paper's 800-s flight: the full loop of deepnav.deep.run_deep
(prediction from the filter state, aiding, signal truth interpolation, the compiled
tracking kernel, GnssEpochs, FilterSession.advance with the 38-state filter).
Spec: < 60 s on one core. The signal-table simulation is timed separately.

    .venv/bin/python benchmarks/bench_deep.py [--span 800] [--mode aided] [--T 1e-3] [--filter centralized]
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--span", type=float, default=800.0)
    ap.add_argument("--mode", default="aided")
    ap.add_argument("--T", type=float, default=1e-3)
    ap.add_argument("--filter", default="centralized", help="centralized | federated (4 locals, 1-s fusion)")
    a = ap.parse_args()
    from deepnav import deep
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario("paper")
    t0 = time.perf_counter()
    sim = deep.simulate_deep(sc, 1, t_end=a.span)
    t_sim = time.perf_counter() - t0
    deep.run_deep(sim, deep.DeepConfig(mode=a.mode, T=a.T, t_end=2.0, filter=a.filter), seed=1)   # compile
    cfg = deep.DeepConfig(mode=a.mode, T=a.T, t_end=a.span, filter=a.filter)
    t0 = time.perf_counter()
    r = deep.run_deep(sim, cfg, seed=1)
    t_loop = time.perf_counter() - t0
    n = r.stats["channel_epochs_1ms"] if a.T == 1e-3 else r.stats["epochs"] * r.stats["channels"] * round(a.T / 1e-3)
    print(f"load average {os.getloadavg()[0]:.2f} (2-core machine shared with other jobs)")
    print(f"signal table + truth + IMU simulation: {t_sim:.1f} s")
    print(f"closed loop ({a.mode}, {a.filter}, T = {a.T * 1e3:g} ms, {r.stats['channels']} channels, "
          f"{r.stats['epochs']} epochs of 10 ms, {n / 1e6:.2f} M channel-intervals): {t_loop:.1f} s "
          f"({t_loop / r.stats['epochs'] * 1e6:.0f} us per 10-ms epoch)")
    print(f"lock kept: {r.lock_kept}, final position error {np.linalg.norm(r.errors['pos'][-1]):.3f} m")


if __name__ == "__main__":
    main()
