"""TDCP rows and the stochastic clone in the engine (issue 20, part 3).

* the row (``_epoch.tdcp_rows``) against the exact phase-difference model at a perturbed
  nominal: residual = H dx to second order (independent: plain numpy geometry);
* the clone step (``_steps.clone_step``) against ``J P J^T`` built in numpy, with a lever arm;
* simulation (walk-consumer preset, consumer IMU): the carrier phase synthesised here from
  the simulator's truth columns (range, clocks, atmosphere) with an integer ambiguity per
  satellite and 3 mm white noise: velocity rms with TDCP <= 1/3 of the Doppler-only
  filter's; a session advanced in chunks gives the one-call result; refusals by name.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deepnav.constants import C_LIGHT
from deepnav.estimation._epoch import tdcp_rows
from deepnav.estimation._steps import clone_step

LAM = C_LIGHT / 1575.42e6


def test_tdcp_row_is_the_linearised_phase_difference():
    rng = np.random.default_rng(3)
    M = 5
    r_true = np.array([-1288000.0, -4720000.0, 4080000.0])
    rc_true = r_true + np.array([1.1, -0.4, 0.3])
    sat = r_true + rng.normal(size=(M, 3)) * 1e7 + 2e7 * r_true / np.linalg.norm(r_true)
    sat_prev = sat - rng.normal(size=(M, 3)) * 3e3
    cdt, cdt_c = 123.4, 120.1
    dadr = np.linalg.norm(sat - r_true, axis=1) - np.linalg.norm(sat_prev - rc_true, axis=1) + cdt - cdt_c
    # error state (dr = r_hat - r; clock residual true - estimated)
    dr, drc = np.array([0.3, -0.2, 0.5]), np.array([-0.4, 0.1, 0.2])
    dcl, dclc = 0.7, -0.3
    r_a, clr = r_true + dr, rc_true + drc
    clk = np.array([cdt - dcl, 0.0])
    clc = np.array([cdt_c - dclc])
    na, ic0, cl_col = 12, 6, 8
    Ha = np.zeros((M, na))
    nu, R, slot = np.zeros(M), np.zeros(M), np.zeros(M, np.int64)
    ok = np.ones((1, M), np.bool_)
    mm = tdcp_rows(0, M, 0, ok, sat[None], sat_prev[None], dadr[None], np.full((1, M), 0.004), np.zeros(M, np.bool_),
                   clk, clr, clc, r_a, np.zeros(3), False, na, ic0, cl_col, Ha, nu, R, slot, np.zeros(3), np.zeros(3))
    assert mm == M
    x = np.zeros(na)
    x[0:3] = dr
    x[ic0] = dcl
    x[cl_col:cl_col + 3] = drc
    x[cl_col + 3] = dclc
    # second order: |dr|^2 / range ~ 1e-8 m
    np.testing.assert_allclose(nu, Ha @ x, atol=1e-6)
    np.testing.assert_allclose(R, 0.004 ** 2)
    assert np.all(slot == 2 * M + np.arange(M))


def test_clone_step_is_J_P_Jt_with_lever_arm():
    rng = np.random.default_rng(7)
    n = 17 + 4
    A = rng.normal(size=(n, n))
    P = A @ A.T
    ipos, iatt, iclk, icl = 0, 6, 15, 17
    a_n = np.array([0.3, -0.2, 0.5])
    ax = np.array([[0, -a_n[2], a_n[1]], [a_n[2], 0, -a_n[0]], [-a_n[1], a_n[0], 0]])
    T = np.zeros((4, n))
    T[0:3, ipos:ipos + 3] = np.eye(3)
    T[0:3, iatt:iatt + 3] = ax
    T[3, iclk] = 1.0
    J = np.eye(n)
    J[icl:icl + 4] = T
    expect = J @ P @ J.T
    P2, x, Phi = P.copy(), np.zeros(n), np.eye(n)
    clr, clc, clok = np.zeros(3), np.zeros(1), np.zeros(1)
    r_a = np.array([1.0, 2.0, 3.0])
    clone_step(P2, x, Phi, True, ipos, iatt, iclk, icl, a_n, True, r_a, np.array([5.0, 0.0]), clr, clc, clok,
               np.zeros((4, n)))
    np.testing.assert_allclose(P2, expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(Phi, J)           # the smoother's transition starts at J
    assert clok[0] == 1.0 and clc[0] == 5.0 and np.all(clr == r_a)


@pytest.fixture(scope="module")
def walk_sim():
    from deepnav import pipeline as P
    from deepnav.gnss.preprocess import dense_epochs
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario("walk-consumer")
    out = []
    for seed in (1, 2, 3):
        sim = P.simulate(sc, seed)
        c = sim.obs.columns
        sat = np.asarray(c["sat"])
        rng = np.random.default_rng(seed + 99)
        amb = {s: int(rng.integers(-10 ** 6, 10 ** 6)) for s in sorted(set(sat.tolist()))}
        adr = (np.asarray(c["range_m"]) + C_LIGHT * (np.asarray(c["rx_clk_s"]) - np.asarray(c["sat_clk_s"]))
               - np.asarray(c["iono_m"]) + np.asarray(c["tropo_m"]) + LAM * np.array([amb[s] for s in sat])
               + 0.003 * rng.standard_normal(sat.size))
        week0, sow, sats, pr, prr, k = dense_epochs(sim.obs)
        A = np.full(pr.shape, np.nan)
        ks = np.unique(np.asarray(c["k"]))
        A[np.searchsorted(ks, np.asarray(c["k"])), [sats.index(s) for s in sat]] = adr
        out.append((sim, A))
    return sc, out


def _epochs(sim, A, with_adr):
    from deepnav import pipeline as P
    from deepnav.gnss.preprocess import dense_epochs, prepare_tight
    sc = sim.scenario
    week0, sow, sats, pr, prr, k = dense_epochs(sim.obs)
    keep = k >= 1
    err = sc.gnss.errors
    approx = P._fill_positions(P.receiver_spp(sim).r_e)
    ep = prepare_tight(week0, sow[keep], k[keep], sats, pr[keep], prr[keep], sim.nav, sim.t0, sim.truth.frame,
                       sc.filter.frame, sim.truth.dt, err.pr_sigma_m, err.prr_sigma_m_s,
                       approx_r_e=approx[keep], iono=err.iono, tropo=err.tropo,
                       adr=A[keep] if with_adr else None, adr_sigma=0.003)
    return P._apply_events(ep, sc, sim.truth.dt)


def _with_clone(cfg, **kw):
    from deepnav.estimation.layout import BLOCKS, StateLayout
    L = StateLayout(tuple(b for b in BLOCKS if b in set(cfg.layout.blocks) | {"clone"}))
    return dataclasses.replace(cfg, layout=L, **kw)


def _vel_rms(sim, res, t_min=20.0):
    from deepnav import pipeline as P
    e = P.compute_errors(sim, res)
    m = res.t > t_min
    return float(np.sqrt(np.mean(np.sum(e["vel"][m] ** 2, 1))))


def test_tdcp_velocity_three_times_better_than_doppler(walk_sim):
    from deepnav import pipeline as P
    from deepnav.estimation.engine import run_filter
    sc, runs = walk_sim
    spec = sc.tuning.spec if sc.tuning.spec is not None else sc.imu
    ratios = []
    for seed, (sim, A) in zip((1, 2, 3), runs):
        out = []
        for with_adr in (False, True):
            ep = _epochs(sim, A, with_adr)
            cfg = _with_clone(sc.filter) if with_adr else sc.filter
            init = P.initial_state(sim, P.seed_streams(seed)["init"], ep)
            res = run_filter(sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, cfg, spec, ep)
            out.append(_vel_rms(sim, res))
            if with_adr:
                assert res.innov.shape[-1] == 3 and res.accepted[..., 2].sum() > 0.95 * (res.innov_var[..., 2] > 0).sum()
        ratios.append(out[1] / out[0])
        print(f"seed {seed}: velocity rms Doppler-only {out[0]:.4f} m/s, with TDCP {out[1]:.4f} m/s")
    assert max(ratios) <= 1 / 3, ratios


def test_chunked_session_equals_one_call(walk_sim):
    from deepnav import pipeline as P
    from deepnav.estimation.engine import FilterSession
    from deepnav.estimation.integrity import _take_epochs
    sc, runs = walk_sim
    sim, A = runs[0]
    spec = sc.tuning.spec if sc.tuning.spec is not None else sc.imu
    ep = _epochs(sim, A, True)
    cfg = _with_clone(sc.filter)
    init = P.initial_state(sim, P.seed_streams(1)["init"], ep)
    args = (sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, cfg, spec)
    one = FilterSession(*args)
    one.advance(one.N, ep)
    ch = FilterSession(*args)
    step = 150
    for k_end in list(range(step, ch.N, step)) + [ch.N]:
        sel = (ep.idx > ch.k) & (ep.idx <= k_end)
        ch.advance(k_end, _take_epochs(ep, sel))
    a, b = one.result(), ch.result()
    np.testing.assert_array_equal(a.r, b.r)
    np.testing.assert_array_equal(a.accepted, b.accepted)


def test_refusals_by_name(walk_sim):
    from deepnav import pipeline as P
    from deepnav.estimation.engine import run_filter
    from deepnav.estimation.ukf import run_ukf
    sc, runs = walk_sim
    sim, A = runs[0]
    spec = sc.tuning.spec if sc.tuning.spec is not None else sc.imu
    ep = _epochs(sim, A, True)
    init = P.initial_state(sim, P.seed_streams(1)["init"], ep)
    args = (sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init)
    with pytest.raises(ValueError, match="'clone' block"):
        run_filter(*args, sc.filter, spec, ep)
    with pytest.raises(ValueError, match="closed loop only"):
        run_filter(*args, _with_clone(sc.filter, closed_loop=False), spec, ep)
    with pytest.raises(ValueError, match="tdcp_pairs"):
        run_filter(*args, _with_clone(sc.filter, tdcp_pairs="every"), spec, ep)
    with pytest.raises(ValueError, match="'clone'"):
        run_ukf(*args, _with_clone(sc.filter), spec, ep)
