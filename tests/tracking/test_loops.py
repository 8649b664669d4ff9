"""Closed-loop tracking against theory: thermal jitter, dynamic stress, measurements."""
import numpy as np
import pytest

from deepnav.constants import C_LIGHT, F_L1, G0
from deepnav.tracking import _kernels as kn
from deepnav.tracking import theory
from deepnav.tracking.channel import (
    LoopConfig,
    aiding_from_range,
    init_state_from_truth,
    run_channels,
    truth_from_range,
)
from deepnav.tracking.loopfilters import pll_gains

LAM = C_LIGHT / F_L1


def _static_run(cfg, cn0_list, n_rep, duration_s, seed, v=120.0):
    """Constant range rate (static geometry: no dynamics stress), random data bits."""
    T = cfg.T
    K = int(round(duration_s / T))
    cn0 = np.repeat(np.asarray(cn0_list, float), n_rep)
    nch = cn0.size
    rho = 2.05e7 + v * np.arange(K + 1)[:, None] * T + np.zeros(nch)
    m = cfg.m_blk
    bits = np.repeat(np.random.default_rng(seed + 1).choice([-1.0, 1.0], (-(-K // m), nch)), m, axis=0)[:K]
    tr = truth_from_range(rho, np.broadcast_to(cn0, (K, nch)), T, bits)
    S = init_state_from_truth(cfg, tr)
    out = run_channels(tr, S, cfg, np.random.default_rng(seed), diagnostics=True)
    return tr, out, cn0


def _jitter(out, T, n_rep, settle_s=2.0):
    n0 = int(round(settle_s / T))
    dphi = out.diag["dphi_cyc"][n0:]
    slips = np.abs(dphi).max(axis=0) > 0.25
    dphi = dphi - dphi.mean(axis=0)
    eps = out.diag["eps_chips"][n0:]
    eps = eps - eps.mean(axis=0)
    pll = np.sqrt(np.mean(dphi.reshape(dphi.shape[0], -1, n_rep) ** 2, axis=(0, 2))) * 360.0
    dll = np.sqrt(np.mean(eps.reshape(eps.shape[0], -1, n_rep) ** 2, axis=(0, 2)))
    return pll, dll, slips


CN0_ALL = [25.0, 30.0, 35.0, 40.0, 45.0]


@pytest.mark.parametrize("case", [
    # (T, PLL Bn, DLL Bn, d, DLL discriminator, C/N0 list)
    (0.02, 2.0, 0.5, 1.0, "emlp_power", CN0_ALL),
    (0.01, 3.0, 0.5, 0.5, "emlp_power", CN0_ALL),
    (0.001, 10.0, 1.0, 1.0, "emlp_power", [35.0, 40.0, 45.0]),
    (0.001, 10.0, 1.0, 0.1, "dot", [35.0, 40.0, 45.0]),
])
def test_pll_and_dll_jitter_match_kaplan_within_20pct(case):
    T, bn, dbn, d, disc, cn0s = case
    cfg = LoopConfig(T=T, pll_order=3, pll_bn_hz=bn, dll_order=1, dll_bn_hz=dbn, spacing_chips=d,
                     dll_disc=disc, output_rate_hz=min(100.0, 1.0 / T),
                     cn0_estimator="nwpr" if T < 0.02 else "moments")
    n_rep = 4
    dur = 300.0 if T >= 0.01 else 40.0
    _, out, _ = _static_run(cfg, cn0s, n_rep, dur, seed=11)
    pll, dll, slips = _jitter(out, T, n_rep)
    assert not slips.any()
    th_pll = theory.pll_jitter_deg(bn, np.array(cn0s), T)
    f = theory.dll_jitter_dot_chips if disc == "dot" else theory.dll_jitter_emlp_chips
    th_dll = f(dbn, np.array(cn0s), T, d)
    print(f"\nT={T} Bn={bn} d={d} {disc}: C/N0 {cn0s}\n  PLL meas {np.round(pll, 3)} deg, "
          f"theory {np.round(th_pll, 3)}, ratio {np.round(pll / th_pll, 3)}\n  DLL meas "
          f"{np.round(dll, 5)} chip, theory {np.round(th_dll, 5)}, ratio {np.round(dll / th_dll, 3)}")
    np.testing.assert_array_less(np.abs(pll / th_pll - 1.0), 0.20)
    np.testing.assert_array_less(np.abs(dll / th_dll - 1.0), 0.20)


def test_formula_breakdown_documented():
    """At T = 1 ms and 30 dB-Hz (2 T C/N0 = 2) the Costas atan is far from linear and the
    Kaplan formula underestimates the jitter (measured ~1.3x); at 25 dB-Hz a 10-Hz loop
    loses lock. This test pins that behaviour so a change in it is noticed."""
    cfg = LoopConfig(T=1e-3, pll_bn_hz=10.0, dll_bn_hz=1.0)
    _, out, _ = _static_run(cfg, [30.0], 4, 40.0, seed=5)
    pll, _, slips = _jitter(out, 1e-3, 4)
    ratio = pll[0] / theory.pll_jitter_deg(10.0, 30.0, 1e-3)
    assert ratio > 1.15


def test_emlp_normalized_gain_loss_at_low_cn0():
    """The instantaneous normalised E-L power has its gain reduced by a^2/(a^2 + 2) (noise in
    the denominator), so its jitter falls BELOW the Kaplan value at low C/N0, and matches
    it at high C/N0."""
    cfg = LoopConfig(T=1e-3, pll_bn_hz=10.0, dll_bn_hz=1.0, dll_disc="emlp_norm")
    _, out, _ = _static_run(cfg, [30.0, 45.0], 4, 40.0, seed=6)
    _, dll, _ = _jitter(out, 1e-3, 4)
    th = theory.dll_jitter_emlp_chips(1.0, np.array([30.0, 45.0]), 1e-3, 1.0)
    r = dll / th
    assert r[0] < 0.6
    assert abs(r[1] - 1.0) < 0.2


def test_discrete_noise_bandwidth_close_to_nominal_for_small_BnT():
    for order, bn, T in [(1, 1.0, 1e-3), (2, 10.0, 1e-3), (3, 10.0, 1e-3), (3, 2.0, 0.02)]:
        c = pll_gains(order, bn)
        beff = theory.discrete_noise_bandwidth(*c, T)
        assert abs(beff / bn - 1.0) < 0.10, (order, bn, T, beff)


def _const_derivative_run(cfg, order, value, duration_s, noise_scale, cn0=45.0):
    """Range with a constant 2nd (order 2) or 3rd (order 3) derivative (m/s^n), from rest."""
    T = cfg.T
    K = int(round(duration_s / T))
    t = np.arange(K + 1) * T
    rho = 2.2e7 - 200.0 * t + (value * t ** 2 / 2 if order == 2 else value * t ** 3 / 6)
    tr = truth_from_range(rho, cn0, T)
    # an unaided PLL cannot follow an acceleration step at t = 0 (infinite jerk): start its
    # frequency-rate integrator on the true rate when the profile has constant acceleration
    fdot = -value / LAM if (order == 2 and cfg.pll_order == 3) else 0.0
    S = init_state_from_truth(cfg, tr, fdot_hz_s=fdot)
    out = run_channels(tr, S, cfg, np.random.default_rng(3), diagnostics=True,
                       noise_scale=noise_scale)
    return out


@pytest.mark.parametrize("noise_scale", [0.0, 1.0])
def test_third_order_pll_jerk_error_matches_closed_form(noise_scale):
    bn = 18.0
    jerk = 10.0 * G0                             # m/s^3 along the line of sight
    cfg = LoopConfig(T=1e-3, pll_order=3, pll_bn_hz=bn)
    out = _const_derivative_run(cfg, 3, jerk, 4.0, noise_scale)
    meas = out.diag["dphi_cyc"][-2000:, 0].mean()
    # phase = -rho/lambda: phase jerk = -jerk/lambda; theta_e = (d3 phase/dt3) / w0^3
    th = theory.steady_state_error(3, bn, -jerk / LAM)
    print(f"\njerk {jerk:.1f} m/s^3, Bn {bn} Hz: measured {meas * 360:.3f} deg, closed form "
          f"{th * 360:.3f} deg, ratio {meas / th:.4f} (noise {noise_scale})")
    assert abs(meas / th - 1.0) < 0.20
    assert abs(out.diag["dphi_cyc"][-2000:, 0]).max() < 0.25


def test_second_order_pll_accel_error_matches_closed_form():
    bn = 15.0
    acc = 2.0 * G0
    cfg = LoopConfig(T=1e-3, pll_order=2, pll_bn_hz=bn)
    out = _const_derivative_run(cfg, 2, acc, 3.0, 0.0)
    meas = out.diag["dphi_cyc"][-1000:, 0].mean()
    th = theory.steady_state_error(2, bn, -acc / LAM)
    print(f"\naccel {acc:.2f} m/s^2, 2nd-order Bn {bn}: measured {meas * 360:.3f} deg, "
          f"closed form {th * 360:.3f} deg, ratio {meas / th:.4f}")
    assert abs(meas / th - 1.0) < 0.20


def test_second_order_dll_unaided_ramp_error():
    """Unaided 2nd-order DLL under constant code-delay acceleration: eps = (d2 tau/dt2)/w0^2."""
    bn = 2.0
    acc = 5.0 * G0
    cfg = LoopConfig(T=1e-3, pll_order=3, pll_bn_hz=15.0, dll_order=2, dll_bn_hz=bn,
                     code_aiding="none")
    out = _const_derivative_run(cfg, 2, acc, 6.0, 0.0)
    meas = out.diag["eps_chips"][-1000:, 0].mean()
    th = theory.steady_state_error(2, bn, acc / (C_LIGHT / 1.023e6))
    assert abs(meas / th - 1.0) < 0.20


def test_fll_assisted_pll_pulls_in_large_frequency_error():
    """2nd-order FLL into 3rd-order PLL converges from 40 Hz; the pure 3-Hz PLL does not."""
    T = 1e-3
    K = 4000
    rho = 2.2e7 + 300.0 * np.arange(K + 1) * T
    tr = truth_from_range(rho, 45.0, T)
    fa = LoopConfig(T=T, pll_order=3, pll_bn_hz=3.0, fll_order=2, fll_bn_hz=10.0)
    pl = LoopConfig(T=T, pll_order=3, pll_bn_hz=3.0)
    res = []
    for cfg in (fa, pl):
        S = init_state_from_truth(cfg, tr, dfreq_hz=40.0)
        out = run_channels(tr, S, cfg, np.random.default_rng(1), diagnostics=True)
        # mean frequency error over the last second (the FLL itself adds ~4 Hz rms of
        # frequency jitter at 10 Hz bandwidth, a real receiver turns it off after pull-in)
        res.append((abs(out.diag["df_hz"][-1000:, 0].mean()), out.diag["pld"][-1, 0]))
    assert res[0][0] < 0.5 and res[0][1] > 0.8
    assert res[1][0] > 5.0 or res[1][1] < 0.5


def test_loss_of_lock_and_reacquisition_from_aiding():
    """A 1-s blockage (C/N0 -> 5 dB-Hz) makes the aided channel declare loss of lock; it is
    re-initialised from the aiding (no search) and tracks again with small errors."""
    T = 1e-3
    K = 6000
    t = np.arange(K + 1) * T
    rho = 2.2e7 - 400.0 * t - 0.5 * 20.0 * t ** 2
    rd = -400.0 - 20.0 * t
    cn0 = np.full(K, 45.0)
    cn0[2000:3000] = 5.0
    tr = truth_from_range(rho, cn0, T)
    aid = aiding_from_range(rho + 3.0, rd[:-1] + 0.05, np.full(K, -20.0), T)
    cfg = LoopConfig(T=T, pll_bn_hz=5.0, carrier_aiding=True, reacquire=True)
    S = init_state_from_truth(cfg, tr, aiding=aid)
    out = run_channels(tr, S, cfg, np.random.default_rng(2), aiding=aid, diagnostics=True)
    lock_t = out.lock[:, 0]
    pld = out.diag["pld"][:, 0]
    assert lock_t[:200].min() == 1.0                       # locked before the blockage
    assert pld[:2000].min() > 0.5 and pld[2000:3000].min() < 0.5
    n_reacq = S[0, kn.S_NREACQ]
    assert n_reacq >= 1                                     # loss declared -> re-initialised
    assert lock_t[-100:].min() == 1.0                      # locked again at the end
    assert pld[-1000:].min() > 0.5
    eps = out.diag["eps_chips"][-1000:, 0]
    assert np.abs(eps).max() < 0.2                         # code back on the peak
    # without aiding there is no prediction to re-initialise from (the 3rd-order NCO coasts)
    cfg_u = LoopConfig(T=T, pll_bn_hz=5.0)
    S_u = init_state_from_truth(cfg_u, tr, fdot_hz_s=20.0 / LAM)
    out_u = run_channels(tr, S_u, cfg_u, np.random.default_rng(2), diagnostics=True)
    assert S_u[0, kn.S_NREACQ] == 0 and out_u.lock.min() == 0.0
    assert np.abs(out.diag["df_hz"][-1000:, 0]).max() < 2.0


def test_measurements_and_their_sigmas():
    """Pseudorange / pseudorange-rate errors vs the theoretical sigmas (within 20 %)."""
    T = 1e-3
    cfg = LoopConfig(T=T, pll_bn_hz=10.0, dll_bn_hz=1.0, output_rate_hz=100.0)
    K = 60_000
    nch = 4
    t = np.arange(K + 1) * T
    rho = (2.1e7 + 150.0 * t)[:, None] + np.zeros(nch)
    cn0 = np.array([35.0, 35.0, 45.0, 45.0])
    tr = truth_from_range(rho, np.broadcast_to(cn0, (K, nch)), T)
    S = init_state_from_truth(cfg, tr)
    out = run_channels(tr, S, cfg, np.random.default_rng(4))
    idx = np.rint(out.t / T).astype(int)
    assert out.pr_m.shape == (K // 10, nch) and np.allclose(np.diff(out.t), 0.01)
    pr_err = out.pr_m - rho[idx]
    prr_true = (rho[idx] - rho[idx - cfg.n_out]) / (cfg.n_out * T)
    prr_err = out.prr_m_s - prr_true
    sl = slice(300, None)
    for j in range(nch):
        s_pr = pr_err[sl, j].std()
        s_prr = prr_err[sl, j].std()
        th_pr, th_prr = (np.median(x[sl, j]) for x in (out.pr_sigma_m, out.prr_sigma_m_s))
        assert abs(pr_err[sl, j].mean()) < 4 * s_pr / np.sqrt(60)   # unbiased (~60 s / 1-s corr)
        assert abs(s_pr / th_pr - 1.0) < 0.2, (j, s_pr, th_pr)
        assert abs(s_prr / th_prr - 1.0) < 0.2, (j, s_prr, th_prr)


def test_betz_bandlimited_formula_reduces_to_kaplan():
    for d in (1.0, 0.5, 0.1):
        for kind, f in (("emlp", theory.dll_jitter_emlp_chips), ("dot", theory.dll_jitter_dot_chips)):
            wide = theory.dll_jitter_bandlimited_chips(1.0, 35.0, 1e-3, d, 2000.0, kind)
            assert abs(wide / f(1.0, 35.0, 1e-3, d) - 1.0) < 0.02, (d, kind)


@pytest.mark.parametrize("bw_chips,d,disc", [(2.0, 1.0, "emlp_power"), (2.0, 0.5, "emlp_power"),
                                             (4.0, 0.2, "dot")])
def test_bandlimited_dll_jitter_matches_betz_within_20pct(bw_chips, d, disc):
    cfg = LoopConfig(T=1e-3, pll_bn_hz=10.0, dll_bn_hz=1.0, spacing_chips=d, dll_disc=disc,
                     frontend_bw_hz=bw_chips * 1.023e6)
    cn0s = [35.0, 40.0, 45.0]
    _, out, _ = _static_run(cfg, cn0s, 4, 40.0, seed=21)
    _, dll, slips = _jitter(out, 1e-3, 4)
    th = theory.dll_jitter_bandlimited_chips(1.0, np.array(cn0s), 1e-3, d, bw_chips,
                                             "dot" if disc == "dot" else "emlp")
    ideal = (theory.dll_jitter_dot_chips if disc == "dot" else theory.dll_jitter_emlp_chips)(
        1.0, np.array(cn0s), 1e-3, d)
    print(f"\nband-limited beta={bw_chips} d={d} {disc}: meas {np.round(dll, 5)}, Betz "
          f"{np.round(th, 5)} (ideal-code Kaplan {np.round(ideal, 5)}), ratio {np.round(dll / th, 3)}")
    assert not slips.any()
    np.testing.assert_array_less(np.abs(dll / th - 1.0), 0.20)
