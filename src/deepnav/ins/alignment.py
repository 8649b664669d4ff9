"""Static initial alignment (coarse analytic + fine Kalman) and a simple NED strapdown.

Frames and signs
----------------
* ``n`` = local-level **NED** at the known position; ``b`` = IMU body axes
  (forward-right-down for deepnav's readers). ``C_nb``: ``v_n = C_nb @ v_b``.
* At rest the accelerometers measure the specific force ``f_b = C_bn f_n`` with
  ``f_n = [0, 0, -g]`` (up, opposite to gravity), and the gyros the Earth rate
  ``w_ie_b = C_bn w_ie_n``, ``w_ie_n = W_E [cos L, 0, -sin L]``.
* Roll, pitch, yaw are the aerospace angles of :func:`deepnav.attitude.dcm_nb_from_euler`
  (yaw = heading, clockwise from north seen from above).

Coarse alignment (double vector, :func:`coarse_align`)
------------------------------------------------------
From the averaged ``f_b`` and ``w_b``:
``d_b = -f_b / |f_b|`` (down), ``n_b = (w_b - (w_b . d_b) d_b) / |...|`` (north: the
horizontal Earth-rate component points north), ``e_b = d_b x n_b``;
``C_nb`` has rows ``n_b, e_b, d_b``. It needs no latitude. Gyrocompassing then
gives the latitude from the Earth rate resolved in n: ``w_n = C_nb w_b``,
``lat = atan2(w_up, w_north) = atan2(-w_n[2], w_n[0])``.
The heading error is about ``eps_E / (W_E cos L)`` (east gyro error eps_E) and
the level errors about ``b_a / g``.

Strapdown (:func:`strapdown_ned`)
---------------------------------
Per sample with increments ``dth``, ``dv`` over dt (biases removed):
coning ``dth' = dth + dth_prev x dth / 12``; sculling/rotation
``dv' = dv + dth x dv / 2 + (dth_prev x dv + dv_prev x dth) / 12``;
``zeta = w_in_n dt``, ``w_in = w_ie + w_en``,
``w_en = [vE/(R_E+h), -vN/(R_N+h), -vE tan L/(R_E+h)]``;
``v += (I - [zeta x]/2) C_nb dv' + (g_n - (2 w_ie + w_en) x v) dt`` with
``g_n = [0, 0, normal_gravity(L, h)]``;
``C_nb <- exp(-[zeta x]) C_nb exp([dth' x])``; latitude, longitude, height
integrated with ``vN/(R_N+h)``, ``vE/((R_E+h) cos L)``, ``-vD``. The vertical
channel is unstable; ``fix_height=True`` holds h and sets vD = 0 (what a
pure-INS horizontal drift test wants).

Fine alignment (:func:`fine_align`) - psi-angle error model, zero-velocity update
------------------------------------------------------------------------------
Errors: ``C_nb_hat = (I - [phi x]) C_nb`` (phi: small rotation, NED, rad);
``dv_n = v_hat - v``; ``b_a``, ``b_g`` the residual accelerometer and gyro
biases (measured minus compensated, m/s^2 and rad/s). State
``x = [dv_n (3), phi (3), b_a (3), b_g (3)]`` and::

    d(dv_n)/dt = -(2 w_ie x) dv_n + f_n x phi + C_nb b_a
    d(phi)/dt  = -w_in x phi - C_nb b_g
    d(b_a)/dt = d(b_g)/dt = 0

so ``F = [[-[2w_ie x], [f_n x], C_nb, 0], [0, -[w_in x], 0, -C_nb], [0...], [0...]]``
(at rest ``w_in = w_ie``; C_nb is the block's mean attitude).
Every ``kf_samples`` samples (period T): ``Phi = I + F T + (F T)^2 / 2`` with f_n
the block mean, ``Q = diag(vrw^2 T I3, arw^2 T I3, 0, 0)``; measurement
``z = v_hat - 0 = H x + w``, ``H = [I3, 0, 0, 0]``, ``R = sigma_v^2 I3``.
After each update the estimate is fed back and zeroed:
``C_nb <- exp([phi x]) C_nb``, ``v <- v - dv_n``, ``b_a_hat += x_ba``,
``b_g_hat += x_bg``. Heading sigma = ``sqrt(P[phi_D, phi_D])``. On a static base
the east gyro bias and the heading error are not separable (that sets the
heading sigma), nor are the horizontal accelerometer biases and the tilts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..attitude import euler_from_dcm_nb, rotvec_to_dcm, skew
from ..constants import (
    DEG,
    DEG_PER_H,
    DEG_PER_SQRT_H,
    GAMMA_EQ,
    MICRO_G,
    OMEGA_E,
    SOMIGLIANA_K,
    WGS84_A,
    WGS84_B,
    WGS84_E2,
    WGS84_F,
    WGS84_GM,
)
from ..earth import normal_gravity, radii_of_curvature

__all__ = ["CoarseAlignment", "coarse_align", "coarse_align_log", "FineAlignmentConfig",
           "FineAlignmentResult", "fine_align", "strapdown_ned", "FreeInertialResult",
           "free_inertial", "NMI"]

NMI = 1852.0  # m per nautical mile


# ----------------------------------------------------------------------------- coarse
@dataclass(frozen=True, eq=False)
class CoarseAlignment:
    """``C_nb`` (3,3) NED/body; roll, pitch, yaw (rad); ``lat`` (rad) by gyrocompassing;
    ``f_b`` (3,) m/s^2 and ``w_b`` (3,) rad/s the averaged inputs; ``g`` = |f_b|;
    ``earth_rate`` = |w_b| (rad/s)."""

    C_nb: np.ndarray
    roll: float
    pitch: float
    yaw: float
    lat: float
    f_b: np.ndarray
    w_b: np.ndarray
    g: float
    earth_rate: float


def coarse_align(f_b, w_b) -> CoarseAlignment:
    """Double-vector analytic alignment from mean specific force ``f_b`` (3,) m/s^2 and
    mean angular rate ``w_b`` (3,) rad/s of a static IMU (equations in the module doc)."""
    f = np.asarray(f_b, dtype=float)
    w = np.asarray(w_b, dtype=float)
    d = -f / np.linalg.norm(f)
    nh = w - np.dot(w, d) * d
    nn = np.linalg.norm(nh)
    if nn == 0.0:
        raise ValueError("coarse_align: no horizontal Earth-rate component (at a pole, or w_b = 0)")
    n = nh / nn
    e = np.cross(d, n)
    C = np.array([n, e, d])
    roll, pitch, yaw = (float(a) for a in euler_from_dcm_nb(C))
    wn = C @ w
    lat = float(math.atan2(-wn[2], wn[0]))
    return CoarseAlignment(C, roll, pitch, yaw, lat, f, w, float(np.linalg.norm(f)),
                           float(np.linalg.norm(w)))


def coarse_align_log(log, start: int = 0, stop: int | None = None, *,
                     sway_window_s: float | None = None) -> CoarseAlignment:
    """:func:`coarse_align` on samples ``start:stop`` of an ImuLog: means are
    ``sum(dtheta) / sum(dt)`` and ``sum(dv) / sum(dt)``.

    ``sway_window_s``: compensate a base that tilts by a bounded amount (people,
    wind, a building). The gyros integrate the tilt change ``delta`` between the
    start and the end, biasing the mean rate by ``delta / T``; the accelerometers
    see the same tilt: with the specific force changing from ``f_1`` to ``f_2``
    (window means, ``|f| = g``) the body rotated by ``delta_perp = -(f_1 x (f_2 - f_1)) / g^2``
    (rotation about the vertical is not observed and taken as zero). The
    Earth rate is then ``w_b = (Theta_2 - Theta_1 - delta_perp) / (t_2 - t_1)``
    with ``Theta_i`` the mean of the cumulated gyro angle over window i and
    ``t_i`` its mean time; ``f_b`` stays the plain mean.
    """
    stop = len(log) if stop is None else min(stop, len(log))
    s = slice(start, stop)
    dt = log.intervals[s]
    T = float(np.sum(dt))
    f_b = log.dv_b[s].sum(0) / T
    if sway_window_s is None:
        return coarse_align(f_b, log.dtheta_b[s].sum(0) / T)
    n = stop - start
    nw = max(1, int(round(sway_window_s * log.rate_hz)))
    if 2 * nw > n:
        raise ValueError(f"coarse_align_log: sway windows of {nw} samples need at least {2 * nw} samples")
    theta = np.cumsum(log.dtheta_b[s], axis=0)
    tt = np.cumsum(dt)
    w1, w2 = slice(0, nw), slice(n - nw, n)
    f1 = log.dv_b[s][w1].sum(0) / dt[w1].sum()
    f2 = log.dv_b[s][w2].sum(0) / dt[w2].sum()
    g2 = float(np.dot(f1, f1))
    delta = -np.cross(f1, f2 - f1) / g2
    w_b = (theta[w2].mean(0) - theta[w1].mean(0) - delta) / (tt[w2].mean() - tt[w1].mean())
    return coarse_align(f_b, w_b)


# ----------------------------------------------------------------------------- strapdown kernel
@njit(cache=True)
def _rod(x, y, z, out):
    """out = exp([r x]) for r = (x, y, z) (Rodrigues, series for small angles)."""
    a2 = x * x + y * y + z * z
    if a2 < 1e-8:
        s = 1.0 - a2 / 6.0 + a2 * a2 / 120.0
        c = 0.5 - a2 / 24.0 + a2 * a2 / 720.0
    else:
        a = math.sqrt(a2)
        s = math.sin(a) / a
        c = (1.0 - math.cos(a)) / a2
    out[0, 0] = 1.0 - c * (y * y + z * z)
    out[1, 1] = 1.0 - c * (x * x + z * z)
    out[2, 2] = 1.0 - c * (x * x + y * y)
    out[0, 1] = -s * z + c * x * y
    out[1, 0] = s * z + c * x * y
    out[0, 2] = s * y + c * x * z
    out[2, 0] = -s * y + c * x * z
    out[1, 2] = -s * x + c * y * z
    out[2, 1] = s * x + c * y * z


@njit(cache=True)
def _gravity(lat, h):
    s2 = math.sin(lat) ** 2
    g0 = GAMMA_EQ * (1.0 + SOMIGLIANA_K * s2) / math.sqrt(1.0 - WGS84_E2 * s2)
    m = OMEGA_E ** 2 * WGS84_A ** 2 * WGS84_B / WGS84_GM
    return g0 * (1.0 - 2.0 / WGS84_A * (1.0 + WGS84_F + m - 2.0 * WGS84_F * s2) * h
                 + 3.0 * h * h / WGS84_A ** 2)


@njit(cache=True)
def _strapdown_kernel(C, v, pos, dth, dvv, dts, bg, ba, prev, move_position, fix_height, fsum):
    """In place: C (3,3), v (3,), pos (3,) = lat, lon, h, prev (6,) previous compensated
    increments; fsum (3,) += sum of C_nb dv' (for the block-mean f_n)."""
    A = np.empty((3, 3))
    B = np.empty((3, 3))
    T = np.empty((3, 3))
    for k in range(dth.shape[0]):
        dt = dts[k]
        tx = dth[k, 0] - bg[0] * dt
        ty = dth[k, 1] - bg[1] * dt
        tz = dth[k, 2] - bg[2] * dt
        ux = dvv[k, 0] - ba[0] * dt
        uy = dvv[k, 1] - ba[1] * dt
        uz = dvv[k, 2] - ba[2] * dt
        px, py, pz, qx, qy, qz = prev[0], prev[1], prev[2], prev[3], prev[4], prev[5]
        # coning
        cx = tx + (py * tz - pz * ty) / 12.0
        cy = ty + (pz * tx - px * tz) / 12.0
        cz = tz + (px * ty - py * tx) / 12.0
        # rotation + sculling
        sx = ux + 0.5 * (ty * uz - tz * uy) + ((py * uz - pz * uy) + (qy * tz - qz * ty)) / 12.0
        sy = uy + 0.5 * (tz * ux - tx * uz) + ((pz * ux - px * uz) + (qz * tx - qx * tz)) / 12.0
        sz = uz + 0.5 * (tx * uy - ty * ux) + ((px * uy - py * ux) + (qx * ty - qy * tx)) / 12.0
        prev[0], prev[1], prev[2], prev[3], prev[4], prev[5] = tx, ty, tz, ux, uy, uz
        lat, h = pos[0], pos[2]
        sl, cl = math.sin(lat), math.cos(lat)
        den = 1.0 - WGS84_E2 * sl * sl
        RN = WGS84_A * (1.0 - WGS84_E2) / den ** 1.5
        RE = WGS84_A / math.sqrt(den)
        wie0, wie2 = OMEGA_E * cl, -OMEGA_E * sl
        wen0 = v[1] / (RE + h)
        wen1 = -v[0] / (RN + h)
        wen2 = -v[1] * sl / cl / (RE + h)
        zx, zy, zz = (wie0 + wen0) * dt, wen1 * dt, (wie2 + wen2) * dt
        # C dv'
        fx = C[0, 0] * sx + C[0, 1] * sy + C[0, 2] * sz
        fy = C[1, 0] * sx + C[1, 1] * sy + C[1, 2] * sz
        fz = C[2, 0] * sx + C[2, 1] * sy + C[2, 2] * sz
        # (I - [zeta x]/2) (C dv')
        gx_ = fx - 0.5 * (zy * fz - zz * fy)
        gy_ = fy - 0.5 * (zz * fx - zx * fz)
        gz_ = fz - 0.5 * (zx * fy - zy * fx)
        fsum[0] += fx
        fsum[1] += fy
        fsum[2] += fz
        # Coriolis (2 w_ie + w_en) x v
        ox, oy, oz = 2.0 * wie0 + wen0, wen1, 2.0 * wie2 + wen2
        cox = oy * v[2] - oz * v[1]
        coy = oz * v[0] - ox * v[2]
        coz = ox * v[1] - oy * v[0]
        g = _gravity(lat, h)
        vn0 = v[0] + gx_ - cox * dt
        vn1 = v[1] + gy_ - coy * dt
        vn2 = v[2] + gz_ + (g - coz) * dt
        if fix_height:
            vn2 = 0.0
        if move_position:
            pos[0] = lat + 0.5 * (v[0] + vn0) / (RN + h) * dt
            pos[1] = pos[1] + 0.5 * (v[1] + vn1) / ((RE + h) * cl) * dt
            if not fix_height:
                pos[2] = h - 0.5 * (v[2] + vn2) * dt
        v[0], v[1], v[2] = vn0, vn1, vn2
        # attitude: C <- exp(-[zeta x]) C exp([dth' x])
        _rod(cx, cy, cz, A)
        _rod(-zx, -zy, -zz, B)
        for i in range(3):
            for j in range(3):
                T[i, j] = C[i, 0] * A[0, j] + C[i, 1] * A[1, j] + C[i, 2] * A[2, j]
        for i in range(3):
            for j in range(3):
                C[i, j] = B[i, 0] * T[0, j] + B[i, 1] * T[1, j] + B[i, 2] * T[2, j]


