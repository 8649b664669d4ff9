"""Benchmark: twelve aided channels at 1 kHz for 800 s (9.6 M channel-epochs) on one core.

Run: .venv/bin/python benchmarks/bench_tracking.py [duration_s]
Truth and aiding are generated in 20-s chunks (as the deep-coupling engine would feed
them); the kernel time and the total time are reported separately.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from deepnav.tracking.channel import (
    LoopConfig,
    aiding_from_range,
    init_state_from_truth,
    run_channels,
    truth_from_range,
)


def main(duration_s: float = 800.0, nch: int = 12, chunk_s: float = 20.0) -> None:
    T = 1e-3
    cfg = LoopConfig(T=T, pll_order=3, pll_bn_hz=3.0, carrier_aiding=True, dll_bn_hz=0.5)
    rng_geo = np.random.default_rng(0)
    r0 = rng_geo.uniform(2.0e7, 2.5e7, nch)
    v0 = rng_geo.uniform(-800.0, 800.0, nch)
    a0 = rng_geo.uniform(-0.2, 0.2, nch)
    cn0 = rng_geo.uniform(30.0, 48.0, nch)
    rng = np.random.default_rng(1)
    Kc = int(round(chunk_s / T))
    n_chunks = int(round(duration_s / chunk_s))
    # warm-up / compile on a tiny run
    t = np.arange(11)[:, None] * T
    tr = truth_from_range(r0 + v0 * t, cn0, T)
    ad = aiding_from_range(r0 + v0 * t, np.broadcast_to(v0, (10, nch)), np.zeros((10, nch)), T)
    run_channels(tr, init_state_from_truth(cfg, tr, aiding=ad), cfg, rng, ad)
    S = None
    t_kernel = 0.0
    t0 = time.perf_counter()
    for ic in range(n_chunks):
        t = (ic * Kc + np.arange(Kc + 1))[:, None] * T
        rho = r0 + v0 * t + 0.5 * a0 * t ** 2
        rd = (v0 + a0 * t)[:-1]
        bits = np.repeat(rng.choice([-1.0, 1.0], (Kc // 20, nch)), 20, axis=0)
        tr = truth_from_range(rho, np.broadcast_to(cn0, (Kc, nch)), T, bits)
        ad = aiding_from_range(rho, rd + 0.02 * rng.standard_normal(rd.shape),
                               np.broadcast_to(a0, (Kc, nch)), T)
        if S is None:
            S = init_state_from_truth(cfg, tr, aiding=ad)
        tk = time.perf_counter()
        out = run_channels(tr, S, cfg, rng, ad)
        t_kernel += time.perf_counter() - tk
    total = time.perf_counter() - t0
    n = n_chunks * Kc * nch
    print(f"{nch} channels x {n_chunks * Kc} intervals = {n / 1e6:.2f} M channel-epochs")
    print(f"kernel {t_kernel:.2f} s ({t_kernel / n * 1e9:.0f} ns/channel-epoch), "
          f"total incl. truth/aiding generation {total:.2f} s")
    print(f"final lock flags {out.lock[-1].astype(int)}, C/N0 est - true "
          f"{np.round(out.cn0_dbhz[-1] - cn0, 2)} dB")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 800.0)
