"""IF / baseband sample generator driven by the correlator model's truth.

Input: a :class:`deepnav.tracking.channel.SignalTruth` (per coherent interval k of length
T and satellite s: mid-interval code delay ``tau_chips``, carrier phase ``phase_cyc``,
mean Doppler ``doppler_hz``, ``cn0_dbhz``, data ``bit``) -- the very arrays the
correlator-level channels are driven with (so a scenario's satellites, dynamics,
receiver clock, C/N0 and data bits are the same at both levels; the pseudorange in
``truth_from_range`` includes the receiver clock). Within interval k the delay and phase
are continued linearly from mid-interval:

    tau(t) = tau_k + taudot_k (t - t_k),  taudot_k = -f_D,k R_c / f_c   [chips]
    phi(t) = phi_k + f_D,k (t - t_k)                                     [cycles]

and the received code phase is p(t) = R_c t - tau(t) (chip index, mod code length).

Samples at t_n = n / fs, noise density N0 = 1 (so C = 10^(C/N0 / 10)):

    real:     x_n = sqrt(2 C) D c(p) cos(2 pi (f_IF t_n + phi)) + w_n,   w_n ~ N(0, fs/2)
    complex:  x_n = sqrt(C) D c(p) exp(j 2 pi (f_IF t_n + phi)) + w_n,   w_n ~ CN(0, fs)

(two-sided noise density N0/2 over [-fs/2, fs/2] for real samples, N0 over [-fs/2, fs/2]
for complex; in both cases the correlator over T seconds has coherent SNR C/N0 T, as in
:mod:`deepnav.tracking.correlator`). Quantisation to b bits (two's complement, mid-rise):
``q = clip(floor(x / Delta), -2^(b-1), 2^(b-1) - 1)`` with ``Delta = k_b sigma / 2^(b-1)``
(k_b = 2 for 2 bits -- thresholds at 0, +/- sigma, near the optimum 0.996 sigma -- 3 for
4 bits, 4 for 8 and 16 bits), per component; 1 bit: the sign (+1 for x >= 0). The
integers q are what :func:`deepnav.signals.frontend.write_samples` stores (e.g. format
``sxnsr2`` / ``int2``); the expected losses are 1.96 dB (1 bit), 0.55 dB (2 bits).
"""
from __future__ import annotations

import numpy as np

from deepnav.constants import C_LIGHT
from deepnav.signals import _kernels as kn
from deepnav.signals.acquisition import GPS_CA, Signal
from deepnav.tracking.channel import SignalTruth

__all__ = ["synthesize", "quantize", "synthesize_reference", "truth_from_table"]

_CLIP_SIGMA = {1: 1.0, 2: 2.0, 4: 3.0, 8: 4.0, 16: 4.0}


def _prepare(truth: SignalTruth, prns, signal: Signal, complex_out: bool):
    K, ns = truth.shape
    if len(prns) != ns:
        raise ValueError(f"{len(prns)} PRNs for {ns} channels of truth")
    codes, lens = kn.code_tables([signal.code(p) for p in prns])
    c = 10.0 ** (0.1 * truth.cn0_dbhz)
    amp = np.sqrt(c) if complex_out else np.sqrt(2.0 * c)
    rate = -truth.doppler_hz * signal.chip_rate / signal.carrier_hz
    return codes, lens, amp, rate


def synthesize(truth: SignalTruth, prns, fs: float, fif: float, T: float, rng: np.random.Generator,
               complex_out: bool = False, signal: Signal = GPS_CA, noise: bool = True,
               n_samples: int | None = None) -> np.ndarray:
    """Unquantised samples (float64 or complex128, (n,)) over the K intervals of ``truth``
    (or the first ``n_samples``); see the module docstring."""
    K, ns = truth.shape
    n = int(np.floor(K * T * fs)) if n_samples is None else int(n_samples)
    codes, lens, amp, rate = _prepare(truth, prns, signal, complex_out)
    re = np.zeros(n)
    im = np.zeros(n if complex_out else 1)
    kn.synth_kernel(re, im, 0, float(fs), float(fif), float(T), truth.tau_chips, rate, truth.phase_cyc,
                    truth.doppler_hz, amp, truth.bit, codes, lens, signal.chip_rate, complex_out)
    if noise:
        sig = np.sqrt(0.5 * fs)
        re += sig * rng.standard_normal(n)
        if complex_out:
            im += sig * rng.standard_normal(n)
    return re + 1j * im if complex_out else re


