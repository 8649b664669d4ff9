"""Speed of the paper's 38-state tightly coupled filter (not a test).

    .venv/bin/python benchmarks/bench_filter.py [--repeat 3] [--scenario paper]

* Whole filter: the 'paper' scenario (800 s ballistic flight, 200 Hz IMU, 100 Hz
  pseudorange + pseudorange rate, closed loop, 'paper38' layout, launch frame,
  covariance propagated at 100 Hz). The simulation (truth, IMU, GNSS observables) and
  the receiver preprocessing are done once, outside the timing; what is timed is one
  ``run_filter`` call (its Python set-up, the compiled loop, the output assembly), best
  of ``--repeat``, after an untimed warm-up on a 2 s segment (numba cache load).
  Real-time factor = flight duration / wall time. Target: >= 400x (<= 2 s).
* Micro-benchmarks of the two kernels that dominate it, on a 38-state P:
  ``propagate_cov`` with the paper layout's sparsity pattern of F
  (``error_model.sparsity_pattern(paper38, 'l')``) and an F built by ``build_F`` at a
  representative flight state, and ``batch_update`` with 20 scalars (10 satellites x
  pseudorange + rate, the 8 measured states pos/vel/clock). Each is timed two ways:
  inside a compiled loop (the cost in the engine) and called from Python (adds the
  numba dispatch overhead). The update loop restores P and x before each call; the
  cost of that copy is measured separately and subtracted.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np
from numba import njit

from deepnav.estimation import _kernels as K
from deepnav.estimation._kernels import batch_update as _upd
from deepnav.estimation._kernels import propagate_cov as _prop


def best_of(fn, repeat):
    ts, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), ts, out


@njit(cache=False)
def _loop_prop(n_iter, P, F, ptr, cols, T, qd, FP, tmp):
    for _ in range(n_iter):
        _prop(P, F, ptr, cols, T, qd, FP, tmp)


@njit(cache=False)
def _loop_update(n_iter, P0, P, x, aidx, Ha, nu, Rd, m, gate, res, s, ok):
    acc = 0.0
    for _ in range(n_iter):
        P[:, :] = P0
        x[:] = 0.0
        nis, _mk = _upd(P, x, aidx, Ha, nu, Rd, m, gate, res, s, ok)
        acc += nis
    return acc


@njit(cache=False)
def _loop_copy(n_iter, P0, P, x):
    acc = 0.0
    for _ in range(n_iter):
        P[:, :] = P0
        x[:] = 0.0
        acc += P[0, 0]
    return acc


def micro(repeat: int = 5, n_prop: int = 20000, n_upd: int = 20000) -> dict:
    from deepnav.estimation.error_model import build_F, sparsity_pattern
    from deepnav.estimation.layout import StateLayout
    L = StateLayout.preset("paper38")
    n = L.n
    ptr, cols = sparsity_pattern(L, "l")
    # representative state: 3 g thrust along body x, slow pitch-over, 6500 km from the centre
    C = np.eye(3)
    F = build_F(L, "l", C, np.array([29.4, 0.1, -0.2]), np.array([1e-3, -2e-2, 5e-4]),
                np.array([6.5e6, 1e5, 2e5]))
    rng = np.random.default_rng(3)
    A = rng.standard_normal((n, n)) * 0.1
    P0 = A @ A.T + np.diag(np.linspace(1.0, 10.0, n))
    T = 0.01
    qd = np.full(n, 1e-8)
    FP, tmp = np.zeros((n, n)), np.zeros((n, n))
    out = {"n": n, "nnz_F": int(ptr[-1]), "n_prop": n_prop, "n_upd": n_upd}
    P = P0.copy()
    _loop_prop(10, P, F, ptr, cols, T, qd, FP, tmp)
    t, _, _ = best_of(lambda: _loop_prop(n_prop, P, F, ptr, cols, T, qd, FP, tmp), repeat)
    out["prop_us"] = t / n_prop * 1e6
    assert np.isfinite(P).all()
    P = P0.copy()
    nn = min(n_prop, 5000)

    def py_prop():
        for _ in range(nn):
            K.propagate_cov(P, F, ptr, cols, T, qd, FP, tmp)
    t, _, _ = best_of(py_prop, repeat)
    out["prop_py_us"] = t / nn * 1e6

    # 20 scalars: 10 satellites, pr rows [u, 0, 1, 0], prr rows [hr, kf u, 0, 1]
    m = 20
    aidx = np.array([L.start("pos") + i for i in range(3)] + [L.start("vel") + i for i in range(3)]
                    + [L.start("clock"), L.start("clock") + 1], dtype=np.int64)
    Ha = np.zeros((m, 8))
    nu = np.zeros(m)
    Rd = np.zeros(m)
    for s in range(10):
        u = rng.standard_normal(3)
        u /= np.linalg.norm(u)
        Ha[2 * s, 0:3] = u
        Ha[2 * s, 6] = 1.0
        Rd[2 * s] = 3.33 ** 2
        nu[2 * s] = rng.standard_normal() * 3.0
        Ha[2 * s + 1, 0:3] = rng.standard_normal(3) * 1e-4
        Ha[2 * s + 1, 3:6] = u
        Ha[2 * s + 1, 7] = 1.0
        Rd[2 * s + 1] = 0.1 ** 2
        nu[2 * s + 1] = rng.standard_normal() * 0.1
    P = P0.copy()
    x = np.zeros(n)
    res, s_, ok = np.empty(m), np.empty(m), np.zeros(m, np.bool_)
    args = (aidx, Ha, nu, Rd, m, 25.0, res, s_, ok)
    _loop_update(10, P0, P, x, *args)
    _loop_copy(10, P0, P, x)
    t_u, _, _ = best_of(lambda: _loop_update(n_upd, P0, P, x, *args), repeat)
    t_c, _, _ = best_of(lambda: _loop_copy(n_upd, P0, P, x), repeat)
    out["upd_us"] = (t_u - t_c) / n_upd * 1e6
    out["copy_us"] = t_c / n_upd * 1e6
    out["upd_accepted"] = int(ok.sum())

    def py_upd():
        for _ in range(nn):
            P[:, :] = P0
            x[:] = 0.0
            K.batch_update(P, x, *args)
    t, _, _ = best_of(py_upd, repeat)
    out["upd_py_us"] = t / nn * 1e6 - out["copy_us"]
    return out


def _warm(sc):
    from deepnav import pipeline as Pl
    d = 2.0
    s2 = dataclasses.replace(sc, duration=d, ballistic=dataclasses.replace(sc.ballistic, duration=d))
    sim = Pl.simulate(s2, 0)
    ep = Pl.receiver_epochs(sim)
    init = Pl.initial_state(sim, Pl.seed_streams(0)["init"], ep)
    Pl.run_filter(sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, s2.filter, s2.imu, ep)


def whole(repeat: int = 3, scenario: str = "paper") -> dict:
    from deepnav import pipeline as Pl
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario(scenario)
    out = {"load_before": os.getloadavg()}
    t0 = time.perf_counter()
    _warm(sc)
    out["warm_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim = Pl.simulate(sc)
    ep = Pl.receiver_epochs(sim)
    init = Pl.initial_state(sim, Pl.seed_streams(sc.seed)["init"], ep)
    out["sim_s"] = time.perf_counter() - t0
    args = (sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, sc.filter, sc.imu, ep)
    out["filter_s"], out["filter_all"], res = best_of(lambda: Pl.run_filter(*args), repeat)
    N = sim.imu.dtheta_b.shape[0]
    dur = N * sim.truth.dt
    ok = ep.ok
    out.update(n_imu=N, duration=dur, imu_hz=1 / sim.truth.dt, n_epochs=int(ep.idx.size),
               gnss_hz=ep.idx.size / dur, sats_mean=float(ok.sum(1).mean()), sats_max=int(ok.sum(1).max()),
               n_scalars=int(res.nmeas.sum()), n_states=sc.filter.layout.n, frame=sc.filter.frame,
               cov_hz=sc.filter.cov_rate_hz, rtf=dur / out["filter_s"])
    err = Pl.compute_errors(sim, res)
    out["pos_err_final_m"] = float(np.linalg.norm(err["pos"][-1]))
    out["load_after"] = os.getloadavg()
    return out


def report_whole(r):
    la = lambda x: "/".join(f"{v:.2f}" for v in x)
    print(f"38-state tight filter, {r['duration']:.0f} s flight: {r['n_imu']} IMU samples at {r['imu_hz']:.0f} Hz, "
          f"{r['n_epochs']} GNSS epochs ({r['gnss_hz']:.0f} Hz), {r['sats_mean']:.1f} satellites on average "
          f"(max {r['sats_max']}), {r['n_scalars']} accepted scalars; frame '{r['frame']}', n = {r['n_states']}, "
          f"covariance at {r['cov_hz']:.0f} Hz")
    print(f"  load avg before {la(r['load_before'])}, after {la(r['load_after'])}; warm-up {r['warm_s']:.1f} s, "
          f"simulation + preprocessing (untimed) {r['sim_s']:.1f} s")
    print(f"  run_filter: best {r['filter_s']:.2f} s (all: {', '.join(f'{t:.2f}' for t in r['filter_all'])}) -> "
          f"real-time factor {r['rtf']:.0f}x; target >= 400x: {'met' if r['rtf'] >= 400 else 'NOT met'}; "
          f"final |dr| {r['pos_err_final_m']:.2f} m")


def report_micro(r):
    print(f"kernels on a {r['n']}-state P (F pattern: {r['nnz_F']} non-zeros of {r['n'] ** 2}):")
    print(f"  propagate_cov           {r['prop_us']:7.2f} us in a compiled loop, {r['prop_py_us']:7.2f} us per Python call")
    print(f"  batch_update (20 meas.) {r['upd_us']:7.2f} us in a compiled loop, {r['upd_py_us']:7.2f} us per Python call "
          f"(P restore {r['copy_us']:.2f} us subtracted; {r['upd_accepted']} of 20 accepted)")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--skip-whole", action="store_true")
    a = ap.parse_args(argv)
    if not a.skip_whole:
        report_whole(whole(a.repeat, a.scenario))
    report_micro(micro(max(a.repeat, 5)))


if __name__ == "__main__":
    main()
