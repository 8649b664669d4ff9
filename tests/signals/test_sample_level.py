"""Sample level against the correlator level, on the same scenario (same truth arrays):
generator + sample-level E/P/L correlators and loops vs the correlator-output model."""
from __future__ import annotations

import numpy as np

from deepnav.signals import frontend as fe
from deepnav.signals.acquisition import GPS_CA, AcqConfig, acquire
from deepnav.signals.frontend import Recording
from deepnav.signals.generator import quantize, synthesize, synthesize_reference
from deepnav.signals.sample_channel import SampleChannels, correlate, correlate_reference
from deepnav.tracking.channel import LoopConfig, init_state_from_truth, run_channels, truth_from_range
from deepnav.tracking.correlator import nav_bits

FS = 5.0e6
FIF = 1.25e6
T = 1e-3
PRNS = [3, 7, 11, 19, 24, 31]


def scenario(K, cn0, rng, rates=(-480.0, -250.0, -60.0, 90.0, 300.0, 520.0)):
    nch = len(rates)
    t = T * np.arange(K + 1)
    rho0 = 2.0e7 + 3.1e5 * np.arange(nch)
    rho = rho0[None, :] + np.asarray(rates)[None, :] * t[:, None]
    bits = np.stack([nav_bits(K, T, rng) for _ in range(nch)], axis=1)
    return truth_from_range(rho, np.broadcast_to(cn0, (nch,)), T, bits)


def start_from_truth(truth, s):
    """Code phase at sample 0 and carrier phase at t = 0 of satellite s."""
    fd = truth.doppler_hz[0, s]
    tau0 = truth.tau_chips[0, s] + fd * GPS_CA.chip_rate / GPS_CA.carrier_hz * 0.5 * T
    return np.mod(-tau0, 1023), truth.phase_cyc[0, s] - 0.5 * fd * T


def test_synthesis_kernel_matches_reference(rng):
    truth = scenario(5, 45.0, rng)
    a = synthesize(truth, PRNS, FS, FIF, T, rng, noise=False)
    b = synthesize_reference(truth, PRNS, FS, FIF, T, a.size)
    assert np.max(np.abs(a - b)) < 1e-6 * np.max(np.abs(b))
    ac = synthesize(truth, PRNS, FS, FIF, T, rng, complex_out=True, noise=False)
    bc = synthesize_reference(truth, PRNS, FS, FIF, T, ac.size, complex_out=True)
    assert np.max(np.abs(ac - bc)) < 1e-6 * np.max(np.abs(bc))


def test_correlator_kernel_matches_reference(rng):
    x = rng.standard_normal(20000) + 1j * rng.standard_normal(20000)
    codes = [GPS_CA.code(p) for p in (1, 5, 9)]
    args = (137, 5003, FS, np.array([0.1, 0.7, -0.3]), np.array([1.25e6 + 900.0, 1.25e6 - 40.0, 1.2e6]),
            np.array([3.2, 1022.9, 511.5]), np.array([1.023e6 + 0.6, 1.023e6 - 3.0, 1.023e6]), codes, 0.5)
    a = correlate(x, *args)
    b = correlate_reference(x, *args)
    assert np.max(np.abs(a - b)) < 1e-8 * np.max(np.abs(b))
    a = correlate(x.real.copy(), *args)
    b = correlate_reference(x.real.copy(), *args)
    assert np.max(np.abs(a - b)) < 1e-8 * np.max(np.abs(b))


def test_generator_amplitude_is_the_correlator_model(rng):
    """Open loop, NCOs on the truth: the unit-noise prompt has mean |P| = A = sqrt(2 C/N0 T)."""
    truth = scenario(200, 45.0, rng)
    x = synthesize(truth, PRNS, FS, FIF, T, rng)
    rec = Recording(x.astype(np.float32), FS, FIF)
    p0, th0 = zip(*(start_from_truth(truth, s) for s in range(len(PRNS))))
    cfg = LoopConfig(T=T, pll_order=3, pll_bn_hz=0.1, dll_bn_hz=0.01)
    o = SampleChannels(rec, PRNS, p0, truth.doppler_hz[0], cfg, theta0_cyc=np.array(th0),
                       noise_var=FS / 4).run(200)          # thermal noise: sigma^2/2 = fs/4
    a_true = np.sqrt(2 * 10 ** 4.5 * T)
    amp = np.mean(o.IP * truth.bit[: o.IP.shape[0]], axis=0)
    assert np.all(np.abs(amp / a_true - 1.0) < 0.03)
    # unit thermal noise plus the other five satellites' signals (multiple-access noise, C each)
    expected = np.sqrt(1.0 + 5 * 10 ** 4.5 / (FS / 2))                      # 1.031
    assert abs(np.sqrt(np.mean(o.QP ** 2)) / expected - 1.0) < 0.05


