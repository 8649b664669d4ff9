"""The error-state model against the full nonlinear INS, and the measurement Jacobians
against finite differences of the measurement functions."""
import numpy as np
import pytest

from deepnav.attitude import dcm_to_rotvec, rotvec_to_dcm
from deepnav.estimation.error_model import build_F
from deepnav.estimation.layout import StateLayout
from deepnav.estimation.measurements import NavPoint, TightModel
from deepnav.frames import W_IE_E
from deepnav.imu import apply_errors
from deepnav.imu.model import ImuErrors
from deepnav.ins import strapdown_e, strapdown_l

L38 = StateLayout.preset("paper38")


def _perturbation(rng):
    x0 = np.zeros(L38.n)
    x0[L38.pos] = rng.standard_normal(3) * 10.0
    x0[L38.vel] = rng.standard_normal(3) * 0.1
    x0[L38.att] = rng.standard_normal(3) * 2e-4
    p = np.concatenate([rng.standard_normal(3) * 2e-3, rng.standard_normal(3) * 2e-4,
                        rng.standard_normal(6) * 2e-4, rng.standard_normal(3) * 2e-6,
                        rng.standard_normal(3) * 2e-5, rng.standard_normal(3) * 2e-4,
                        rng.standard_normal(6) * 2e-4])
    x0[L38.param_index] = p
    return x0, p


@pytest.mark.parametrize("frame", ["l", "e"])
def test_transition_matches_nonlinear_ins(ballistic, rng, frame):
    tr = ballistic
    k0, n = 10000, 2000                      # 50 s .. 60 s: boost with pitch-over
    T = tr.dt
    x0, p = _perturbation(rng)
    dth_t, dv_t = tr.dtheta_b[k0:k0 + n], tr.dv_b[k0:k0 + n]
    dth_m, dv_m = apply_errors(ImuErrors.from_vector(p), dth_t, dv_t, T)
    if frame == "l":
        r0, v0, C0 = tr.r_l[k0], tr.v_l[k0], tr.C_lb[k0]
        run = lambda C, v, r, a, b: strapdown_l(tr.frame, C, v, r, a, b, T)
        r_c0 = tr.frame.r0_l
        w = np.zeros(3)
    else:
        r_e, v_e, C_eb = tr.ecef()
        r0, v0, C0 = r_e[k0], v_e[k0], C_eb[k0]
        run = lambda C, v, r, a, b: strapdown_e(C, v, r, a, b, T)
        r_c0 = np.zeros(3)
        w = W_IE_E
    nom = run(C0, v0, r0, dth_t, dv_t)
    C_hat0 = (rotvec_to_dcm(-x0[L38.att])) @ C0        # C_hat = (I - [phi x]) C
    per = run(C_hat0, v0 + x0[L38.vel], r0 + x0[L38.pos], dth_m, dv_m)
    Phi = np.eye(L38.n)
    for k in range(n):
        F = build_F(L38, frame, nom.C[k], dv_t[k] / T, dth_t[k] / T, r_c0 + nom.r[k], w)
        Phi = (np.eye(L38.n) + F * T) @ Phi
    x_lin = Phi @ x0
    dr = per.r[-1] - nom.r[-1]
    dv = per.v[-1] - nom.v[-1]
    phi = -dcm_to_rotvec(per.C[-1] @ nom.C[-1].T)
    for name, act, lin in (("pos", dr, x_lin[L38.pos]), ("vel", dv, x_lin[L38.vel]), ("att", phi, x_lin[L38.att])):
        assert np.linalg.norm(act - lin) < 5e-3 * np.linalg.norm(act), (name, act, lin)


