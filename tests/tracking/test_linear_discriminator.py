"""Linear pilot discriminator Q / A_hat (known data bits) and the low-C/N0 ultra-tight channel:
discriminator statistics against closed form, kernel = reference, jitter against theory."""
import numpy as np

from deepnav.tracking import _kernels as kn
from deepnav.tracking import discriminators as dsc
from deepnav.tracking import theory
from deepnav.tracking.channel import (
    LoopConfig,
    aiding_from_range,
    init_state_from_truth,
    run_channels,
    truth_from_range,
)
from deepnav.tracking.reference import run_reference

from .conftest import aided_ramp

T20 = 0.02


def _gain_var(fn, A, n=400_000, d=0.05, seed=0):
    """Slope at zero (central difference of the mean, common noise) and variance at zero."""
    w = np.random.default_rng(seed).standard_normal((2, n))
    e0 = fn(A + w[0], w[1])
    ep = fn(A * np.cos(d) + w[0], A * np.sin(d) + w[1])
    em = fn(A * np.cos(d) + w[0], -A * np.sin(d) + w[1])
    return (ep.mean() - em.mean()) / (2 * d), e0.var()


def test_linear_discriminator_unit_slope_and_thermal_variance():
    """At 16 dB-Hz, T = 20 ms (C/N0 T = 0.8) with the true A: slope 1 rad/rad and variance
    1 / (2 C/N0 T) rad^2 (the linear theory); atan2 is worse by > 2 dB there (noise over
    slope^2), and both agree at 30 dB-Hz."""
    cn0 = 10 ** 1.6
    A = np.sqrt(2 * cn0 * T20)
    lin = lambda I, Q: 2 * np.pi * dsc.pll_linear(Q, A * A)
    g, v = _gain_var(lin, A)
    assert abs(g - 1.0) < 0.02
    assert abs(v / (1.0 / (2 * cn0 * T20)) - 1.0) < 0.03
    ga, va = _gain_var(lambda I, Q: np.arctan2(Q, I), A)
    assert 10 * np.log10((va / ga ** 2) / (v / g ** 2)) > 2.0
    A30 = np.sqrt(2 * 10 ** 3.0 * T20)
    g3, v3 = _gain_var(lambda I, Q: 2 * np.pi * dsc.pll_linear(Q, A30 * A30), A30)
    ga3, va3 = _gain_var(lambda I, Q: np.arctan2(Q, I), A30)
    assert abs(10 * np.log10((va3 / ga3 ** 2) / (v3 / g3 ** 2))) < 0.3
    # S-curve: sin(2 pi dphi) / (2 pi), sign right out to +/- 1/2 cycle; clipped at 1/2
    assert np.allclose(dsc.pll_linear(A * np.sin(2 * np.pi * 0.3), A * A), np.sin(2 * np.pi * 0.3) / (2 * np.pi))
    assert dsc.pll_linear(1e3, 1.0) == 0.5 and dsc.pll_linear(-1e3, 1.0) == -0.5


