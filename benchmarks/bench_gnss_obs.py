"""Benchmark: GNSS measurement generation for the paper's receiver.

Run: .venv/bin/python benchmarks/bench_gnss_obs.py [--profile]

Scenario: the ballistic preset truth (boost + exo-atmospheric flight, 800 s) at
100 Hz, nominal GPS constellation, 12 satellites (those highest at launch),
paper error preset. Timed:

1. ``simulate_observables`` (light time, geometry, visibility, C/N0, iono, tropo,
   clock, noise) for 12 satellites x 80 001 epochs;
2. pure geometry ``predict_geometry_l`` (what the filter side calls), batched over
   the whole flight;
3. the same geometry called epoch by epoch, once per satellite, as a sequential
   filter naively would, over 1 000 epochs, extrapolated to the flight;
4. ``SatelliteCache`` + ``predict_epoch_l`` (all 12 satellites in one vectorized
   call per epoch), over 5 000 epochs, extrapolated;
5. Parquet output of the table.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from deepnav.gnss.constellation import default_constellation
from deepnav.gnss.observables import (
    GnssErrorConfig,
    ReceiverTrack,
    SatelliteCache,
    predict_epoch_l,
    predict_geometry_l,
    simulate_observables,
    write_observations_parquet,
)
from deepnav.time import GpsTime
from deepnav.trajectory.ballistic import ballistic_truth


def main(profile: bool = False) -> None:
    t = time.perf_counter()
    truth = ballistic_truth(rate_hz=100.0)
    t_truth = time.perf_counter() - t
    t0 = GpsTime(2183, 185492.5)
    nav = default_constellation(t0.week, t0.sow, systems="G")
    track = ReceiverTrack.from_truth(truth)
    frame = truth.frame
    # 12 satellites highest at launch
    up = frame.C_il[:, 1]
    el = []
    for s in nav.satellites():
        p = nav.sat_state(s, t0.week, np.array([t0.sow])).pos_e[0] - frame.r0_e
        el.append((float(np.dot(p, up) / np.linalg.norm(p)), s))
    sats = [s for _, s in sorted(el, reverse=True)[:12]]
    n = truth.n_samples
    print(f"truth: {n} samples at 100 Hz, {truth.t[-1]:.0f} s, apogee "
          f"{truth.meta.get('apogee_m', float('nan')) / 1e3:.0f} km ({t_truth:.2f} s)")

    cfg = GnssErrorConfig.paper()
    if profile:
        import cProfile
        import pstats
        pr = cProfile.Profile()
        pr.enable()
    t = time.perf_counter()
    tb = simulate_observables(track, nav, t0, cfg, np.random.default_rng(1), rate_hz=100.0,
                              sats=sats)
    t_sim = time.perf_counter() - t
    if profile:
        pr.disable()
        pstats.Stats(pr).sort_stats("cumulative").print_stats(18)
    n_meas = len(tb)
    print(f"simulate_observables: 12 sats x {n} epochs -> {n_meas} visible measurements "
          f"in {t_sim:.2f} s ({1e6 * t_sim / (12 * n):.2f} us per sat-epoch)")

    t = time.perf_counter()
    for s in sats:
        predict_geometry_l(nav, s, t0, frame, truth.t, truth.r_l, truth.v_l, truth.a_l)
    t_geo = time.perf_counter() - t
    print(f"predict_geometry_l batched: {t_geo:.2f} s for 12 x {n}")

    m = 1000
    t = time.perf_counter()
    for k in range(m):
        for s in sats:
            predict_geometry_l(nav, s, t0, frame, truth.t[k:k + 1], truth.r_l[k:k + 1],
                               truth.v_l[k:k + 1], truth.a_l[k:k + 1])
    t_seq = time.perf_counter() - t
    print(f"predict_geometry_l per epoch: {1e3 * t_seq / m:.2f} ms per epoch (12 sats) -> "
          f"{t_seq / m * n:.0f} s for the flight at 100 Hz")

    t = time.perf_counter()
    cache = SatelliteCache(nav, sats, t0, 0.0, float(truth.t[-1]), step=5.0)
    t_cache = time.perf_counter() - t
    m = 5000
    t = time.perf_counter()
    for k in range(m):
        predict_epoch_l(cache, frame, truth.t[k], truth.r_l[k], truth.v_l[k], truth.a_l[k])
    t_ep = time.perf_counter() - t
    print(f"SatelliteCache build {t_cache:.3f} s; predict_epoch_l: {1e3 * t_ep / m:.3f} ms per "
          f"epoch (12 sats) -> {t_ep / m * n:.0f} s for the flight at 100 Hz")

    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        write_observations_parquet(tb, Path(d) / "obs.parquet")
        t_pq = time.perf_counter() - t
        size = (Path(d) / "obs.parquet").stat().st_size
    print(f"parquet: {n_meas} rows, {size / 1e6:.1f} MB in {t_pq:.2f} s")


if __name__ == "__main__":
    main(profile="--profile" in sys.argv)
