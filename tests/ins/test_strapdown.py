import numpy as np
import pytest

from deepnav.attitude import dcm_to_rotvec, rotvec_to_dcm
from deepnav.constants import ARCSEC
from deepnav.earth import gravity_ecef
from deepnav.frames import W_IE_E, LaunchFrame
from deepnav.imu import IMU_GRADES, apply_errors, draw_errors
from deepnav.imu.model import ImuErrors
from deepnav.ins import strapdown_e, strapdown_l
from deepnav.ins.reference import strapdown_e_ref, strapdown_l_ref


def _att_err(C_hat, C):
    return np.linalg.norm(dcm_to_rotvec(np.swapaxes(C_hat, -1, -2) @ C), axis=-1)


def test_kernel_equals_reference(ballistic, rng):
    tr = ballistic
    k0, n = 12000, 400          # in the boost, with pitch-over
    err = draw_errors(IMU_GRADES["tactical"], rng)
    dth, dv = apply_errors(err, tr.dtheta_b[k0:k0 + n], tr.dv_b[k0:k0 + n], tr.dt)
    comp = ImuErrors.from_vector(err.vector * 0.9)
    s = strapdown_l(tr.frame, tr.C_lb[k0], tr.v_l[k0], tr.r_l[k0], dth, dv, tr.dt, comp)
    q, v, r = strapdown_l_ref(tr.frame, tr.C_lb[k0], tr.v_l[k0], tr.r_l[k0], dth, dv, tr.dt, comp)
    assert np.abs(s.r - r).max() < 1e-7 and np.abs(s.v - v).max() < 1e-9 and np.abs(s.q - q).max() < 1e-12
    r_e, v_e, C_eb = tr.ecef()
    s = strapdown_e(C_eb[k0], v_e[k0], r_e[k0], dth, dv, tr.dt, comp)
    q, v, r = strapdown_e_ref(C_eb[k0], v_e[k0], r_e[k0], dth, dv, tr.dt, comp)
    assert np.abs(s.r - r).max() < 1e-7 and np.abs(s.v - v).max() < 1e-9 and np.abs(s.q - q).max() < 1e-12


def test_error_free_ballistic_flight(ballistic):
    """800 s at 200 Hz: the spec is 0.5 m, 5 mm/s, 1 arcsec (README reports the figures)."""
    tr = ballistic
    assert tr.t[-1] >= 800.0
    s = strapdown_l(tr.frame, tr.C_lb[0], tr.v_l[0], tr.r_l[0], tr.dtheta_b, tr.dv_b, tr.dt)
    assert np.linalg.norm(s.r - tr.r_l, axis=1).max() < 0.5
    assert np.linalg.norm(s.v - tr.v_l, axis=1).max() < 5e-3
    assert _att_err(s.C, tr.C_lb).max() < 1 * ARCSEC


def test_frames_agree(ballistic):
    tr = ballistic
    r_e, v_e, C_eb = tr.ecef()
    sl = strapdown_l(tr.frame, tr.C_lb[0], tr.v_l[0], tr.r_l[0], tr.dtheta_b, tr.dv_b, tr.dt)
    se = strapdown_e(C_eb[0], v_e[0], r_e[0], tr.dtheta_b, tr.dv_b, tr.dt)
    r_l_from_e, v_l_from_e = tr.frame.from_ecef(tr.t, se.r, se.v)
    assert np.linalg.norm(r_l_from_e - sl.r, axis=1).max() < 0.01
    assert np.linalg.norm(v_l_from_e - sl.v, axis=1).max() < 1e-4
    C_lb_from_e = np.swapaxes(tr.frame.dcm_el(tr.t), 1, 2) @ se.C
    assert _att_err(C_lb_from_e, sl.C).max() < 0.01 * ARCSEC


def _static(frame, n, T):
    C_eb = frame.C_il.copy()                    # body axes = l axes at t = 0, fixed on the Earth
    f_b = C_eb.T @ (-gravity_ecef(frame.r0_e))
    w_b = C_eb.T @ W_IE_E
    r_l, v_l = frame.from_ecef(0.0, frame.r0_e, np.zeros(3))
    return np.tile(w_b * T, (n, 1)), np.tile(f_b * T, (n, 1)), r_l, v_l, f_b