def _orthonormalize_inplace(C):
    U, _, Vt = np.linalg.svd(C)
    C[:] = U @ Vt


def strapdown_ned(C_nb, v_n, lat, lon, h, dtheta_b, dv_b, dt, *, gyro_bias=None, accel_bias=None,
                  move_position=True, fix_height=False, prev=None):
    """Run the NED strapdown (module doc) over the given increments; returns
    ``(C_nb, v_n, (lat, lon, h), prev, f_sum)`` after the last sample (copies;
    ``prev`` carries the coning/sculling memory into the next call; ``f_sum`` (3,)
    is the sum of ``C_nb dv'`` in m/s). ``dtheta_b``, ``dv_b`` (N,3) rad, m/s; ``dt`` (N,) s;
    biases (3,) rad/s and m/s^2 subtracted before use."""
    C = np.array(C_nb, dtype=float)
    v = np.array(v_n, dtype=float)
    pos = np.array([lat, lon, h], dtype=float)
    pv = np.zeros(6) if prev is None else np.array(prev, dtype=float)
    fsum = np.zeros(3)
    bg = np.zeros(3) if gyro_bias is None else np.asarray(gyro_bias, float)
    ba = np.zeros(3) if accel_bias is None else np.asarray(accel_bias, float)
    # the kernel always gets C-ordered, writable arrays: an F-ordered C_nb (a transpose) or a
    # read-only bias would be another numba specialization, compiled on the first run after
    # `deepnav warmup`
    Cc = np.ascontiguousarray(C)
    _strapdown_kernel(Cc, v, pos, np.ascontiguousarray(dtheta_b, dtype=float),
                      np.ascontiguousarray(dv_b, dtype=float), np.ascontiguousarray(dt, dtype=float),
                      np.array(bg, dtype=float), np.array(ba, dtype=float),      # writable copies
                      pv, bool(move_position), bool(fix_height), fsum)
    if Cc is not C:
        C[...] = Cc
    _orthonormalize_inplace(C)
    return C, v, (float(pos[0]), float(pos[1]), float(pos[2])), pv, fsum


