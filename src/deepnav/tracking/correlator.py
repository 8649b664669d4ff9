"""Correlator-output model (post-correlation, one value per coherent interval).

Model, for a coherent interval of length T (s) with mean code error tau (chips),
mean frequency error df (Hz) and phase error dphi (rad, signal minus replica, at
mid-interval), for a correlator at code offset o (chips; early o = -d/2, prompt 0,
late o = +d/2, where d is the early-late spacing):

    I_o = A R(tau - o) sinc(pi df T) cos(dphi) D + n_I,o
    Q_o = A R(tau - o) sinc(pi df T) sin(dphi) D + n_Q,o
    A   = sqrt(2 (C/N0) T),   C/N0 in Hz (linear),  sinc(x) = sin(x)/x

Units: the correlator outputs are scaled so that the noise of each component has
unit variance, var(n_I,o) = var(n_Q,o) = 1; then the coherent SNR A^2/2 = C/N0 T.
D = +/-1 is the data-bit sign (intervals are bit-aligned, T divides 20 ms).
Sign convention: tau = tau_signal - tau_replica, the early replica is advanced by
d/2 chips, so the early correlator sees R(tau + d/2) and the late one R(tau - d/2).

R is the ideal (infinite-bandwidth) autocorrelation of a random +/-1 code with unit
chips, R(x) = max(0, 1 - |x|) (the C/A code's -1/1023 floor and the B1I sidelobes are
neglected). The noise of two correlators at offsets o1, o2 of the same interval is
correlated with coefficient R(o1 - o2): for E, P, L

    corr(E, P) = corr(P, L) = R(d/2),   corr(E, L) = R(d),

and I and Q noises are independent. Noise is drawn exactly as n = L w, with L the
Cholesky factor of that 3x3 matrix and w i.i.d. N(0, 1).

Band-limited option: an ideal (rectangular) front-end filter of two-sided bandwidth
B (Hz), beta = B / R_c in chip-rate units, applied to signal and noise before
correlation with the unfiltered replica. With the rectangular-chip PSD
S(x) = sinc^2(pi x) (x = f / R_c, unit area):

    R_B(tau) = integral_{-beta/2}^{beta/2} S(x) cos(2 pi x tau) dx      (R_B -> R as beta -> inf)

The correlator noise then has correlation R_B(o1 - o2) / R_B(0) and, in unit-noise
units, the signal term becomes A R_B(tau - o) / sqrt(R_B(0)) (the prompt SNR loses the
factor R_B(0), the filtered-out power).

Interference: a jammer of power J (J/S = J/C in dB) with spectral-separation
coefficient Q_j (Kaplan & Hegarty eq. 9.12; Q_j = 1 narrowband, 1.5 spread-spectrum,
2 band-limited white noise) degrades C/N0 to

    (C/N0)_eff = 1 / ( 1/(C/N0) + (J/S) / (Q_j R_c) ).
"""
from __future__ import annotations

import numpy as np

from deepnav.constants import CA_CHIP_RATE


def code_autocorrelation(x):
    """Ideal triangle R(x) = max(0, 1 - |x|), x in chips; same shape as x."""
    return np.maximum(0.0, 1.0 - np.abs(np.asarray(x, dtype=float)))


def composite_gauss_nodes(a: float, b: float, panel: float = 0.05, order: int = 12):
    """Nodes and weights of composite Gauss-Legendre quadrature on [a, b] (panels of width
    <= ``panel``); exact enough for the smooth, slowly oscillating integrands used here."""
    m = max(1, int(np.ceil((b - a) / panel)))
    u, w = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(a, b, m + 1)
    h = np.diff(edges)
    x = (edges[:-1, None] + 0.5 * h[:, None] * (u[None, :] + 1.0)).ravel()
    ww = (0.5 * h[:, None] * w[None, :]).ravel()
    return x, ww


def _gl_nodes(bw_chips: float):
    return composite_gauss_nodes(0.0, 0.5 * bw_chips)     # nodes/weights on [0, beta/2]