def synthesize_reference(truth: SignalTruth, prns, fs: float, fif: float, T: float, n_samples: int,
                         complex_out: bool = False, signal: Signal = GPS_CA) -> np.ndarray:
    """Plain numpy version of the noise-free synthesis (tests the kernel)."""
    codes, lens, amp, rate = _prepare(truth, prns, signal, complex_out)
    t = np.arange(n_samples) / fs
    k = np.minimum(np.floor(t / T).astype(int), truth.shape[0] - 1)
    dtm = t - (k + 0.5) * T
    out = np.zeros(n_samples, dtype=complex if complex_out else float)
    for s in range(truth.shape[1]):
        tau = truth.tau_chips[k, s] + rate[k, s] * dtm
        p = np.mod(signal.chip_rate * t - tau, lens[s])
        c = codes[s, p.astype(int)]
        ph = 2 * np.pi * (fif * t + truth.phase_cyc[k, s] + truth.doppler_hz[k, s] * dtm)
        g = amp[k, s] * truth.bit[k, s] * c
        out += g * (np.exp(1j * ph) if complex_out else np.cos(ph))
    return out


def quantize(x: np.ndarray, bits: int, fs: float) -> np.ndarray:
    """Quantise samples of noise standard deviation sqrt(fs/2) per component (module
    docstring); returns integers (float32 or complex64 on the format's levels)."""
    if bits not in _CLIP_SIGMA:
        raise ValueError(f"quantize: bits must be one of {sorted(_CLIP_SIGMA)}, got {bits}")
    sigma = np.sqrt(0.5 * fs)

    def q(v):
        if bits == 1:
            return np.where(v >= 0.0, 1.0, -1.0)
        delta = _CLIP_SIGMA[bits] * sigma / 2 ** (bits - 1)
        return np.clip(np.floor(v / delta), -2 ** (bits - 1), 2 ** (bits - 1) - 1)

    if np.iscomplexobj(x):
        return (q(x.real) + 1j * q(x.imag)).astype(np.complex64)
    return q(x).astype(np.float32)


def truth_from_table(table, t_start: float, duration: float, T: float = 1e-3,
                     signal: Signal = GPS_CA) -> tuple[list, SignalTruth]:
    """The deep loop's signal table (``deepnav.deep.SignalTable``: code and carrier
    pseudoranges ``pr_code``/``pr_phase`` (m, receiver clock included, carrier advanced by
    the ionosphere), ``cn0_dbhz``, ``visible`` on the aiding grid t = g / rate_hz, data
    ``bits`` per 20 ms from t = 0) resampled to the coherent intervals of
    [t_start, t_start + duration): cubic splines through the grid give the edge values, then

        tau_k = pr_code(t_mid,k) / L_chip,  phase_k = -pr_phase(t_mid,k) / lambda,
        f_D,k = -(pr_phase(t_k+1) - pr_phase(t_k)) / (lambda T)

    (mid values by the edge mean, as :func:`deepnav.tracking.channel.truth_from_range`),
    C/N0 linear in time and set to -inf dB-Hz (no signal) where not visible. Returns
    (PRNs, SignalTruth) for the satellites of ``signal``'s system visible at t_start;
    the samples' time origin is t_start."""
    from scipy.interpolate import CubicSpline
    lam = C_LIGHT / signal.carrier_hz
    lc = C_LIGHT / signal.chip_rate
    sys_letter = "G" if signal.name == "gps_ca" else "C"
    g = np.arange(table.pr_code.shape[0]) / table.rate_hz
    K = int(round(duration / T))
    te = t_start + T * np.arange(K + 1)
    tol = 1e-9 * max(1.0, abs(g[-1]))      # float round-off of block starts (b * block_s)
    if te[0] < g[0] - tol or te[-1] > g[-1] + tol:
        raise ValueError(f"window [{t_start}, {t_start + duration}] s outside the table [0, {g[-1]}] s")
    i0 = int(np.floor(t_start * table.rate_hz + 1e-9))
    cols = [j for j, s in enumerate(table.sats) if str(s).startswith(sys_letter) and table.visible[i0, j]]
    if not cols:
        raise ValueError(f"no {signal.name} satellite visible at t = {t_start} s")
    code = CubicSpline(g, table.pr_code[:, cols])(te)
    carr = CubicSpline(g, table.pr_phase[:, cols])(te)
    tm = 0.5 * (te[1:] + te[:-1])
    cn0 = np.stack([np.interp(tm, g, table.cn0_dbhz[:, j]) for j in cols], axis=1)
    vis = np.stack([np.interp(tm, g, table.visible[:, j].astype(float)) > 0.5 for j in cols], axis=1)
    cn0 = np.where(vis, cn0, -np.inf)
    kb = np.minimum((tm / 0.02).astype(int), table.bits.shape[1] - 1)
    bits = table.bits[np.asarray(cols)][:, kb].T
    mid_c = 0.5 * (code[1:] + code[:-1])
    mid_p = 0.5 * (carr[1:] + carr[:-1])
    prns = [int(str(table.sats[j])[1:]) for j in cols]
    return prns, SignalTruth(mid_c / lc, -mid_p / lam, -(carr[1:] - carr[:-1]) / (lam * T), cn0, bits)
