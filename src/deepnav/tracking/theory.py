"""Closed-form tracking-performance formulas and exact analysis of the discrete loops.

Thermal-noise jitter (Kaplan & Hegarty 2nd ed., eqs. 5.6x-5.7x; C/N0 linear, Hz):

    PLL (Costas):  sigma_PLL = (360 / 2 pi) sqrt( Bn/(C/N0) (1 + 1/(2 T C/N0)) )   deg
    DLL, non-coherent early-minus-late power, spacing d (chips):
                   sigma_DLL = sqrt( Bn d / (2 C/N0) (1 + 2 / ((2 - d) T C/N0)) ) chips
    DLL, dot product:
                   sigma_DLL = sqrt( Bn d / (2 C/N0) (1 + 1 / (T C/N0)) )          chips

They follow from the per-interval discriminator variance sigma_n^2 (below) and the
closed-loop variance sigma^2 = 2 Bn T sigma_n^2 of a loop with noise bandwidth Bn
(valid for Bn T << 1 and small errors):

    PLL:    sigma_n^2 = (1 + 1/(2 T C/N0)) / (2 T C/N0)                     rad^2
    EMLP:   sigma_n^2 = d / (4 T C/N0) (1 + 2 / ((2 - d) T C/N0))           chip^2
    dot:    sigma_n^2 = d / (4 T C/N0) (1 + 1 / (T C/N0))                    chip^2

Steady-state dynamic error of a type-n loop under a constant n-th derivative of the
line-of-sight phase (Kaplan eq. 5.x): order 2: theta_e = (d^2R/dt^2) / w0^2, order 3:
theta_e = (d^3R/dt^3) / w0^3 (R in carrier cycles gives theta_e in cycles; in metres
gives metres). For the rectangular discrete filter of :mod:`loopfilters` these are
exact: in steady state the last integrator must ramp at the input's derivative, which
fixes e = (derivative)/c_n.
"""
from __future__ import annotations

import numpy as np

from deepnav.tracking.correlator import composite_gauss_nodes
from deepnav.tracking.loopfilters import natural_frequency

RAD2DEG = 180.0 / np.pi


def _cn0(cn0_dbhz):
    return 10.0 ** (0.1 * np.asarray(cn0_dbhz, dtype=float))


def pll_jitter_deg(bn_hz, cn0_dbhz, T):
    """Kaplan PLL thermal-noise jitter, deg (1 sigma)."""
    c = _cn0(cn0_dbhz)
    return RAD2DEG * np.sqrt(bn_hz / c * (1.0 + 1.0 / (2.0 * T * c)))


def dll_jitter_emlp_chips(bn_hz, cn0_dbhz, T, d):
    """Kaplan DLL thermal jitter for the (normalised) early-minus-late power discriminator, chips."""
    c = _cn0(cn0_dbhz)
    return np.sqrt(bn_hz * d / (2.0 * c) * (1.0 + 2.0 / ((2.0 - d) * T * c)))


def dll_jitter_dot_chips(bn_hz, cn0_dbhz, T, d):
    """Kaplan DLL thermal jitter for the dot-product discriminator, chips."""
    c = _cn0(cn0_dbhz)
    return np.sqrt(bn_hz * d / (2.0 * c) * (1.0 + 1.0 / (T * c)))


def pll_disc_var_cyc2(cn0_dbhz, T):
    """Per-interval Costas discriminator noise variance, cycles^2."""
    snr2 = 2.0 * T * _cn0(cn0_dbhz)
    return (1.0 + 1.0 / snr2) / snr2 / (2.0 * np.pi) ** 2


def _betz_integrals(d: float, bw_chips: float):
    """Integrals of the band-limited code PSD S(x) = sinc^2(pi x), |x| <= beta/2 (x = f/R_c):
    I1 = int S sin^2(pi x d), I2 = int x S sin(pi x d), I3 = int S cos^2(pi x d),
    I4 = int S cos(pi x d), R0 = int S."""
    x, w = composite_gauss_nodes(0.0, 0.5 * bw_chips)
    w = 2.0 * w                                   # even integrands: 2 * int_0^{beta/2}
    S = np.sinc(x) ** 2
    sn, cs = np.sin(np.pi * x * d), np.cos(np.pi * x * d)
    return (np.sum(w * S * sn * sn), np.sum(w * x * S * sn), np.sum(w * S * cs * cs),
            np.sum(w * S * cs), np.sum(w * S))


