"""Shared tracking-test scenarios."""
import numpy as np

from deepnav.tracking.channel import aiding_from_range, truth_from_range


def aided_ramp(K: int, cn0_pair, T: float):
    """Two channels over K intervals of T: ranges 2.1e7 m + 300 t + 5 t^2 and 2.3e7 m - 150 t,
    constant C/N0 ``cn0_pair`` (dB-Hz), no data bits; aiding offset by 2 m in range and
    0.03 m/s in rate. Returns (truth, aiding)."""
    t = np.arange(K + 1) * T
    rho = np.stack([2.1e7 + 300 * t + 5 * t ** 2, 2.3e7 - 150 * t], axis=1)
    rd = np.gradient(rho, T, axis=0)
    ra = np.gradient(rd, T, axis=0)
    cn0 = np.broadcast_to(np.asarray(cn0_pair, float), (K, 2)).copy()
    return truth_from_range(rho, cn0, T, 1.0), aiding_from_range(rho + 2.0, rd[:-1] + 0.03, ra[:-1], T)