def test_F_columns_by_finite_difference_of_the_error_model(rng):
    """Each instrument column of F is the derivative of the compensated specific force /
    rate (resolved in the nav frame) with respect to that parameter."""
    C = rotvec_to_dcm(rng.standard_normal(3))
    f = np.array([30.0, -5.0, 12.0])
    w = np.array([0.3, -0.1, 0.2])
    T = 0.005
    F = build_F(L38, "l", C, f, w, np.array([6.4e6, 1e5, 2e5]))
    for k, s in enumerate(L38.param_index):
        h = 1e-7
        p = np.zeros(27); p[k] = h
        # truth has error h on parameter k; estimate 0 -> compensated = measured
        dth_m, dv_m = apply_errors(ImuErrors.from_vector(p), (w * T)[None], (f * T)[None], T)
        dfn = C @ ((dv_m[0] - f * T) / T) / h
        dwn = -C @ ((dth_m[0] - w * T) / T) / h
        if k < 15:
            assert np.allclose(F[L38.vel, s], dfn, rtol=1e-5, atol=1e-9)
            assert np.all(F[L38.att, s] == 0)
        else:
            assert np.allclose(F[L38.att, s], dwn, rtol=1e-5, atol=1e-12)


def test_tight_jacobian_numerical(rng):
    model = TightModel()
    L = L38
    sat_pos = rng.standard_normal((6, 3)) * 1.5e7 + np.array([0, 2.2e7, 0])
    sat_vel = rng.standard_normal((6, 3)) * 3e3
    r = np.array([1e4, 2e5, -3e3])
    v = np.array([2000.0, 1500.0, -30.0])
    true = NavPoint(r, v, np.eye(3), 120.0, 1.5)
    dx = np.zeros(L.n)
    dx[L.pos] = rng.standard_normal(3) * 5
    dx[L.vel] = rng.standard_normal(3) * 0.05
    dx[L.clock] = [3.0, 0.02]
    # nominal = true + dx for nav, nominal = true - dx for the (true - est) clock residual
    nom = NavPoint(r + dx[L.pos], v + dx[L.vel], np.eye(3), 120.0 - 3.0, 1.5 - 0.02)
    z_true, _, _ = model.predict(true, sat_pos, sat_vel, 1.0, 0.1, L)
    z_nom, H, _ = model.predict(nom, sat_pos, sat_vel, 1.0, 0.1, L)
    lin = H @ dx
    err = (z_true - z_nom) - lin
    # second-order remainder: |dr|^2 / rho ~ 1e-6 m
    assert np.abs(err[:6]).max() < 1e-5
    assert np.abs(err[6:]).max() < 1e-6
    # and H is the exact first derivative (central differences, per state)
    for i in list(range(0, 6)) + [L.start("clock"), L.start("clock") + 1]:
        # step sizes keep round-off of ~2e7 m ranges (4e-9 m) well below 1e-6 relative
        h = 1.0 if i in (0, 1, 2, L.start("clock")) else 1e-3
        e = np.zeros(L.n); e[i] = h
        def z_of(e_):   # about the nominal, where H is evaluated
            pt = NavPoint(nom.r + e_[L.pos], nom.v + e_[L.vel], np.eye(3), nom.cdt - e_[L.clock][0],
                          nom.cddt - e_[L.clock][1])
            return model.predict(pt, sat_pos, sat_vel, 1.0, 0.1, L)[0]
        num = -(z_of(e) - z_of(-e)) / (2 * h)    # z_meas - z_pred(nominal = true + dx)
        assert np.allclose(num, H[:, i], rtol=1e-6, atol=1e-9), i


def test_layout_blocks():
    L = StateLayout.preset("paper38")
    assert L.n == 38
    assert L.labels[L.accel_bias.start] == "b_x"
    assert L.labels[-2:] == ["cdt", "cddt"]
    L17 = StateLayout.preset("bias17")
    assert L17.n == 17
    assert (L17.param_index >= 0).sum() == 6
    with pytest.raises(ValueError, match="unknown state block"):
        StateLayout(("pos", "vel", "att", "lever"))
    with pytest.raises(AttributeError, match="not in this layout"):
        L17.accel_sf
