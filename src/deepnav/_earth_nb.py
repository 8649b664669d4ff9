"""The numba form of :func:`deepnav.earth.gravitation` (``deepnav.earth.gravitation_nb``),
kept apart so that importing :mod:`deepnav.earth` does not import numba."""
from __future__ import annotations

import numpy as np
from numba import njit

from .constants import J2, J4, J6, WGS84_A, WGS84_GM

__all__ = ["gravitation_nb"]


@njit(cache=True, fastmath=False)
def gravitation_nb(x, y, z):
    """Scalar numba version of :func:`gravitation` (same equation), for kernels."""
    rn = np.sqrt(x * x + y * y + z * z)
    u = z / rn
    u2 = u * u
    P2 = 1.5 * u2 - 0.5
    dP2 = 3.0 * u
    P4 = (35.0 * u2 * u2 - 30.0 * u2 + 3.0) / 8.0
    dP4 = (140.0 * u2 * u - 60.0 * u) / 8.0
    P6 = (231.0 * u2 ** 3 - 315.0 * u2 * u2 + 105.0 * u2 - 5.0) / 16.0
    dP6 = (1386.0 * u2 * u2 * u - 1260.0 * u2 * u + 210.0 * u) / 16.0
    ar = WGS84_A / rn
    base = WGS84_GM / (rn * rn)
    k2 = base * J2 * ar * ar
    k4 = base * J4 * ar ** 4
    k6 = base * J6 * ar ** 6
    radial = -base + k2 * (3.0 * P2 + u * dP2) + k4 * (5.0 * P4 + u * dP4) + k6 * (7.0 * P6 + u * dP6)
    axial = -(k2 * dP2 + k4 * dP4 + k6 * dP6)
    return radial * x / rn, radial * y / rn, radial * z / rn + axial