def test_sample_level_agrees_with_correlator_model():
    """Same truth (6 satellites, 40 dB-Hz, static range rates, random data bits), same
    loops (3rd-order PLL 15 Hz, carrier-aided DLL 1 Hz, d = 1, T = 1 ms), 3 s: true phase
    and code jitter and the C/N0 estimate agree between the two levels and with theory."""
    rng = np.random.default_rng(7)
    K = 3000
    truth = scenario(K, 40.0, rng)
    cfg = LoopConfig(T=T, pll_order=3, pll_bn_hz=15.0, dll_order=1, dll_bn_hz=1.0, spacing_chips=1.0)
    state = init_state_from_truth(cfg, truth)
    mo = run_channels(truth, state, cfg, rng, diagnostics=True)
    x = synthesize(truth, PRNS, FS, FIF, T, rng)
    rec = Recording(x.astype(np.float32), FS, FIF)
    p0, th0 = zip(*(start_from_truth(truth, s) for s in range(len(PRNS))))
    so = SampleChannels(rec, PRNS, p0, truth.doppler_hz[0], cfg, theta0_cyc=np.array(th0)).run(K)
    k = so.IP.shape[0]
    assert k >= K - 1
    sl = slice(500, k - 1)
    # sample-level true errors at mid interval
    th_mid = so.theta_cyc[:-1] + 0.5 * so.doppler_hz[:-1] * T
    dphi = truth.phase_cyc[: k - 1] - th_mid
    dphi = dphi - 0.5 * np.round(2.0 * dphi)                    # Costas: modulo half a cycle
    dp = np.mod(so.code_phase_chips[1:] - so.code_phase_chips[:-1] + 511.5, 1023) - 511.5
    p_rep = so.code_phase_chips[:-1] + 0.5 * (GPS_CA.chip_rate * T + dp)   # 1023 chips a period + residual
    p_sig = GPS_CA.chip_rate * (np.arange(k - 1)[:, None] + 0.5) * T - truth.tau_chips[: k - 1]
    eps = np.mod(p_rep - p_sig + 511.5, 1023) - 511.5
    s_phase = np.std(dphi[sl])
    m_phase = np.std(mo.diag["dphi_cyc"][sl])
    s_code = np.std(eps[sl])
    m_code = np.std(mo.diag["eps_chips"][sl])
    assert 0.85 < s_phase / m_phase < 1.18, (s_phase, m_phase)
    assert 0.8 < s_code / m_code < 1.25, (s_code, m_code)
    kaplan_phase = np.sqrt(15.0 / 1e4 * (1 + 1 / (2 * T * 1e4))) / (2 * np.pi)
    assert 0.85 < s_phase / kaplan_phase < 1.25
    kaplan_code = np.sqrt(1.0 * 1.0 / (2 * 1e4) * (1 + 2 / ((2 - 1.0) * T * 1e4)))
    assert 0.8 < s_code / kaplan_code < 1.25
    cn0_s = so.cn0_dbhz(T, last=2000)
    assert np.all(np.abs(cn0_s - 40.0) < 0.7)
    assert np.max(np.abs(np.median(cn0_s) - np.median(mo.cn0_dbhz[-1]))) < 0.7
    print(f"phase jitter sample/model/Kaplan {s_phase:.5f}/{m_phase:.5f}/{kaplan_phase:.5f} cyc, code"
          f" {s_code:.5f}/{m_code:.5f}/{kaplan_code:.5f} chip, C/N0 {np.round(cn0_s, 2)}")