def _strapdown_reference(C_nb, v_n, lat, lon, h, dtheta_b, dv_b, dt, *, gyro_bias=None,
                         accel_bias=None, move_position=True, fix_height=False):
    """Plain numpy version of the kernel (same equations, vector form), for the tests."""
    C = np.array(C_nb, dtype=float)
    v = np.array(v_n, dtype=float)
    pos = np.array([lat, lon, h], dtype=float)
    bg = np.zeros(3) if gyro_bias is None else np.asarray(gyro_bias, float)
    ba = np.zeros(3) if accel_bias is None else np.asarray(accel_bias, float)
    p_th = np.zeros(3)
    p_dv = np.zeros(3)
    for k in range(len(dt)):
        th = dtheta_b[k] - bg * dt[k]
        dv = dv_b[k] - ba * dt[k]
        th_c = th + np.cross(p_th, th) / 12.0
        dv_c = dv + 0.5 * np.cross(th, dv) + (np.cross(p_th, dv) + np.cross(p_dv, th)) / 12.0
        p_th, p_dv = th, dv
        L, hh = pos[0], pos[2]
        RN, RE = radii_of_curvature(L)
        w_ie = OMEGA_E * np.array([math.cos(L), 0.0, -math.sin(L)])
        w_en = np.array([v[1] / (RE + hh), -v[0] / (RN + hh), -v[1] * math.tan(L) / (RE + hh)])
        zeta = (w_ie + w_en) * dt[k]
        g_n = np.array([0.0, 0.0, float(normal_gravity(L, hh))])
        v_new = (v + (np.eye(3) - 0.5 * skew(zeta)) @ C @ dv_c
                 + (g_n - np.cross(2.0 * w_ie + w_en, v)) * dt[k])
        if fix_height:
            v_new[2] = 0.0
        if move_position:
            vm = 0.5 * (v + v_new)
            pos[0] = L + vm[0] / (RN + hh) * dt[k]
            pos[1] += vm[1] / ((RE + hh) * math.cos(L)) * dt[k]
            if not fix_height:
                pos[2] = hh - vm[2] * dt[k]
        v = v_new
        C = rotvec_to_dcm(-zeta) @ C @ rotvec_to_dcm(th_c)
    return C, v, tuple(float(x) for x in pos)


