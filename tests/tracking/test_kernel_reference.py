"""The numba kernel equals the plain-Python reference step by step."""
import numpy as np

from deepnav.tracking import _kernels as kn
from deepnav.tracking.channel import (
    ChannelBank,
    LoopConfig,
    aiding_from_range,
    init_state_from_truth,
    run_channels,
    truth_from_range,
)
from deepnav.tracking.reference import run_reference


def _scenario(K=600, seed=0):
    T = 1e-3
    t = np.arange(K + 1) * T
    rho = np.stack([2.1e7 + 300 * t + 5 * t ** 2, 2.3e7 - 150 * t + 0.5 * 40 * t ** 3,
                    2.0e7 + 10 * t, 2.4e7 - 600 * t - 8 * t ** 2], axis=1)
    rd = np.gradient(rho, T, axis=0)
    ra = np.gradient(rd, T, axis=0)
    cn0 = np.broadcast_to(np.array([45.0, 38.0, 30.0, 41.0]), (K, 4)).copy()
    cn0[300:360, 3] = 0.0                       # forces a loss of lock on channel 3
    bits = np.repeat(np.random.default_rng(seed).choice([-1.0, 1.0], (K // 20, 4)), 20, axis=0)
    tr = truth_from_range(rho, cn0, T, bits)
    aid = aiding_from_range(rho + 2.0, rd[:-1] + 0.03, ra[:-1], T)
    cfgs = [LoopConfig(T=T, pll_order=3, pll_bn_hz=15.0, dll_disc="emlp_norm",
                       frontend_bw_hz=4.0e6),
            LoopConfig(T=T, pll_order=2, pll_bn_hz=10.0, fll_order=1, fll_bn_hz=5.0,
                       dll_disc="dot", spacing_chips=0.5, cn0_estimator="moments",
                       frontend_bw_hz=2.046e6,
                       cn0_window_s=0.2),
            LoopConfig(T=T, pll_order=0, fll_order=2, fll_bn_hz=8.0, code_aiding="none",
                       dll_order=2, dll_bn_hz=2.0, pll_disc="pilot", cn0_window_s=0.1),
            LoopConfig(T=T, pll_order=3, pll_bn_hz=4.0, carrier_aiding=True,
                       code_aiding="external", lost_blocks=2, pld_tau_s=0.02,
                       cn0_window_s=0.1)]
    return tr, aid, cfgs


def test_kernel_equals_reference():
    tr, aid, cfgs = _scenario()
    S1 = init_state_from_truth(cfgs, tr, dphase_cyc=0.05, dfreq_hz=3.0, dtau_chips=0.1, aiding=aid)
    S2 = S1.copy()
    out_k = run_channels(tr, S1, cfgs, np.random.default_rng(7), aiding=aid, diagnostics=True)
    out_r, diag_r = run_reference(tr, S2, cfgs, np.random.default_rng(7), aiding=aid)
    for name, j in [("dphi_cyc", kn.G_DPHI), ("eps_chips", kn.G_EPS), ("df_hz", kn.G_DF),
                    ("IP", kn.G_IP), ("QP", kn.G_QP), ("pld", kn.G_PLD), ("ep_cyc", kn.G_EP),
                    ("ec_chips", kn.G_EC), ("fnco_hz", kn.G_FNCO)]:
        np.testing.assert_allclose(out_k.diag[name], diag_r[:, :, j], rtol=1e-9, atol=1e-9,
                                   err_msg=name)
    np.testing.assert_allclose(out_k.pr_m, out_r[:, :, kn.O_PR], rtol=1e-13)
    np.testing.assert_allclose(out_k.prr_m_s, out_r[:, :, kn.O_PRR], rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(out_k.cn0_dbhz, out_r[:, :, kn.O_CN0], rtol=1e-9)
    np.testing.assert_array_equal(out_k.lock, out_r[:, :, kn.O_LOCK])
    # the scenario exercises loss of lock + re-initialisation on channel 3
    assert S1[3, kn.S_NREACQ] >= 1


def test_chunked_run_equals_single_run():
    """Running in chunks (as the deep-coupling engine will, with fresh aiding) is seamless."""
    tr, aid, cfgs = _scenario(K=1000)
    S1 = init_state_from_truth(cfgs, tr, aiding=aid)
    S2 = S1.copy()
    full = run_channels(tr, S1, cfgs, np.random.default_rng(3), aiding=aid, diagnostics=True)
    bank = ChannelBank(cfgs, S2, np.random.default_rng(3))
    parts = []
    for a, b in [(0, 370), (370, 1000)]:
        sl = slice(a, b)
        trc = type(tr)(tr.tau_chips[sl], tr.phase_cyc[sl], tr.doppler_hz[sl], tr.cn0_dbhz[sl],
                       tr.bit[sl])
        adc = type(aid)(aid.doppler_hz[sl], aid.doppler_rate_hz_s[sl],
                        aid.code_doppler_chips_s[sl], aid.tau_chips[sl])
        parts.append(bank.run(trc, adc, diagnostics=True))
    np.testing.assert_array_equal(np.concatenate([p.diag["dphi_cyc"] for p in parts]),
                                  full.diag["dphi_cyc"])
    np.testing.assert_array_equal(np.concatenate([p.pr_m for p in parts]), full.pr_m)
    np.testing.assert_array_equal(S1, S2)
    assert bank.lock.shape == (4,) and bank.n_reacquisitions.shape == (4,)
