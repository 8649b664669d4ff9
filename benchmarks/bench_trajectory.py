"""Speed of the truth generators (not a test). Run: .venv/bin/python benchmarks/bench_trajectory.py

Requirement: the 800 s ballistic truth with 200 Hz increments in < 2 s.
The first call in a fresh process also loads (or, the very first time, compiles
and caches) the numba kernels; both figures are printed.
"""
import time

import numpy as np


def _time(fn, repeat=3):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main():
    t0 = time.perf_counter()
    from deepnav.trajectory import ballistic_truth
    tr = ballistic_truth()
    first = time.perf_counter() - t0
    best = _time(ballistic_truth)
    print(f"ballistic_truth(800 s, 200 Hz): first call (import + numba load) {first:.2f} s, "
          f"best of 3 {best:.2f} s; {tr.n_samples} samples")
    m = tr.meta
    print(f"  peak {m['peak_g']:.2f} g, apogee {m['apogee_m'] / 1e3:.1f} km, burnout "
          f"{m['burnout_time']:.1f} s, max jerk {m['max_jerk']:.1f} m/s^3")
    try:
        from deepnav.trajectory import aircraft_demo_segments, segment_truth
    except ImportError:
        return
    segs, start = aircraft_demo_segments()
    best = _time(lambda: segment_truth(segs, *start, rate_hz=200.0))
    tr = segment_truth(segs, *start, rate_hz=200.0)
    print(f"segment_truth(aircraft demo, {tr.t[-1]:.0f} s, 200 Hz): best of 3 {best:.2f} s")
    np.asarray(tr.t)


if __name__ == "__main__":
    main()
