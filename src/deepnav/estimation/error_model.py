"""INS error dynamics (continuous-time ``dx/dt = F x + w``) in the launch frame and in ECEF.

Error-state definitions (see :mod:`deepnav.estimation.layout`): ``dr = r_hat - r``,
``dv = v_hat - v``, ``C_nb_hat = (I - [phi x]) C_nb``, instrument and clock states
are residuals ``true - estimated``. The compensated IMU output is then (to first
order, ``f``, ``w`` the compensated measurements along body axes)::

    f_c = f + J_a(f) eps_a,   J_a = [ I | diag(f) | M(f) | diag(f o f) ]      (3 x 15)
    w_c = w + J_g(w) eps_g,   J_g = [ I | diag(w) | M(w) ]                   (3 x 12)

with ``M(f)`` the 3x6 matrix whose column for ``m_ij`` is ``f_j e_i``. With the optional
block ``gyro_g_sens`` (g-dependent gyro bias, ``eps_G = G_g - G_g_hat``, rad/s per m/s^2,
row-major) the rate error gains ``eps_G f`` (``f`` the compensated specific force along
body axes), i.e. ``J_g`` gains the 3 x 9 columns ``J_G(f)``, column ``(i, j)`` =
``f_j e_i``, entering ``d(phi)/dt`` exactly as the gyro bias does (``-C J_G eps_G``).

Launch-inertial frame ``l`` (inertial; ``Gamma = dG/dr``)::

    d(dr)/dt  = dv
    d(dv)/dt  = Gamma dr + [(C_lb f) x] phi + C_lb J_a eps_a
    d(phi)/dt = -C_lb J_g eps_g
    d(cdt)/dt = cddt (+ w_b),   d(cddt)/dt = w_d

ECEF ``e`` (rotating at ``w_ie``; ``v`` Earth-relative)::

    d(dr)/dt  = dv
    d(dv)/dt  = (Gamma + Omega_c) dr - 2 [w_ie x] dv + [(C_eb f) x] phi + C_eb J_a eps_a
    d(phi)/dt = -[w_ie x] phi - C_eb J_g eps_g

where ``Omega_c = -[w_ie x]^2`` is the centrifugal gradient. ``Gamma`` is the
point-mass gravity gradient ``GM/|r|^3 (3 r_hat r_hat^T - I)`` at the position
from the Earth's centre (J2 changes it by ~0.1 %, far below what the filter
can see over its propagation interval).

Instrument states are random constants (optionally random walks through Q).
Discretization over ``T``: ``Phi = I + F T`` (T = 10 ms at 100 Hz), i.e.
``P <- P + T (F P + P F^T) + T^2 F P F^T + Q_d``.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..constants import WGS84_GM
from .layout import StateLayout

__all__ = ["build_F_nb", "build_F", "sparsity_pattern"]


@njit(cache=True)
def build_F_nb(frame_id, C, f_b, w_b, r_c, w_ie_n, pidx, ipos, ivel, iatt, iclk, F):
    """Fill the non-zero entries of ``F`` (n x n, assumed zero elsewhere). Equations in the
    module docstring. ``frame_id`` 0 = l, 1 = e. ``C = C_nb``; ``f_b, w_b`` compensated
    specific force and rate; ``r_c`` position from the Earth's centre in the nav frame.
    ``pidx``: state index of each instrument parameter, (27,) (``layout.param_index``)
    or (36,) (``layout.instrument_index``: entries 27..35 the G_g states)."""
    # position
    for i in range(3):
        F[ipos + i, ivel + i] = 1.0
    # gravity gradient
    rn = np.sqrt(r_c[0] ** 2 + r_c[1] ** 2 + r_c[2] ** 2)
    k = WGS84_GM / rn ** 3
    for i in range(3):
        for j in range(3):
            g = 3.0 * k * r_c[i] * r_c[j] / (rn * rn)
            if i == j:
                g -= k
            F[ivel + i, ipos + j] = g
    fn0 = C[0, 0] * f_b[0] + C[0, 1] * f_b[1] + C[0, 2] * f_b[2]
    fn1 = C[1, 0] * f_b[0] + C[1, 1] * f_b[1] + C[1, 2] * f_b[2]
    fn2 = C[2, 0] * f_b[0] + C[2, 1] * f_b[1] + C[2, 2] * f_b[2]
    # [fn x] phi
    F[ivel + 0, iatt + 1] = -fn2
    F[ivel + 0, iatt + 2] = fn1
    F[ivel + 1, iatt + 0] = fn2
    F[ivel + 1, iatt + 2] = -fn0
    F[ivel + 2, iatt + 0] = -fn1
    F[ivel + 2, iatt + 1] = fn0
    if frame_id == 1:
        wx, wy, wz = w_ie_n[0], w_ie_n[1], w_ie_n[2]
        # -2 [w x] dv
        F[ivel + 0, ivel + 1] = 2.0 * wz
        F[ivel + 0, ivel + 2] = -2.0 * wy
        F[ivel + 1, ivel + 0] = -2.0 * wz
        F[ivel + 1, ivel + 2] = 2.0 * wx
        F[ivel + 2, ivel + 0] = 2.0 * wy
        F[ivel + 2, ivel + 1] = -2.0 * wx
        # centrifugal gradient -[w x]^2 = |w|^2 I - w w^T
        w2 = wx * wx + wy * wy + wz * wz
        wv = (wx, wy, wz)
        for i in range(3):
            for j in range(3):
                c = -wv[i] * wv[j]
                if i == j:
                    c += w2
                F[ivel + i, ipos + j] += c
        # -[w x] phi
        F[iatt + 0, iatt + 1] = wz
        F[iatt + 0, iatt + 2] = -wy
        F[iatt + 1, iatt + 0] = -wz
        F[iatt + 1, iatt + 2] = wx
        F[iatt + 2, iatt + 0] = wy
        F[iatt + 2, iatt + 1] = -wx
    # instrument columns: d(f_c)/d(eps_p) resolved in n
    for p in range(pidx.shape[0]):
        s = pidx[p]
        if s < 0:
            continue
        if p >= 27:
            # G_g entry (a, b): d(w_c)/d(eps_ab) = f_b[b] e_a, so F[att, s] = -C[:, a] f_b[b]
            a = (p - 27) // 3
            fb = f_b[(p - 27) % 3]
            for i in range(3):
                F[iatt + i, s] = -C[i, a] * fb
        elif p < 15:
            c0, c1, c2 = _instrument_column(p, f_b)
            for i in range(3):
                F[ivel + i, s] = C[i, 0] * c0 + C[i, 1] * c1 + C[i, 2] * c2
        else:
            c0, c1, c2 = _instrument_column(p - 15, w_b)
            for i in range(3):
                F[iatt + i, s] = -(C[i, 0] * c0 + C[i, 1] * c1 + C[i, 2] * c2)
    if iclk >= 0:
        F[iclk, iclk + 1] = 1.0


@njit(cache=True, inline="always")
def _instrument_column(p, m_b):
    """Body-axes column ``d(m_c)/d(eps_p)`` (3 scalars) of parameter ``p`` of one sensor
    triad (accelerometer 0..14 with ``m_b = f_b``, gyro 0..11 with ``m_b = w_b``): bias
    0..2 a unit vector, scale factor 3..5 ``m_b[a] e_a``, misalignment 6..11 ``m_b[b] e_a``
    for the pairs (a, b) = 01 02 10 12 20 21, quadratic 12..14 ``m_b[a]^2 e_a``."""
    c0, c1, c2 = 0.0, 0.0, 0.0
    if p < 3:
        a, val = p, 1.0
    elif p < 6:
        a, val = p - 3, m_b[p - 3]
    elif p < 12:
        a = (0, 0, 1, 1, 2, 2)[p - 6]
        val = m_b[(1, 2, 0, 2, 0, 1)[p - 6]]
    else:
        a, val = p - 12, m_b[p - 12] * m_b[p - 12]
    if a == 0:
        c0 = val
    elif a == 1:
        c1 = val
    else:
        c2 = val
    return c0, c1, c2


def build_F(layout: StateLayout, frame: str, C_nb, f_b, w_b, r_c, w_ie_n=None) -> np.ndarray:
    """Dense ``F`` (n, n) for a layout (Python entry point to :func:`build_F_nb`)."""
    F = np.zeros((layout.n, layout.n))
    w = np.zeros(3) if w_ie_n is None else np.asarray(w_ie_n, float)
    build_F_nb(0 if frame == "l" else 1, np.asarray(C_nb, float), np.asarray(f_b, float),
               np.asarray(w_b, float), np.asarray(r_c, float), w, layout.instrument_index,
               layout.start("pos"), layout.start("vel"), layout.start("att"),
               layout.start("clock"), F)
    return F


def sparsity_pattern(layout: StateLayout, frame: str):
    """CSR-like pattern of the rows of F: (ptr (n+1,), cols) of the entries that can be
    non-zero, found by filling F with generic values."""
    rng = np.random.default_rng(12345)
    C = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    F = build_F(layout, frame, C, rng.standard_normal(3) + 1, rng.standard_normal(3) + 1,
                rng.standard_normal(3) * 7e6, rng.standard_normal(3))
    ptr, cols = [0], []
    for i in range(layout.n):
        nz = np.nonzero(F[i])[0]
        cols.extend(nz.tolist())
        ptr.append(len(cols))
    return np.array(ptr, dtype=np.int64), np.array(cols, dtype=np.int64)
