"""Same-run speed comparison of ``run_filter`` (not a test): another revision of the
package against the working tree, in one process, interleaved, on the whole-filter case
of ``bench_filter.py`` (the 'paper' flight, 800 s, 38 states, 100 Hz tight).

    git archive 28f8076 src | tar -x -C /tmp/rev       # the revision to compare with
    PYTHONPATH=src .venv/bin/python benchmarks/bench_filter_compare.py /tmp/rev/src/deepnav [--repeat 9]

The other tree is copied under the name ``deepnav_old`` (relative imports: its engine is
self-contained) into a temporary folder; both filters get the same simulated inputs
(each rebuilt with its own dataclasses) and must give bit-identical outputs. Prints the
best and median wall times and ``ratio = old / new`` (>= 1: the working tree is faster).
The machine's load moves single runs by 10-30 %: use many repeats and read both ratios.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import tempfile
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("old_pkg", help="path of the other revision's src/deepnav folder")
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--scenario", default="paper")
    a = ap.parse_args(argv)
    tmp = tempfile.mkdtemp(prefix="deepnav_old_")
    shutil.copytree(a.old_pkg, os.path.join(tmp, "deepnav_old"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    sys.path.insert(0, tmp)
    import deepnav_old.estimation.engine as E_old
    import deepnav_old.estimation.layout as L_old

    from deepnav import pipeline as Pl
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario(a.scenario)
    sim = Pl.simulate(sc)
    ep = Pl.receiver_epochs(sim)
    init = Pl.initial_state(sim, Pl.seed_streams(sc.seed)["init"], ep)
    base = (sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt)
    new = base + (init, sc.filter, sc.imu, ep)
    def fields(o, cls=None):
        # the values of o's fields that the (older) class cls also has
        known = None if cls is None else {f.name for f in dataclasses.fields(cls)}
        return {f.name: getattr(o, f.name) for f in dataclasses.fields(o) if known is None or f.name in known}
    cfg_o = E_old.FilterConfig(**{k: v for k, v in fields(sc.filter, E_old.FilterConfig).items() if k != "layout"},
                               layout=L_old.StateLayout(sc.filter.layout.blocks))
    old = base + (E_old.NavInit(**fields(init, E_old.NavInit)), cfg_o, sc.imu,
                  E_old.GnssEpochs(**fields(ep, E_old.GnssEpochs)))
    fn = {"old": lambda: E_old.run_filter(*old), "new": lambda: Pl.run_filter(*new)}
    ro, rn = fn["old"](), fn["new"]()          # also the numba compilation / cache load
    assert np.array_equal(ro.r, rn.r) and np.array_equal(ro.sigma, rn.sigma)
    ts = {"old": [], "new": []}
    for i in range(a.repeat):
        for k in (("old", "new") if i % 2 == 0 else ("new", "old")):
            t0 = time.perf_counter()
            fn[k]()
            ts[k].append(time.perf_counter() - t0)
    bo, bn = min(ts["old"]), min(ts["new"])
    mo, mn = float(np.median(ts["old"])), float(np.median(ts["new"]))
    print(f"{a.scenario}: old best {bo:.3f} s median {mo:.3f} s; new best {bn:.3f} s median {mn:.3f} s; "
          f"ratio old/new {bo / bn:.3f} (best), {mo / mn:.3f} (median); outputs bit-identical")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
