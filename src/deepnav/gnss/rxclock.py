"""Receiver clock: two-state (bias, drift) random process from oscillator Allan parameters.

State ``x = [dt_r, ddt_r]`` (s, s/s); ``c dt_r`` enters the pseudorange, ``c ddt_r``
the pseudorange rate. Continuous model (Brown & Hwang, *Introduction to Random
Signals and Applied Kalman Filtering*, 4th ed., 2012, sec. 9.3)::

    d(dt_r)/dt  = ddt_r + w_b,    E[w_b w_b] = q1 delta(t),   q1 = h0 / 2        (s^2/s)
    d(ddt_r)/dt = w_d,            E[w_d w_d] = q2 delta(t),   q2 = 2 pi^2 h_-2   (1/s)

h0 (white frequency) and h_-2 (random-walk frequency) are the coefficients of the
fractional-frequency power spectrum ``S_y(f) = h0 + h_-1/f + h_-2/f^2``; the flicker
term h_-1 has no finite-state equivalent and is neglected (the usual choice).
Discrete transition and process noise over dt::

    Phi = [[1, dt], [0, 1]],
    Q   = [[q1 dt + q2 dt^3/3, q2 dt^2/2], [q2 dt^2/2, q2 dt]]          (s^2 units)

multiply by c^2 for metres. The truth simulation draws exactly from this
discrete model (so the filter side's Q is the truth's).

Presets (Brown & Hwang 2012, Table 9.2 "typical Allan variance parameters"):

=================  ========  =========  =========
oscillator         h0        h_-1       h_-2
=================  ========  =========  =========
TCXO (compensated) 2e-19     7e-21      2e-20
OCXO (ovenized)    8e-20     2e-21      4e-23
Rubidium           2e-20     7e-24      4e-29
=================  ========  =========  =========
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import C_LIGHT

__all__ = ["Oscillator", "TCXO", "OCXO", "RUBIDIUM", "ReceiverClockConfig",
           "clock_process_noise", "simulate_clock"]


@dataclass(frozen=True)
class Oscillator:
    """Allan (power-law) coefficients of an oscillator: h0 (s), h_m1 (-), h_m2 (1/s)."""

    name: str
    h0: float
    h_m1: float
    h_m2: float

    @property
    def q1(self) -> float:
        """White-frequency PSD driving the bias, ``h0/2`` (s^2/s = s)."""
        return self.h0 / 2.0

    @property
    def q2(self) -> float:
        """Random-walk-frequency PSD driving the drift, ``2 pi^2 h_-2`` (1/s)."""
        return 2.0 * math.pi ** 2 * self.h_m2


TCXO = Oscillator("TCXO", 2e-19, 7e-21, 2e-20)
OCXO = Oscillator("OCXO", 8e-20, 2e-21, 4e-23)
RUBIDIUM = Oscillator("Rubidium", 2e-20, 7e-24, 4e-29)


@dataclass(frozen=True)
class ReceiverClockConfig:
    """Receiver clock truth: oscillator and initial state (bias s, drift s/s).

    ``enabled=False`` gives a perfect clock (dt_r = ddt_r = 0)."""

    oscillator: Oscillator = TCXO
    bias0_s: float = 1.0e-4
    drift0: float = 2.0e-8
    random_initial: bool = False   # if True, bias0/drift0 are 1-sigma of a random start
    enabled: bool = True


def clock_process_noise(osc: Oscillator, dt: float, metres: bool = False) -> np.ndarray:
    """Q (2,2) over dt (s) in s^2 units (or m^2, (m/s)^2 if ``metres``), see module doc."""
    q1, q2 = osc.q1, osc.q2
    Q = np.array([[q1 * dt + q2 * dt ** 3 / 3.0, q2 * dt ** 2 / 2.0],
                  [q2 * dt ** 2 / 2.0, q2 * dt]])
    return Q * C_LIGHT ** 2 if metres else Q


def simulate_clock(cfg: ReceiverClockConfig, n: int, dt: float,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Draw ``(dt_r (n,) s, ddt_r (n,) s/s)`` on a uniform grid of step dt from the exact
    discrete model (module doc), starting at ``(bias0_s, drift0)``."""
    if not cfg.enabled:
        return np.zeros(n), np.zeros(n)
    b0, d0 = cfg.bias0_s, cfg.drift0
    if cfg.random_initial:
        b0, d0 = b0 * rng.standard_normal(), d0 * rng.standard_normal()
    if n == 0:
        return np.zeros(0), np.zeros(0)
    Q = clock_process_noise(cfg.oscillator, dt)
    # Cholesky of a 2x2 (Q may be tiny; scale to keep it well conditioned)
    L = np.linalg.cholesky(Q + np.diag([1e-300, 1e-300]))
    w = rng.standard_normal((n - 1, 2)) @ L.T
    drift = np.empty(n)
    drift[0] = d0
    drift[1:] = d0 + np.cumsum(w[:, 1])
    bias = np.empty(n)
    bias[0] = b0
    bias[1:] = b0 + np.cumsum(drift[:-1] * dt + w[:, 0])
    return bias, drift