# ----------------------------------------------------------------------------- fine alignment
@dataclass(frozen=True)
class FineAlignmentConfig:
    """Fine-alignment filter settings (SI).

    ``sigma_phi0`` (3,) rad initial attitude error (north, east, down);
    ``sigma_ba0`` m/s^2 and ``sigma_bg0`` rad/s initial bias sigmas; ``arw`` rad/sqrt(s),
    ``vrw`` m/s/sqrt(s) white-noise densities; ``sigma_v`` m/s zero-velocity
    measurement noise (covers base sway and vibration); ``kf_samples`` samples per
    filter epoch. Defaults suit a navigation-grade (laser-gyro) IMU.
    """

    sigma_phi0: tuple = (0.1 * DEG, 0.1 * DEG, 3.0 * DEG)
    sigma_ba0: float = 100 * MICRO_G
    sigma_bg0: float = 0.01 * DEG_PER_H
    arw: float = 0.005 * DEG_PER_SQRT_H
    vrw: float = 1e-4
    sigma_v: float = 0.01
    kf_samples: int = 100
    sigma_v0: float = 0.01


@dataclass(frozen=True, eq=False)
class FineAlignmentResult:
    """Result of :func:`fine_align` at the end of the alignment interval.

    ``C_nb`` (3,3); roll, pitch, yaw (rad) and their sigmas (rad, from P of phi);
    ``gyro_bias`` (3,) rad/s, ``accel_bias`` (3,) m/s^2 (body axes, estimated,
    subtracted from the increments); ``v_n`` (3,); ``P`` (12,12); ``stop`` index of
    the first sample not used; ``prev`` coning/sculling memory; ``history``: dict of
    arrays ``t``, ``roll``, ``pitch``, ``yaw``, ``sigma_yaw``, ``v_n`` (K,3) per epoch.
    """

    C_nb: np.ndarray
    roll: float
    pitch: float
    yaw: float
    sigma_roll: float
    sigma_pitch: float
    sigma_yaw: float
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    v_n: np.ndarray
    P: np.ndarray
    t: float
    stop: int
    prev: np.ndarray
    history: dict = field(default_factory=dict)


