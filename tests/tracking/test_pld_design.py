"""Phase-lock indicator designed for a false-alarm probability (tracking.detectors):
closed-form H0 variances against Monte Carlo, the designed threshold's false-alarm rate
on simulated out-of-lock blocks, the kernel's adaptive threshold against the plain-Python
reference, and the deep loop's per-mode design."""
import numpy as np
import pytest
from scipy.signal import lfilter

from deepnav import deep
from deepnav.tracking import _kernels as kn
from deepnav.tracking import discriminators as dsc
from deepnav.tracking.channel import LoopConfig, init_state_from_truth, run_channels
from deepnav.tracking.detectors import pld_h0_variance, pld_threshold
from deepnav.tracking.reference import run_reference

from .conftest import aided_ramp

CASES = [("ratio", 5.0, 2), ("costas_norm", 5.0, 2), ("costas_norm", 0.5, 1), ("pilot_norm", 0.5, 1),
         ("pilot_norm", 2.5, 1)]


def _h0_blocks(kind, rho, m, n, rng):
    """Per-block indicators with the carrier out of lock: phase uniform, block SNR rho
    (rho = m A^2 / 2 in the unit-noise scale), the indicator functions of the loops."""
    a2 = 2.0 * rho / m
    th = rng.uniform(0.0, 2.0 * np.pi, n)[:, None]
    i = np.sqrt(a2) * np.cos(th) + rng.standard_normal((n, m))
    q = np.sqrt(a2) * np.sin(th) + rng.standard_normal((n, m))
    if kind == "ratio":
        return dsc.phase_lock_indicator(i, q)
    return dsc.phase_lock_indicator_normalised(i, q, a2, pilot=kind == "pilot_norm")


@pytest.mark.parametrize("kind,rho,m", CASES)
def test_h0_variance_closed_form(kind, rho, m):
    """Mean 0 and variance v0 (ratio 1/2, costas_norm 1/2 + 2/rho + 1/rho^2, pilot_norm
    1/2 + 1/(2 rho)) over 400k simulated blocks: 3 % covers the sampling error of a
    variance at this n even for the heavy-tailed costas_norm at rho = 0.5 (kurtosis ~ 10)."""
    c = _h0_blocks(kind, rho, m, 400_000, np.random.default_rng(3))
    v0 = pld_h0_variance(kind, rho)
    assert abs(c.mean()) < 5.0 * np.sqrt(v0 / c.size)
    assert c.var() == pytest.approx(v0, rel=0.03)


@pytest.mark.parametrize("kind,rho,m", CASES)
def test_designed_threshold_false_alarm_rate(kind, rho, m):
    """Smoothed as in the kernel (gain 0.02 / tau per block), the fraction of blocks above
    the threshold designed for p = 1e-2 per block is p within the Gaussian approximation
    of a 50-100-block average: measured 0.87-1.08 p; the band [0.6, 1.6] p is the accuracy
    the design claims (docs/deep.md), not a fit."""
    c = _h0_blocks(kind, rho, m, 400_000, np.random.default_rng(5))
    for tau in (1.0, 2.0):
        al = 0.02 / tau
        y = lfilter([al], [1.0, -(1.0 - al)], c)[1000:]
        frac = float(np.mean(y > pld_threshold(1e-2, tau, kind, rho)))
        assert 0.6e-2 < frac < 1.6e-2, (tau, frac)


def test_threshold_values_and_input_checks():
    """z(2e-5) = 4.1075; alpha = 0.02 / tau: ratio, tau 1 s -> 4.1075 sqrt(0.5 * 0.02 / 1.98)
    = 0.292; pilot_norm at rho = 0.5, tau 2 s -> 4.1075 sqrt(1.5 * 0.01 / 1.99) = 0.357."""
    assert pld_threshold(2e-5, 1.0, "ratio") == pytest.approx(4.1075 * np.sqrt(0.5 * 0.02 / 1.98), rel=1e-4)
    assert pld_threshold(2e-5, 2.0, "pilot_norm", 0.5) == pytest.approx(4.1075 * np.sqrt(1.5 * 0.01 / 1.99),
                                                                      rel=1e-4)
    # the indicator's threshold falls with a longer average and rises as the signal weakens
    assert pld_threshold(2e-5, 2.0, "ratio") < pld_threshold(2e-5, 1.0, "ratio")
    assert pld_threshold(2e-5, 1.0, "costas_norm", 0.5) > pld_threshold(2e-5, 1.0, "costas_norm", 5.0)
    for bad in (dict(p_blk=0.0, tau_s=1.0, kind="ratio"), dict(p_blk=1e-3, tau_s=0.0, kind="ratio"),
                dict(p_blk=1e-3, tau_s=1.0, kind="x")):
        with pytest.raises(ValueError):
            pld_threshold(**bad)
    with pytest.raises(ValueError):
        LoopConfig(pld_p_fa=0.7)


