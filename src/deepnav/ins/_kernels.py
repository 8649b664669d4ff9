"""Numba kernels of the strapdown mechanization (private; see :mod:`deepnav.ins.strapdown`
for the equations and :mod:`deepnav.ins.reference` for the plain-Python twin they are
tested against)."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..constants import OMEGA_E
from ..earth import gravitation_nb


@njit(cache=True, inline="always")
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, inline="always")
def _dcm9(q):
    """The 9 entries of C(q), row-major, as scalars (no array: the strapdown steps call it
    every IMU sample)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2),
            2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1),
            2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)


@njit(cache=True)
def quat_to_dcm_nb(q, C):
    """``C (3,3) <- C(q)``, the DCM of the scalar-first unit quaternion ``q``."""
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = _dcm9(q)
    C[0, 0] = c00
    C[0, 1] = c01
    C[0, 2] = c02
    C[1, 0] = c10
    C[1, 1] = c11
    C[1, 2] = c12
    C[2, 0] = c20
    C[2, 1] = c21
    C[2, 2] = c22


@njit(cache=True)
def _half_angle(phi):
    """(cos(|phi|/2), sin(|phi|/2)/|phi|) of a rotation vector: the quaternion
    exp(phi/2) = [c, k phi] (series below |phi| = 1e-4 rad)."""
    a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if a2 < 1e-8:
        return 1.0 - a2 / 8.0 + a2 * a2 / 384.0, 0.5 - a2 / 48.0 + a2 * a2 / 3840.0
    a = np.sqrt(a2)
    return np.cos(0.5 * a), np.sin(0.5 * a) / a


@njit(cache=True)
def _quat_rotvec_update(q, phi):
    """q <- q * exp(phi/2) (body-side update), renormalized."""
    c, k = _half_angle(phi)
    p0, p1, p2, p3 = c, k * phi[0], k * phi[1], k * phi[2]
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    n0 = q0 * p0 - q1 * p1 - q2 * p2 - q3 * p3
    n1 = q0 * p1 + q1 * p0 + q2 * p3 - q3 * p2
    n2 = q0 * p2 - q1 * p3 + q2 * p0 + q3 * p1
    n3 = q0 * p3 + q1 * p2 - q2 * p1 + q3 * p0
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    q[0] = n0 / nn
    q[1] = n1 / nn
    q[2] = n2 / nn
    q[3] = n3 / nn


@njit(cache=True)
def quat_left_rotvec(q, phi):
    """q <- exp(phi/2) * q (left, i.e. nav-side, rotation by the rotation vector phi)."""
    c, k = _half_angle(phi)
    e1, e2, e3 = k * phi[0], k * phi[1], k * phi[2]
    a0, a1, a2_, a3 = q[0], q[1], q[2], q[3]
    n0 = c * a0 - e1 * a1 - e2 * a2_ - e3 * a3
    n1 = c * a1 + e1 * a0 + e2 * a3 - e3 * a2_
    n2 = c * a2_ - e1 * a3 + e2 * a0 + e3 * a1
    n3 = c * a3 + e1 * a2_ - e2 * a1 + e3 * a0
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    q[0] = n0 / nn
    q[1] = n1 / nn
    q[2] = n2 / nn
    q[3] = n3 / nn


@njit(cache=True)
def inv3(A, out):
    """Explicit inverse of a 3x3 matrix (cofactors)."""
    _inv3_entries(A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2], out)


@njit(cache=True, inline="always")
def _inv3_entries(a, b, c, d, e, f, g, h, i, out):
    """``out <- [[a, b, c], [d, e, f], [g, h, i]]^-1`` (cofactors), from the 9 entries."""
    c00 = e * i - f * h
    c01 = -(d * i - f * g)
    c02 = d * h - e * g
    det = a * c00 + b * c01 + c * c02
    r = 1.0 / det
    out[0, 0] = c00 * r
    out[1, 0] = c01 * r
    out[2, 0] = c02 * r
    out[0, 1] = -(b * i - c * h) * r
    out[1, 1] = (a * i - c * g) * r
    out[2, 1] = -(a * h - b * g) * r
    out[0, 2] = (b * f - c * e) * r
    out[1, 2] = -(a * f - c * d) * r
    out[2, 2] = (a * e - b * d) * r


