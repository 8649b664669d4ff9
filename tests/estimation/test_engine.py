"""The compiled engine: algebra against references, closed vs open loop, long-run
positive definiteness, loose coupling through the same interface."""
import dataclasses

import numpy as np
import pytest

from deepnav.attitude import rotvec_to_dcm
from deepnav.earth import gravity_ecef
from deepnav.estimation import _kernels as K
from deepnav.estimation.engine import FilterConfig, LooseEpochs, NavInit, run_filter
from deepnav.estimation.layout import StateLayout
from deepnav.frames import W_IE_E, LaunchFrame
from deepnav.imu import IMU_GRADES, draw_errors, simulate_imu


def test_batch_update_equals_sequential_joseph(rng):
    n = 38
    A = rng.standard_normal((n, n))
    P = A @ A.T / n + np.diag(rng.uniform(0.1, 2, n))
    x = rng.standard_normal(n) * 0.01
    aidx = np.array([0, 1, 2, 3, 4, 5, 36, 37])
    m = 14
    Ha = rng.standard_normal((m, 8))
    nu = rng.standard_normal(m)
    Rd = rng.uniform(0.5, 2.0, m)
    P1, x1 = P.copy(), x.copy()
    res, s, ok = np.empty(m), np.empty(m), np.zeros(m, np.bool_)
    nis, cnt = K.batch_update(P1, x1, aidx, Ha, nu, Rd, m, 0.0, res, s, ok)
    P2, x2 = P.copy(), x.copy()
    Ph, Kg = np.empty(n), np.empty(n)
    nis2 = 0.0
    for i in range(m):
        r, S, _ = K.joseph_scalar(P2, x2, aidx, Ha[i], 8, nu[i], Rd[i], Ph, Kg, 0.0)
        nis2 += r * r / S
    assert cnt == m
    assert np.allclose(P1, P2, atol=1e-11) and np.allclose(x1, x2, atol=1e-12)
    assert nis == pytest.approx(nis2, rel=1e-9)
    # and against the textbook dense form
    H = np.zeros((m, n)); H[:, aidx] = Ha
    S = H @ P @ H.T + np.diag(Rd)
    Kd = P @ H.T @ np.linalg.inv(S)
    I = np.eye(n)
    Pj = (I - Kd @ H) @ P @ (I - Kd @ H).T + Kd @ np.diag(Rd) @ Kd.T
    assert np.allclose(P1, Pj, atol=1e-11)
    assert np.allclose(x1, x + Kd @ (nu - H @ x), atol=1e-12)


def test_gating_rejects_outlier(rng):
    n = 17
    P = np.eye(n)
    x = np.zeros(n)
    aidx = np.array([0, 1, 2, 3, 4, 5, 15, 16])
    Ha = np.zeros((3, 8)); Ha[:, 0] = 1; Ha[:, 6] = 1
    nu = np.array([0.5, 100.0, -0.3])
    res, s, ok = np.empty(3), np.empty(3), np.zeros(3, np.bool_)
    nis, cnt = K.batch_update(P, x, aidx, Ha, nu, np.ones(3), 3, 25.0, res, s, ok)
    assert cnt == 2 and list(ok) == [True, False, True]


def _static_setup(T, n, rng, spec):
    L = LaunchFrame(0.6, 1.9, 100.0, 0.4)
    C_eb = L.C_il.copy()
    f_b = C_eb.T @ (-gravity_ecef(L.r0_e))
    w_b = C_eb.T @ W_IE_E
    t = np.arange(n + 1) * T
    r_l, v_l = L.from_ecef(t, np.broadcast_to(L.r0_e, (n + 1, 3)), np.zeros((n + 1, 3)))
    C_lb = np.swapaxes(L.dcm_el(t), 1, 2) @ C_eb
    err = draw_errors(spec, rng)
    imu = simulate_imu(t[1:], np.tile(w_b * T, (n, 1)), np.tile(f_b * T, (n, 1)), T, spec, err, rng)
    return L, t, r_l, v_l, C_lb, imu


@pytest.mark.slow
def test_long_static_run_keeps_covariance_positive_definite(rng, synthetic_gnss):
    """One hour at 100 Hz (360 000 updates of 20 scalars), 38 states."""
    T, n = 0.01, 360_000
    spec = IMU_GRADES["paper"]
    L, t, r_l, v_l, C_lb, imu = _static_setup(T, n, rng, spec)
    idx = np.arange(1, n + 1)
    meas = synthetic_gnss(L, idx, t[idx], r_l[idx], v_l[idx], rng)
    cfg = FilterConfig(clk_sigma=(300.0, 3.0))
    init = NavInit(rotvec_to_dcm(-np.array([1e-4, 5e-4, 1e-4])) @ C_lb[0], v_l[0] + 0.05, r_l[0] + 3.0)
    res = run_filter(L, imu.dtheta_b, imu.dv_b, T, init, cfg, spec, meas, p_rate_hz=0.05)
    Ps = res.P_hist
    assert np.all(Ps == np.swapaxes(Ps, 1, 2))
    d = np.sqrt(np.einsum("jii->ji", Ps))
    eig = np.linalg.eigvalsh(Ps / (d[:, :, None] * d[:, None, :]))
    assert eig.min() > 0
    assert np.all(np.isfinite(res.sigma)) and res.sigma.min() > 0
    assert np.linalg.norm(res.r[-1] - r_l[-1]) < 3.0


