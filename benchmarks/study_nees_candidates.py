"""Issue 24: where does the instrument NEES above its band come from? (docs/excitation_design.md
section 7). Per-block NEES (navigation 9, accelerometer 15, gyro 12, instruments 27) of a
seeded campaign, its value at t = 0 (the truth's draw), and controlled variants of the
candidates, run on the same seeds so that each variant is compared run by run.

    python benchmarks/study_nees_candidates.py campaign SCENARIO RUNS VARIANT OUT.npz
    python benchmarks/study_nees_candidates.py compare BASE.npz VARIANT.npz [...]
    python benchmarks/study_nees_candidates.py draws SCENARIO RUNS [BASE_SEED]
    python benchmarks/study_nees_candidates.py strapdown

VARIANT (one per campaign):
  base     the scenario as it is
  cov200   the filter's covariance propagated at 200 Hz (the IMU rate) instead of 100 Hz
  nok2     k2 negligible in truth and filter (its 3-sigma x 1e-9; the same random draws)
  reset    the closed-loop reset's covariance transform P <- G P G^T, G = I + [phi_hat x]/2
           on the attitude rows, before each feedback (a copy of the engine loop with that
           one call added, compiled at run time; the engine itself is unchanged)
  att0.1   initial attitude errors and their sigmas x 0.1 (linearization about a 40' yaw)
  nonoise  the truth IMU without ARW/VRW, the filter still assuming them (sensitivity)

``draws``: the instrument NEES at t = 0 of each seed computed from the truth's draw alone
(no simulation): the per-block means over the campaign and their bands. ``strapdown``:
the exact truth increments through the engine's INS (no error, no noise, open loop) on
both presets: the algorithm's own drift (coning, sculling, integration).

Each 100-run campaign takes 5-8 min on one core (``nice -n 10``, one process).
"""
from __future__ import annotations

import dataclasses
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from deepnav import pipeline as P
from deepnav.analysis.consistency import chi2_bounds, error_state, nees, prior_adjusted_mean
from deepnav.scenarios.config import load_scenario

BLOCKS = (("nav", 9), ("acc", 15), ("gyr", 12), ("ins", 27))