def _cumtrapz(y, T):
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * T, axis=0)
    return out


def test_accel_bias_error_growth_closed_form():
    """Static, l frame: a body-frame bias b gives d(dv)/dt = C_lb(t) b, d(dr)/dt = dv (the
    body turns with the Earth, so C_lb(t) = C_lb(0) exp([w_ib_b x] t)); gravity-gradient
    feedback is ~ w_s^2 t^2 / 3 ~ 5e-4 of it at 30 s."""
    L = LaunchFrame(0.6, 1.9, 100.0, 0.4)
    T, n = 0.005, 6000
    dth, dv, r_l, v_l, f_b = _static(L, n, T)
    s0 = strapdown_l(L, np.eye(3), v_l, r_l, dth, dv, T)
    b = np.array([2e-3, -1e-3, 3e-3])
    s1 = strapdown_l(L, np.eye(3), v_l, r_l, dth, dv + b * T, T)
    tau = np.arange(n + 1) * T
    w_b = dth[0] / T
    C = rotvec_to_dcm(np.outer(tau, w_b))            # C_lb(t) of the static body (C_lb(0) = I)
    assert np.abs(C - s0.C).max() < 1e-12
    dv_cf = _cumtrapz(C @ b, T)
    dr_cf = _cumtrapz(dv_cf, T)
    assert np.allclose(s1.v[-1] - s0.v[-1], dv_cf[-1], rtol=1e-3)
    assert np.allclose(s1.r[-1] - s0.r[-1], dr_cf[-1], rtol=1e-3)


def test_gyro_drift_error_growth_closed_form():
    """Static, l frame: drift d gives d(phi)/dt = -C_lb(t) d and d(dv)/dt = [f_l x] phi
    (f_l = C_lb f_b ~ +g up), d(dr)/dt = dv: for a constant C the closed form is
    phi = -C d t, dv = -[f_l x] C d t^2/2, dr = -[f_l x] C d t^3/6."""
    L = LaunchFrame(0.6, 1.9, 100.0, 0.4)
    T, n = 0.005, 6000
    dth, dv, r_l, v_l, f_b = _static(L, n, T)
    d = np.array([1e-5, -2e-5, 1.5e-5])
    s0 = strapdown_l(L, np.eye(3), v_l, r_l, dth, dv, T)
    s1 = strapdown_l(L, np.eye(3), v_l, r_l, dth + d * T, dv, T)
    C = s0.C
    phi_cf = -_cumtrapz(C @ d, T)
    f_l = C @ f_b
    dv_cf = _cumtrapz(np.cross(f_l, phi_cf), T)
    dr_cf = _cumtrapz(dv_cf, T)
    phi = -dcm_to_rotvec(s1.C[-1] @ C[-1].T)         # C_hat = (I - [phi x]) C
    assert np.allclose(phi, phi_cf[-1], rtol=1e-6)
    # the constant-C closed form is within the Earth-rotation angle (2e-3 rad) of it
    t = n * T
    dr_const = -np.cross(f_l[0], C[0] @ d) * t ** 3 / 6
    assert np.linalg.norm(dr_cf[-1] - dr_const) < 2e-2 * np.linalg.norm(dr_const)
    # second-order terms (phi^2 f, gravity gradient) are ~1e-3 of the first-order growth
    assert np.linalg.norm(s1.v[-1] - s0.v[-1] - dv_cf[-1]) < 2e-3 * np.linalg.norm(dv_cf[-1])
    assert np.linalg.norm(s1.r[-1] - s0.r[-1] - dr_cf[-1]) < 2e-3 * np.linalg.norm(dr_cf[-1])


def test_bad_increments_rejected():
    L = LaunchFrame(0.6, 1.9, 100.0, 0.4)
    with pytest.raises(ValueError, match="NaN"):
        strapdown_l(L, np.eye(3), np.zeros(3), np.zeros(3), np.full((3, 3), np.nan), np.zeros((3, 3)), 0.01)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        strapdown_l(L, np.eye(3), np.zeros(3), np.zeros(3), np.zeros((3, 2)), np.zeros((3, 2)), 0.01)
