"""Speed of the covariance-only flight evaluation against the full filter (not a test).

    .venv/bin/python benchmarks/bench_design.py [--repeat 3] [--span 800]

Per flight of the paper preset over ``--span`` s, in this process, best of ``--repeat``
after an untimed warm-up (numba cache load):

* full filter: ``simulate`` (truth, IMU, GNSS observables) + receiver preprocessing +
  ``run_filter`` (what evaluating a candidate trajectory with the filter costs), and
  ``run_filter`` alone (simulation done once, outside the timing);
* covariance-only, exact: the same recursion at 100 Hz along the truth, every epoch
  (``covariance_flight`` on ``linearization_from_truth`` + ``geometry_from_epochs``);
* covariance-only, design path: ``DesignProblem.evaluate_params`` at ``dt`` = 0.5 s
  (fast RK4 flight, visibility from the precomputed constellation, one update per step
  standing for 50 receiver epochs, limits and impact check included), and at 0.2 s.

Ratios are printed against both full-filter figures; the machine load (``os.getloadavg``)
is printed with them, since other jobs share the two cores.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np


def best_of(fn, repeat):
    ts = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), out


def run(repeat: int = 3, span: float = 800.0) -> dict:
    from deepnav import pipeline
    from deepnav.analysis import covariance_only as co
    from deepnav.analysis.design import DesignProblem, Target
    from deepnav.estimation.engine import run_filter
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, duration=span, ballistic=dataclasses.replace(sc.ballistic, duration=span))
    targets = (Target("s_x", 100.0, 2e-5), Target("k2_x", 100.0, 1e-7), Target("b_x", span, 1e-4))

    def full():
        sim = pipeline.simulate(sc)
        ep = pipeline.receiver_epochs(sim)
        init = pipeline.initial_state(sim, pipeline.seed_streams(sc.seed)["init"], ep)
        return sim, ep, init, run_filter(sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init,
                                         sc.filter, sc.imu, ep)
    pipeline._truth_cached.cache_clear()
    sim, ep, init, res = full()          # warm-up
    out = {"span_s": span, "load_before": os.getloadavg()[0]}

    def full_cold():
        pipeline._truth_cached.cache_clear()
        return full()
    out["full_simulate_filter_s"], _ = best_of(full_cold, repeat)
    out["filter_only_s"], res = best_of(lambda: run_filter(sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b,
                                                           sim.truth.dt, init, sc.filter, sc.imu, ep), repeat)
    lin = co.linearization_from_truth(sim.truth, 2)
    geo = co.geometry_from_epochs(ep, 2)
    co.covariance_flight(lin, geo, sc.filter, sc.imu, sim.truth.frame)
    out["cov_exact_s"], cr = best_of(lambda: co.covariance_flight(lin, geo, sc.filter, sc.imu, sim.truth.frame),
                                     repeat)
    for dt in (0.5, 0.2):
        prob = DesignProblem(sc, targets=targets, dt=dt)
        prob.evaluate_params(sc.ballistic)
        t, m = best_of(lambda: prob.evaluate_params(sc.ballistic), repeat)
        out[f"cov_design_dt{dt:g}_s"] = t
        out[f"cov_design_dt{dt:g}_s_x_3sigma_100s"] = m["s_x_3sigma_100s"]
    j = np.searchsorted(res.t, 100.0)
    out["filter_s_x_3sigma_100s"] = float(3 * res.sigma[j, sc.filter.layout.labels.index("s_x")])
    out["cov_exact_s_x_3sigma_100s"] = cr.sigma3_at("s_x", 100.0)
    out["load_after"] = os.getloadavg()[0]
    return out


def report(o: dict) -> None:
    print(f"per flight of {o['span_s']:.0f} s (paper preset), best of repeats; load {o['load_before']:.1f} -> "
          f"{o['load_after']:.1f}")
    rows = [("full: simulate + receiver + filter", o["full_simulate_filter_s"]),
            ("full: run_filter alone", o["filter_only_s"]),
            ("covariance-only, exact (100 Hz, every epoch)", o["cov_exact_s"]),
            ("covariance-only, design path dt = 0.2 s", o["cov_design_dt0.2_s"]),
            ("covariance-only, design path dt = 0.5 s", o["cov_design_dt0.5_s"])]
    for name, t in rows:
        print(f"  {name:48s} {t * 1e3:9.1f} ms   x{o['full_simulate_filter_s'] / t:7.1f} vs full, "
              f"x{o['filter_only_s'] / t:6.1f} vs filter alone")
    print(f"  s_x 3-sigma at 100 s: filter {o['filter_s_x_3sigma_100s']:.4g}, exact {o['cov_exact_s_x_3sigma_100s']:.4g}, "
          f"dt 0.2 {o['cov_design_dt0.2_s_x_3sigma_100s']:.4g}, dt 0.5 {o['cov_design_dt0.5_s_x_3sigma_100s']:.4g}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--span", type=float, default=800.0)
    a = ap.parse_args()
    report(run(a.repeat, a.span))
