"""Constraint updates: zero velocity (ZUPT), zero angular rate (ZARU), non-holonomic (NHC).

Pseudo-measurements the engine applies at IMU samples the caller flags (the detector
that decides "still" or "driving on the road" is not here). ECEF navigation frame only
(``v`` is the Earth-relative velocity there; in the inertial ``l`` frame a parked vehicle
moves). Error state as everywhere (:mod:`deepnav.estimation.layout`): ``dv = v_hat - v``,
``C_hat = (I - [phi x]) C`` (so ``C = (I + [phi x]) C_hat`` to first order), instrument
residuals ``eps = true - estimated``. Each row is a scalar ``nu = z - h(nominal) ~= H dx + n``.

ZUPT (kind 1), three rows ``i = x, y, z`` of the ECEF velocity, sigma ``zupt_sigma`` m/s::

    z = 0 = v_i + n        nu = -v_hat_i,        H = -1 on dv_i

ZARU (kind 2), three rows of the body rate: at rest ``w_ib_b = C^T w_ie``. With the
compensated mean rate ``w_c = w + J_g(w) eps_g`` over the covariance interval ending at
the epoch (``J_g = [I | diag(w) | M(w)]``, :mod:`deepnav.estimation.error_model`) and
``C^T w_ie = C_hat^T w_ie + C_hat^T (w_ie x phi)``::

    nu = w_c - C_hat^T w_ie ~= J_g eps_g + C_hat^T [w_ie x] phi + n
    H  = J_g on (d, e, n gyro states),  (c_i x w_ie)^T on phi   (c_i = column i of C_hat)
    R  = zaru_sigma^2 + ARW^2 / Tc      (the white noise of the window mean is added)

NHC (kind 4), body lateral (y) and vertical (z) velocity of a land vehicle, sigma
``nhc_sigma`` m/s. ``v_b = C^T v = C_hat^T v_hat - C_hat^T dv + C_hat^T (v_hat x phi)``::

    nu = -(C_hat^T v_hat)_i,   H = -c_i^T on dv,  (c_i x v_hat)^T on phi
    (c_i = column i of C_hat: c_i . (v x phi) = (c_i x v) . phi)

(the IMU-to-axle lever arm is neglected: its ``w x l`` adds lateral velocity in turns).
Each scalar goes through the engine's Joseph update with the chi-square gate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["ZUPT", "ZARU", "NHC", "ConstraintEpochs", "zupt_row", "zaru_row", "nhc_row", "N_SLOTS"]

ZUPT, ZARU, NHC = 1, 2, 4
N_SLOTS = 8          # recorded residual slots: ZUPT x y z, ZARU x y z, NHC y z


@dataclass(frozen=True)
class ConstraintEpochs:
    """``idx (Kc,)`` IMU sample index (the constraint holds at the end of sample ``idx``;
    strictly increasing, >= 1), ``kind (Kc,)`` bit mask ``ZUPT | ZARU | NHC`` (1, 2, 4)."""

    idx: np.ndarray
    kind: np.ndarray

    def __post_init__(self):
        i = np.asarray(self.idx)
        k = np.asarray(self.kind)
        if i.ndim != 1 or k.shape != i.shape:
            raise ValueError(f"ConstraintEpochs: idx and kind must be (Kc,), got {i.shape} and {k.shape}")
        if i.size and (np.any(np.diff(i) <= 0) or i[0] < 1):
            raise ValueError("ConstraintEpochs: idx must be strictly increasing IMU sample indices >= 1")
        if k.size and (k.min() < 0 or k.max() > 7):
            raise ValueError("ConstraintEpochs: kind is a bit mask of ZUPT=1, ZARU=2, NHC=4 (0..7)")

    @classmethod
    def from_flags(cls, zupt=None, zaru=None, nhc=None, every: int = 1) -> "ConstraintEpochs":
        """From boolean flags per IMU sample end, ``(N+1,)`` each: flag ``k`` says the
        constraint holds at the end of sample ``k`` (``k = 0``, the start, is ignored);
        keeps one flagged sample in ``every`` (the constraints are strongly correlated
        from sample to sample: applying every one of them overstates their information)."""
        flags = [(f, b) for f, b in ((zupt, ZUPT), (zaru, ZARU), (nhc, NHC)) if f is not None]
        if not flags:
            return cls(np.zeros(0, np.int64), np.zeros(0, np.int64))
        n = len(flags[0][0])
        kind = np.zeros(n, np.int64)
        for f, bit in flags:
            f = np.asarray(f, bool)
            if f.shape != (n,):
                raise ValueError("ConstraintEpochs.from_flags: all flags need the same length (N+1,)")
            kind |= np.where(f, bit, 0)
        idx = np.flatnonzero(kind > 0)
        idx = idx[idx >= 1][:: max(1, int(every))]
        return cls(idx.astype(np.int64), kind[idx])


@njit(cache=True)
def zupt_row(i, v, ivel, hidx, hval):
    """ZUPT row ``i`` (module doc): fills ``hidx, hval``; returns (nh, nu)."""
    hidx[0] = ivel + i
    hval[0] = -1.0
    return 1, -v[i]


@njit(cache=True)
def zaru_row(i, C, w_c, w_ie, pidx, iatt, hidx, hval):
    """ZARU row ``i`` (module doc) with ``C = C_hat`` (nav <- body), ``w_c`` (3,) the mean
    compensated body rate, ``w_ie`` (3,) the Earth rate in the nav frame; returns (nh, nu)."""
    # C^T w_ie, and the row of C^T [w_ie x]: (C^T [w x])_ij = sum_k C_ki [w x]_kj
    ct = C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2]
    nu = w_c[i] - ct
    nh = 0
    # (C^T [w_ie x])_i . phi = c_i . (w_ie x phi) = (c_i x w_ie) . phi
    c0, c1, c2 = C[0, i], C[1, i], C[2, i]
    hx = c1 * w_ie[2] - c2 * w_ie[1]
    hy = c2 * w_ie[0] - c0 * w_ie[2]
    hz = c0 * w_ie[1] - c1 * w_ie[0]
    for j, hv in ((0, hx), (1, hy), (2, hz)):
        hidx[nh] = iatt + j
        hval[nh] = hv
        nh += 1
    # J_g: drift d_i (p 15+i), scale factor e_i (p 18+i) * w_i, misalignment n_ij * w_j
    if pidx[15 + i] >= 0:
        hidx[nh] = pidx[15 + i]
        hval[nh] = 1.0
        nh += 1
    if pidx[18 + i] >= 0:
        hidx[nh] = pidx[18 + i]
        hval[nh] = w_c[i]
        nh += 1
    mis_i = (0, 0, 1, 1, 2, 2)
    mis_j = (1, 2, 0, 2, 0, 1)
    for q in range(6):
        if mis_i[q] == i and pidx[21 + q] >= 0:
            hidx[nh] = pidx[21 + q]
            hval[nh] = w_c[mis_j[q]]
            nh += 1
    return nh, nu


@njit(cache=True)
def nhc_row(i, C, v, ivel, iatt, hidx, hval):
    """NHC row for body axis ``i`` (1 lateral, 2 vertical; module doc); returns (nh, nu)."""
    c0, c1, c2 = C[0, i], C[1, i], C[2, i]
    nu = -(c0 * v[0] + c1 * v[1] + c2 * v[2])
    hidx[0] = ivel
    hidx[1] = ivel + 1
    hidx[2] = ivel + 2
    hval[0] = -c0
    hval[1] = -c1
    hval[2] = -c2
    # (c x v) . phi
    hidx[3] = iatt
    hidx[4] = iatt + 1
    hidx[5] = iatt + 2
    hval[3] = c1 * v[2] - c2 * v[1]
    hval[4] = c2 * v[0] - c0 * v[2]
    hval[5] = c0 * v[1] - c1 * v[0]
    return 6, nu