def test_two_bit_quantisation_loss(rng, tmp_path):
    """Written as sxnsr2 and read back; the C/N0 seen in the 2-bit samples is lower by the
    2-bit loss (0.55 dB at the ideal threshold; thresholds at sigma here)."""
    truth = scenario(400, 45.0, rng)
    x = synthesize(truth, PRNS, FS, FIF, T, rng)
    q = quantize(x, 2, FS)
    fe.write_samples(tmp_path / "s.bin", q, "sxnsr2")
    rec2 = fe.read_samples(tmp_path / "s.bin", "sxnsr2", FS, FIF)
    assert np.array_equal(rec2.samples, q)
    p0, th0 = zip(*(start_from_truth(truth, s) for s in range(len(PRNS))))
    cfg = LoopConfig(T=T, pll_order=3, pll_bn_hz=0.1, dll_bn_hz=0.01)
    cn0 = {}
    for name, r in (("float", Recording(x.astype(np.float32), FS, FIF)), ("2bit", rec2)):
        o = SampleChannels(r, PRNS, p0, truth.doppler_hz[0], cfg, theta0_cyc=np.array(th0)).run(400)
        cn0[name] = np.mean(o.cn0_dbhz(T))
    loss = cn0["float"] - cn0["2bit"]
    assert 0.35 < loss < 0.8, loss
    # and the acquisition finds them at the right code phase and Doppler
    res = acquire(rec2, AcqConfig(prns=tuple(PRNS), doppler_max_hz=3000.0, doppler_step_hz=250.0))
    assert res.detected.all()
    assert np.all(np.abs(res.doppler_hz - truth.doppler_hz[0]) < 5.0)
    cp_err = np.mod(res.code_phase_chips - np.array(p0) + 511.5, 1023) - 511.5
    assert np.all(np.abs(cp_err) < 0.1)


def test_formats_round_trip(tmp_path, rng):
    for name, f in fe.FORMATS.items():
        n = 64
        lv = f.levels if f.bits < 8 else np.arange(-2 ** (f.bits - 1), 2 ** (f.bits - 1)) if f.encoding == "twos" \
            else np.arange(-128, 128)
        v = rng.choice(np.asarray(lv, dtype=float), size=n)
        if f.complex:
            v = v + 1j * rng.choice(np.asarray(lv, dtype=float), size=n)
        fe.write_samples(tmp_path / name, v, f)
        back = fe.read_samples(tmp_path / name, name, 4e6, 1e6 if not f.complex else 0.0)
        assert np.array_equal(back.samples, v.astype(back.samples.dtype)), name


def test_sxnsr2_bit_layout():
    """README: four samples a byte, least significant pair first, 00=0, 01=+1, 10=-2, 11=-1."""
    b = np.array([0b11100100], dtype=np.uint8)            # pairs (LSB first): 00, 01, 10, 11
    assert fe.decode_bytes(b, fe.get_format("sxnsr2")).tolist() == [0.0, 1.0, -2.0, -1.0]
    assert fe.decode_bytes(np.array([0b01000000], np.uint8), fe.get_format("sign1")).tolist()[:2] == [1.0, -1.0]


def test_beidou_b1i_generate_acquire_track(rng):
    """BeiDou B1I (2046 chips, 2.046 Mchip/s, 1561.098 MHz): generated at 10 MHz real IF,
    acquired at the right code phase and Doppler, then tracked with the same loops."""
    from deepnav.constants import B1I_CHIP_RATE, F_B1I
    from deepnav.signals.acquisition import BDS_B1I
    fs, fif = 10e6, 2.5e6
    prns = [6, 14, 33]
    K = 300
    t = T * np.arange(K + 1)
    rho = np.array([2.2e7, 3.6e7, 2.5e7])[None, :] + np.array([-350.0, 40.0, 610.0])[None, :] * t[:, None]
    truth = truth_from_range(rho, np.array([44.0, 42.0, 46.0]), T, carrier_hz=F_B1I, chip_rate=B1I_CHIP_RATE)
    x = synthesize(truth, prns, fs, fif, T, rng, signal=BDS_B1I)
    rec = Recording(quantize(x, 2, fs), fs, fif)
    res = acquire(rec, AcqConfig(signal=BDS_B1I, prns=tuple(prns) + (1, 20), doppler_max_hz=4000.0))
    assert res.detected.tolist() == [True, True, True, False, False]
    tau0 = truth.tau_chips[0] + truth.doppler_hz[0] / F_B1I * B1I_CHIP_RATE * 0.5 * T
    cp_err = np.mod(res.code_phase_chips[:3] + tau0 + 1023, 2046) - 1023
    assert np.all(np.abs(cp_err) < 0.1)
    assert np.all(np.abs(res.doppler_hz[:3] - truth.doppler_hz[0]) < 5.0)
    cfg = LoopConfig(T=T, pll_order=2, pll_bn_hz=20.0, fll_order=1, fll_bn_hz=10.0, dll_bn_hz=2.0,
                     carrier_hz=F_B1I, chip_rate=B1I_CHIP_RATE)
    o = SampleChannels(rec, prns, res.code_phase_chips[:3], res.doppler_hz[:3], cfg, signal=BDS_B1I).run(K)
    cn0 = o.cn0_dbhz(T, last=150)
    assert np.all(np.abs(cn0 - (np.array([44.0, 42.0, 46.0]) - 0.7)) < 1.0), cn0