def dll_jitter_bandlimited_chips(bn_hz, cn0_dbhz, T, d, bw_chips, kind: str = "emlp"):
    """Betz & Kolodziejski (2000) DLL thermal jitter with a front-end of two-sided
    bandwidth beta = ``bw_chips`` chip rates (chips, 1 sigma; small B_n T):

    EMLP: sigma^2 = Bn I1 / ((2 pi)^2 C/N0 I2^2) [1 + I3 / (T C/N0 I4^2)]
    dot : sigma^2 = Bn I1 / ((2 pi)^2 C/N0 I2^2) [1 + 1 / (T C/N0 R0)]

    (integrals of :func:`_betz_integrals`; as beta -> inf they reduce to the Kaplan
    formulas since I1 -> d/2, I2 -> 1/(2 pi), I3/I4^2 -> 2/(2-d), R0 -> 1)."""
    return np.sqrt(2.0 * bn_hz * T * dll_disc_var_chips2(cn0_dbhz, T, d, kind, bw_chips))


def dll_disc_var_chips2(cn0_dbhz, T, d, kind: str = "emlp", bw_chips: float | None = None):
    """Per-interval code discriminator noise variance, chips^2 (kind 'emlp' or 'dot'),
    ideal code or band-limited (``bw_chips``, see :func:`dll_jitter_bandlimited_chips`)."""
    ct = T * _cn0(cn0_dbhz)
    if kind not in ("emlp", "dot"):
        raise ValueError(f"unknown discriminator kind {kind!r}")
    if bw_chips is None:
        if kind == "emlp":
            return d / (4.0 * ct) * (1.0 + 2.0 / ((2.0 - d) * ct))
        return d / (4.0 * ct) * (1.0 + 1.0 / ct)
    I1, I2, I3, I4, R0 = _betz_integrals(d, bw_chips)
    base = I1 / (2.0 * ct * (2.0 * np.pi) ** 2 * I2 * I2)
    if kind == "emlp":
        return base * (1.0 + I3 / (ct * I4 * I4))
    return base * (1.0 + 1.0 / (ct * R0))


def steady_state_error(order: int, bn_hz: float, derivative: float) -> float:
    """Steady-state tracking error of an order-2/3 loop: derivative / w0^order.

    ``derivative``: the constant 2nd (order 2) or 3rd (order 3) time derivative of the
    tracked quantity (e.g. cycles/s^3 for a PLL under jerk); result in the same unit.
    """
    if order not in (2, 3):
        raise ValueError("steady-state error defined here for order 2 or 3")
    w0 = natural_frequency(order, bn_hz)
    return derivative / w0 ** order


def closed_loop_impulse(c1: float, c2: float, c3: float, T: float, n: int = 20000):
    """Impulse response of the linearised discrete loop to a unit discriminator-noise impulse.

    Loop (as implemented in the kernel): e_k = x_k - r_mid,k + n_k with the signal
    x = 0, r_mid,k = r_k + f_k T / 2, r_{k+1} = r_k + f_k T, and the filter
    x3 += T c3 e; x2 += T (x3 + c2 e); f_{k+1} = x2 + c1 e (f applies to the next interval).
    Returns (r_mid, r_start, f), each shape (n,), for n_0 = 1.
    """
    r = 0.0
    f = 0.0
    x2 = 0.0
    x3 = 0.0
    rmid = np.empty(n)
    rst = np.empty(n)
    fo = np.empty(n)
    for k in range(n):
        rst[k] = r
        fo[k] = f
        rm = r + 0.5 * f * T
        rmid[k] = rm
        e = -rm + (1.0 if k == 0 else 0.0)
        x3 += T * c3 * e
        x2 += T * (x3 + c2 * e)
        r += f * T
        f = x2 + c1 * e
    return rmid, rst, fo


def discrete_noise_bandwidth(c1: float, c2: float, c3: float, T: float, n: int = 20000) -> float:
    """Noise bandwidth (Hz) of the implemented discrete loop: sum(h^2) / (2 T)."""
    h, _, _ = closed_loop_impulse(c1, c2, c3, T, n)
    return float(np.sum(h * h) / (2.0 * T))


def window_increment_gain(c1: float, c2: float, c3: float, T: float, n_win: int,
                          n: int = 20000) -> float:
    """Sum of squares of the response of r_{k+n_win} - r_k to a discriminator-noise impulse.

    var(NCO phase increment over a window of n_win intervals) = gain * sigma_n^2.
    """
    _, r, _ = closed_loop_impulse(c1, c2, c3, T, n + n_win)
    rp = np.concatenate([np.zeros(n_win), r])
    dr = rp[n_win:] - rp[:-n_win]
    return float(np.sum(dr * dr))