def test_closed_and_open_loop_agree_on_short_run(ballistic, rng, synthetic_gnss):
    tr = ballistic
    n = 6000                                         # 30 s
    spec = IMU_GRADES["paper"]
    err = draw_errors(spec, rng)
    imu = simulate_imu(tr.t[1:n + 1], tr.dtheta_b[:n], tr.dv_b[:n], tr.dt, spec, err, rng)
    idx = np.arange(2, n + 1, 2)
    meas = synthetic_gnss(tr.frame, idx, tr.t[idx], tr.r_l[idx], tr.v_l[idx], rng)
    base = FilterConfig(clk_sigma=(300.0, 3.0))
    init = NavInit(rotvec_to_dcm(-np.array([1e-4, 5e-3, 1e-4])) @ tr.C_lb[0], tr.v_l[0], tr.r_l[0] + 2.0)
    rc = run_filter(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, base, spec, meas)
    ro = run_filter(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, dataclasses.replace(base, closed_loop=False),
                    spec, meas)
    j = rc.out_idx
    # both estimate the trajectory; the open loop linearizes about a drifting INS, so
    # they agree to a small fraction of the errors they remove
    ec = np.linalg.norm(rc.r - tr.r_l[j], axis=1)
    eo = np.linalg.norm(ro.r - tr.r_l[j], axis=1)
    assert ec[-1] < 1.0 and eo[-1] < 1.5
    assert np.abs(rc.sigma[-1] / ro.sigma[-1] - 1).max() < 0.05


def test_loose_coupling_same_interface(ballistic, rng):
    tr = ballistic
    n = 4000
    spec = IMU_GRADES["paper"]
    err = draw_errors(spec, rng)
    imu = simulate_imu(tr.t[1:n + 1], tr.dtheta_b[:n], tr.dv_b[:n], tr.dt, spec, err, rng)
    idx = np.arange(20, n + 1, 20)
    z = np.concatenate([tr.r_l[idx] + rng.standard_normal((len(idx), 3)) * 2.0,
                        tr.v_l[idx] + rng.standard_normal((len(idx), 3)) * 0.05], axis=1)
    sig = np.tile([2.0, 2.0, 2.0, 0.05, 0.05, 0.05], (len(idx), 1))
    cfg = FilterConfig(layout=StateLayout.preset("bias17"))
    init = NavInit(tr.C_lb[0], tr.v_l[0], tr.r_l[0] + 5.0)
    res = run_filter(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec, LooseEpochs(idx, z, sig))
    e = np.linalg.norm(res.r[-1] - tr.r_l[res.out_idx[-1]])
    assert e < 3 * np.sqrt((res.sigma[-1, 0:3] ** 2).sum())
    nis = res.nis[res.nmeas > 0] / res.nmeas[res.nmeas > 0]
    assert 0.8 < nis.mean() < 1.2


def test_bad_measurement_indices_rejected(ballistic):
    from deepnav.estimation.engine import LooseEpochs
    tr = ballistic
    with pytest.raises(ValueError, match="strictly increasing"):
        run_filter(tr.frame, tr.dtheta_b[:100], tr.dv_b[:100], tr.dt, NavInit(tr.C_lb[0], tr.v_l[0], tr.r_l[0]),
                   FilterConfig(), None, LooseEpochs(np.array([5, 5]), np.zeros((2, 6)), np.ones((2, 6))))


def test_chunked_session_equals_single_run(ballistic, rng, synthetic_gnss):
    """Driving the engine epoch by epoch (as deep coupling does) gives the same result."""
    import dataclasses as dc

    from deepnav.estimation.engine import FilterSession
    tr = ballistic
    n = 2000
    spec = IMU_GRADES["paper"]
    err = draw_errors(spec, rng)
    imu = simulate_imu(tr.t[1:n + 1], tr.dtheta_b[:n], tr.dv_b[:n], tr.dt, spec, err, rng)
    idx = np.arange(2, n + 1, 2)
    meas = synthetic_gnss(tr.frame, idx, tr.t[idx], tr.r_l[idx], tr.v_l[idx], rng)
    cfg = FilterConfig(clk_sigma=(300.0, 3.0))
    init = NavInit(tr.C_lb[0], tr.v_l[0], tr.r_l[0] + 2.0)
    one = run_filter(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec, meas)
    ses = FilterSession(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec)
    ses.advance(0)
    for j, k in enumerate(idx):
        ep = dc.replace(meas, idx=meas.idx[j:j + 1], sat_pos=meas.sat_pos[j:j + 1], sat_vel=meas.sat_vel[j:j + 1],
                        pr=meas.pr[j:j + 1], prr=meas.prr[j:j + 1], pr_sigma=meas.pr_sigma[j:j + 1],
                        prr_sigma=meas.prr_sigma[j:j + 1], ok=meas.ok[j:j + 1])
        ses.advance(int(k), ep)
    chunked = ses.result()
    assert np.array_equal(chunked.out_idx, one.out_idx)
    assert np.abs(chunked.r - one.r).max() < 1e-9
    assert np.abs(chunked.sigma - one.sigma).max() < 1e-12
    assert np.allclose(chunked.nis, one.nis, rtol=1e-12)
