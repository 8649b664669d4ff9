"""Rotations: direction cosine matrices, quaternions, rotation vectors, Euler angles.

Conventions
-----------
* ``C_ab`` takes frame-b coordinates to frame-a coordinates: ``v_a = C_ab @ v_b``.
* Quaternions are **scalar first**, ``q = [q0, q1, q2, q3]``, Hamilton product,
  ``q_ab`` has the same meaning as ``C_ab`` (``v_a = q_ab * v_b * conj(q_ab)``).
* A rotation vector ``phi`` (rad) gives ``C = exp([phi x])`` (Rodrigues).
* ``skew(v) @ w == cross(v, w)``.
* Euler angles of the launch frame (used by the paper): the body attitude in
  ``l`` is given as pitch ``theta`` (about z_l), yaw ``psi`` (about y_l) and
  roll ``gamma`` (about x_b), see :func:`dcm_lb_from_euler`.

All functions accept a single item or a stack with the component axis last
(``(3,)`` or ``(N, 3)``; ``(3, 3)`` or ``(N, 3, 3)``; ``(4,)`` or ``(N, 4)``).
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "skew", "rotvec_to_dcm", "dcm_to_rotvec", "dcm_to_quat", "quat_to_dcm",
    "quat_mult", "quat_conj", "rotvec_to_quat", "quat_to_rotvec", "rot_x", "rot_y",
    "rot_z", "orthonormalize", "dcm_lb_from_euler", "euler_from_dcm_lb",
    "dcm_nb_from_euler", "euler_from_dcm_nb",
]


def skew(v):
    """Skew-symmetric matrix ``[v x]`` with ``skew(v) @ w = v x w``. ``(...,3) -> (...,3,3)``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def rotvec_to_dcm(phi):
    """Rodrigues: ``C = I + sin(a)/a [phi x] + (1-cos a)/a^2 [phi x]^2``, a = |phi|.

    Series expansions are used for small angles so the result is exact to
    machine precision for any |phi|.
    """
    phi = np.asarray(phi, dtype=float)
    a2 = np.sum(phi * phi, axis=-1)
    a = np.sqrt(a2)
    small = a < 1e-4
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(small, 1.0 - a2 / 6.0 + a2 * a2 / 120.0, np.sin(a) / np.where(small, 1.0, a))
        c = np.where(small, 0.5 - a2 / 24.0 + a2 * a2 / 720.0,
                     (1.0 - np.cos(a)) / np.where(small, 1.0, a2))
    K = skew(phi)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + s[..., None, None] * K + c[..., None, None] * (K @ K)


def rot_x(a):
    """Frame rotation matrix about x by angle a (rad): ``C_new_old`` of a frame turned by a.

    ``rot_x(a) = [[1,0,0],[0,c,s],[0,-s,c]]`` so that a vector fixed in space has
    coordinates ``rot_x(a) @ v_old`` in the rotated frame.
    """
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, s], -1), np.stack([z, -s, c], -1)], -2)


def rot_y(a):
    """Frame rotation about y: ``[[c,0,-s],[0,1,0],[s,0,c]]`` (see :func:`rot_x`)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, -s], -1), np.stack([z, o, z], -1), np.stack([s, z, c], -1)], -2)


def rot_z(a):
    """Frame rotation about z: ``[[c,s,0],[-s,c,0],[0,0,1]]`` (see :func:`rot_x`)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], -2)


