"""Recording forward pass and closed-loop RTS smoother on simulation.

Scenario: the paper preset truncated to 60 s, GNSS at 5 Hz, ECEF frame, 38 states
(the filter's model matches the simulated IMU). Checks:
* the recording pass reproduces the compiled engine exactly (no lever arm);
* Monte Carlo over seeds: smoothed errors inside the smoothed 3 sigma, smoothed
  sigmas never above the forward ones, smoothed errors smaller than the forward ones;
* lever arm: measurements made at an offset antenna are consistent only when the
  filter models the offset.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deepnav import pipeline as pl
from deepnav.attitude import dcm_to_rotvec
from deepnav.estimation.engine import run_filter
from deepnav.estimation.smoother import rts_smooth, run_recording_filter
from deepnav.scenarios.config import load_scenario

DUR = 60.0


@pytest.fixture(scope="module")
def scenario():
    sc = load_scenario("paper")
    return dataclasses.replace(
        sc, duration=DUR, ballistic=dataclasses.replace(sc.ballistic, duration=DUR),
        gnss=dataclasses.replace(sc.gnss, rate=5.0),
        filter=dataclasses.replace(sc.filter, frame="e", cov_rate_hz=50.0))


def _setup(sc, seed):
    sim = pl.simulate(sc, seed=seed)
    g = pl.seed_streams(seed)
    ep = pl.receiver_epochs(sim)
    init = pl.initial_state(sim, g["init"], ep)
    return sim, ep, init


def _errors(sim, idx, r, v, C, params):
    r_e, v_e, C_eb = sim.truth.ecef()
    att = -dcm_to_rotvec(C @ np.swapaxes(C_eb[idx], 1, 2))
    return r - r_e[idx], v - v_e[idx], att, params - sim.imu.errors.vector[None, :]


def test_recording_pass_equals_engine(scenario):
    sim, ep, init = _setup(scenario, 3)
    a = run_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, scenario.filter, scenario.imu, ep)
    b = run_recording_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, scenario.filter,
                             scenario.imu, ep)
    # the same equations with the same kernels: equal to round-off
    L = scenario.filter.layout
    assert np.abs(b.r - a.r).max() < 1e-6
    assert np.abs(b.v - a.v).max() < 1e-8
    m = L.param_index >= 0
    assert np.all(np.abs(b.params - a.params)[:, m] < 1e-6 * a.sigma[:, L.param_index[m]])
    np.testing.assert_allclose(b.sigma, a.sigma, rtol=1e-7, atol=1e-15)
    ok = np.isfinite(a.innov)
    assert np.array_equal(ok, np.isfinite(b.innov))
    assert np.abs(b.innov - a.innov)[ok].max() < 1e-6
    # the record is self-consistent: P^- = Phi P^+_prev Phi^T + Q with Q >= 0 (PSD)
    j = 10
    Q = b.Pm[j] - b.Phi[j] @ b.Pp[j - 1] @ b.Phi[j].T
    assert np.linalg.eigvalsh(0.5 * (Q + Q.T)).min() > -1e-9 * np.abs(b.Pm[j]).max()
    # the correction is the posterior mean: dx = K nu, P^+ <= P^-
    assert np.all(np.diagonal(b.Pp, axis1=1, axis2=2) <= np.diagonal(b.Pm, axis1=1, axis2=2) * (1 + 1e-9))


@pytest.mark.parametrize("seeds", [tuple(range(11, 19))])
def test_smoother_monte_carlo(scenario, seeds):
    L = scenario.filter.layout
    pidx = L.param_index
    m = pidx >= 0
    zs_all, ef_all, es_all = [], [], []
    for seed in seeds:
        sim, ep, init = _setup(scenario, seed)
        rec = run_recording_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, scenario.filter,
                                   scenario.imu, ep)
        sm = rts_smooth(rec)
        # smoothed sigma never above the forward posterior sigma
        assert np.all(sm.sigma <= rec.ep_sigma * (1 + 1e-6) + 1e-12)
        ef = _errors(sim, sm.idx, rec.ep_r, rec.ep_v, rec.ep_C, rec.ep_params)
        es = _errors(sim, sm.idx, sm.r, sm.v, sm.C_nb, sm.params)
        z = np.concatenate([es[0] / sm.sigma[:, L.pos], es[1] / sm.sigma[:, L.vel], es[2] / sm.sigma[:, L.att],
                            es[3][:, m] / sm.sigma[:, pidx[m]]], axis=1)
        zs_all.append(z)
        ef_all.append(np.concatenate([ef[0], ef[1]], 1))
        es_all.append(np.concatenate([es[0], es[1]], 1))
        # smoothed sigmas are clearly smaller on average for position, velocity, attitude
        for blk in ("pos", "vel", "att"):
            sl = L.slices[blk]
            assert sm.sigma[:, sl].mean() < 0.9 * rec.ep_sigma[:, sl].mean(), blk
    z = np.concatenate(zs_all)
    frac = np.mean(np.abs(z) < 3.0)
    assert frac > 0.99, frac
    nees = np.mean(z ** 2)                # per component; 1 for a consistent smoother
    assert 0.3 < nees < 2.0, nees
    ef = np.concatenate(ef_all)
    es = np.concatenate(es_all)
    rms_f = np.sqrt(np.mean(ef ** 2, 0))
    rms_s = np.sqrt(np.mean(es ** 2, 0))
    assert np.all(rms_s < rms_f), (rms_s, rms_f)


def test_lever_arm_consistency(scenario):
    """Move the measurements to an antenna at l_b from the IMU: the filter that models
    l_b stays consistent, the one that ignores it is biased by about |l_b|."""
    sim, ep, init = _setup(scenario, 5)
    lever = np.array([3.0, -1.0, -2.0])
    r_e, v_e, C_eb = sim.truth.ecef()
    k = ep.idx
    a = np.einsum("kij,j->ki", C_eb[k], lever)
    # antenna velocity from the truth by central differences of r + C l
    ra_all = r_e + np.einsum("kij,j->ki", C_eb, lever)
    dt = sim.truth.dt
    va = (ra_all[np.minimum(k + 1, len(r_e) - 1)] - ra_all[k - 1]) / (2 * dt)
    S0 = ep.sat_pos - r_e[k][:, None, :]
    S1 = ep.sat_pos - (r_e[k] + a)[:, None, :]
    d0, d1 = np.linalg.norm(S0, axis=-1), np.linalg.norm(S1, axis=-1)
    u0, u1 = S0 / d0[..., None], S1 / d1[..., None]
    rr0 = np.einsum("ksi,ksi->ks", ep.sat_vel - v_e[k][:, None, :], u0)
    rr1 = np.einsum("ksi,ksi->ks", ep.sat_vel - va[:, None, :], u1)
    ep2 = dataclasses.replace(ep, pr=ep.pr + (d1 - d0), prr=ep.prr + (rr1 - rr0))
    init2 = dataclasses.replace(init, r=init.r)
    out = {}
    for name, lv in (("modelled", lever), ("ignored", np.zeros(3))):
        rec = run_recording_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, dt, init2, scenario.filter, scenario.imu,
                                   ep2, lever_b=lv)
        e = rec.ep_r - r_e[rec.meas_idx]
        L = rec.layout
        half = rec.meas_idx.size // 2
        out[name] = (np.sqrt(np.mean(np.sum(e[half:] ** 2, 1))),
                     np.mean(np.sum((e[half:] / rec.ep_sigma[half:, L.pos]) ** 2, 1)))
    print(out)
    rms_ok, nees_ok = out["modelled"]
    rms_bad, nees_bad = out["ignored"]
    assert nees_ok < 3 * 3.0, out            # 3-dof NEES mean ~3 when consistent
    assert rms_ok < 0.5 * rms_bad, out
    assert rms_bad > 0.5 * np.linalg.norm(lever), out


def test_lever_arm_jacobian_against_finite_differences():
    """``z - h(nominal) ~= H dx`` for the attitude columns of the lever-arm rows, with
    ``dx = nominal - truth`` and ``C_hat = (I - [phi x]) C``."""
    from deepnav.attitude import rotvec_to_dcm
    from deepnav.estimation._kernels import lever_att_row
    from deepnav.estimation.measurements import tight_predict_nb
    rng = np.random.default_rng(7)
    C = rotvec_to_dcm(rng.standard_normal(3))
    r = np.array([-2.1e6, 4.9e6, 3.5e6])
    v = np.array([5.0, -3.0, 1.0])
    s = r + 2.2e7 * np.array([0.3, 0.5, 0.81]) / np.linalg.norm([0.3, 0.5, 0.81])
    sd = np.array([1200.0, -2500.0, 900.0])
    lever = np.array([1.5, -0.7, -2.0])
    u, hr, h = np.empty(3), np.empty(3), np.empty(3)
    for _ in range(5):
        phi = rng.standard_normal(3) * 0.005         # 0.3 deg-level attitude error
        C_hat = rotvec_to_dcm(-phi) @ C
        rho, rdot = tight_predict_nb(r + C @ lever, v, 0.0, 0.0, s, sd, u, hr)          # truth (z)
        rho_h, rdot_h = tight_predict_nb(r + C_hat @ lever, v, 0.0, 0.0, s, sd, u, hr)  # nominal
        a = C_hat @ lever
        lever_att_row(u, a, h)
        tol = np.linalg.norm(lever) * np.linalg.norm(phi) ** 2        # second order
        assert rho - rho_h == pytest.approx(h @ phi, abs=tol)
        assert abs(h @ phi) > 10 * tol
        lever_att_row(hr, a, h)
        # tiny (|hr| ~ |sdot - v| / |S| ~ 1e-4 1/s): first order to 25 %
        assert rdot - rdot_h == pytest.approx(h @ phi, rel=0.25)
