import numpy as np
import pytest

from deepnav.imu import IMU_GRADES, PARAM_NAMES, ImuErrors, apply_errors, compensate, draw_errors, simulate_imu
from deepnav.imu.grades import ImuSpec


def _rich_increments(rng, n=4000, T=0.005):
    dth = rng.standard_normal((n, 3)) * 0.02 + 0.005
    dv = rng.standard_normal((n, 3)) * 0.2 + np.array([0.05, 0.3, -0.1])
    return dth, dv


def test_noise_free_lsq_recovers_every_parameter(rng):
    T = 0.005
    spec = IMU_GRADES["paper"].noiseless()
    err = draw_errors(spec, rng)
    dth, dv = _rich_increments(rng)
    out = simulate_imu(np.arange(1, len(dth) + 1) * T, dth, dv, T, spec, err, rng)
    est = np.zeros(27)
    for i in range(3):
        others = [j for j in range(3) if j != i]
        # accelerometer: dv_m_i - dv_i = b T + s dv_i + m_ij dv_j + m_ik dv_k + k2 dv_i^2 / T
        A = np.column_stack([np.full(len(dv), T), dv[:, i], dv[:, others[0]], dv[:, others[1]], dv[:, i] ** 2 / T])
        sol = np.linalg.lstsq(A, out.dv_b[:, i] - dv[:, i], rcond=None)[0]
        est[i], est[3 + i], est[12 + i] = sol[0], sol[1], sol[4]
        est[6 + 2 * i], est[6 + 2 * i + 1] = sol[2], sol[3]
        G = np.column_stack([np.full(len(dth), T), dth[:, i], dth[:, others[0]], dth[:, others[1]]])
        sg = np.linalg.lstsq(G, out.dtheta_b[:, i] - dth[:, i], rcond=None)[0]
        est[15 + i], est[18 + i] = sg[0], sg[1]
        est[21 + 2 * i], est[21 + 2 * i + 1] = sg[2], sg[3]
    truth = err.vector
    rel = np.abs(est - truth) / np.abs(truth)
    worst = PARAM_NAMES[int(np.argmax(rel))]
    assert rel.max() < 1e-9, f"{worst}: relative error {rel.max():.2e}"


def test_compensation_inverts_model(rng):
    T = 0.005
    err = draw_errors(IMU_GRADES["mems"], rng)
    dth, dv = _rich_increments(rng, 200)
    a, b = apply_errors(err, dth, dv, T)
    c, d = compensate(err, a, b, T)
    # residual of the one-pass inversion is second order in the (large, MEMS) errors
    assert np.abs(c - dth).max() < 1e-15
    assert np.abs(d - dv).max() < 1e-10


@pytest.mark.parametrize("grade", list(IMU_GRADES))
def test_drawn_errors_match_specs(grade):
    spec = IMU_GRADES[grade]
    g = np.random.default_rng(7)
    draws = np.array([draw_errors(spec, g).vector for _ in range(4000)])
    sd = draws.std(axis=0)
    # sample std of 4000 normal draws has 1.1 % standard error: 5 % is 4.5 of them
    assert np.all(np.abs(sd / spec.sigma_vector() - 1) < 0.05)
    assert np.all(np.abs(draws.mean(axis=0)) < 4 * spec.sigma_vector() / np.sqrt(4000) * 1.5)


def test_paper_grade_is_table_1():
    from deepnav.constants import ARCSEC, DEG_PER_H, G0
    s = IMU_GRADES["paper"]
    assert s.accel_bias == pytest.approx(2e-4 * G0)
    assert s.accel_sf == 2e-4 and s.gyro_sf == 3e-5
    assert s.accel_k2 * G0 == pytest.approx(2e-5)
    assert s.accel_misalign == pytest.approx(20 * ARCSEC) and s.gyro_misalign == pytest.approx(20 * ARCSEC)
    assert s.gyro_drift == pytest.approx(0.1 * DEG_PER_H)


def test_noise_statistics():
    T = 0.01
    n = 200_000
    spec = ImuSpec(0, 0, 0, 0, 0, 0, 0, arw=1e-4, vrw=2e-3, gyro_bi_sigma=1e-5, gyro_bi_tau=50.0)
    g = np.random.default_rng(3)
    out = simulate_imu(np.arange(n) * T, np.zeros((n, 3)), np.zeros((n, 3)), T, spec, ImuErrors.zeros(), g)
    assert np.std(out.dv_b) == pytest.approx(spec.vrw * np.sqrt(T), rel=0.01)
    bi = out.gyro_bi
    assert np.std(bi) == pytest.approx(1e-5, rel=0.15)
    lag = int(50.0 / T)
    rho = np.mean(bi[:-lag] * bi[lag:]) / np.mean(bi * bi)
    assert rho == pytest.approx(np.exp(-1), abs=0.12)
    white = out.dtheta_b - bi * T
    assert np.std(white) == pytest.approx(spec.arw * np.sqrt(T), rel=0.01)


def test_quantization_carries_remainder():
    T = 0.005
    q = 1e-6
    spec = ImuSpec(0, 0, 0, 0, 0, 0, 0, gyro_quantum=q, accel_quantum=q)
    g = np.random.default_rng(1)
    x = g.uniform(0, 3e-6, (5000, 3))
    out = simulate_imu(np.arange(5000) * T, x, x, T, spec, ImuErrors.zeros(), g)
    assert np.allclose(out.dv_b / q, np.round(out.dv_b / q))
    # the running sum never departs from the true running sum by more than half a count
    assert np.abs(np.cumsum(out.dv_b, 0) - np.cumsum(x, 0)).max() <= 0.5 * q + 1e-18