def quat_mult(p, q):
    """Hamilton product ``p * q`` (scalar first). ``q_ac = quat_mult(q_ab, q_bc)``."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    p0, p1, p2, p3 = np.moveaxis(p, -1, 0)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    return np.stack([
        p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
        p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
        p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
        p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0,
    ], axis=-1)


def quat_conj(q):
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def rotvec_to_quat(phi):
    """``q = [cos(a/2), sin(a/2)/a * phi]``."""
    phi = np.asarray(phi, dtype=float)
    a2 = np.sum(phi * phi, axis=-1)
    a = np.sqrt(a2)
    small = a < 1e-4
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(small, 0.5 - a2 / 48.0, np.sin(0.5 * a) / np.where(small, 1.0, a))
    return np.concatenate([np.cos(0.5 * a)[..., None], k[..., None] * phi], axis=-1)


def quat_to_rotvec(q):
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    a = 2.0 * np.arctan2(s, q[..., 0])
    small = s < 1e-8
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(small, 2.0 / np.where(small, q[..., 0], 1.0), a / np.where(small, 1.0, s))
    return k[..., None] * v


def quat_to_dcm(q):
    """DCM ``C_ab`` of the unit quaternion ``q_ab`` (scalar first)."""
    q = np.asarray(q, dtype=float)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([q0*q0 + q1*q1 - q2*q2 - q3*q3, 2*(q1*q2 - q0*q3), 2*(q1*q3 + q0*q2)], -1),
        np.stack([2*(q1*q2 + q0*q3), q0*q0 - q1*q1 + q2*q2 - q3*q3, 2*(q2*q3 - q0*q1)], -1),
        np.stack([2*(q1*q3 - q0*q2), 2*(q2*q3 + q0*q1), q0*q0 - q1*q1 - q2*q2 + q3*q3], -1),
    ], -2)


def dcm_to_quat(C):
    """Quaternion (scalar first, q0 >= 0) of a DCM, Shepperd's method (stable everywhere)."""
    C = np.asarray(C, dtype=float)
    tr = np.trace(C, axis1=-2, axis2=-1)
    d = np.stack([tr, C[..., 0, 0], C[..., 1, 1], C[..., 2, 2]], -1)
    k = np.argmax(d, axis=-1)
    out = np.empty(C.shape[:-2] + (4,))
    # compute all four candidates then pick (vectorized)
    q = np.empty(C.shape[:-2] + (4, 4))
    s0 = np.sqrt(np.maximum(1 + tr, 1e-300)) * 2
    q[..., 0, :] = np.stack([0.25 * s0, (C[..., 2, 1] - C[..., 1, 2]) / s0,
                             (C[..., 0, 2] - C[..., 2, 0]) / s0, (C[..., 1, 0] - C[..., 0, 1]) / s0], -1)
    s1 = np.sqrt(np.maximum(1 + C[..., 0, 0] - C[..., 1, 1] - C[..., 2, 2], 1e-300)) * 2
    q[..., 1, :] = np.stack([(C[..., 2, 1] - C[..., 1, 2]) / s1, 0.25 * s1,
                             (C[..., 0, 1] + C[..., 1, 0]) / s1, (C[..., 0, 2] + C[..., 2, 0]) / s1], -1)
    s2 = np.sqrt(np.maximum(1 - C[..., 0, 0] + C[..., 1, 1] - C[..., 2, 2], 1e-300)) * 2
    q[..., 2, :] = np.stack([(C[..., 0, 2] - C[..., 2, 0]) / s2, (C[..., 0, 1] + C[..., 1, 0]) / s2,
                             0.25 * s2, (C[..., 1, 2] + C[..., 2, 1]) / s2], -1)
    s3 = np.sqrt(np.maximum(1 - C[..., 0, 0] - C[..., 1, 1] + C[..., 2, 2], 1e-300)) * 2
    q[..., 3, :] = np.stack([(C[..., 1, 0] - C[..., 0, 1]) / s3, (C[..., 0, 2] + C[..., 2, 0]) / s3,
                             (C[..., 1, 2] + C[..., 2, 1]) / s3, 0.25 * s3], -1)
    out = np.take_along_axis(q, k[..., None, None], axis=-2)[..., 0, :]
    out = np.where(out[..., :1] < 0, -out, out)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def dcm_to_rotvec(C):
    return quat_to_rotvec(dcm_to_quat(C))


def orthonormalize(C):
    """Nearest orthonormal matrix (polar decomposition via SVD)."""
    U, _, Vt = np.linalg.svd(np.asarray(C, dtype=float))
    return U @ Vt


# ----------------------------------------------------------------------------- Euler angles
def dcm_lb_from_euler(pitch, yaw, roll):
    """Body attitude in the launch frame from the launch-frame Euler angles (rad).

    Rotation sequence from ``l`` to ``b`` (the Chinese launch-vehicle 3-2-1
    convention, z-y-x): pitch ``theta`` about z_l, then yaw ``psi`` about the new
    y, then roll ``gamma`` about x_b:
    ``C_bl = rot_x(roll) @ rot_y(yaw) @ rot_z(pitch)``, ``C_lb = C_bl.T``.
    At pitch 90 deg the body x axis points up along y_l (vertical launch).
    """
    C_bl = rot_x(roll) @ rot_y(yaw) @ rot_z(pitch)
    return np.swapaxes(C_bl, -1, -2)


def euler_from_dcm_lb(C_lb):
    """Inverse of :func:`dcm_lb_from_euler`; returns (pitch, yaw, roll), yaw in [-pi/2, pi/2]."""
    C_bl = np.swapaxes(np.asarray(C_lb, dtype=float), -1, -2)
    # C_bl row 0 = x_b in l = [cy*cp, cy*sp, -sy]
    yaw = np.arcsin(np.clip(-C_bl[..., 0, 2], -1, 1))
    pitch = np.arctan2(C_bl[..., 0, 1], C_bl[..., 0, 0])
    roll = np.arctan2(C_bl[..., 1, 2], C_bl[..., 2, 2])
    return pitch, yaw, roll


def dcm_nb_from_euler(roll, pitch, yaw):
    """NED body attitude from aerospace roll, pitch, yaw (rad): ``C_bn = R1(roll) R2(pitch) R3(yaw)``."""
    C_bn = rot_x(roll) @ rot_y(pitch) @ rot_z(yaw)
    return np.swapaxes(C_bn, -1, -2)


def euler_from_dcm_nb(C_nb):
    """Inverse of :func:`dcm_nb_from_euler`; returns (roll, pitch, yaw)."""
    C_nb = np.asarray(C_nb, dtype=float)
    pitch = np.arcsin(np.clip(-C_nb[..., 2, 0], -1, 1))
    roll = np.arctan2(C_nb[..., 2, 1], C_nb[..., 2, 2])
    yaw = np.arctan2(C_nb[..., 1, 0], C_nb[..., 0, 0])
    return roll, pitch, yaw
