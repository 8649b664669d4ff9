"""Plain-Python reference of the strapdown equations in :mod:`deepnav.ins.strapdown`.

Written with the vectorized library functions (DCMs, ``earth.gravitation``) instead of
the hand-unrolled scalar code of the kernels, to be an independent transcription of
the same equations. Slow: for tests on short records only.
"""
from __future__ import annotations

import numpy as np

from ..attitude import dcm_to_quat, orthonormalize, rot_z, rotvec_to_dcm
from ..constants import OMEGA_E
from ..earth import gravitation
from ..frames import W_IE_E, LaunchFrame
from ..imu.model import ImuErrors, compensate


def _terms(dth, dv, dth_p, dv_p):
    phi = dth + np.cross(dth_p, dth) / 12.0
    dvp = dv + 0.5 * np.cross(dth, dv) + (np.cross(dth_p, dv) + np.cross(dv_p, dth)) / 12.0
    return phi, dvp


def strapdown_l_ref(frame: LaunchFrame, C_lb0, v0, r0, dtheta, dv, T, comp: ImuErrors | None = None):
    comp = comp or ImuErrors.zeros()
    dtheta, dv = compensate(comp, dtheta, dv, T)
    C, v, r = np.array(C_lb0, float), np.array(v0, float), np.array(r0, float)
    qs, vs, rs = [dcm_to_quat(C)], [v.copy()], [r.copy()]
    for k in range(len(dtheta)):
        kp = max(k - 1, 0)
        phi, dvp = _terms(dtheta[k], dv[k], dtheta[kp], dv[kp])
        dvl = C @ dvp
        r_mid = r + v * T / 2 + dvl * T / 4
        g = frame.C_li @ gravitation(frame.r0_e + frame.C_il @ r_mid)
        v_new = v + dvl + g * T
        r = r + (v + v_new) * T / 2
        v = v_new
        C = orthonormalize(C @ rotvec_to_dcm(phi))
        qs.append(dcm_to_quat(C)); vs.append(v.copy()); rs.append(r.copy())
    return np.array(qs), np.array(vs), np.array(rs)


def strapdown_e_ref(C_eb0, v0, r0, dtheta, dv, T, comp: ImuErrors | None = None):
    comp = comp or ImuErrors.zeros()
    dtheta, dv = compensate(comp, dtheta, dv, T)
    C, v, r = np.array(C_eb0, float), np.array(v0, float), np.array(r0, float)
    W = np.array([[0, -OMEGA_E, 0], [OMEGA_E, 0, 0], [0, 0, 0.0]])
    qs, vs, rs = [dcm_to_quat(C)], [v.copy()], [r.copy()]
    for k in range(len(dtheta)):
        kp = max(k - 1, 0)
        phi, dvp = _terms(dtheta[k], dv[k], dtheta[kp], dv[kp])
        dve = (np.eye(3) - W * T / 2) @ C @ dvp
        r_mid = r + v * T / 2
        g = gravitation(r_mid) - np.cross(W_IE_E, np.cross(W_IE_E, r_mid))
        v_mid = v + 0.5 * (dve + (g - 2 * np.cross(W_IE_E, v)) * T)
        v_new = v + dve + (g - 2 * np.cross(W_IE_E, v_mid)) * T
        r = r + (v + v_new) * T / 2
        v = v_new
        C = orthonormalize(rot_z(OMEGA_E * T) @ C @ rotvec_to_dcm(phi))
        qs.append(dcm_to_quat(C)); vs.append(v.copy()); rs.append(r.copy())
    return np.array(qs), np.array(vs), np.array(rs)
