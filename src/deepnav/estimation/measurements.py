"""Measurement models: one interface, three couplings.

``model.predict(nav, obs, layout) -> (z_pred, H, R)`` for one epoch, where ``nav``
is the nominal navigation state (:class:`NavPoint`), ``obs`` that epoch's
measurements, ``H`` (m x n) the Jacobian of the measurement with respect to the
error state, so that ``z_meas - z_pred ~= H dx + noise``.

Tight coupling (paper eqs. 3 and 4), in an inertial frame (l) or in ECEF at the
reception time (the receiver's preprocessing has already rotated the satellite
state by the Earth's rotation during the signal flight, so no Sagnac term remains)::

    S_j   = s_j - r_hat        (s_j at the true transmit time: the receiver side takes
                                it from its own time tag, t_tx = t_tag - PR/c - dt_s,
                                exact whatever its clock bias)
    rho_j = |S_j| + cdt_hat,                    u_j = S_j / |S_j|
    rdot_j = (sdot_j - v_hat) . u_j / (1 + u_j . sdot_j / c) + cddt_hat

The factor ``1 / (1 + u . sdot / c)`` is the light-time rate (``dt_tx/dt_rx = 1 - rdot/c``):
without it a 5 km/s vehicle sees a systematic 0.05 m/s error, half the paper's
pseudorange-rate noise. With ``k = 1 / (1 + u . sdot / c)``::

    h_r      = k (sdot - v)^T (I - u u^T) / |S| - (w.u) k^2 sdot^T (I - u u^T) / (c |S|)
    d(rho)   ~= u . dr + d(cdt)
    d(rdot)  ~= k u . dv + h_r . dr + d(cddt)

(the second term of h_r is the derivative of k through u, 1e-5 of the first).

(the rows of H; ``dr = r_hat - r``, clock residual ``true - estimated``).

Loose coupling: the receiver's own position/velocity fix ``r_fix, v_fix`` in the
navigation frame: ``z = [r_fix, v_fix]``, ``z_pred = [r_hat, v_hat]``,
``H = [-I 0; 0 -I]`` on ``(dr, dv)``. (Lever arm: not modelled yet.)

Deep coupling uses the tight model with measurements from the tracking loops.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..constants import C_LIGHT
from .layout import StateLayout

__all__ = ["NavPoint", "tight_predict_nb", "tight_predict_k_nb", "TightModel"]


@dataclass(frozen=True)
class NavPoint:
    """Nominal navigation state at one epoch (nav frame l or e)."""

    r: np.ndarray
    v: np.ndarray
    C_nb: np.ndarray
    cdt: float = 0.0
    cddt: float = 0.0


@njit(cache=True)
def tight_predict_k_nb(r, v, cdt, cddt, s, sd, u_out, hr_out):
    """Predicted pseudorange and rate for one satellite; fills the LOS unit vector
    ``u_out`` and the rate's position row ``hr_out``. Returns (rho, rdot, k) with ``k``
    the light-time rate factor (the rate's velocity row is ``k u``)."""
    S0 = s[0] - r[0]
    S1 = s[1] - r[1]
    S2 = s[2] - r[2]
    d = np.sqrt(S0 * S0 + S1 * S1 + S2 * S2)
    u_out[0] = S0 / d
    u_out[1] = S1 / d
    u_out[2] = S2 / d
    w0 = sd[0] - v[0]
    w1 = sd[1] - v[1]
    w2 = sd[2] - v[2]
    wu = w0 * u_out[0] + w1 * u_out[1] + w2 * u_out[2]
    su = sd[0] * u_out[0] + sd[1] * u_out[1] + sd[2] * u_out[2]
    k = 1.0 / (1.0 + su / C_LIGHT)
    # h_r = k (w - (w.u) u)/d  -  (w.u) k^2 (sd - (sd.u) u) / (c d)
    c2 = wu * k * k / (C_LIGHT * d)
    hr_out[0] = k * (w0 - wu * u_out[0]) / d - c2 * (sd[0] - su * u_out[0])
    hr_out[1] = k * (w1 - wu * u_out[1]) / d - c2 * (sd[1] - su * u_out[1])
    hr_out[2] = k * (w2 - wu * u_out[2]) / d - c2 * (sd[2] - su * u_out[2])
    return d + cdt, k * wu + cddt, k


@njit(cache=True)
def tight_predict_nb(r, v, cdt, cddt, s, sd, u_out, hr_out):
    """:func:`tight_predict_k_nb` without the factor k: returns (rho, rdot)."""
    rho, rdot, k = tight_predict_k_nb(r, v, cdt, cddt, s, sd, u_out, hr_out)
    return rho, rdot


@dataclass(frozen=True)
class TightModel:
    """Pseudorange and/or pseudorange-rate residuals (paper eqs. 3, 4)."""

    use_pr: bool = True
    use_prr: bool = True

    def predict(self, nav: NavPoint, sat_pos, sat_vel, pr_sigma, prr_sigma, layout: StateLayout):
        """``sat_pos, sat_vel (M,3)`` in the nav frame; returns z_pred (m,), H (m,n), R (m,m)
        ordered [pr_1..pr_M, prr_1..prr_M] (each part present if enabled)."""
        if "clock" not in layout:
            raise ValueError("tight coupling needs the 'clock' block in the state layout")
        M = len(sat_pos)
        zp, zr = np.empty(M), np.empty(M)
        Hp, Hr = np.zeros((M, layout.n)), np.zeros((M, layout.n))
        u, hr = np.empty(3), np.empty(3)
        ip, iv, ic = layout.start("pos"), layout.start("vel"), layout.start("clock")
        for j in range(M):
            zp[j], zr[j], kf = tight_predict_k_nb(nav.r, nav.v, nav.cdt, nav.cddt, np.asarray(sat_pos[j], float),
                                                np.asarray(sat_vel[j], float), u, hr)
            Hp[j, ip:ip + 3] = u
            Hp[j, ic] = 1.0
            Hr[j, iv:iv + 3] = kf * u
            Hr[j, ip:ip + 3] = hr
            Hr[j, ic + 1] = 1.0
        parts = [(zp, Hp, np.broadcast_to(pr_sigma, (M,)))] if self.use_pr else []
        if self.use_prr:
            parts.append((zr, Hr, np.broadcast_to(prr_sigma, (M,))))
        z = np.concatenate([p[0] for p in parts])
        H = np.vstack([p[1] for p in parts])
        R = np.diag(np.concatenate([p[2] for p in parts]) ** 2)
        return z, H, R