@njit(cache=True)
def comp_mats(p, Ag, Aa):
    """``Ag = (I + E + N)^-1``, ``Aa = (I + S + M)^-1`` from the 27-vector ``p``."""
    # I + diag(scale) + misalignment (off-diagonal slots 01 02 10 12 20 21), entry by entry
    # (the feedback calls this at every epoch: no temporary arrays)
    _inv3_entries(1.0 + p[3], 0.0 + p[6], 0.0 + p[7], 0.0 + p[8], 1.0 + p[4], 0.0 + p[9],
                  0.0 + p[10], 0.0 + p[11], 1.0 + p[5], Aa)
    _inv3_entries(1.0 + p[18], 0.0 + p[21], 0.0 + p[22], 0.0 + p[23], 1.0 + p[19], 0.0 + p[24],
                  0.0 + p[25], 0.0 + p[26], 1.0 + p[20], Ag)


@njit(cache=True)
def compensate_nb(dth_m, dv_m, T, Ag, d, Aa, b, k2, dth, dv):
    """Instrument-error compensation of one pair of increments (same equations and passes
    as imu.model.compensate).

    ``Ag = (I + E + N)^-1``, ``Aa = (I + S + M)^-1`` precomputed by the caller. Called
    every IMU sample: the intermediate vectors are scalars (no temporary arrays).
    """
    r0, r1, r2 = dth_m[0] - d[0] * T, dth_m[1] - d[1] * T, dth_m[2] - d[2] * T
    for i in range(3):
        dth[i] = Ag[i, 0] * r0 + Ag[i, 1] * r1 + Ag[i, 2] * r2
    r0, r1, r2 = dv_m[0] - b[0] * T, dv_m[1] - b[1] * T, dv_m[2] - b[2] * T
    for i in range(3):
        dv[i] = Aa[i, 0] * r0 + Aa[i, 1] * r1 + Aa[i, 2] * r2
    if k2[0] != 0.0 or k2[1] != 0.0 or k2[2] != 0.0:
        for it in range(3):
            c0 = r0 - k2[0] * dv[0] * dv[0] / T
            c1 = r1 - k2[1] * dv[1] * dv[1] / T
            c2 = r2 - k2[2] * dv[2] * dv[2] / T
            for i in range(3):
                dv[i] = Aa[i, 0] * c0 + Aa[i, 1] * c1 + Aa[i, 2] * c2


@njit(cache=True)
def _coning_sculling(dth, dv, dth_p, dv_p, work):
    """Two-sample terms into ``work``: row 0 the rotation vector
    ``phi = dth + (dth_p x dth)/12``, row 2 the body velocity increment
    ``dv + (dth x dv)/2 + (dth_p x dv + dv_p x dth)/12``; rows 1, 3 scratch."""
    c1 = work[0]
    c2 = work[1]
    dvb = work[2]
    tmp = work[3]
    _cross(dth_p, dth, c1)
    for i in range(3):
        c1[i] = dth[i] + c1[i] / 12.0
    _cross(dth, dv, c2)
    for i in range(3):
        dvb[i] = dv[i] + 0.5 * c2[i]
    _cross(dth_p, dv, c2)
    _cross(dv_p, dth, tmp)
    for i in range(3):
        dvb[i] += (c2[i] + tmp[i]) / 12.0