def _reset_kernel():
    """The engine loop with ``reset_cov(P, x, iatt)`` before its feedback (variant reset)."""
    import deepnav.estimation._kernels as K
    src = Path(K.__file__).read_text()
    body = src[src.index("@njit(cache=True)\ndef run_filter"):]
    body = body.replace("@njit(cache=True)\ndef run_filter", "@njit(cache=False)\ndef run_filter")
    call = "                feedback_step(q, v, r, clk, p, isb, Gh, x, pidx, ipos, ivel, iatt, iclk, isb_s, igg, Ag, Aa)"
    if body.count(call) != 1:
        raise RuntimeError("study: the engine loop's feedback call has changed; update the reset variant")
    body = body.replace(call, "                reset_cov(P, x, iatt)\n" + call)
    head = '''import numpy as np
from numba import njit
from deepnav.estimation._kernels import *  # noqa
from deepnav.estimation._kernels import (comp_mats, make_work, nominal_step, covariance_step, antenna_point,
    tight_rows, tdcp_rows, batch_update, loose_whitened_rows, loose_whitened_antenna_rows, loose_diag_rows,
    store_innovations, constraint_updates, clone_feedback, feedback_step, record_nominal, clone_step, store_output)
from deepnav.estimation._slots import *  # noqa


@njit(cache=False)
def reset_cov(P, x, iatt):
    # C_hat = (I - [phi x]) C, reset C <- exp([phi_hat x]) C_hat: the new error is
    # phi' = (phi - phi_hat) + phi_hat x (phi - phi_hat) / 2, i.e. G = I + [phi_hat x] / 2
    n = P.shape[0]
    a0, a1, a2 = 0.5 * x[iatt], 0.5 * x[iatt + 1], 0.5 * x[iatt + 2]
    G = np.eye(3)
    G[0, 1], G[0, 2], G[1, 0], G[1, 2], G[2, 0], G[2, 1] = -a2, a1, a2, -a0, -a1, a0
    R = np.empty((3, n))
    for i in range(3):
        for j in range(n):
            R[i, j] = G[i, 0] * P[iatt, j] + G[i, 1] * P[iatt + 1, j] + G[i, 2] * P[iatt + 2, j]
    P[iatt:iatt + 3, :] = R
    for j in range(n):
        c0, c1, c2 = P[j, iatt], P[j, iatt + 1], P[j, iatt + 2]
        for i in range(3):
            P[j, iatt + i] = c0 * G[i, 0] + c1 * G[i, 1] + c2 * G[i, 2]


'''
    path = Path(tempfile.mkdtemp()) / "reset_kernel.py"
    path.write_text(head + body)
    spec = importlib.util.spec_from_file_location("reset_kernel", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    K.run_filter = mod.run_filter          # engine.FilterSession.advance calls K.run_filter


def variant(sc, v: str):
    spec = sc.imu
    if v == "base":
        return sc
    if v == "cov200":
        return dataclasses.replace(sc, filter=dataclasses.replace(sc.filter, cov_rate_hz=200.0))
    if v == "nok2":
        return dataclasses.replace(sc, imu=dataclasses.replace(spec, accel_k2=spec.accel_k2 * 1e-9))
    if v == "reset":
        _reset_kernel()
        return sc
    if v == "att0.1":
        return dataclasses.replace(sc, filter=dataclasses.replace(
            sc.filter, att_sigma=tuple(np.asarray(sc.filter.att_sigma) * 0.1)))
    if v == "nonoise":
        tu = dataclasses.replace(sc.tuning, spec=spec)          # the filter keeps the noise model
        return dataclasses.replace(sc, imu=dataclasses.replace(spec, arw=0.0, vrw=0.0), tuning=tu)
    raise SystemExit(f"unknown variant {v!r}")


def campaign(scn: str, runs: int, v: str, out: str):
    sc = variant(load_scenario(scn), v)
    acc = {k: [] for k, _ in BLOCKS}
    seeds, t, t0 = [], None, time.time()
    for i in range(runs):
        seed = sc.seed + i
        sim = P.simulate(sc, seed)
        res, _ = P.estimate(sim, seed)
        err = P.compute_errors(sim, res)
        e = error_state(err, res, res.P_idx)
        L = res.layout
        pi = np.asarray(L.param_index)
        ia, ig = pi[:15][pi[:15] >= 0], pi[15:27][pi[15:27] >= 0]
        idx = {"nav": np.r_[L.pos, L.vel, L.att], "acc": ia, "gyr": ig, "ins": np.r_[ia, ig]}
        for k, _ in BLOCKS:
            acc[k].append(nees(e, res.P_hist, idx[k]))
        seeds.append(seed)
        t = res.P_idx * sim.truth.dt
        if (i + 1) % 10 == 0:
            print(f"{scn} {v}: {i + 1}/{runs} runs, {time.time() - t0:.0f} s", flush=True)
    T = min(len(a) for a in acc["nav"])
    arr = {k: np.stack([a[:T] for a in acc[k]]) for k in acc}
    np.savez(out, t=t[:T], seed=np.array(seeds), **arr)
    report(arr, runs, f"{scn} {v}")


def report(arr, n, title):
    print(f"{title}: {n} runs")
    for k, dof in BLOCKS:
        X = arr[k]
        y = X.mean(axis=1)
        lo, hi = chi2_bounds(dof, n)
        d = y - X[:, 0]
        a, se, b = prior_adjusted_mean(X[:, 0], y, dof)
        print(f"  {k} ({dof} dof): t=0 {X[:, 0].mean():6.2f}  time-mean {y.mean():6.2f}  band {lo:.2f}-{hi:.2f}  "
              f"change {d.mean():+.2f} +- {d.std(ddof=1) / np.sqrt(n):.2f}  adjusted {a:.2f} +- {se:.2f} "
              f"(beta {b:.2f})")


def compare(base: str, others):
    B = np.load(base)
    report(B, B["nav"].shape[0], base)
    for f in others:
        D = np.load(f)
        if not np.array_equal(D["seed"], B["seed"]):
            raise SystemExit(f"{f}: not the seeds of {base}")
        n = D["nav"].shape[0]
        report(D, n, f)
        for k, dof in BLOCKS:
            T = min(D[k].shape[1], B[k].shape[1])
            d = D[k][:, :T].mean(1) - B[k][:, :T].mean(1)
            print(f"    {k}: variant - base, run by run: {d.mean():+.3f} +- {d.std(ddof=1) / np.sqrt(n):.3f}")


def draws(scn: str, runs: int, base_seed: int | None):
    from deepnav.imu import draw_errors
    sc = load_scenario(scn)
    s0 = sc.seed if base_seed is None else base_seed
    sig = sc.imu.sigma_vector()
    z2 = np.array([(draw_errors(sc.imu, P.seed_streams(s0 + i)["imu_errors"]).vector / sig) ** 2
                   for i in range(runs)])
    for name, sl, dof in (("accelerometer", slice(0, 15), 15), ("gyro", slice(15, 27), 12),
                          ("instruments", slice(0, 27), 27)):
        lo, hi = chi2_bounds(dof, runs)
        print(f"{scn} seeds {s0}-{s0 + runs - 1}: {name} NEES of the draw {z2[:, sl].sum(1).mean():.2f} "
              f"(band {lo:.2f}-{hi:.2f})")


def strapdown():
    from deepnav.attitude import dcm_to_rotvec
    from deepnav.estimation.engine import NavInit, run_filter
    for scn in ("paper", "paper-excited"):
        sc = load_scenario(scn)
        tr = P.make_truth(sc)
        res = run_filter(tr.frame, tr.dtheta_b, tr.dv_b, tr.dt, NavInit(tr.C_lb[0], tr.v_l[0], tr.r_l[0]),
                         sc.filter, sc.imu, None)
        j = res.out_idx
        dr = np.linalg.norm(res.r - tr.r_l[j], axis=1)[-1]
        dv = np.linalg.norm(res.v - tr.v_l[j], axis=1)[-1]
        da = np.linalg.norm(dcm_to_rotvec(res.C_nb @ np.swapaxes(tr.C_lb[j], 1, 2)), axis=1)[-1]
        print(f"{scn}: exact increments, open loop, t = {res.t[-1]:.0f} s: |dr| {dr:.2e} m, |dv| {dv:.2e} m/s, "
              f"|phi| {da:.2e} rad")


def main(argv):
    if not argv:
        print(__doc__)
        return 2
    if argv[0] == "campaign" and len(argv) == 5:
        campaign(argv[1], int(argv[2]), argv[3], argv[4])
    elif argv[0] == "compare" and len(argv) >= 2:
        compare(argv[1], argv[2:])
    elif argv[0] == "draws" and len(argv) in (3, 4):
        draws(argv[1], int(argv[2]), int(argv[3]) if len(argv) == 4 else None)
    elif argv[0] == "strapdown":
        strapdown()
    else:
        print(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
