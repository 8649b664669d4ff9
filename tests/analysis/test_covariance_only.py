"""Covariance-only recursion against the full filter on the paper preset (0-150 s).

* Open loop, linearized along the filter's own nominal (a strapdown run on the raw
  increments, reproducible outside the filter): equal to round-off.
* Closed loop, linearized along the truth: equal to the linearization-point effect
  (attitude error up to 40' before convergence, metre-level position, 2e-4 relative
  compensation), bounded by the tolerances below.
* The design path (fast RK4 flight, precomputed constellation, one update per 0.5 s
  standing for 50 receiver epochs) against the exact full-rate recursion.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deepnav import pipeline
from deepnav.analysis import covariance_only as co
from deepnav.attitude import dcm_to_quat, quat_to_dcm
from deepnav.estimation.engine import run_filter
from deepnav.ins._kernels import run_l
from deepnav.scenarios.config import load_scenario

SPAN = 150.0


@pytest.fixture(scope="module")
def paper_short():
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, duration=SPAN, ballistic=dataclasses.replace(sc.ballistic, duration=SPAN))
    sim = pipeline.simulate(sc)
    g = pipeline.seed_streams(sc.seed)
    ep = pipeline.receiver_epochs(sim)
    init = pipeline.initial_state(sim, g["init"], ep)
    return sc, sim, ep, init


def _filter(sc, sim, ep, init, closed):
    cfg = dataclasses.replace(sc.filter, closed_loop=closed, gate=0.0)
    return cfg, run_filter(sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, cfg, sc.imu, ep)


def test_open_loop_equals_filter_to_roundoff(paper_short):
    sc, sim, ep, init = paper_short
    cfg, res = _filter(sc, sim, ep, init, closed=False)
    fr, N = sim.truth.frame, sim.imu.dv_b.shape[0]
    q, v, r = np.empty((N + 1, 4)), np.empty((N + 1, 3)), np.empty((N + 1, 3))
    z = np.zeros(3)
    # the open-loop nominal: the INS on the initial (zero) compensation
    run_l(dcm_to_quat(init.C_nb), init.v.copy(), init.r.copy(), sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt,
          np.ascontiguousarray(fr.r0_e), np.ascontiguousarray(fr.C_il), np.eye(3), z, np.eye(3), z, z, q, v, r)
    lin = co.linearization_from_nav(sim.truth.t, quat_to_dcm(q), r, v, sim.imu.dtheta_b, sim.imu.dv_b,
                                    sim.truth.dt, 2)
    cr = co.covariance_flight(lin, co.geometry_from_epochs(ep, 2), cfg, sc.imu, fr)
    assert np.array_equal(res.out_idx, 2 * np.arange(cr.t.size))
    assert np.all(cr.nsat >= 4)
    np.testing.assert_allclose(cr.sigma, res.sigma, rtol=1e-10, atol=0)
    np.testing.assert_allclose(cr.P_final, res.P_final, rtol=1e-9, atol=1e-9 * np.abs(res.P_final).max())


def test_closed_loop_along_truth(paper_short):
    sc, sim, ep, init = paper_short
    cfg, res = _filter(sc, sim, ep, init, closed=True)
    cr = co.covariance_flight(co.linearization_from_truth(sim.truth, 2), co.geometry_from_epochs(ep, 2), cfg,
                              sc.imu, sim.truth.frame)
    rel = np.abs(cr.sigma / res.sigma - 1.0)
    L = cfg.layout
    for lab in ("s_x", "k2_x", "b_x"):
        i = L.labels.index(lab)
        assert rel[:, i].max() < 1e-4, lab          # along-thrust channel: 9e-6 measured
    # every state: the attitude error of the nominal (40' yaw at the start) moves the
    # attitude sigmas by 2.6e-3 before the boost has aligned the filter, 1.1e-3 after 20 s
    assert rel.max() < 5e-3
    assert rel[res.t >= 20.0].max() < 2e-3
    # the filter's own 3-sigma at 100 s quoted in the README
    j = np.searchsorted(res.t, 100.0)
    assert 3 * res.sigma[j, L.labels.index("s_x")] == pytest.approx(7.53e-5, rel=2e-3)


def test_design_path_against_exact(paper_short):
    from deepnav.analysis.design import DesignProblem, Target
    sc, sim, ep, init = paper_short
    cr = co.covariance_flight(co.linearization_from_truth(sim.truth, 2), co.geometry_from_epochs(ep, 2),
                              sc.filter, sc.imu, sim.truth.frame)
    prob = DesignProblem(load_scenario("paper"), targets=(Target("s_x", 100.0, 2e-5), Target("k2_x", 100.0, 1e-7),
                                                          Target("b_x", 150.0, 1e-4)), dt=0.5)
    _, fast = prob.covariance(sc.ballistic)
    for lab, t, tol in (("s_x", 100.0, 5e-3), ("k2_x", 100.0, 1e-2), ("b_x", 150.0, 1e-2), ("phi_y", 100.0, 2e-2)):
        assert fast.sigma3_at(lab, t) == pytest.approx(cr.sigma3_at(lab, t), rel=tol), lab
    # the same satellites are tracked (visibility from the precomputed constellation)
    n_exact = cr.nsat[np.searchsorted(ep.idx * sim.truth.dt, fast.t[1:] - 1e-9)]
    assert np.mean(np.abs(fast.nsat - n_exact) <= 1) > 0.98


def test_info_rows_reproduce_information(rng):
    Ha = np.zeros((8, 8))
    A = rng.standard_normal((20, 8))
    J = A.T @ A
    m = co._info_rows(J.copy(), Ha)
    assert m == 8
    np.testing.assert_allclose(Ha[:m].T @ Ha[:m], J, rtol=1e-12, atol=1e-12 * np.abs(J).max())
    # rank 5 (too few satellites): rank-deficient pivots dropped, J still reproduced
    B = rng.standard_normal((5, 8))
    J2 = B.T @ B
    m2 = co._info_rows(J2.copy(), Ha)
    assert m2 == 5
    np.testing.assert_allclose(Ha[:m2].T @ Ha[:m2], J2, atol=1e-9 * np.abs(J2).max())


def test_bad_input():
    sc = load_scenario("paper")
    t = np.array([0.0, 0.1])
    lin = co.Linearization(t, np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)), np.zeros((2, 3)),
                           np.full((1, 3), np.nan), np.zeros((1, 3)))
    geo = co.Geometry(np.array([1]), np.zeros((1, 1, 3)), np.zeros((1, 1, 3)), np.ones((1, 1), bool),
                      np.ones((1, 1)), np.ones((1, 1)), np.ones(1))
    with pytest.raises(ValueError, match="f_b"):
        co.covariance_flight(lin, geo, sc.filter, sc.imu, sc.ballistic.frame)
    lin = dataclasses.replace(lin, f_b=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="Geometry.step"):
        co.covariance_flight(lin, dataclasses.replace(geo, step=np.array([2])), sc.filter, sc.imu,
                             sc.ballistic.frame)
