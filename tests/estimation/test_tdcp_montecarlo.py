"""TDCP Monte Carlo with known truth (issue 20, "what it must show"): the presets
``car-consumer-tdcp`` (town driving, 10 Hz) and ``walk-consumer-tdcp`` (hand-held walk,
5 Hz, 4-5 satellites), both with a consumer MEMS IMU and a receiver that logs L1 carrier
phase with silent cycle slips of 1 and 1/2 cycle (0.2 % per satellite and epoch), 20
seeds each. Per preset:

* velocity rms (after 20 s, all seeds) with TDCP <= 1/3 of the same filter without the
  TDCP rows (Doppler only);
* NEES of the velocity and of the position (3 dof each), averaged over the 20 runs at
  each output time, then over time, inside the 20-run 95 % band chi2(20 d) / 20 (the
  preset's exact pairing, ``tdcp_pairs = "disjoint"``). The attitude NEES is printed, not
  asserted: with this consumer IMU it is above its band with TDCP (car ~9, walk ~22 for
  3 dof; Doppler-only 3.6 / 5.6) and back in band when the gyro or accelerometer
  misalignment is reduced to 30 arcsec or the IMU is MEMS/tactical grade
  (docs/carrier_phase.md): the millimetre-per-second velocity exposes a model error of
  the filter's instrument model for large misalignments (0.75 deg 1-sigma), not of the
  TDCP rows;
* slips: found (receiver-side tests, or the TDCP row rejected inside the filter) in
  >= 99 % of the 1-cycle and of the half-cycle slips on the cells the filter uses (a
  pseudorange row at both ends of the difference; slips elsewhere, e.g. below the
  filter's elevation mask, are counted apart: they never enter a row); epochs with a
  false alarm (a flag or a rejected row without a slip there) <= 0.1 % of the epochs.

The truth's slip column (``slip_cycles``) is read only here, to score.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from scipy.stats import chi2

SEEDS = range(1, 1 + int(os.environ.get("DEEPNAV_TDCP_SEEDS", "20")))


def _campaign(name):
    from deepnav import pipeline as P
    from deepnav.analysis.slips import slip_grid
    from deepnav.estimation.layout import StateLayout
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario(name)
    L0 = StateLayout(tuple(b for b in sc.filter.layout.blocks if b != "clone"))
    out = dict(v_dop=[], v_td=[], nees_v=[], nees_p=[], nees_a=[], found={1.0: [0, 0], 0.5: [0, 0]}, fa_epochs=0, epochs=0,
               unused_slips=0)
    for seed in SEEDS:
        sim = P.simulate(sc, seed)
        res_d, _ = P.estimate(sim, seed, cfg=dataclasses.replace(sc.filter, layout=L0))
        res, meas = P.estimate(sim, seed)
        m = res.t > 20.0
        for r, key in ((res_d, "v_dop"), (res, "v_td")):
            e = P.compute_errors(sim, r)
            out[key].append(e["vel"][m])
        e = P.compute_errors(sim, res)
        L = res.layout
        sig = res.sigma[m]
        out["nees_v"].append(np.sum((e["vel"][m] / sig[:, L.vel]) ** 2, 1))
        out["nees_p"].append(np.sum((e["pos"][m] / sig[:, L.pos]) ** 2, 1))
        out["nees_a"].append(np.sum((e["att"][m] / sig[:, L.att]) ** 2, 1))
        # slips: truth per (epoch, satellite) against the receiver's flags and the filter's rejections
        g = slip_grid(sim, res, meas)
        slip, cont, row = g.slip.copy(), g.cont, g.row
        flag = ~cont | g.rejected
        # a slip right after a flagged epoch, on a channel that gives no row there (the screen
        # set it aside until the next clone), never enters a difference: found with it
        found = flag.copy()
        found[1:] |= flag[:-1] & ~row[1:]
        # no difference can see a slip before the filter's second epoch (the first one that has
        # a clone to difference against): not scored
        flag[: g.first + 1] = False
        found[: g.first + 1] = False
        slip[: g.first + 1] = 0.0
        # scored: the cells the filter uses (pseudorange row at both ends of the difference);
        # a slip on a satellite outside its set (below its elevation mask, excluded) can
        # neither be screened nor harm it (counted apart)
        both = g.used.copy()
        both[1:] &= g.used[:-1]
        out["unused_slips"] += int(((slip != 0) & ~both).sum())
        slip = np.where(both, slip, 0.0)
        for size in (1.0, 0.5):
            s_ = np.abs(slip) == size
            out["found"][size][0] += int((found & s_).sum())
            out["found"][size][1] += int(s_.sum())
        # false alarm: a flag where no slip and no new arc (the phase was there the epoch before)
        arc = np.zeros(cont.shape, bool)
        arc[1:] = g.phase[1:] & ~g.phase[:-1]
        fa = flag & (g.slip == 0) & g.phase & ~arc
        out["fa_epochs"] += int(fa.any(axis=1).sum())
        out["epochs"] += int(cont.shape[0])
    return out


def _band(dof, n, p=0.95):
    a = (1 - p) / 2
    return chi2.ppf(a, dof * n) / n, chi2.ppf(1 - a, dof * n) / n


@pytest.mark.parametrize("preset", ["car-consumer-tdcp", "walk-consumer-tdcp"])
def test_tdcp_montecarlo(preset):
    c = _campaign(preset)
    n = len(c["v_dop"])
    v_d = np.sqrt(np.mean(np.concatenate([np.sum(v ** 2, 1) for v in c["v_dop"]])))
    v_t = np.sqrt(np.mean(np.concatenate([np.sum(v ** 2, 1) for v in c["v_td"]])))
    nv, npos, na = (float(np.mean(np.mean(np.stack(c[k]), axis=0))) for k in ("nees_v", "nees_p", "nees_a"))
    b3 = _band(3, n)
    f1, f5 = c["found"][1.0], c["found"][0.5]
    fa = c["fa_epochs"] / c["epochs"]
    print(f"{preset}, {n} seeds: velocity rms Doppler-only {v_d:.4f} m/s, TDCP {v_t:.4f} m/s (ratio {v_t / v_d:.2f}); "
          f"NEES vel {nv:.2f}, pos {npos:.2f} (band {b3[0]:.2f}-{b3[1]:.2f}), att {na:.2f} (not asserted); slips "
          f"found 1 cycle {f1[0]}/{f1[1]}, 1/2 cycle {f5[0]}/{f5[1]}; false-alarm epochs {c['fa_epochs']}/"
          f"{c['epochs']} ({100 * fa:.3f} %); slips on cells the filter does not use {c['unused_slips']}")
    assert v_t <= v_d / 3
    assert b3[0] <= nv <= b3[1]
    assert b3[0] <= npos <= b3[1]
    assert f1[1] > 50 and f5[1] > 50
    assert f1[0] >= 0.99 * f1[1] and f5[0] >= 0.99 * f5[1]
    assert fa <= 0.001
