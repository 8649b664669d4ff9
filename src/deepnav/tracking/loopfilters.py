"""Loop-filter coefficients and a reference loop filter (Kaplan & Hegarty, 2nd ed., Table 5.6).

A loop of order n with noise bandwidth ``Bn`` (Hz) has natural frequency w0 (rad/s):

    order 1:  w0 = Bn / 0.25          F(s) = w0
    order 2:  w0 = Bn / 0.53          F(s) = a2 w0 + w0^2 / s                  a2 = 1.414
    order 3:  w0 = Bn / 0.7845        F(s) = b3 w0 + a3 w0^2 / s + w0^3 / s^2  a3 = 1.1, b3 = 2.4

and the NCO adds the last integrator 1/s. The discrete filter (one update per
coherent interval T, rectangular integrators) used everywhere in this package is

    x3 <- x3 + T (c3p e_p + c3f e_f)           frequency-rate integrator [Hz/s]
    x2 <- x2 + T (x3 + c2p e_p + c2f e_f)      frequency integrator       [Hz]
    f   = x2 + c1p e_p                          NCO frequency command      [Hz]

with e_p the phase-discriminator output (cycles) and e_f the frequency-discriminator
output (Hz). PLL gains: order 1 c1p = w0; order 2 (c1p, c2p) = (a2 w0, w0^2);
order 3 (c1p, c2p, c3p) = (b3 w0, a3 w0^2, w0^3). FLL-assist gains (Kaplan Fig. 5.17):
1st-order FLL c2f = w0f; 2nd-order FLL (c2f, c3f) = (a2 w0f, w0f^2). A 2nd-order FLL
into a 3rd-order PLL is the "FLL-assisted PLL". A pure FLL is PLL order 0.

The DLL uses the same form on the code-discriminator output e_c (chips) giving a
delay-rate correction (chip/s): order 1 v = w0 e_c; order 2 x <- x + T w0^2 e_c,
v = x + a2 w0 e_c.

The rectangular discretisation and the one-interval delay of the NCO update make the
true noise bandwidth of the discrete loop differ from Bn by O(Bn T);
:func:`deepnav.tracking.theory.discrete_noise_bandwidth` computes it exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

A2 = 1.414
A3 = 1.1
B3 = 2.4
_BN_OVER_W0 = {1: 0.25, 2: 0.53, 3: 0.7845}


def natural_frequency(order: int, bn_hz: float) -> float:
    """w0 (rad/s) of a loop of ``order`` 1..3 with noise bandwidth ``bn_hz``."""
    if order not in _BN_OVER_W0:
        raise ValueError(f"loop order must be 1, 2 or 3, got {order}")
    if bn_hz <= 0.0:
        raise ValueError(f"noise bandwidth must be > 0, got {bn_hz}")
    return bn_hz / _BN_OVER_W0[order]


def pll_gains(order: int, bn_hz: float) -> tuple[float, float, float]:
    """(c1p, c2p, c3p) for a PLL of ``order`` 0..3 (0: no PLL, returns zeros)."""
    if order == 0:
        return 0.0, 0.0, 0.0
    w0 = natural_frequency(order, bn_hz)
    if order == 1:
        return w0, 0.0, 0.0
    if order == 2:
        return A2 * w0, w0 * w0, 0.0
    return B3 * w0, A3 * w0 * w0, w0 ** 3


def fll_gains(order: int, bn_hz: float) -> tuple[float, float]:
    """(c2f, c3f) for an FLL (assist) of ``order`` 0..2 (0: no FLL)."""
    if order == 0:
        return 0.0, 0.0
    if order not in (1, 2):
        raise ValueError(f"FLL order must be 0, 1 or 2, got {order}")
    w0 = natural_frequency(order, bn_hz)
    if order == 1:
        return w0, 0.0
    return A2 * w0, w0 * w0


def dll_gains(order: int, bn_hz: float) -> tuple[float, float]:
    """(c1, c2) of a DLL of ``order`` 1 or 2."""
    if order not in (1, 2):
        raise ValueError(f"DLL order must be 1 or 2, got {order}")
    w0 = natural_frequency(order, bn_hz)
    if order == 1:
        return w0, 0.0
    return A2 * w0, w0 * w0


@dataclass
class CarrierLoopFilter:
    """Reference (plain Python) carrier loop filter; see the module docstring."""

    T: float
    c1p: float
    c2p: float
    c3p: float
    c2f: float = 0.0
    c3f: float = 0.0
    x2: float = 0.0
    x3: float = 0.0

    def update(self, e_p: float, e_f: float = 0.0) -> float:
        """Advance one interval; return the NCO frequency command (Hz)."""
        self.x3 += self.T * (self.c3p * e_p + self.c3f * e_f)
        self.x2 += self.T * (self.x3 + self.c2p * e_p + self.c2f * e_f)
        return self.x2 + self.c1p * e_p


@dataclass
class CodeLoopFilter:
    """Reference DLL filter: returns the delay-rate correction (chip/s)."""

    T: float
    c1: float
    c2: float
    x: float = 0.0

    def update(self, e_c: float) -> float:
        self.x += self.T * self.c2 * e_c
        return self.x + self.c1 * e_c
