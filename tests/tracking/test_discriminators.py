"""Discriminator slopes/signs, and C/N0 estimators against the true C/N0."""
import numpy as np
import pytest

from deepnav.tracking import discriminators as dsc
from deepnav.tracking.channel import LoopConfig, init_state_from_truth, run_channels, truth_from_range
from deepnav.tracking.correlator import correlate


def _noiseless(tau, df, dphi, d, T=1e-3):
    I, Q = correlate(tau, df, dphi, 40.0, T, d, None, noise=False)
    return I, Q


@pytest.mark.parametrize("d", [1.0, 0.5, 0.1])
@pytest.mark.parametrize("tau", [-0.3, -0.05, 0.02, 0.3])
def test_dll_discriminators_unit_slope_and_sign(d, tau):
    tau = tau * d                               # stay inside |tau| < d/2
    I, Q = _noiseless(tau, 0.0, 0.7, d)
    A2 = 2 * 1e4 * 1e-3
    e1 = dsc.dll_emlp_normalized(I[0], Q[0], I[2], Q[2], d)
    e2 = dsc.dll_emlp_power(I[0], Q[0], I[2], Q[2], d, A2)
    e3 = dsc.dll_dot_product(I[0], Q[0], I[1], Q[1], I[2], Q[2], A2)
    # exact for the power forms; normalized form: tau (1 - d/2)^2 / ((1 - d/2)^2 + tau^2)
    assert e2 == pytest.approx(tau, rel=1e-9)
    assert e1 == pytest.approx(tau * (1 - d / 2) ** 2 / ((1 - d / 2) ** 2 + tau ** 2), rel=1e-9)
    assert e3 == pytest.approx(tau * (1 - abs(tau)), rel=1e-9)


@pytest.mark.parametrize("dphi_cyc", [-0.2, -0.01, 0.03, 0.2])
def test_carrier_discriminators(dphi_cyc):
    T = 1e-3
    I, Q = _noiseless(0.0, 0.0, 2 * np.pi * dphi_cyc, 1.0)
    assert float(dsc.pll_costas_atan(I[1], Q[1])) == pytest.approx(dphi_cyc, rel=1e-12)
    assert float(dsc.pll_costas_atan(-I[1], -Q[1])) == pytest.approx(dphi_cyc, rel=1e-12)  # bit flip
    assert float(dsc.pll_atan2(I[1], Q[1])) == pytest.approx(dphi_cyc, rel=1e-12)
    # FLL: phase advances by 2 pi df T between prompts
    df = 80.0
    I1, Q1 = _noiseless(0.0, df, 0.3, 1.0)
    I2, Q2 = _noiseless(0.0, df, 0.3 + 2 * np.pi * df * T, 1.0)
    assert float(dsc.fll_cross_dot(I1[1], Q1[1], I2[1], Q2[1], T)) == pytest.approx(df, rel=1e-9)
    assert float(dsc.fll_cross_dot(I1[1], Q1[1], -I2[1], -Q2[1], T)) == pytest.approx(df, rel=1e-9)


@pytest.mark.parametrize("cn0", [30.0, 35.0, 40.0, 45.0, 50.0])
def test_cn0_estimators_open_loop_within_1db(cn0):
    rng = np.random.default_rng(int(cn0))
    T, M, K = 1e-3, 20, 100                     # 2 s of 1-ms prompts
    bits = np.repeat(rng.choice([-1.0, 1.0], K), M)
    dphi = 0.05 * rng.standard_normal(K * M)    # a tracked carrier (small phase jitter)
    I, Q = correlate(0.0, 0.0, dphi, cn0, T, 1.0, rng, bit=bits)
    IP, QP = I[:, 1], Q[:, 1]
    assert abs(dsc.cn0_nwpr(IP.reshape(K, M), QP.reshape(K, M), T) - cn0) < 1.0
    assert abs(dsc.cn0_moments(IP, QP, T) - cn0) < 1.0
    if cn0 >= 35.0:   # Beaulieu's estimator is biased at low SNR per interval (2 C/N0 T < 6)
        assert abs(dsc.cn0_beaulieu(IP, T) - cn0) < 1.0


def test_phase_lock_indicator():
    T = 1e-3
    I, Q = correlate(0.0, 0.0, np.full((5, 20), 0.3), 50.0, T, 1.0, None, noise=False)
    np.testing.assert_allclose(dsc.phase_lock_indicator(I[..., 1], Q[..., 1]), np.cos(0.6))


@pytest.mark.parametrize("est", ["nwpr", "moments"])
def test_in_loop_cn0_estimate_within_1db(est):
    T = 1e-3
    cn0 = np.array([30.0, 35.0, 40.0, 45.0, 50.0])
    K = 20_000
    rho = 2.1e7 - 250.0 * np.arange(K + 1)[:, None] * T + np.zeros(5)
    bits = np.repeat(np.random.default_rng(3).choice([-1.0, 1.0], (K // 20, 5)), 20, axis=0)
    tr = truth_from_range(rho, np.broadcast_to(cn0, (K, 5)), T, bits)
    cfg = LoopConfig(T=T, pll_bn_hz=10.0, cn0_estimator=est)
    S = init_state_from_truth(cfg, tr, cn0_init_dbhz=40.0)
    out = run_channels(tr, S, cfg, np.random.default_rng(9))
    est_db = out.cn0_dbhz[200:]                 # after the first 1-s window
    err = np.abs(est_db - cn0)
    bias = est_db.mean(axis=0) - cn0
    assert np.all(np.abs(bias) < 1.0), bias                         # 30 .. 50 dB-Hz
    p95 = np.percentile(err, 95, axis=0)
    # each 1-s estimate within 1 dB (95 %) from 35 dB-Hz; at 30 dB-Hz the 1-s
    # estimator spread is ~1.2-2 dB (statistical, shrinks as 1/sqrt(window))
    assert np.all(p95[1:] < 1.0), p95
    print(f"C/N0 estimator {est}: bias {np.round(bias, 2)} dB, 95% |err| {np.round(p95, 2)} dB")
