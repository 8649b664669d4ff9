"""Strapdown throughput on the 800 s ballistic truth (not a test).

    .venv/bin/python benchmarks/bench_strapdown.py [--repeat 5]

Measures, in one process on one core (numba kernels are single-threaded):

* generation of the truth (``ballistic_truth()``, 800 s at 200 Hz) and of the IMU
  output (``draw_errors`` + ``simulate_imu`` with the paper's IMU grade);
* ``strapdown_l`` (launch-inertial) and ``strapdown_e`` (ECEF) over the exact truth
  increments, compiled and warm (one untimed call first), best of ``--repeat``.

Throughput = number of IMU intervals / best wall time. The wrapper overhead (input
checks, allocation of the (N+1) output arrays, the quaternion of C0) is included, so
this is what a user calling the public function sees. Target: > 2 M samples/s.
As a sanity check the final position error against the truth is printed (exact
increments, so it measures the integration error of the algorithm, not sensor errors).
"""
from __future__ import annotations

import argparse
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
    return min(ts), ts, out


def load():
    return os.getloadavg()


def run(repeat: int = 5) -> dict:
    from deepnav.imu import draw_errors, simulate_imu
    from deepnav.ins.strapdown import strapdown_e, strapdown_l
    from deepnav.scenarios.config import load_scenario
    from deepnav.trajectory.ballistic import ballistic_truth

    res = {"load_before": load()}
    t0 = time.perf_counter()
    tr = ballistic_truth()
    res["truth_first_s"] = time.perf_counter() - t0
    res["truth_s"], res["truth_all"], tr = best_of(ballistic_truth, max(1, min(repeat, 3)))
    n = tr.dtheta_b.shape[0]
    res["n"] = n
    res["duration_s"] = float(tr.t[-1] - tr.t[0])
    res["rate_hz"] = 1.0 / tr.dt

    spec = load_scenario("paper").imu

    def imu():
        g = np.random.default_rng(1)
        err = draw_errors(spec, g)
        return simulate_imu(tr.t[1:], tr.dtheta_b, tr.dv_b, tr.dt, spec, err, g)
    imu()
    res["imu_s"], res["imu_all"], _ = best_of(imu, max(1, min(repeat, 3)))

    fr = tr.frame
    run_l = lambda: strapdown_l(fr, tr.C_lb[0], tr.v_l[0], tr.r_l[0], tr.dtheta_b, tr.dv_b, tr.dt)
    t0 = time.perf_counter()
    nav = run_l()
    res["l_first_s"] = time.perf_counter() - t0
    res["l_s"], res["l_all"], nav = best_of(run_l, repeat)
    res["l_pos_err_m"] = float(np.linalg.norm(nav.r[-1] - tr.r_l[-1]))

    r_e, v_e, C_eb = tr.ecef()
    run_e = lambda: strapdown_e(C_eb[0], v_e[0], r_e[0], tr.dtheta_b, tr.dv_b, tr.dt)
    t0 = time.perf_counter()
    nav = run_e()
    res["e_first_s"] = time.perf_counter() - t0
    res["e_s"], res["e_all"], nav = best_of(run_e, repeat)
    res["e_pos_err_m"] = float(np.linalg.norm(nav.r[-1] - r_e[-1]))
    res["l_rate"] = n / res["l_s"]
    res["e_rate"] = n / res["e_s"]
    res["load_after"] = load()
    return res


def report(r: dict) -> None:
    la = lambda x: "/".join(f"{v:.2f}" for v in x)
    print(f"strapdown benchmark: {r['n']} intervals ({r['duration_s']:.0f} s at {r['rate_hz']:.0f} Hz); "
          f"load avg before {la(r['load_before'])}, after {la(r['load_after'])}")
    print(f"  truth generation    first {r['truth_first_s']:.2f} s, best {r['truth_s']:.2f} s "
          f"(all: {', '.join(f'{t:.2f}' for t in r['truth_all'])})")
    print(f"  IMU output          best {r['imu_s']:.3f} s")
    for fr, name in (("l", "launch frame"), ("e", "ECEF")):
        print(f"  strapdown_{fr} ({name:12s}) first {r[fr + '_first_s']:.3f} s, best {r[fr + '_s'] * 1e3:.1f} ms "
              f"-> {r[fr + '_rate'] / 1e6:.2f} M samples/s  (all: "
              f"{', '.join(f'{t * 1e3:.1f}' for t in r[fr + '_all'])} ms); final |dr| {r[fr + '_pos_err_m']:.3g} m")
    ok = min(r["l_rate"], r["e_rate"]) > 2e6
    print(f"  target > 2 M samples/s: {'met' if ok else 'NOT met'}")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    report(run(a.repeat))


if __name__ == "__main__":
    main()
