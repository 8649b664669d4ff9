"""Strapdown mechanization from raw increments, in the launch-inertial frame and in ECEF.

Both integrate IMU increments ``dtheta_k, dv_k`` over intervals of length ``T`` (or,
with ``dt``, each over its own interval ``T_k = t_k - t_{k-1}``: gravity, Coriolis, the
Earth-rotation terms and the bias compensation ``b T_k`` all use ``T_k``; the two-sample
coning/sculling terms assume equal neighbouring intervals, an error of second order in
the rate change)
(after instrument-error compensation, the *hook* the closed-loop filter uses:
:func:`deepnav.imu.model.compensate` with the current estimates).

Two-sample coning and sculling (previous-interval form, Savage 1998, ch. 7)::

    phi_k  = dtheta_k + (dtheta_{k-1} x dtheta_k) / 12                 rotation vector
    dv'_k  = dv_k + (dtheta_k x dv_k) / 2                                rotation term
                  + (dtheta_{k-1} x dv_k + dv_{k-1} x dtheta_k) / 12    sculling

Launch-inertial frame ``l`` (inertial: no Coriolis, no Earth-rate term)::

    C_lb(k)  = C_lb(k-1) exp([phi_k x])
    v_l(k)   = v_l(k-1) + C_lb(k-1) dv'_k + G_l(r_mid) T
    r_l(k)   = r_l(k-1) + (v_l(k-1) + v_l(k)) T / 2
    r_mid    = r_l(k-1) + v_l(k-1) T/2 + C_lb(k-1) dv'_k T/4

with ``G_l(r) = C_li G(r0 + C_il r)`` the gravitation of :mod:`deepnav.earth` (J2..J6).

ECEF ``e`` (Earth-relative velocity)::

    C_eb(k)  = R3(w_ie T) C_eb(k-1) exp([phi_k x])
    dv_e     = (I - [w_ie x] T/2) C_eb(k-1) dv'_k
    v_e(k)   = v_e(k-1) + dv_e + (g_e(r_mid) - 2 w_ie x v_mid) T
    r_e(k)   = r_e(k-1) + (v_e(k-1) + v_e(k)) T / 2

``g_e`` = gravitation + centrifugal; ``r_mid = r + v T/2``; ``v_mid`` one
predictor pass. The very first interval uses its own increments as the
"previous" ones (constant-rate start).

Attitude is carried as a unit quaternion (scalar first), renormalized each step.
The numba kernels are in ``_kernels.py``; ``reference.py`` is the plain-Python
twin the tests compare them with.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..attitude import dcm_to_quat, quat_to_dcm
from ..frames import LaunchFrame
from ..imu.model import ImuErrors
from . import _kernels as K

__all__ = ["NavStates", "strapdown_l", "strapdown_e", "compensation_arrays", "earth_fixed_increments"]


@dataclass(frozen=True)
class NavStates:
    """Navigation time series: ``q (N+1,4)`` (q_lb or q_eb), ``v, r (N+1,3)``; frame 'l' or 'e'."""

    frame: str
    q: np.ndarray
    v: np.ndarray
    r: np.ndarray

    @property
    def C(self) -> np.ndarray:
        return quat_to_dcm(self.q)


def compensation_arrays(comp: ImuErrors | None):
    """(Ag, d, Aa, b, k2) for the kernels: ``Ag = (I+E+N)^-1``, ``Aa = (I+S+M)^-1``."""
    comp = comp or ImuErrors.zeros()
    Ag = np.linalg.inv(np.eye(3) + comp.gyro_matrix)
    Aa = np.linalg.inv(np.eye(3) + comp.accel_matrix)
    return Ag, comp.d.copy(), Aa, comp.b.copy(), comp.k2.copy()


def _check(dtheta, dv):
    dtheta = np.ascontiguousarray(dtheta, dtype=float)
    dv = np.ascontiguousarray(dv, dtype=float)
    if dtheta.ndim != 2 or dtheta.shape[1] != 3 or dv.shape != dtheta.shape:
        raise ValueError(f"increments: expected two (N, 3) arrays, got {dtheta.shape} and {dv.shape}")
    if not (np.isfinite(dtheta).all() and np.isfinite(dv).all()):
        raise ValueError("increments contain NaN or infinite values")
    return dtheta, dv


def _q0(C0):
    return np.ascontiguousarray(dcm_to_quat(np.asarray(C0, dtype=float)))


def _intervals(dt, n):
    if dt is None:
        return np.zeros(0)
    d = np.ascontiguousarray(dt, dtype=float)
    if d.shape != (n,) or not np.all(np.isfinite(d) & (d > 0)):
        raise ValueError(f"dt: expected ({n},) finite intervals > 0 s, got shape {d.shape}")
    return d


def strapdown_l(frame: LaunchFrame, C_lb0, v_l0, r_l0, dtheta, dv, T: float,
                comp: ImuErrors | None = None, *, dt=None) -> NavStates:
    """Integrate increments ``(N,3)`` in the launch frame from the initial state; ``dt``
    (N,) s the actual interval of each sample (None: every interval ``T``)."""
    dtheta, dv = _check(dtheta, dv)
    n = dtheta.shape[0]
    q, v, r = np.empty((n + 1, 4)), np.empty((n + 1, 3)), np.empty((n + 1, 3))
    K.run_nav(0, _q0(C_lb0), np.asarray(v_l0, float), np.asarray(r_l0, float), dtheta, dv, float(T),
              np.ascontiguousarray(frame.r0_e), np.ascontiguousarray(frame.C_il),
              *compensation_arrays(comp), q, v, r, _intervals(dt, n))
    return NavStates("l", q, v, r)


def strapdown_e(C_eb0, v_e0, r_e0, dtheta, dv, T: float, comp: ImuErrors | None = None, *,
                dt=None) -> NavStates:
    """Integrate increments ``(N,3)`` in ECEF from the initial state; ``dt`` as in
    :func:`strapdown_l`."""
    dtheta, dv = _check(dtheta, dv)
    n = dtheta.shape[0]
    q, v, r = np.empty((n + 1, 4)), np.empty((n + 1, 3)), np.empty((n + 1, 3))
    K.run_nav(1, _q0(C_eb0), np.asarray(v_e0, float), np.asarray(r_e0, float), dtheta, dv, float(T),
              np.zeros(3), np.eye(3), *compensation_arrays(comp), q, v, r, _intervals(dt, n))
    return NavStates("e", q, v, r)


def earth_fixed_increments(r_e, C_eb, dt):
    """Exact increments ``(dtheta, dv)`` (N,3) rad, m/s of an IMU fixed on the rotating
    Earth at ``r_e`` (3,) m ECEF with attitude ``C_eb`` (3,3), over the intervals ``dt``
    (N,) s. In body axes the rate ``w_b = C_eb^T w_ie`` and the specific force
    ``f_b = -C_eb^T (G(r) + w_ie x (w_ie x r))`` (G: J2..J6 gravitation) are constant, so
    the increments are ``w_b dt_k`` and ``f_b dt_k`` whatever the partition: a closed-form
    truth for static and irregular-sampling tests."""
    from ..constants import OMEGA_E
    from ..earth import gravitation
    from ..frames import W_IE_E
    r = np.asarray(r_e, dtype=float)
    C = np.asarray(C_eb, dtype=float)
    g = gravitation(r) + np.array([OMEGA_E ** 2 * r[0], OMEGA_E ** 2 * r[1], 0.0])
    d = np.asarray(dt, dtype=float)
    return np.outer(d, C.T @ W_IE_E), np.outer(d, C.T @ (-g))
