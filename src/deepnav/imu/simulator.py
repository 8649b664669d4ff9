"""IMU simulator: exact truth increments -> measured increments.

``dtheta_m, dv_m = model(dtheta, dv) + noise`` with the deterministic model of
:mod:`deepnav.imu.model` and the noise of :mod:`deepnav.imu.grades`. The truth
side draws with its own ``numpy.random.Generator``; nothing here is visible to
the filter except the returned increments.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grades import ImuSpec
from .model import ImuErrors, apply_errors

__all__ = ["ImuOutput", "simulate_imu"]


@dataclass(frozen=True)
class ImuOutput:
    """Measured increments over ``[t_{k-1}, t_k]`` (``t (N,)`` are the interval ends)."""

    t: np.ndarray
    dtheta_b: np.ndarray   # (N,3) rad
    dv_b: np.ndarray       # (N,3) m/s
    dt: float
    errors: ImuErrors      # the truth values (for analysis only)
    gyro_bi: np.ndarray | None = None   # (N,3) rad/s Gauss-Markov part, truth
    accel_bi: np.ndarray | None = None  # (N,3) m/s^2


def _gauss_markov(n, sigma, tau, T, rng):
    if sigma <= 0.0:
        return None
    a = np.exp(-T / tau)
    w = rng.standard_normal((n, 3)) * sigma * np.sqrt(1.0 - a * a)
    x = np.empty((n, 3))
    x0 = rng.standard_normal(3) * sigma
    # x_k = a x_{k-1} + w_k, via scipy's IIR filter (exact recursion, vectorized)
    from scipy.signal import lfilter
    x = lfilter([1.0], [1.0, -a], w, axis=0, zi=(a * x0)[None, :])[0]
    return x


def _quantize(x, q):
    if q <= 0.0:
        return x
    S = np.cumsum(x, axis=0)
    Q = np.round(S / q)
    out = np.diff(Q, axis=0, prepend=0.0) * q
    return out


def simulate_imu(t_end, dtheta, dv, T: float, spec: ImuSpec, errors: ImuErrors,
                 rng: np.random.Generator) -> ImuOutput:
    """Measured increments from exact ones. ``t_end (N,)``, ``dtheta, dv (N,3)``, ``T`` s."""
    n = dtheta.shape[0]
    dth_m, dv_m = apply_errors(errors, dtheta, dv, T)
    if spec.arw > 0:
        dth_m = dth_m + rng.standard_normal((n, 3)) * spec.arw * np.sqrt(T)
    if spec.vrw > 0:
        dv_m = dv_m + rng.standard_normal((n, 3)) * spec.vrw * np.sqrt(T)
    gbi = _gauss_markov(n, spec.gyro_bi_sigma, spec.gyro_bi_tau, T, rng)
    abi = _gauss_markov(n, spec.accel_bi_sigma, spec.accel_bi_tau, T, rng)
    if gbi is not None:
        dth_m = dth_m + gbi * T
    if abi is not None:
        dv_m = dv_m + abi * T
    dth_m = _quantize(dth_m, spec.gyro_quantum)
    dv_m = _quantize(dv_m, spec.accel_quantum)
    return ImuOutput(np.asarray(t_end, dtype=float), dth_m, dv_m, float(T), errors, gbi, abi)
