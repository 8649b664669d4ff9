"""Fixtures of the truth tests: a small high-order strapdown reference in the launch frame.

Two-sample coning and sculling corrections (previous-interval increments),
trapezoid gravity with a predictor, trapezoid position; it integrates the
increments of a Truth and returns the position, velocity and attitude errors.
"""
import numpy as np
import pytest

from deepnav.attitude import dcm_to_rotvec, rotvec_to_dcm


def strapdown_errors(truth, n_steps=None):
    """Max |dr| (m), |dv| (m/s), attitude error (rad) of the reference strapdown over
    the first n_steps intervals (all by default)."""
    n = truth.n_samples - 1 if n_steps is None else n_steps
    dt = truth.dt
    C = truth.C_lb[0].copy()
    v = truth.v_l[0].copy()
    r = truth.r_l[0].copy()
    g = truth.frame.gravitation_l
    g_prev = g(r)
    dth_p, dv_p = truth.dtheta_b[0], truth.dv_b[0]
    er = ev = ea = 0.0
    for k in range(n):
        dth, dv = truth.dtheta_b[k], truth.dv_b[k]
        phi = dth + np.cross(dth_p, dth) / 12.0
        scul = 0.5 * np.cross(dth, dv) + (np.cross(dth_p, dv) + np.cross(dv_p, dth)) / 12.0
        dvl = C @ (dv + scul)
        v_pred = v + dvl + g_prev * dt
        g_new = g(r + 0.5 * (v + v_pred) * dt)
        v_new = v + dvl + 0.5 * (g_prev + g_new) * dt
        r = r + 0.5 * (v + v_new) * dt
        v, g_prev = v_new, g_new
        C = C @ rotvec_to_dcm(phi)
        dth_p, dv_p = dth, dv
        if k % 50 == 49 or k == n - 1:
            er = max(er, float(np.linalg.norm(r - truth.r_l[k + 1])))
            ev = max(ev, float(np.linalg.norm(v - truth.v_l[k + 1])))
            ea = max(ea, float(np.linalg.norm(dcm_to_rotvec(C.T @ truth.C_lb[k + 1]))))
    return er, ev, ea


@pytest.fixture(scope="session")
def strapdown_ref():
    """The function ``strapdown_errors(truth, n_steps=None) -> (dr_m, dv_m_s, dphi_rad)``."""
    return strapdown_errors
