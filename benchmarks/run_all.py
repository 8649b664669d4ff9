"""Run the deepnav-only benchmarks and print a summary table (``make bench``).

    .venv/bin/python benchmarks/run_all.py [--repeat 5] [--quick]

Runs, in this process: the strapdown throughput (``bench_strapdown``), the 38-state
tight filter over the paper's 800 s flight and the kernel micro-benchmarks
(``bench_filter``), and one closed deep-coupling run (``bench_deep``: 12 channels at 1 kHz
with aiding and the 38-state filter over 800 s). The comparison with pyins (``bench_vs_pyins.py``) needs pyins
installed and is not run here. ``--quick`` skips the whole-filter and deep runs (which need the
simulation of the paper scenario). Timings on a shared machine are noisy: every
figure is the best of ``--repeat`` runs, and the load average is printed with it.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_deep
import bench_filter
import bench_strapdown


def _row(name, value, target, ok):
    mark = "" if ok is None else ("ok" if ok else "MISSED")
    return f"  {name:<52s} {value:>22s}   {target:<14s} {mark}"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="skip the whole-filter and deep runs")
    a = ap.parse_args(argv)
    la = lambda x: "/".join(f"{v:.2f}" for v in x)
    print(f"deepnav benchmarks on {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}; load avg {la(os.getloadavg())}")
    s = bench_strapdown.run(a.repeat)
    bench_strapdown.report(s)
    w = None
    if not a.quick:
        w = bench_filter.whole(a.repeat)
        bench_filter.report_whole(w)
    m = bench_filter.micro(a.repeat)
    bench_filter.report_micro(m)
    d = None
    if not a.quick:
        d = bench_deep.run()
        bench_deep.report(d)

    print()
    print(_row("benchmark", "figure (best)", "target", None).replace("  benchmark", "  benchmark", 1))
    print("  " + "-" * 100)
    print(_row("truth generation, ballistic 800 s @ 200 Hz", f"{s['truth_s']:.2f} s", "< 2 s", s["truth_s"] < 2))
    print(_row("IMU output (paper grade)", f"{s['imu_s'] * 1e3:.0f} ms", "", None))
    print(_row("strapdown_l (launch frame)", f"{s['l_rate'] / 1e6:.2f} M samples/s", "> 2 M/s", s["l_rate"] > 2e6))
    print(_row("strapdown_e (ECEF)", f"{s['e_rate'] / 1e6:.2f} M samples/s", "> 2 M/s", s["e_rate"] > 2e6))
    if w is not None:
        print(_row(f"38-state tight filter, {w['duration']:.0f} s flight (wall)", f"{w['filter_s']:.2f} s",
                   "<= 2 s", w["filter_s"] <= 2.0))
        print(_row("  real-time factor", f"{w['rtf']:.0f}x", ">= 400x", w["rtf"] >= 400))
    print(_row("propagate_cov, 38 states, paper sparsity", f"{m['prop_us']:.2f} us", "", None))
    print(_row("batch_update, 20 scalars, 38 states", f"{m['upd_us']:.2f} us", "", None))
    if d is not None:
        print(_row("deep loop, 12 ch @ 1 kHz + aiding + filter, 800 s", f"{d['loop_s']:.1f} s", "< 60 s",
                   d["loop_s"] < 60.0))
    print(f"  load avg at the end {la(os.getloadavg())}")


if __name__ == "__main__":
    main()