def bandlimited_autocorrelation(x, bw_chips: float):
    """R_B(x) for two-sided bandwidth ``bw_chips`` (= B / R_c); x in chips, same shape."""
    if bw_chips <= 0.0:
        raise ValueError(f"front-end bandwidth must be > 0, got {bw_chips} chip rates")
    xf, wf = _gl_nodes(bw_chips)
    xa = np.asarray(x, dtype=float)
    ws = wf * np.sinc(xf) ** 2                                # np.sinc(u) = sin(pi u)/(pi u)
    flat = xa.ravel()
    out = np.empty(flat.size)
    step = max(1, 2_000_000 // xf.size)
    for i in range(0, flat.size, step):
        out[i:i + step] = 2.0 * np.cos(2.0 * np.pi * np.multiply.outer(flat[i:i + step], xf)) @ ws
    return out.reshape(xa.shape)


def bandlimited_autocorrelation_slope(x, bw_chips: float):
    """dR_B/dx (1/chip) at x (chips)."""
    xf, wf = _gl_nodes(bw_chips)
    xa = np.asarray(x, dtype=float)
    S = np.sinc(xf) ** 2
    out = -2.0 * np.sin(2.0 * np.pi * np.multiply.outer(xa.ravel(), xf)) @ (wf * S * 2.0 * np.pi * xf)
    return out.reshape(xa.shape)


def correlation_table(bw_chips: float, x_max: float = 3.0, dx: float = 1e-3):
    """Tabulated R_B on [-x_max, x_max] for the kernel: returns (x0, dx, table (n,))."""
    n = int(round(2 * x_max / dx)) + 1
    x = -x_max + dx * np.arange(n)
    return -x_max, dx, bandlimited_autocorrelation(x, bw_chips)


def epl_noise_correlation(d: float, bw_chips: float | None = None) -> np.ndarray:
    """3x3 correlation matrix of the (E, P, L) noise for early-late spacing d (chips);
    ideal code (``bw_chips`` None) or band-limited: R_B(offset difference) / R_B(0)."""
    if not 0.0 < d < 2.0:
        raise ValueError(f"early-late spacing d must be in (0, 2) chips, got {d}")
    if bw_chips is None:
        r1 = float(code_autocorrelation(0.5 * d))
        r2 = float(code_autocorrelation(d))
    else:
        r0, r1, r2 = bandlimited_autocorrelation(np.array([0.0, 0.5 * d, d]), bw_chips)
        r1, r2 = r1 / r0, r2 / r0
    return np.array([[1.0, r1, r2], [r1, 1.0, r1], [r2, r1, 1.0]])


def epl_noise_cholesky(d: float, bw_chips: float | None = None) -> np.ndarray:
    """Lower Cholesky factor L of :func:`epl_noise_correlation` (L @ L.T = C)."""
    return np.linalg.cholesky(epl_noise_correlation(d, bw_chips))


def amplitude(cn0_dbhz, T: float):
    """A = sqrt(2 (C/N0) T) with C/N0 given in dB-Hz."""
    return np.sqrt(2.0 * 10.0 ** (0.1 * np.asarray(cn0_dbhz, dtype=float)) * T)


def correlate(tau, df, dphi, cn0_dbhz, T: float, d: float, rng: np.random.Generator,
              bit=1.0, noise: bool = True, bw_chips: float | None = None):
    """Draw E, P, L correlator outputs.

    Parameters: ``tau`` code error (chips), ``df`` frequency error (Hz), ``dphi`` phase
    error (rad), ``cn0_dbhz``, data ``bit`` (+/-1) -- broadcastable arrays of shape S;
    ``bw_chips``: two-sided front-end bandwidth / chip rate (None: ideal code).
    Returns ``(I, Q)``, each shape S + (3,) ordered (E, P, L).
    """
    tau, df, dphi, cn0_dbhz, bit = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (tau, df, dphi, cn0_dbhz, bit)))
    off = np.array([-0.5 * d, 0.0, 0.5 * d])
    a = amplitude(cn0_dbhz, T) * np.sinc(df * T) * bit     # np.sinc(x) = sin(pi x)/(pi x)
    if bw_chips is None:
        r = code_autocorrelation(tau[..., None] - off)
    else:
        r0 = float(bandlimited_autocorrelation(0.0, bw_chips))
        x0, dx, tab = correlation_table(bw_chips)              # linear interpolation
        xs = x0 + dx * np.arange(tab.size)
        r = np.interp(tau[..., None] - off, xs, tab, left=0.0, right=0.0) / np.sqrt(r0)
    I = (a * np.cos(dphi))[..., None] * r
    Q = (a * np.sin(dphi))[..., None] * r
    if noise:
        L = epl_noise_cholesky(d, bw_chips)
        I = I + rng.standard_normal(I.shape) @ L.T
        Q = Q + rng.standard_normal(Q.shape) @ L.T
    return I, Q


def jammed_cn0_dbhz(cn0_dbhz, js_db, q_factor: float = 1.5, chip_rate: float = CA_CHIP_RATE):
    """Effective C/N0 (dB-Hz) under a jammer of J/S ``js_db`` (dB); see module docstring."""
    cn0 = 10.0 ** (0.1 * np.asarray(cn0_dbhz, dtype=float))
    js = 10.0 ** (0.1 * np.asarray(js_db, dtype=float))
    return 10.0 * np.log10(1.0 / (1.0 / cn0 + js / (q_factor * chip_rate)))


def nav_bits(n_intervals: int, T: float, rng: np.random.Generator, bit_rate: float = 50.0):
    """Random +/-1 data-bit sign per interval, shape (n_intervals,), bit-aligned at t = 0.

    T must divide the bit period (1/bit_rate) exactly: every interval lies in one bit.
    """
    per_bit = 1.0 / (bit_rate * T)
    n_per = int(round(per_bit))
    if n_per < 1 or abs(per_bit - n_per) > 1e-9:
        raise ValueError(f"coherent interval T={T} s must divide the bit period {1 / bit_rate} s")
    nb = -(-n_intervals // n_per)
    bits = rng.choice(np.array([-1.0, 1.0]), size=nb)
    return np.repeat(bits, n_per)[:n_intervals]