def fine_align(log, lat, lon, h, *, C_nb0=None, start=0, stop=None,
               config: FineAlignmentConfig = FineAlignmentConfig()) -> FineAlignmentResult:
    """Zero-velocity Kalman fine alignment on samples ``start:stop`` of ``log`` at the
    known position (lat, lon rad, h m). ``C_nb0`` default: :func:`coarse_align_log`
    over the same samples. Equations in the module docstring."""
    n_total = len(log)
    stop = n_total if stop is None else min(stop, n_total)
    if C_nb0 is None:
        C_nb0 = coarse_align_log(log, start, stop).C_nb
    cfg = config
    C = np.array(C_nb0, dtype=float)
    v = np.zeros(3)
    bg = np.zeros(3)
    ba = np.zeros(3)
    prev = np.zeros(6)
    P = np.diag(np.concatenate([np.full(3, cfg.sigma_v0 ** 2), np.asarray(cfg.sigma_phi0) ** 2,
                                np.full(3, cfg.sigma_ba0 ** 2), np.full(3, cfg.sigma_bg0 ** 2)]))
    H = np.zeros((3, 12))
    H[:, :3] = np.eye(3)
    R = np.eye(3) * cfg.sigma_v ** 2
    I12 = np.eye(12)
    w_ie = OMEGA_E * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    intervals = log.intervals
    hist = {k: [] for k in ("t", "roll", "pitch", "yaw", "sigma_yaw", "v_n")}
    k = start
    while k + cfg.kf_samples <= stop:
        s = slice(k, k + cfg.kf_samples)
        dts = intervals[s]
        C_prev = C
        C, v, _, prev, fsum = strapdown_ned(C, v, lat, lon, h, log.dtheta_b[s], log.dv_b[s], dts,
                                            gyro_bias=bg, accel_bias=ba, move_position=False,
                                            prev=prev)
        T = float(dts.sum())
        f_n = fsum / T
        Cm = 0.5 * (C_prev + C)
        F = np.zeros((12, 12))
        F[0:3, 0:3] = -skew(2.0 * w_ie)
        F[0:3, 3:6] = skew(f_n)
        F[0:3, 6:9] = Cm
        F[3:6, 3:6] = -skew(w_ie)
        F[3:6, 9:12] = -Cm
        FT = F * T
        Phi = I12 + FT + 0.5 * FT @ FT
        Q = np.diag(np.concatenate([np.full(3, cfg.vrw ** 2 * T), np.full(3, cfg.arw ** 2 * T),
                                    np.zeros(6)]))
        P = Phi @ P @ Phi.T + Q
        # zero-velocity update (x = 0 before it: closed loop)
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T
        x = K @ v
        IKH = I12 - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T
        P = 0.5 * (P + P.T)
        v = v - x[0:3]
        C = rotvec_to_dcm(x[3:6]) @ C
        ba = ba + x[6:9]
        bg = bg + x[9:12]
        k += cfg.kf_samples
        r, p, y = euler_from_dcm_nb(C)
        hist["t"].append(log.t[k - 1])
        hist["roll"].append(float(r))
        hist["pitch"].append(float(p))
        hist["yaw"].append(float(y))
        hist["sigma_yaw"].append(math.sqrt(P[5, 5]))
        hist["v_n"].append(v.copy())
    if not hist["t"]:
        raise ValueError(f"fine_align: need at least {cfg.kf_samples} samples, got {stop - start}")
    r, p, y = (float(a) for a in euler_from_dcm_nb(C))
    # roll/pitch sigmas from phi: for small tilts roll ~ phi along the heading, pitch across it
    cy, sy = math.cos(y), math.sin(y)
    Rh = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Pb = Rh @ P[3:6, 3:6] @ Rh.T
    return FineAlignmentResult(C, r, p, y, math.sqrt(Pb[0, 0]), math.sqrt(Pb[1, 1]),
                               math.sqrt(P[5, 5]), bg, ba, v, P, float(log.t[k - 1]), k, prev,
                               {kk: np.asarray(vv) for kk, vv in hist.items()})


