"""Open carrier loop (vector FLL): the NCO follows the aiding only, the cross/dot FLL
discriminator is measured: kernel against the plain-Python reference, measurement noise
against its closed form, bias against the truth."""
import numpy as np
import pytest

from deepnav.constants import C_LIGHT
from deepnav.tracking import _kernels as kn
from deepnav.tracking.channel import (
    LoopConfig,
    aiding_from_range,
    init_state_from_truth,
    measurement_sigmas,
    run_channels,
    truth_from_range,
    vfll_freq_sigma_hz,
)
from deepnav.tracking.reference import run_reference

F_L1 = 1575.42e6
LAM = C_LIGHT / F_L1


def _geometry(K, T, nch, rd0=-400.0, acc=3.0):
    t = np.arange(K + 1) * T
    rho = 2.1e7 + (rd0 + 50.0 * np.arange(nch))[None, :] * t[:, None] + 0.5 * acc * t[:, None] ** 2
    rd = rd0 + 50.0 * np.arange(nch)[None, :] + acc * t[:-1, None]
    return t, rho, rd


def test_open_loop_kernel_equals_reference():
    T, K, nch = 1e-2, 700, 3
    t, rho, rd = _geometry(K, T, nch)
    cn0 = np.broadcast_to(np.array([45.0, 33.0, 40.0]), (K, nch)).copy()
    cn0[200:450, 2] = -10.0                                # no signal: the C/N0 detector drops channel 2
    bits = np.repeat(np.random.default_rng(1).choice([-1.0, 1.0], (K // 2, nch)), 2, axis=0)
    tr = truth_from_range(rho, cn0, T, bits)
    aid = aiding_from_range(rho + 3.0, rd + 0.4, np.full((K, nch), 3.0), T)     # 0.4 m/s = 2.1 Hz error
    cfg = LoopConfig(T=T, carrier_aiding=True, carrier_loop="open", code_aiding="external",
                     dll_bn_hz=1e-6, cn0_estimator="moments", cn0_window_s=0.5, output_rate_hz=100.0)
    S1 = init_state_from_truth(cfg, tr, aiding=aid)
    S2 = S1.copy()
    out_k = run_channels(tr, S1, cfg, np.random.default_rng(7), aiding=aid, diagnostics=True)
    out_r, diag_r = run_reference(tr, S2, cfg, np.random.default_rng(7), aiding=aid)
    np.testing.assert_allclose(out_k.freq_disc_hz, out_r[:, :, kn.O_EFREQ], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out_k.prr_m_s, out_r[:, :, kn.O_PRR], rtol=1e-9, atol=1e-7)
    np.testing.assert_array_equal(out_k.lock, out_r[:, :, kn.O_LOCK])
    # the NCO followed the aiding only: frequency error = aiding error throughout
    np.testing.assert_allclose(out_k.diag["df_hz"][:, 0], 0.4 / LAM, atol=1e-5)   # round-off of 1e8-cycle phases
    lock2 = out_k.lock[:, 2]
    assert lock2[:150].all() and not lock2[250:450].all() and lock2[-100:].all()   # detector off, then on
    assert S1[:, kn.S_NREACQ].sum() == 0                   # no re-initialisation in the open loop


@pytest.mark.parametrize("cn0", [30.0, 35.0, 40.0, 45.0])
def test_open_loop_rate_noise_and_bias(cn0):
    """Rate measurement -lambda (f_NCO + mean e_f) over 10-ms windows: unbiased, and its
    scatter within 20 % of vfll_freq_sigma_hz (static-rate geometry, 2 Hz aiding error)."""
    T, K, nch = 1e-2, 6000, 4
    t, rho, rd = _geometry(K, T, nch, acc=0.0)
    tr = truth_from_range(rho, cn0, T, np.repeat(np.random.default_rng(2).choice([-1.0, 1.0], (K // 2, nch)), 2, 0))
    aid = aiding_from_range(rho, rd + 0.4, np.zeros((K, nch)), T)
    cfg = LoopConfig(T=T, carrier_aiding=True, carrier_loop="open", code_aiding="external", dll_bn_hz=1e-6,
                     cn0_estimator="moments", output_rate_hz=100.0)
    S = init_state_from_truth(cfg, tr, aiding=aid)
    out = run_channels(tr, S, cfg, np.random.default_rng(int(cn0)), aiding=aid)
    meas = out.prr_m_s - LAM * out.freq_disc_hz               # (Kout, nch)
    true = rd[0][None, :]
    e = (meas - true)[5:]                                    # first window has no previous prompt
    sig = LAM * float(vfll_freq_sigma_hz(cfg, cn0))
    assert 0.8 < e.std() / sig < 1.2
    assert abs(e.mean()) < 4 * sig / np.sqrt(e.size / 2)      # lag-1 correlation -1/2 only helps
    # successive windows share one prompt phase: correlation -1/2
    x = e - e.mean(axis=0)
    c1 = np.mean(x[1:] * x[:-1]) / np.mean(x * x)
    assert -0.6 < c1 < -0.4
    _, prr_sig = measurement_sigmas(cfg, np.array([cn0]))
    assert prr_sig[0] == pytest.approx(sig)


def test_open_loop_needs_carrier_aiding():
    with pytest.raises(ValueError, match="carrier_aiding"):
        LoopConfig(carrier_loop="open")
    with pytest.raises(ValueError, match="carrier_loop"):
        LoopConfig(carrier_aiding=True, carrier_loop="half")