@njit(cache=True)
def step_l(q, v, r, dth, dv, dth_p, dv_p, T, r0_i, C_il, work):
    """One launch-frame update in place. ``q`` (4,) q_lb, ``v``, ``r`` (3,) in l.

    ``dth_p, dv_p``: previous interval's increments (two-sample coning/sculling).
    ``work`` (4,3) scratch. Returns nothing; see strapdown.py for the equations.
    """
    c1 = work[0]
    dvb = work[2]
    _coning_sculling(dth, dv, dth_p, dv_p, work)
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = _dcm9(q)
    dvl0 = c00 * dvb[0] + c01 * dvb[1] + c02 * dvb[2]
    dvl1 = c10 * dvb[0] + c11 * dvb[1] + c12 * dvb[2]
    dvl2 = c20 * dvb[0] + c21 * dvb[1] + c22 * dvb[2]
    # gravitation at the mid-interval position r + v T/2 + dv_sf T/4
    m0 = r[0] + 0.5 * T * v[0] + 0.25 * T * dvl0
    m1 = r[1] + 0.5 * T * v[1] + 0.25 * T * dvl1
    m2 = r[2] + 0.5 * T * v[2] + 0.25 * T * dvl2
    xi = r0_i[0] + C_il[0, 0] * m0 + C_il[0, 1] * m1 + C_il[0, 2] * m2
    yi = r0_i[1] + C_il[1, 0] * m0 + C_il[1, 1] * m1 + C_il[1, 2] * m2
    zi = r0_i[2] + C_il[2, 0] * m0 + C_il[2, 1] * m1 + C_il[2, 2] * m2
    gx, gy, gz = gravitation_nb(xi, yi, zi)
    g0 = C_il[0, 0] * gx + C_il[1, 0] * gy + C_il[2, 0] * gz
    g1 = C_il[0, 1] * gx + C_il[1, 1] * gy + C_il[2, 1] * gz
    g2 = C_il[0, 2] * gx + C_il[1, 2] * gy + C_il[2, 2] * gz
    vn0 = v[0] + dvl0 + g0 * T
    vn1 = v[1] + dvl1 + g1 * T
    vn2 = v[2] + dvl2 + g2 * T
    r[0] += 0.5 * T * (v[0] + vn0)
    r[1] += 0.5 * T * (v[1] + vn1)
    r[2] += 0.5 * T * (v[2] + vn2)
    v[0] = vn0
    v[1] = vn1
    v[2] = vn2
    _quat_rotvec_update(q, c1)


@njit(cache=True)
def step_e(q, v, r, dth, dv, dth_p, dv_p, T, work):
    """One ECEF update in place. ``q`` q_eb, ``v`` Earth-relative velocity, ``r`` in e."""
    w = OMEGA_E
    c1 = work[0]
    dvb = work[2]
    _coning_sculling(dth, dv, dth_p, dv_p, work)
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = _dcm9(q)
    a0 = c00 * dvb[0] + c01 * dvb[1] + c02 * dvb[2]
    a1 = c10 * dvb[0] + c11 * dvb[1] + c12 * dvb[2]
    a2 = c20 * dvb[0] + c21 * dvb[1] + c22 * dvb[2]
    # Earth rotation during the interval: (I - 0.5 [w_ie x] T) applied to C_eb dv
    h = 0.5 * w * T
    dve0 = a0 + h * a1
    dve1 = a1 - h * a0
    dve2 = a2
    m0 = r[0] + 0.5 * T * v[0]
    m1 = r[1] + 0.5 * T * v[1]
    m2 = r[2] + 0.5 * T * v[2]
    gx, gy, gz = gravitation_nb(m0, m1, m2)
    gx += w * w * m0
    gy += w * w * m1
    # Coriolis at the mid-interval velocity (one predictor pass)
    vm0 = v[0] + 0.5 * (dve0 + (gx + 2 * w * v[1]) * T)
    vm1 = v[1] + 0.5 * (dve1 + (gy - 2 * w * v[0]) * T)
    vn0 = v[0] + dve0 + (gx + 2 * w * vm1) * T
    vn1 = v[1] + dve1 + (gy - 2 * w * vm0) * T
    vn2 = v[2] + dve2 + gz * T
    r[0] += 0.5 * T * (v[0] + vn0)
    r[1] += 0.5 * T * (v[1] + vn1)
    r[2] += 0.5 * T * (v[2] + vn2)
    v[0] = vn0
    v[1] = vn1
    v[2] = vn2
    _quat_rotvec_update(q, c1)
    # frame rotation of e over T: q_eb <- q_{e(k) e(k-1)} * q_eb, rotation -wT about z
    s = np.sin(-0.5 * w * T)
    c = np.cos(-0.5 * w * T)
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    q[0] = c * q0 - s * q3
    q[1] = c * q1 - s * q2
    q[2] = c * q2 + s * q1
    q[3] = c * q3 + s * q0