def test_decimated_search_matches_full_rate(rng):
    """Search on baseband decimated by 5 (20 -> 4 MHz), re-measured at full rate: same
    detections, code phases within 0.02 chip and Dopplers within 1 Hz of the full-rate search."""
    fs, fif = 20e6, 4.5e6
    truth = scenario(30, 42.0, rng)
    x = quantize(synthesize(truth, PRNS, fs, fif, T, rng), 2, fs)
    rec = Recording(x, fs, fif)
    prns = tuple(PRNS) + (2, 30)
    full = acquire(rec, AcqConfig(prns=prns, doppler_max_hz=2500.0))
    dec = acquire(rec, AcqConfig(prns=prns, doppler_max_hz=2500.0, decimate=5))
    assert dec.info["decimation"] == 5
    assert full.detected.tolist() == dec.detected.tolist() == [True] * 6 + [False] * 2
    dcp = np.mod(full.code_phase_chips[:6] - dec.code_phase_chips[:6] + 511.5, 1023) - 511.5
    assert np.all(np.abs(dcp) < 0.02)
    assert np.all(np.abs(full.doppler_hz[:6] - dec.doppler_hz[:6]) < 1.0)


def test_aided_narrow_loop_keeps_lock_at_7g():
    """The deep-coupling path at sample level: the line-of-sight acceleration ramps from 0
    to 7 g in 0.5 s (jerk 137 m/s^3) and holds, 40 dB-Hz, 1.2 s. A 3-Hz 3rd-order PLL at
    T = 10 ms with carrier aiding (Doppler and rate from the truth + 0.05 m/s white error,
    as a navigation filter supplies) keeps the true phase error within +/-0.1 cycle; the
    same loop unaided slips (its jerk error jerk/(lambda w0^3) = 13 cycles); the unaided
    18-Hz loop at T = 1 ms (jerk error 0.06 cycle) holds."""
    from deepnav.constants import C_LIGHT, F_L1, G0
    rng = np.random.default_rng(5)
    lam = C_LIGHT / F_L1
    amax, tr, v0, r0 = 7 * G0, 0.5, -150.0, 2.2e7
    j = amax / tr

    def kin(t):
        t = np.asarray(t, dtype=float)
        t1 = np.minimum(t, tr)
        t2 = np.maximum(t - tr, 0.0)
        r = r0 + v0 * t + j * t1 ** 3 / 6 + 0.5 * j * tr ** 2 * t2 + 0.5 * amax * t2 ** 2
        v = v0 + 0.5 * j * t1 ** 2 + amax * t2
        acc = np.where(t < tr, j * t, amax)
        return r, v, acc

    Tg = 1e-3
    K = 1200
    truth = truth_from_range(kin(Tg * np.arange(K + 1))[0][:, None], np.array([40.0]), Tg,
                             np.repeat(rng.choice([-1.0, 1.0], size=K // 20 + 1), 20)[:K, None])
    rec = Recording(synthesize(truth, [9], FS, FIF, Tg, rng).astype(np.float32), FS, FIF)
    p0, th0 = start_from_truth(truth, 0)

    def run(cfg, aided):
        Tl = cfg.T
        Kl = int(round(K * Tg / Tl))
        ts = Tl * np.arange(Kl)
        _, v, acc = kin(ts)
        aid_f = aid_r = None
        f0 = truth.doppler_hz[0, 0]
        if aided:
            aid_f = ((-(v + rng.normal(0.0, 0.05, Kl))) / lam)[:, None]
            aid_r = (-acc / lam)[:, None]
            f0 = 0.0
        o = SampleChannels(rec, [9], [p0], [f0], cfg, theta0_cyc=th0).run(Kl, aid_f, aid_r)
        tm = ts[: o.IP.shape[0]] + 0.5 * Tl
        dphi = -kin(tm)[0] / lam - (o.theta_cyc[:, 0] + 0.5 * o.doppler_hz[:, 0] * Tl)
        dphi = dphi - np.round(dphi[0])                      # whole cycles of the start
        return dphi - 0.5 * np.round(2.0 * dphi)              # Costas: modulo half a cycle, and
        # a slip shows as |dphi| reaching 1/4

    narrow = dict(T=0.01, pll_order=3, pll_bn_hz=3.0, dll_bn_hz=0.5, output_rate_hz=100.0)
    d_aided = run(LoopConfig(**narrow, carrier_aiding=True), True)
    d_unaided = run(LoopConfig(**narrow), False)
    d_wide = run(LoopConfig(T=1e-3, pll_order=3, pll_bn_hz=18.0, dll_bn_hz=1.0), False)
    print(f"max |dphi| aided {np.max(np.abs(d_aided)):.3f}, unaided narrow {np.max(np.abs(d_unaided)):.3f},"
          f" unaided wide {np.max(np.abs(d_wide)):.3f} cycles")
    assert np.max(np.abs(d_aided)) < 0.1, np.max(np.abs(d_aided))
    assert np.max(np.abs(d_unaided)) > 0.24
    assert np.max(np.abs(d_wide)) < 0.15, np.max(np.abs(d_wide))


def test_longer_coherent_integration_gains(rng):
    """4-ms coherent blocks (bit-aligned here) x 3 against 1 ms x 12 on the same 12 ms of
    a 37 dB-Hz signal: the per-block SNR S/K - 1 = C/N0 T_c is 4x larger (20 against 5;
    same bin scallop, 62.5- against 250-Hz steps) and both find the right code phase."""
    truth = scenario(12, 37.0, rng)
    x = synthesize(truth, PRNS, FS, FIF, T, rng, n_samples=int(12 * T * FS))
    rec = Recording(x.astype(np.float32), FS, FIF)
    f = truth.doppler_hz[0, 0]
    c4 = acquire(rec, AcqConfig(coherent_ms=4, noncoherent=3, prns=(PRNS[0],), doppler_center_hz=f,
                                doppler_max_hz=250.0, doppler_step_hz=62.5))
    c1 = acquire(rec, AcqConfig(coherent_ms=1, noncoherent=12, prns=(PRNS[0],), doppler_center_hz=f,
                                doppler_max_hz=250.0, doppler_step_hz=250.0))
    p0, _ = start_from_truth(truth, 0)
    for r in (c4, c1):
        assert r.detected[0]
        assert abs((r.code_phase_chips[0] - p0 + 511.5) % 1023 - 511.5) < 0.1
    snr4 = c4.metric[0] / 3 - 1
    snr1 = c1.metric[0] / 12 - 1
    assert 2.5 < snr4 / snr1 < 6.0, (snr4, snr1)


def test_spectrally_inverted_front_end(rng):
    """A front end that inverts the spectrum (complex samples conjugated, IF -> -IF):
    declared ``inverted=True``, acquisition and tracking see the same Dopplers, code
    phases and C/N0 as on the original samples."""
    truth = scenario(200, 44.0, rng)
    x = synthesize(truth, PRNS, FS, FIF, T, rng, complex_out=True)
    normal = Recording(x.astype(np.complex64), FS, FIF)
    inv = Recording(np.conj(x).astype(np.complex64), FS, -FIF, inverted=True)
    cfg = AcqConfig(prns=tuple(PRNS), doppler_max_hz=3000.0)
    a, b = acquire(normal, cfg), acquire(inv, cfg)
    assert a.detected.all() and b.detected.all()
    assert np.allclose(a.doppler_hz, b.doppler_hz, atol=0.5)
    assert np.allclose(a.code_phase_chips, b.code_phase_chips, atol=0.02)
    lc = LoopConfig(T=T, pll_order=2, pll_bn_hz=20.0, fll_order=1, fll_bn_hz=10.0, dll_bn_hz=2.0)
    ca = SampleChannels(normal, PRNS, a.code_phase_chips, a.doppler_hz, lc).run(200).cn0_dbhz(T, last=100)
    cb = SampleChannels(inv, PRNS, b.code_phase_chips, b.doppler_hz, lc).run(200).cn0_dbhz(T, last=100)
    assert np.all(np.abs(ca - cb) < 0.5) and np.all(np.abs(ca - 44.0) < 1.5)
