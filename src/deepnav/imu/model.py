"""Instrument error model of the paper (truth side and estimation side share it).

Per body axis i (x, y, z), with ``f`` the true specific force and ``w`` the true
angular rate along the body (IMU) axes::

    accelerometer (15):  df_i = b_i + s_i f_i + sum_{j != i} m_ij f_j + k2_i f_i^2
    gyro (12):           dw_i = d_i + e_i w_i + sum_{j != i} n_ij w_j

plus, on the truth side only, an optional g-dependent gyro bias ``G_g f`` (3x3, rad/s
per m/s^2, Groves 2013 eq. 4.18: ``w_meas = w + d + (E + N) w + G_g f``); it is no
filter parameter (``ImuErrors.G``, outside the 27-vector), i.e.
``f_meas = f + b + (S + M) f + K2 (f o f)`` with ``S = diag(s)``, ``M`` the
off-diagonal misalignments (``M[i, j] = m_ij``), ``K2 = diag(k2)``, and likewise
``w_meas = w + d + (E + N) w``. Units: ``b`` m/s^2, ``s``, ``m_ij``, ``e``, ``n_ij``
dimensionless (rad for misalignments), ``k2`` 1/(m/s^2) (the paper quotes it per
g0: ``k2 [1/g0] = k2 [1/(m/s^2)] * G0``), ``d`` rad/s.

Increments
----------
The IMU outputs increments over ``[t_{k-1}, t_k]`` of length ``T``. The model is
applied to the interval-mean quantities ``f = dv/T``, ``w = dtheta/T``::

    dv_meas     = dv + b T + (S + M) dv + K2 (dv o dv) / T
    dtheta_meas = dtheta + d T + (E + N) dtheta

(the neglected part of the nonlinearity, ``k2 T var_k(f)``, is below 1e-12 m/s here).

Parameter vector
----------------
The 27 parameters in one fixed order (also the order of the filter's blocks and
of every output column)::

    accel: b_x b_y b_z  s_x s_y s_z  m_xy m_xz m_yx m_yz m_zx m_zy  k2_x k2_y k2_z
    gyro:  d_x d_y d_z  e_x e_y e_z  n_xy n_xz n_yx n_yz n_zx n_zy
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "ACCEL_NAMES", "GYRO_NAMES", "PARAM_NAMES", "MISALIGN_INDEX", "ImuErrors",
    "misalign_matrix", "apply_errors", "compensate",
]

_AX = "xyz"
MISALIGN_INDEX = [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]   # (i, j) of m_ij, in order
_MIS = ["xy", "xz", "yx", "yz", "zx", "zy"]
ACCEL_NAMES = ([f"b_{a}" for a in _AX] + [f"s_{a}" for a in _AX] + [f"m_{p}" for p in _MIS]
               + [f"k2_{a}" for a in _AX])
GYRO_NAMES = [f"d_{a}" for a in _AX] + [f"e_{a}" for a in _AX] + [f"n_{p}" for p in _MIS]
PARAM_NAMES = ACCEL_NAMES + GYRO_NAMES


def misalign_matrix(scale, mis):
    """``diag(scale) + M`` with ``M[i, j] = mis[k]`` for ``(i, j) = MISALIGN_INDEX[k]``.

    ``scale (..., 3)``, ``mis (..., 6)`` -> ``(..., 3, 3)``.
    """
    scale = np.asarray(scale, dtype=float)
    mis = np.asarray(mis, dtype=float)
    out = np.zeros(np.broadcast_shapes(scale.shape[:-1], mis.shape[:-1]) + (3, 3))
    for i in range(3):
        out[..., i, i] = scale[..., i]
    for k, (i, j) in enumerate(MISALIGN_INDEX):
        out[..., i, j] = mis[..., k]
    return out


@dataclass(frozen=True)
class ImuErrors:
    """Values of the 27 instrument error parameters (SI; see module doc)."""

    b: np.ndarray        # (3,) m/s^2
    s: np.ndarray        # (3,)
    m: np.ndarray        # (6,) rad, order xy xz yx yz zx zy
    k2: np.ndarray       # (3,) 1/(m/s^2)
    d: np.ndarray        # (3,) rad/s
    e: np.ndarray        # (3,)
    n: np.ndarray        # (6,) rad
    G: np.ndarray | None = None   # (3,3) rad/s per m/s^2, g-dependent gyro bias (truth only)

    @classmethod
    def zeros(cls) -> "ImuErrors":
        return cls.from_vector(np.zeros(27))

    @classmethod
    def from_vector(cls, p) -> "ImuErrors":
        p = np.asarray(p, dtype=float)
        if p.shape != (27,):
            raise ValueError(f"ImuErrors.from_vector: expected shape (27,), got {p.shape}")
        return cls(p[0:3].copy(), p[3:6].copy(), p[6:12].copy(), p[12:15].copy(),
                   p[15:18].copy(), p[18:21].copy(), p[21:27].copy())

    @property
    def vector(self) -> np.ndarray:
        return np.concatenate([self.b, self.s, self.m, self.k2, self.d, self.e, self.n])

    @property
    def accel_matrix(self) -> np.ndarray:
        """``S + M`` (3,3)."""
        return misalign_matrix(self.s, self.m)

    @property
    def gyro_matrix(self) -> np.ndarray:
        """``E + N`` (3,3)."""
        return misalign_matrix(self.e, self.n)

    def as_dict(self) -> dict[str, float]:
        return dict(zip(PARAM_NAMES, self.vector.tolist()))


def apply_errors(err: ImuErrors, dtheta, dv, T: float):
    """Corrupt true increments with the deterministic model (module doc). ``(N,3)`` each.
    ``dtheta_m += G dv`` when ``err.G`` is set (g-dependent gyro bias)."""
    dtheta = np.asarray(dtheta, dtype=float)
    dv = np.asarray(dv, dtype=float)
    dv_m = dv + err.b * T + dv @ err.accel_matrix.T + err.k2 * dv * dv / T
    dth_m = dtheta + err.d * T + dtheta @ err.gyro_matrix.T
    if err.G is not None:                 # G_g f T = G_g dv (interval-mean specific force)
        dth_m = dth_m + dv @ np.asarray(err.G, dtype=float).T
    return dth_m, dv_m


def compensate(err: ImuErrors, dtheta_m, dv_m, T: float):
    """Invert :func:`apply_errors` with the estimated parameters ``err``.

    ``dtheta = (I + E + N)^-1 (dtheta_m - d T)``;
    ``dv = (I + S + M)^-1 (dv_m - b T - K2 (dv_j o dv_j)/T)`` iterated from ``dv_0``
    without the K2 term (three fixed-point passes, each shrinking the error by
    ``2 k2 f``: the residual is ``~ k2 f^2 T (2 k2 f)^3``, < 1e-10 m/s for the MEMS
    grade at 12 g, < 1e-16 m/s for the paper's grade).
    """
    Ag = np.linalg.inv(np.eye(3) + err.gyro_matrix)
    Aa = np.linalg.inv(np.eye(3) + err.accel_matrix)
    dth = (np.asarray(dtheta_m, dtype=float) - err.d * T) @ Ag.T
    r = np.asarray(dv_m, dtype=float) - err.b * T
    dv = r @ Aa.T
    for _ in range(3):
        dv = (r - err.k2 * dv * dv / T) @ Aa.T
    return dth, dv