def test_kernel_adaptive_threshold_equals_reference():
    """With pld_p_fa the compiled kernel and the plain-Python reference (which calls
    pld_threshold) give the same indicator and lock flags step by step, for the three
    indicator kinds, at a C/N0 where the designed threshold is crossed (12 dB-Hz, rho 0.3)
    and at 30 dB-Hz."""
    T = 0.02
    tr, aid = aided_ramp(600, (12.0, 30.0), T)
    for kind in ("ratio", "costas_norm", "pilot_norm"):
        cfg = LoopConfig(T=T, pll_bn_hz=3.0, pll_disc="pilot_linear", carrier_aiding=True, dll_bn_hz=0.05,
                         output_rate_hz=50.0, cn0_estimator="power", reacquire=True, pld_kind=kind,
                         pld_tau_s=0.2, pld_p_fa=1e-3, cn0_lock_threshold_dbhz=-50.0)
        S1 = init_state_from_truth(cfg, tr, dphase_cyc=0.1, aiding=aid)
        S2 = S1.copy()
        out_k = run_channels(tr, S1, cfg, np.random.default_rng(7), aiding=aid, diagnostics=True)
        out_r, diag_r = run_reference(tr, S2, cfg, np.random.default_rng(7), aiding=aid)
        np.testing.assert_allclose(out_k.diag["pld"], diag_r[:, :, kn.G_PLD], rtol=1e-9, atol=1e-9, err_msg=kind)
        np.testing.assert_array_equal(out_k.lock, out_r[:, :, kn.O_LOCK], err_msg=kind)
        # the weak channel is declared lost at least once, the strong one never
        assert out_k.lock[:, 0].min() == 0.0 and out_k.lock[:, 1].min() == 1.0, kind


def test_deep_modes_design():
    """Without p_fa the historical fixed threshold; with p_fa every scalar mode's indicator
    is designed for p_fa per second (p_fa * 0.02 per block) with its own time constant."""
    assert deep.loop_config(deep.DeepConfig(mode="aided")).pld_p_fa is None
    assert deep.loop_config(deep.DeepConfig(mode="aided")).pld_tau_s == 0.1
    taus = {"unaided": 0.5, "aided": 1.0, "vector_pll": 1.0, "ultra": 2.0}
    for mode, tau in taus.items():
        lc = deep.loop_config(deep.DeepConfig(mode=mode, p_fa=1e-3))
        assert lc.pld_p_fa == pytest.approx(2e-5) and lc.pld_tau_s == tau, mode
    assert deep.loop_config(deep.DeepConfig(mode="aided", p_fa=1e-3, pld_tau_s=0.4)).pld_tau_s == 0.4
    with pytest.raises(ValueError):
        deep.DeepConfig(pld_tau_s=0.01)


def test_power_detector_window_design():
    """The per-mode window is the shortest of 1, 2, 4, 8 s whose designed threshold (p_fa per
    second, p_fa W per decision) misses the design C/N0 with probability <= 1e-3 per
    decision (else the longest): checked against the closed-form miss probability on both
    sides. The vector mode's design point (12 dB-Hz at T = 10 ms) is not met even at 8 s
    (3.7 % per decision), so it gets the longest window."""
    from deepnav.tracking.detectors import power_detector_pmiss, power_detector_threshold_dbhz, power_detector_window_s

    def pmiss(T, w, c):
        return float(power_detector_pmiss(T, w, power_detector_threshold_dbhz(T, w, 1e-3 * w), c))
    for T, cn0, w_exp in ((1e-3, 30.0, 1.0), (1e-2, 24.0, 1.0), (2e-2, 15.0, 4.0), (1e-2, 12.0, 8.0)):
        w = power_detector_window_s(T, 1e-3, cn0)
        assert w == w_exp
        assert pmiss(T, w, cn0) <= 1e-3 or w == 8.0
        if w > 1.0:
            assert pmiss(T, w / 2, cn0) > 1e-3
    assert 0.03 < pmiss(1e-2, 8.0, 12.0) < 0.05
    for mode, w in (("unaided", 1.0), ("aided", 1.0), ("vector_pll", 1.0), ("ultra", 4.0), ("vector", 8.0)):
        assert deep.DeepConfig(mode=mode, p_fa=1e-3).detector_window == w, mode
    with pytest.raises(ValueError):
        deep.DeepConfig(detector_window_s=0.03)
