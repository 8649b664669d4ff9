"""Screening of IMU samples for :func:`deepnav.io.imu_readers.build_imu_log`: physical
limits, the robust one-sample spike test and the interpolation bridge (see the
``imu_readers`` module docstring for the policy)."""
from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = ["PHYSICAL_LIMITS", "SPIKE_FLOOR", "SPIKE_N_SIGMA", "ImuQualityWarning", "spikes",
           "bridge_channels"]

#: |rate| beyond which no strapdown IMU sample is physical: (gyro rad/s, accel m/s^2)
PHYSICAL_LIMITS = (100.0, 5000.0)
#: smallest one-sample excursion called a spike: (gyro rad/s, accel m/s^2)
SPIKE_FLOOR = (10.0, 100.0)
#: spike threshold in robust sigmas of the second difference
SPIKE_N_SIGMA = 50.0


class ImuQualityWarning(UserWarning):
    """IMU samples bridged by interpolation (spike, saturated, implausible), counted."""


def spikes(x: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """(N,C) bool: isolated one-sample excursions of the rates ``x`` (N,C).

    ``r_k = x_k - (x_{k-1} + x_{k+1}) / 2``, ``sigma = 1.4826 MAD(r)`` per column; a
    spike where ``|r_k| > max(SPIKE_N_SIGMA sigma, floor)`` and ``|r_k|`` exceeds both
    neighbours' (a jump of A gives ``r_k = A``, ``r_{k+-1} = -A/2``). End samples: the
    jump to the neighbour exceeds twice the threshold."""
    out = np.zeros(x.shape, bool)
    if len(x) < 3:
        return out
    r = x[1:-1] - 0.5 * (x[:-2] + x[2:])
    sigma = 1.4826 * np.median(np.abs(r - np.median(r, axis=0)), axis=0)
    thr = np.maximum(SPIKE_N_SIGMA * sigma, floor)
    ar = np.abs(r)
    left = np.concatenate([np.zeros((1, x.shape[1])), ar[:-1]])
    right = np.concatenate([ar[1:], np.zeros((1, x.shape[1]))])
    out[1:-1] = (ar > thr) & (ar > left) & (ar >= right)
    # end samples: compare with the neighbour's value
    for k, nb in ((0, 1), (len(x) - 1, len(x) - 2)):
        out[k] = np.abs(x[k] - x[nb]) > 2.0 * thr
    return out


def bridge_channels(t, y, mask, fname, line, names):
    """Replace ``y[mask]`` ((N,6), gyro then accelerometer) by linear interpolation in
    time ``t`` (N,) between the unmasked samples of the same column. Returns (gyro (N,3),
    accel (N,3)). InputError if a column has no unmasked sample."""
    y = np.array(y, dtype=float)
    for c in range(y.shape[1]):
        m = mask[:, c]
        if m.any():
            good = ~m
            if not good.any():
                raise InputError(fname, line, names[c],
                                 "every sample of the channel is saturated, implausible or a spike")
            y[m, c] = np.interp(t[m], t[good], y[good, c])
    return y[:, :3], y[:, 3:]