def test_kernel_equals_reference_linear():
    """Compiled kernel and plain-Python reference agree step by step for the linear
    discriminator (own growing-memory power estimate), aided, T = 20 ms, weak and strong."""
    tr, aid = aided_ramp(400, (16.0, 30.0), T20)
    cfg = [LoopConfig(T=T20, pll_bn_hz=3.0, pll_disc="pilot_linear", carrier_aiding=True, dll_bn_hz=0.05,
                      output_rate_hz=50.0, cn0_estimator="power", reacquire=False, pld_kind=k, pld_tau_s=0.2)
           for k in ("pilot_norm", "costas_norm")]
    S1 = init_state_from_truth(cfg, tr, dphase_cyc=0.1, aiding=aid)
    S2 = S1.copy()
    out_k = run_channels(tr, S1, cfg, np.random.default_rng(7), aiding=aid, diagnostics=True)
    out_r, diag_r = run_reference(tr, S2, cfg, np.random.default_rng(7), aiding=aid)
    for name, j in [("dphi_cyc", kn.G_DPHI), ("ep_cyc", kn.G_EP), ("eps_chips", kn.G_EPS), ("pld", kn.G_PLD)]:
        np.testing.assert_allclose(out_k.diag[name], diag_r[:, :, j], rtol=1e-9, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(out_k.prr_m_s, out_r[:, :, kn.O_PRR], rtol=1e-9, atol=1e-7)
    np.testing.assert_array_equal(out_k.lock, out_r[:, :, kn.O_LOCK])


def _static_aided(disc, pll_bn, dll_bn, cn0_list, n_rep=4, dur=300.0, seed=5):
    K = int(round(dur / T20))
    cn0 = np.repeat(np.asarray(cn0_list, float), n_rep)
    nch = cn0.size
    rho = 2.05e7 + 120.0 * np.arange(K + 1)[:, None] * T20 + np.zeros(nch)
    tr = truth_from_range(rho, np.broadcast_to(cn0, (K, nch)), T20, 1.0)
    aid = aiding_from_range(rho, np.full((K, nch), 120.0), np.zeros((K, nch)), T20)
    cfg = LoopConfig(T=T20, pll_bn_hz=pll_bn, pll_disc=disc, carrier_aiding=True, dll_bn_hz=dll_bn,
                     output_rate_hz=50.0, cn0_estimator="power", reacquire=False)
    S = init_state_from_truth(cfg, tr, aiding=aid)
    out = run_channels(tr, S, cfg, np.random.default_rng(seed), aiding=aid, diagnostics=True)
    n0 = int(round(5.0 / T20))
    return cfg, cn0, out.diag["dphi_cyc"][n0:] * 360.0, out.diag["eps_chips"][n0:]


def test_ultra_channel_tracks_at_15_dbhz_with_narrow_dll():
    """Perfect aiding, known bits, T = 20 ms, 3-Hz PLL: with the linear discriminator and a
    0.05-Hz carrier-aided DLL the phase jitter at 15-16 dB-Hz is within 20 % of the linear
    theory (discrete-loop noise bandwidth) and the code stays far inside 0.5 chip; with the
    0.5-Hz DLL and atan2 (the earlier ultra settings) the code loop is lost at 16 dB-Hz."""
    cfg, cn0, dphi, eps = _static_aided("pilot_linear", 3.0, 0.05, [15.0, 16.0])
    bn = theory.discrete_noise_bandwidth(*cfg.pll_coeffs, T20)
    for c in (15.0, 16.0):
        m = cn0 == c
        th = np.degrees(np.sqrt(2 * bn * T20 / (2 * T20 * 10 ** (c / 10))))
        assert 0.95 < dphi[:, m].std() / th < 1.2
        assert np.abs(dphi[:, m]).max() < 180.0                 # no cycle slip
        dll = float(theory.dll_jitter_emlp_chips(0.05, c, T20, 1.0))
        assert 0.7 < eps[:, m].std() / dll < 1.3
        assert np.abs(eps[:, m]).max() < 0.5
    _, cn0b, dphib, epsb = _static_aided("pilot", 3.0, 0.5, [16.0])
    assert np.abs(epsb).max() > 0.5                              # code lost somewhere


def test_normalised_phase_lock_indicators_are_unbiased_at_low_cn0():
    """Blocks of M prompts at 16 dB-Hz (T = 20 ms, M = 1; T = 10 ms, M = 2) at 20 deg:
    NBD/(M A)^2 has mean cos 2 dphi and NBI/(M A) mean cos dphi (closed form); the ratio
    NBD/NBP is pulled down by M A^2/(M A^2 + 2)-ish (well below cos 2 dphi)."""
    rng = np.random.default_rng(3)
    dphi = np.radians(20.0)
    for T, M in ((0.02, 1), (0.01, 2)):
        A = np.sqrt(2 * 10 ** 1.6 * T)
        I = A * np.cos(dphi) + rng.standard_normal((200_000, M))
        Q = A * np.sin(dphi) + rng.standard_normal((200_000, M))
        c2 = dsc.phase_lock_indicator_normalised(I, Q, A * A).mean()
        c1 = dsc.phase_lock_indicator_normalised(I, Q, A * A, pilot=True).mean()
        assert abs(c2 - np.cos(2 * dphi)) < 0.02 and abs(c1 - np.cos(dphi)) < 0.01
        assert dsc.phase_lock_indicator(I, Q).mean() < 0.7 * np.cos(2 * dphi)