@njit(cache=True, inline="always")      # one call per IMU sample: inlined
def mech_step(frame_id, dth_raw, dv_raw, T, Ag, d, Aa, b, k2, first, q, v, r, dth_p, dv_p,
              r0_i, C_il, work, dth, dv):
    """One compensated strapdown interval, shared by the kernels that mechanize inside a
    filter (engine, smoother recording pass, UKF nominal and sigma points; ``run_nav``
    keeps it written out, which measured 1.45x faster there): raw increments
    -> ``compensate_nb`` (into ``dth``, ``dv``) -> ``step_l`` (frame_id 0) or ``step_e``,
    with the previous compensated increments ``dth_p, dv_p`` (coning/sculling) primed
    from the current ones when ``first`` and updated afterwards."""
    compensate_nb(dth_raw, dv_raw, T, Ag, d, Aa, b, k2, dth, dv)
    if first:
        dth_p[:] = dth
        dv_p[:] = dv
    if frame_id == 0:
        step_l(q, v, r, dth, dv, dth_p, dv_p, T, r0_i, C_il, work)
    else:
        step_e(q, v, r, dth, dv, dth_p, dv_p, T, work)
    dth_p[:] = dth
    dv_p[:] = dv


@njit(cache=True)
def run_nav(frame_id, q0, v0, r0, dth_m, dv_m, T, r0_i, C_il, Ag, d, Aa, b, k2, q_out, v_out, r_out, dts):
    """Integrate N increments with compensation in l (``frame_id`` 0; ``r0_i``, ``C_il``
    give gravitation) or ECEF (1); outputs (N+1, .) arrays. ``dts`` (N,) s: the actual
    interval of each sample (empty: every interval ``T``)."""
    n = dth_m.shape[0]
    uniform = dts.shape[0] == 0
    Tk = T
    q = q0.copy()
    v = v0.copy()
    r = r0.copy()
    work = np.empty((4, 3))
    dth = np.empty(3)
    dv = np.empty(3)
    dth_p = np.zeros(3)
    dv_p = np.zeros(3)
    q_out[0] = q
    v_out[0] = v
    r_out[0] = r
    for k in range(n):
        # mech_step written out: the strapdown loop is 1.45x slower through it (even inlined)
        if not uniform:
            Tk = dts[k]
        compensate_nb(dth_m[k], dv_m[k], Tk, Ag, d, Aa, b, k2, dth, dv)
        if k == 0:
            dth_p[:] = dth
            dv_p[:] = dv
        if frame_id == 0:
            step_l(q, v, r, dth, dv, dth_p, dv_p, Tk, r0_i, C_il, work)
        else:
            step_e(q, v, r, dth, dv, dth_p, dv_p, Tk, work)
        dth_p[:] = dth
        dv_p[:] = dv
        q_out[k + 1] = q
        v_out[k + 1] = v
        r_out[k + 1] = r


@njit(cache=True)
def run_l(q0, v0, r0, dth_m, dv_m, T, r0_i, C_il, Ag, d, Aa, b, k2, q_out, v_out, r_out):
    """:func:`run_nav` in the launch frame."""
    run_nav(0, q0, v0, r0, dth_m, dv_m, T, r0_i, C_il, Ag, d, Aa, b, k2, q_out, v_out, r_out, np.zeros(0))


@njit(cache=True)
def run_e(q0, v0, r0, dth_m, dv_m, T, Ag, d, Aa, b, k2, q_out, v_out, r_out):
    """:func:`run_nav` in ECEF."""
    run_nav(1, q0, v0, r0, dth_m, dv_m, T, np.zeros(3), np.eye(3), Ag, d, Aa, b, k2, q_out, v_out, r_out,
            np.zeros(0))
