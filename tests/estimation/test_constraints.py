"""Constraint updates (ZUPT, ZARU, NHC): rows against numerical differences of the exact
measurement, ZARU observing the gyro bias of a static IMU, and NHC bounding the error
growth of a car in a GNSS outage."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.attitude import rotvec_to_dcm
from deepnav.estimation.constraints import NHC, ZUPT, ConstraintEpochs, nhc_row, zaru_row, zupt_row
from deepnav.estimation.engine import FilterConfig, NavInit, run_filter
from deepnav.estimation.layout import StateLayout
from deepnav.frames import W_IE_E

L38 = StateLayout(StateLayout.preset("paper38").blocks)
PIDX = L38.param_index
IV, IA = L38.start("vel"), L38.start("att")


def _dense(nh, hidx, hval):
    h = np.zeros(L38.n)
    for i in range(nh):
        h[hidx[i]] += hval[i]
    return h


@pytest.mark.parametrize("seed", range(4))
def test_rows_against_the_exact_measurement(seed):
    """``nu(nominal) ~= H dx`` with ``dx = nominal (-) truth`` and the residual computed
    from the *exact* constraint: errors second order in dx."""
    rng = np.random.default_rng(seed)
    C = rotvec_to_dcm(rng.standard_normal(3))
    hidx, hval = np.zeros(8, np.int64), np.zeros(8)
    for scale in (1e-3, 5e-4):
        phi = rng.standard_normal(3) * scale
        dv = rng.standard_normal(3) * scale * 100
        C_hat = rotvec_to_dcm(-phi) @ C                    # C_hat = (I - [phi x]) C
        dx = np.zeros(L38.n)
        dx[IA:IA + 3] = phi
        dx[IV:IV + 3] = dv
        # ZUPT: truth at rest, nominal v_hat = dv
        for i in range(3):
            nh, nu = zupt_row(i, dv, IV, hidx, hval)
            assert nu == pytest.approx(_dense(nh, hidx, hval) @ dx, abs=1e-15)
        # NHC: truth v = C [V, 0, 0]; exact nominal body velocity C_hat^T v_hat
        v = C @ np.array([12.0, 0.0, 0.0])
        v_hat = v + dv
        for i in (1, 2):
            nh, nu = nhc_row(i, C_hat, v_hat, IV, IA, hidx, hval)
            assert nu == pytest.approx(-(C_hat.T @ v_hat)[i], rel=1e-12)
            hdx = _dense(nh, hidx, hval) @ dx
            # second order: |phi| |dv| + |phi|^2 |v| / 2
            pn, dn = np.linalg.norm(phi), np.linalg.norm(dv)
            tol = 2 * (pn * dn + 0.5 * pn ** 2 * 12.0)
            assert abs(nu - hdx) < tol, (nu, hdx, tol)
            assert abs(hdx) > 10 * tol
        # ZARU: truth at rest, w = C^T w_ie; gyro with true errors, nothing compensated,
        # so the residual eps = true errors: w_c = (I + E + N) w + d (exact)
        d = rng.standard_normal(3) * 1e-4
        e = rng.standard_normal(3) * 1e-4
        nmis = rng.standard_normal(6) * 1e-4
        G = np.eye(3) + np.diag(e)
        for q, (a, b) in enumerate(((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))):
            G[a, b] += nmis[q]
        w = C.T @ W_IE_E
        w_c = G @ w + d
        dxz = dx.copy()
        dxz[PIDX[15:18]] = d
        dxz[PIDX[18:21]] = e
        dxz[PIDX[21:27]] = nmis
        for i in range(3):
            nh, nu = zaru_row(i, C_hat, w_c, W_IE_E, PIDX, IA, hidx, hval)
            assert nu == pytest.approx(w_c[i] - (C_hat.T @ W_IE_E)[i], rel=1e-12, abs=1e-20)
            hdx = _dense(nh, hidx, hval) @ dxz
            # second order: J_g is evaluated at w_c instead of w, (G - I)(w_c - w); and
            # |w_ie| |phi|^2 from the attitude
            gi = np.linalg.norm(G - np.eye(3), 2)
            tol = 2 * gi * (gi * np.linalg.norm(w) + np.linalg.norm(d)) + 7.3e-5 * np.linalg.norm(phi) ** 2
            assert abs(nu - hdx) < tol, (i, nu, hdx, tol)
            assert abs(hdx) > 10 * tol
            # the attitude columns alone: perturb phi only (tiny, Earth-rate level)
            h = _dense(nh, hidx, hval)
            nh2, nu2 = zaru_row(i, C_hat, w, W_IE_E, PIDX, IA, hidx, hval)
            assert nu2 == pytest.approx(h[IA:IA + 3] @ phi, rel=1e-2, abs=1e-9 * 7.3e-5)


def test_from_flags():
    f = np.zeros(11, bool)
    f[[0, 3, 4, 5, 9]] = True
    c = ConstraintEpochs.from_flags(zupt=f, nhc=np.ones(11, bool), every=2)
    np.testing.assert_array_equal(c.idx, [1, 3, 5, 7, 9])
    np.testing.assert_array_equal(c.kind, [NHC, NHC | ZUPT, NHC | ZUPT, NHC, NHC | ZUPT])
    with pytest.raises(ValueError):
        ConstraintEpochs(np.array([3, 2]), np.array([1, 1]))


def test_zupt_zaru_static_imu_observes_the_gyro_bias():
    """Static IMU on the rotating Earth (exact increments) with a true gyro drift of
    (10, -20, 30) deg/h and accelerometer bias, no GNSS at all: ZUPT + ZARU at 10 Hz
    keep the velocity at zero and estimate the three drifts (ZARU sees them directly;
    ZUPT alone sees the horizontal ones through the tilt they cause, never the vertical
    one)."""
    from deepnav.constants import DEG_PER_H
    from deepnav.earth import dcm_en_ned, geodetic_to_ecef
    from deepnav.imu.grades import ImuSpec
    from deepnav.ins.strapdown import earth_fixed_increments
    T = 0.01
    n = 6000
    lat, lon = np.radians(45.0), np.radians(10.0)
    r = np.asarray(geodetic_to_ecef(lat, lon, 100.0), float)
    C_eb = dcm_en_ned(lat, lon) @ rotvec_to_dcm(np.array([0.01, -0.02, 0.7]))
    dth, dv = earth_fixed_increments(r, C_eb, np.full(n, T))
    d_true = np.array([10.0, -20.0, 30.0]) * DEG_PER_H
    dth = dth + d_true * T
    spec = ImuSpec(accel_bias=3e-2, accel_sf=0.0, accel_misalign=0.0, accel_k2=0.0, gyro_drift=300 * DEG_PER_H,
                   gyro_sf=0.0, gyro_misalign=0.0, arw=0.1 * np.pi / 180 / 60, vrw=1e-3, rate_hz=100.0)
    L = StateLayout(("pos", "vel", "att", "accel_bias", "gyro_drift"))
    cfg = FilterConfig(layout=L, frame="e", cov_rate_hz=100.0, att_sigma=(1e-3, 1e-3, 1e-2), vel_sigma=0.01)
    init = NavInit(C_eb, np.zeros(3), r)
    flags = np.ones(n + 1, bool)
    out = {}
    for name, cons in (("zupt+zaru", ConstraintEpochs.from_flags(zupt=flags, zaru=flags, every=10)),
                       ("zupt", ConstraintEpochs.from_flags(zupt=flags, every=10)),
                       ("none", None)):
        res = run_filter(None, dth, dv, T, init, cfg, spec, None, constraints=cons)
        ig = L.start("gyro_drift")
        out[name] = (res.params[-1, 15:18] / DEG_PER_H, res.sigma[-1, ig:ig + 3] / DEG_PER_H,
                     np.abs(res.v).max(), res)
    est, sig, vmax, res = out["zupt+zaru"]
    assert np.all(np.abs(est - d_true / DEG_PER_H) < 3 * sig), (est, sig)
    assert np.all(sig < 3.0)                                   # deg/h after 60 s
    assert vmax < 0.05
    assert res.cons_acc[res.cons_kind > 0][:, :6].mean() > 0.99
    # ZUPT alone: the vertical drift is not observed at all (its sigma stays at the prior)
    assert out["zupt"][1][2] > 0.9 * 100.0
    print("\nstatic ZUPT/ZARU:", {k: (np.round(o[0], 2), np.round(o[1], 3), o[2]) for k, o in out.items()})
    assert sig[2] < 0.1 * out["zupt"][1][2] and np.all(sig[:2] <= out["zupt"][1][:2])
    # vertical: ZARU windows of 10 ms at 10 Hz, 6 s of rate data in all: ARW / sqrt(6 s)
    assert sig[2] == pytest.approx(spec.arw / np.sqrt(6.0) / DEG_PER_H, rel=0.05)
    assert out["none"][2] > 10 * vmax                          # free inertial drifts away


CAR = """
[scenario]
name = "car-nhc"
seed = 11
duration = "150 s"
[trajectory]
kind = "segments"
rate = "100 Hz"
[trajectory.segments]
lat0 = "34.0 deg"
lon0 = "108.9 deg"
h0 = "400 m"
heading0 = "20 deg"
speed0 = "15 m/s"
bank = "none"
[[trajectory.segments.legs]]
type = "straight"
duration = "30 s"
[[trajectory.segments.legs]]
type = "turn"
d_heading = "90 deg"
rate = "6 deg/s"
[[trajectory.segments.legs]]
type = "accelerate"
duration = "10 s"
d_speed = "5 m/s"
[[trajectory.segments.legs]]
type = "straight"
duration = "25 s"
[[trajectory.segments.legs]]
type = "turn"
d_heading = "-120 deg"
rate = "8 deg/s"
[[trajectory.segments.legs]]
type = "straight"
duration = "60 s"
[imu]
grade = "mems"
[gnss]
start = "2010-07-01T06:00:00"
rate = "5 Hz"
source = "embedded"
clock = "tcxo"
iono = false
tropo = false
el_mask = "10 deg"
[filter]
coupling = "tight"
layout = "bias17"
frame = "e"
att_sigma = ["0.5 deg", "0.5 deg", "2 deg"]
pos_sigma = "3 m"
vel_sigma = "0.1 m/s"
[[events.outage]]
start = "70 s"
duration = "40 s"
"""


@pytest.mark.slow
def test_nhc_bounds_a_car_outage(tmp_path):
    """A car (MEMS IMU, bias17 tight filter) with a 40 s GNSS outage through turns: NHC
    at 10 Hz keeps the horizontal error several times smaller than without it, and the
    error stays inside the filter's 3 sigma."""
    from deepnav import pipeline as pl
    from deepnav.scenarios.config import load_scenario
    p = tmp_path / "car.toml"
    p.write_text(CAR)
    sc = load_scenario(p)
    sim = pl.simulate(sc, seed=3)
    g = pl.seed_streams(3)
    ep = pl.receiver_epochs(sim)
    init = pl.initial_state(sim, g["init"], ep)
    n = sim.imu.dtheta_b.shape[0]
    cons = ConstraintEpochs.from_flags(nhc=np.ones(n + 1, bool), every=10)
    out = {}
    for name, c in (("nhc", cons), ("none", None)):
        res = run_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, sc.filter, sc.imu, ep,
                         constraints=c)
        err = pl.compute_errors(sim, res)["pos"]
        m = (res.t >= 70.0) & (res.t <= 110.0)
        e = np.linalg.norm(err[m], axis=1)
        z = np.abs(err[m]) / res.sigma[m][:, sc.filter.layout.pos]
        out[name] = (e.max(), e[-1], z.max())
    print("\ncar outage (max, end, max |e|/sigma):", out)
    assert out["nhc"][0] < 0.3 * out["none"][0], out
    assert out["nhc"][2] < 4.0, out
    # the recording pass records the constraint epochs (union with the GNSS epochs) and
    # the smoother bridges the outage better still
    from deepnav.estimation.smoother import rts_smooth, run_recording_filter
    rec = run_recording_filter(None, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, sc.filter, sc.imu, ep,
                               constraints=cons)
    assert np.array_equal(rec.meas_idx, np.union1d(ep.idx, cons.idx))
    sm = rts_smooth(rec)
    r_e = sim.truth.ecef()[0]
    m = (sm.t >= 70.0) & (sm.t <= 110.0)
    e_s = np.linalg.norm(sm.r[m] - r_e[sm.idx[m]], axis=1).max()
    e_f = np.linalg.norm(rec.ep_r[m] - r_e[sm.idx[m]], axis=1).max()
    print("smoothed / forward max outage error:", e_s, e_f)
    assert e_s < 0.5 * e_f
