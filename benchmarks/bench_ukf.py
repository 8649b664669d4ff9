"""EKF vs UKF on the paper's scenario: claim metrics and wall time per run.

    .venv/bin/python benchmarks/bench_ukf.py [--seeds 1 2 3] [--alpha 1 --beta 2 --kappa 0]
                                             [--init-scale 10]

For each seed: one simulation, then the compiled EKF (engine.run_filter) and the
compiled UKF (estimation.ukf.run_ukf) on the same increments, epochs and initial
state. Prints per-claim the worst (max over seeds) error and 3-sigma of each filter,
the per-seed differences UKF - EKF, and the wall time of each filter run (the numba
compilation is excluded: both filters are warmed on a 2 s segment first).
``--init-scale`` multiplies the initial position, velocity and attitude sigmas (both the
drawn initial errors and the filters' P0): the regime where sigma-point filters are
said to help (the paper's refs to Julier/Uhlmann and Wendel et al.).
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from deepnav.analysis.claims import CLAIMS
from deepnav.analysis.filter_compare import compare_ekf_ukf
from deepnav.estimation.ukf import UkfConfig, run_ukf
from deepnav.scenarios.config import load_scenario


def _warm(sc, ukf):
    from deepnav import pipeline as P
    d = 2.0
    s2 = dataclasses.replace(sc, duration=d, ballistic=dataclasses.replace(sc.ballistic, duration=d))
    sim = P.simulate(s2, 0)
    ep = P.receiver_epochs(sim)
    init = P.initial_state(sim, P.seed_streams(0)["init"], ep)
    args = (sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, s2.filter, s2.imu, ep)
    P.run_filter(*args)
    run_ukf(*args, ukf=ukf)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--alpha", type=float, default=1.0)
    ap.add_argument("--beta", type=float, default=2.0)
    ap.add_argument("--kappa", type=float, default=0.0)
    ap.add_argument("--init-scale", type=float, default=1.0,
                    help="multiply the initial position/velocity/attitude sigmas (drawn errors and P0)")
    a = ap.parse_args(argv)
    sc = load_scenario(a.scenario)
    if a.init_scale != 1.0:
        f = a.init_scale
        fc = sc.filter
        sc = dataclasses.replace(sc, filter=dataclasses.replace(
            fc, pos_sigma=fc.pos_sigma * f, vel_sigma=fc.vel_sigma * f,
            att_sigma=tuple(float(x) * f for x in fc.att_sigma)))
    ukf = UkfConfig(a.alpha, a.beta, a.kappa)
    t0 = time.perf_counter()
    _warm(sc, ukf)
    print(f"warm-up (compile or cache load): {time.perf_counter() - t0:.1f} s")
    out = compare_ekf_ukf(sc, a.seeds, ukf)
    print(f"\nscenario {sc.name!r}, {sc.duration:.0f} s, {sc.filter.layout.n} states, seeds {a.seeds}, "
          f"UT alpha={a.alpha} beta={a.beta} kappa={a.kappa}, initial nav sigmas x {a.init_scale}")
    print("claim metrics: max over seeds of (max |error| in window) and of the filter's 3-sigma")
    hdr = f"{'claim':<22}{'bound':>12}{'EKF err':>12}{'UKF err':>12}{'EKF 3sig':>12}{'UKF 3sig':>12}  unit"
    print(hdr)
    print("-" * len(hdr))
    for c in CLAIMS:
        ve = [m[c.key][0] for m in out["claims"]["ekf"]]
        vu = [m[c.key][0] for m in out["claims"]["ukf"]]
        se = [m[c.key][1] for m in out["claims"]["ekf"]]
        su = [m[c.key][1] for m in out["claims"]["ukf"]]
        f = c.scale
        print(f"{c.key:<22}{c.bound:>12.3g}{max(ve) * f:>12.4g}{max(vu) * f:>12.4g}"
              f"{max(se) * f:>12.4g}{max(su) * f:>12.4g}  {c.unit}")
    print("\nper seed: claim errors (display units), EKF / UKF")
    for i, s in enumerate(a.seeds):
        parts = [f"{c.key}={out['claims']['ekf'][i][c.key][0] * c.scale:.3g}/"
                 f"{out['claims']['ukf'][i][c.key][0] * c.scale:.3g}" for c in CLAIMS]
        print(f"  seed {s}: " + ", ".join(parts))
    print("\nper seed: largest |UKF - EKF| over the run, final sigma ratios UKF/EKF, wall time")
    print(f"{'seed':>5}{'pos m':>10}{'vel m/s':>10}{'att arcmin':>12}{'sig pos':>9}{'sig yaw':>9}"
          f"{'EKF s':>8}{'UKF s':>8}{'UKF cpu':>8}{'jitter':>8}")
    for i, s in enumerate(a.seeds):
        d = out["diff"][i]
        st = out["ukf_stats"][i]
        print(f"{s:>5}{d['pos_m']:>10.3g}{d['vel_m_s']:>10.3g}{d['att_rad'] * 180 / np.pi * 60:>12.3g}"
              f"{d['sig_pos_ratio']:>9.4f}{d['sig_yaw_ratio']:>9.4f}"
              f"{out['wall_s']['ekf'][i]:>8.1f}{out['wall_s']['ukf'][i]:>8.1f}{st.cpu_s:>8.1f}{st.n_jitter:>8d}")


if __name__ == "__main__":
    main()
