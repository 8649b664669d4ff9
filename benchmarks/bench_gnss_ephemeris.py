"""Benchmark: RINEX navigation reading and broadcast satellite states.

Run: .venv/bin/python benchmarks/bench_gnss_ephemeris.py
Targets: reading brdc1820.10n (a day of GPS, 421 records) < 1 s; states of 32
satellites at 100 Hz over 800 s (32 x 80 000 epochs) < 1 s in total.
"""
from __future__ import annotations

import os
import time
import warnings
from pathlib import Path

import numpy as np

from deepnav.gnss.constellation import default_constellation
from deepnav.gnss.errors import EphemerisScreeningWarning
from deepnav.gnss.rinex_nav import read_rinex_nav
from deepnav.gnss.sp3 import read_sp3

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
BRDC = DATA / "orbits-2010-07-01" / "brdc1820.10n"
SP3 = DATA / "orbits-2010-07-01" / "igs15904.sp3"


def timed(fn, repeat=5):
    out, times = None, []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, times


def states(nav, sats, week, sow):
    n_valid = 0
    for s in sats:
        n_valid += int(nav.sat_state(s, week, sow).valid.sum())
    return n_valid


def main():
    sow_rel = np.arange(0.0, 800.0, 0.01)                    # 100 Hz x 800 s
    print(f"epochs per satellite: {sow_rel.size}")
    if BRDC.exists():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EphemerisScreeningWarning)
            nav, tr = timed(lambda: read_rinex_nav(BRDC))
            _, tr_ns = timed(lambda: read_rinex_nav(BRDC, screen=False))
        print(f"read {BRDC.name} ({len(nav)} records, screening on): first {tr[0]:.3f} s, "
              f"best {min(tr):.3f} s; without screening best {min(tr_ns):.3f} s  [target < 1 s]")
        sats = nav.satellites()                              # G01..G32
        sow = 360000.0 + sow_rel
        nv, ts = timed(lambda: states(nav, sats, 1590, sow), repeat=3)
        print(f"brdc1820: {len(sats)} satellites x {sow.size} epochs ({nv} valid states): "
              f"first {ts[0]:.3f} s, best {min(ts):.3f} s  [target < 1 s]")
    else:
        print(f"skipped real-file benchmarks: {BRDC} not found")
    nom = default_constellation(2300, 200000.0)
    sats = [f"G{k:02d}" for k in range(1, 25)] + [f"C{k:02d}" for k in range(19, 27)]
    sow = 200000.0 + sow_rel
    nv, ts = timed(lambda: states(nom, sats, 2300, sow), repeat=3)
    print(f"nominal: 32 satellites (24 GPS + 8 BDS MEO) x {sow.size} epochs ({nv} valid): "
          f"first {ts[0]:.3f} s, best {min(ts):.3f} s  [target < 1 s]")
    geo = ["C01", "C02", "C03", "C06", "C07", "C08"]
    nv, ts = timed(lambda: states(nom, geo, 2300, sow), repeat=3)
    print(f"nominal BDS GEO/IGSO: 6 satellites x {sow.size} epochs: best {min(ts):.3f} s")
    if SP3.exists():
        sp3 = read_sp3(SP3)
        q = 345600.0 + 3600.0 + np.arange(0.0, 800.0, 0.1)
        _, ts = timed(lambda: sp3.state("G05", 1590, q), repeat=3)
        print(f"SP3 Lagrange order 10 with velocity: {q.size} epochs, 1 satellite: "
              f"best {min(ts):.3f} s")


if __name__ == "__main__":
    main()