# ----------------------------------------------------------------------------- free inertial
@dataclass(frozen=True, eq=False)
class FreeInertialResult:
    """Pure-INS navigation from a known start: per record epoch ``t`` (K,) s,
    ``lat``, ``lon``, ``h`` (K,), ``v_n`` (K,3); ``north_m``, ``east_m`` (K,) position
    error against the (static) start point; ``horizontal_m`` (K,);
    ``drift_nmi_h`` = final horizontal error / elapsed hours; ``max_nmi_h`` = max
    over the run of horizontal error / elapsed hours after the first 10 minutes
    (NaN if shorter)."""

    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    v_n: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    horizontal_m: np.ndarray
    drift_nmi_h: float
    max_nmi_h: float


def free_inertial(log, C_nb0, lat, lon, h, *, start=0, stop=None, v_n0=(0.0, 0.0, 0.0),
                  gyro_bias=None, accel_bias=None, prev=None, fix_height=True,
                  record_every=100) -> FreeInertialResult:
    """Unaided NED strapdown over samples ``start:stop`` from attitude ``C_nb0`` at
    (lat, lon rad, h m); height held when ``fix_height`` (module doc). For a static
    record the position error is the displacement from the start."""
    stop = len(log) if stop is None else min(stop, len(log))
    C = np.array(C_nb0, dtype=float)
    v = np.array(v_n0, dtype=float)
    pos = (lat, lon, h)
    pv = prev
    intervals = log.intervals
    out = {k: [] for k in ("t", "lat", "lon", "h", "v")}
    for k in range(start, stop, record_every):
        s = slice(k, min(k + record_every, stop))
        C, v, pos, pv, _ = strapdown_ned(C, v, pos[0], pos[1], pos[2], log.dtheta_b[s], log.dv_b[s],
                                         intervals[s], gyro_bias=gyro_bias, accel_bias=accel_bias,
                                         move_position=True, fix_height=fix_height, prev=pv)
        out["t"].append(log.t[s.stop - 1])
        out["lat"].append(pos[0])
        out["lon"].append(pos[1])
        out["h"].append(pos[2])
        out["v"].append(v.copy())
    t = np.asarray(out["t"])
    la, lo = np.asarray(out["lat"]), np.asarray(out["lon"])
    RN, RE = radii_of_curvature(lat)
    north = (la - lat) * (RN + h)
    east = (lo - lon) * (RE + h) * math.cos(lat)
    hor = np.hypot(north, east)
    el = t - (log.t[start] - float(intervals[start]))
    drift = float(hor[-1] / NMI / (el[-1] / 3600.0))
    late = el >= 600.0
    mx = float(np.max(hor[late] / NMI / (el[late] / 3600.0))) if late.any() else math.nan
    return FreeInertialResult(t, la, lo, np.asarray(out["h"]), np.asarray(out["v"]), north, east,
                              hor, drift, mx)
