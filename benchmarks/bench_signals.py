"""Benchmark: sample-level tracking of 12 channels at 4.092 MHz (real IF, 1-ms intervals)
on one core, as a ratio against real time, and against a plain numpy correlator (the
same E/P/L correlation, vectorised per interval and channel) in the same script; and the
FFT acquisition of the shared flight recording (32 PRNs, 10 x 1 ms) if present.

Run: .venv/bin/python benchmarks/bench_signals.py [seconds_of_signal]
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from deepnav.signals.acquisition import AcqConfig, acquire
from deepnav.signals.frontend import Recording, read_samples
from deepnav.signals.generator import quantize, synthesize
from deepnav.signals.sample_channel import SampleChannels
from deepnav.tracking.channel import LoopConfig, truth_from_range

FS = 4.092e6
FIF = 1.023e6
T = 1e-3


def numpy_correlate(x, i0, n, theta, fnco, p, prate, codes, d):
    """Plain numpy E/P/L for one interval, all channels (the peer)."""
    m = np.arange(n)
    out = np.empty((len(codes), 6))
    seg = x[i0:i0 + n]
    for c, code in enumerate(codes):
        z = seg * np.exp(-2j * np.pi * (theta[c] + fnco[c] * m / FS))
        ph = p[c] + prate[c] * m / FS
        for j, off in enumerate((0.5 * d, 0.0, -0.5 * d)):
            s = z @ code[(ph + off).astype(np.int64) % code.size]
            out[c, 2 * j], out[c, 2 * j + 1] = s.real, s.imag
    return out


def main(seconds: float = 2.0, nch: int = 12) -> None:
    rng = np.random.default_rng(0)
    K = int(round(seconds / T))
    prns = list(range(1, nch + 1))
    v = rng.uniform(-700.0, 700.0, nch)
    rho = 2.1e7 + 2e5 * np.arange(nch) + v * (T * np.arange(K + 1))[:, None]
    truth = truth_from_range(rho, rng.uniform(38.0, 48.0, nch), T)
    t0 = time.perf_counter()
    x = quantize(synthesize(truth, prns, FS, FIF, T, rng), 2, FS)
    t_gen = time.perf_counter() - t0
    rec = Recording(x, FS, FIF)
    tau0 = truth.tau_chips[0] + truth.doppler_hz[0] / 1540.0 * 0.5 * T
    cfg = LoopConfig(T=T, pll_order=3, pll_bn_hz=15.0, dll_bn_hz=1.0)
    SampleChannels(rec, prns, np.mod(-tau0, 1023), truth.doppler_hz[0], cfg).run(3)     # compile
    best = np.inf
    for _ in range(3):
        ch = SampleChannels(rec, prns, np.mod(-tau0, 1023), truth.doppler_hz[0], cfg)
        t0 = time.perf_counter()
        o = ch.run(K)
        best = min(best, time.perf_counter() - t0)
    locked = np.mean(np.abs(o.IP[-200:]), axis=0) > 3 * np.std(o.QP[-200:], axis=0)
    codes = [c.astype(np.float64) for c in (ch.sig.code(p) for p in prns)]
    n_np = 50
    N = int(round(T * FS))
    t0 = time.perf_counter()
    for k in range(n_np):
        numpy_correlate(x, k * N, N, np.zeros(nch), FIF + truth.doppler_hz[0], np.zeros(nch),
                        np.full(nch, 1.023e6), codes, 1.0)
    t_np = (time.perf_counter() - t0) / (n_np * T)          # seconds per second of signal
    rt = best / seconds
    print(f"sample-level tracking, {nch} channels, fs {FS / 1e6:.3f} MHz, 2-bit real IF, {seconds:g} s:"
          f" {best:.3f} s = {1 / rt:.1f}x real time (one core), {int(locked.sum())}/{nch} channels locked")
    print(f"plain numpy correlator (same E/P/L, correlation only): {t_np:.2f} s per s = {1 / t_np:.2f}x real"
          f" time; numba tracking is {t_np / rt:.0f}x faster")
    print(f"generation of {seconds:g} s of 2-bit samples ({nch} satellites): {t_gen:.2f} s")
    p = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "if-flight-2012-01-26" / "sxnsr_flight.stream"
    if p.exists():
        r = read_samples(p, "sxnsr2", 20.48e6, 5499998.47412109)
        t0 = time.perf_counter()
        res = acquire(r, AcqConfig())
        print(f"acquisition of the flight recording (32 PRNs, +/-7 kHz in 250 Hz, 10 x 1 ms at 20.48 MHz):"
              f" {time.perf_counter() - t0:.2f} s, {int(res.detected.sum())} detected")


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:2]))
