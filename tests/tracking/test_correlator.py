"""Correlator model statistics against the closed form."""
import numpy as np
import pytest

from deepnav.tracking.correlator import correlate, epl_noise_correlation, jammed_cn0_dbhz, nav_bits


@pytest.mark.parametrize("d", [1.0, 0.5, 0.1])
def test_correlator_means_variances_and_e_minus_l(d):
    rng = np.random.default_rng(42)
    n = 200_000
    tau, df, dphi, cn0, T = 0.2 * d, 60.0, 0.4, 40.0, 1e-3
    I, Q = correlate(np.full(n, tau), df, dphi, cn0, T, d, rng, bit=-1.0)
    A = np.sqrt(2 * 1e4 * T)
    sinc = np.sin(np.pi * df * T) / (np.pi * df * T)
    R = np.maximum(0, 1 - np.abs(tau - np.array([-d / 2, 0, d / 2])))
    mI = -A * sinc * np.cos(dphi) * R
    mQ = -A * sinc * np.sin(dphi) * R
    se = 4.0 / np.sqrt(n)                 # 4 sigma of a mean of unit-variance noise
    np.testing.assert_allclose(I.mean(0), mI, atol=se)
    np.testing.assert_allclose(Q.mean(0), mQ, atol=se)
    # unit variance per component, chi-square-ish tolerance 2 %
    np.testing.assert_allclose(I.var(0), 1.0, rtol=0.02)
    np.testing.assert_allclose(Q.var(0), 1.0, rtol=0.02)
    # E/P/L noise correlation R(offset difference); I and Q independent
    C = np.corrcoef((I - mI).T)
    np.testing.assert_allclose(C, epl_noise_correlation(d), atol=0.01)
    assert abs(np.corrcoef(I[:, 1], Q[:, 1])[0, 1]) < 0.01
    # E - L: mean A sinc cos (R_E - R_L) D, variance 2 (1 - R(d)) = 2 d for d <= 1
    el = I[:, 0] - I[:, 2]
    assert abs(el.mean() - (mI[0] - mI[2])) < 4 * np.sqrt(2 * d / n)
    np.testing.assert_allclose(el.var(), 2 * d, rtol=0.02)


def test_jammer_limits():
    # no jammer: unchanged; strong jammer: C/N0 -> Q Rc / (J/S)
    assert abs(jammed_cn0_dbhz(45.0, -200.0) - 45.0) < 1e-9
    strong = jammed_cn0_dbhz(45.0, 80.0, q_factor=1.5, chip_rate=1.023e6)
    assert abs(strong - (10 * np.log10(1.5 * 1.023e6) - 80.0)) < 0.01
    # Kaplan-style example: J/S = 40 dB broadband (Q = 2) on 45 dB-Hz -> ~ 22.9 dB-Hz
    assert 22.0 < jammed_cn0_dbhz(45.0, 40.0, q_factor=2.0) < 24.0


def test_nav_bits_bit_aligned():
    rng = np.random.default_rng(0)
    b = nav_bits(1000, 1e-3, rng)
    assert b.shape == (1000,)
    blocks = b.reshape(50, 20)
    assert np.all(blocks == blocks[:, :1])               # constant within each 20-ms bit
    assert 10 < np.sum(np.diff(blocks[:, 0]) != 0) < 40   # and random between bits
    with pytest.raises(ValueError):
        nav_bits(10, 3e-3, rng)


def test_bandlimited_correlation_limits_and_known_loss():
    from deepnav.tracking.correlator import bandlimited_autocorrelation, bandlimited_autocorrelation_slope
    x = np.linspace(-1.5, 1.5, 61)
    # wide band -> ideal triangle
    np.testing.assert_allclose(bandlimited_autocorrelation(x, 400.0),
                               np.maximum(0, 1 - np.abs(x)), atol=2e-3)
    # C/A in a 2.046-MHz (two-sided) front end loses ~0.44 dB of correlation power
    r0 = float(bandlimited_autocorrelation(0.0, 2.0))
    assert abs(10 * np.log10(r0) + 0.44) < 0.02
    # slope is the derivative
    h = 1e-4
    num = (bandlimited_autocorrelation(0.3 + h, 2.0) - bandlimited_autocorrelation(0.3 - h, 2.0)) / (2 * h)
    assert abs(float(bandlimited_autocorrelation_slope(0.3, 2.0)) - num) < 1e-6


def test_bandlimited_correlator_statistics():
    from deepnav.tracking.correlator import bandlimited_autocorrelation
    rng = np.random.default_rng(5)
    n, d, bw = 200_000, 0.5, 2.0
    I, Q = correlate(np.full(n, 0.1), 0.0, 0.0, 40.0, 1e-3, d, rng, bw_chips=bw)
    r = bandlimited_autocorrelation(np.array([0.1 + d / 2, 0.1, 0.1 - d / 2, 0.0, d / 2, d]), bw)
    A = np.sqrt(2 * 1e4 * 1e-3)
    np.testing.assert_allclose(I.mean(0), A * r[:3] / np.sqrt(r[3]), atol=4 / np.sqrt(n))
    C = np.corrcoef((I - I.mean(0)).T)
    np.testing.assert_allclose(C[0, 1], r[4] / r[3], atol=0.01)
    np.testing.assert_allclose(C[0, 2], r[5] / r[3], atol=0.01)
