"""The ballistic preset: flight properties, self-consistency of the increments."""
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from deepnav.attitude import dcm_lb_from_euler
from deepnav.constants import ARCSEC, G0
from deepnav.trajectory import AngleStep, BallisticParams, Stage, Truth, ballistic_truth
from deepnav.trajectory import ballistic as B


@pytest.fixture(scope="module")
def truth():
    return ballistic_truth()


@pytest.fixture(scope="module")
def boost():
    """The first 150 s (boost, staging, burnout) at 200 Hz."""
    return ballistic_truth(replace(BallisticParams(), duration=150.0))


def test_shapes_and_grid(truth):
    assert isinstance(truth, Truth)
    assert truth.n_samples == 160001
    assert truth.dt == pytest.approx(0.005, rel=1e-12)
    assert truth.t[-1] == pytest.approx(800.0, abs=1e-9)
    assert np.allclose(truth.t, np.arange(160001) * 0.005, rtol=0, atol=1e-12)
    assert truth.a_l.shape == (160001, 3)


def test_flight_properties(truth):
    m = truth.meta
    fn = np.linalg.norm(truth.f_b, axis=1)
    assert fn.max() / G0 >= 5.0
    assert m["peak_g"] == pytest.approx(fn.max() / G0)
    _, _, h = truth.geodetic()
    assert h.max() > 200e3
    assert m["apogee_m"] > 200e3
    assert h[-1] > 100e3                         # still exo-atmospheric at the end, no impact
    bo = m["burnout_time"]
    assert 60.0 < bo < 300.0
    after = truth.t > bo + 1.0
    assert np.all(fn[after] < 1e-5)             # near-zero specific force (drag only)
    # vertical launch: body x up (y_l) at t = 0, along the initial velocity relative to the pad
    assert truth.C_lb[0][:, 0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)
    # staging: a coast with (almost) no thrust between the stages
    ign = m["ignition"]
    k = int(round((ign[1] - 1.0) / truth.dt))
    assert fn[k] < 0.5 * G0
    # finite and visible jerk
    assert 20.0 < m["max_jerk"] < 1000.0
    # attitude rate exercises more than one axis
    w = truth.w_ib_b
    assert np.all(np.abs(w).max(axis=0) > 1e-3)


def test_euler_rate_equation_matches_dcm_derivative():
    model = B._Model(BallisticParams())
    t = np.linspace(0.3, 790.0, 997)
    h = 1e-5
    Cp, Cm, C0 = model.C_lb(t + h), model.C_lb(t - h), model.C_lb(t)
    Om = np.swapaxes(C0, 1, 2) @ (Cp - Cm) / (2 * h)      # C_bl dC_lb/dt = [w_lb_b x]
    w_fd = np.stack([Om[:, 2, 1], Om[:, 0, 2], Om[:, 1, 0]], axis=1)
    assert np.abs(w_fd - model.w_ib_b(t)).max() < 1e-8


def test_numba_dcm_matches_attitude_module():
    rng = np.random.default_rng(1)
    for p, y, r in rng.uniform(-3, 3, size=(20, 3)):
        assert np.allclose(B._C_bl(p, y, r), dcm_lb_from_euler(p, y, r).T, atol=1e-15)


def test_specific_force_is_acceleration_minus_gravitation(truth):
    f_l = np.einsum("nij,nj->ni", truth.C_lb, truth.f_b)
    G = truth.frame.gravitation_l(truth.r_l)
    assert np.abs(truth.a_l - G - f_l).max() < 1e-9
    # and a_l is the derivative of v_l (4th-order central differences)
    dt = truth.dt
    v = truth.v_l
    k = np.arange(2, truth.n_samples - 2, 37)
    k = k[np.all(np.abs(truth.meta["breakpoints"][:, None] - truth.t[k]) > 0.05, axis=0)]
    a_fd = (-v[k + 2] + 8 * v[k + 1] - 8 * v[k - 1] + v[k - 2]) / (12 * dt)
    assert np.abs(a_fd - truth.a_l[k]).max() < 1e-4


def test_trajectory_against_independent_integration(truth):
    model = B._Model(truth.meta["params"])
    y0 = np.concatenate([np.zeros(3), np.cross(model.w_ie_l, model.r0_l)])
    idx = np.arange(0, truth.n_samples, 4000)
    sol = solve_ivp(model.rhs, (0.0, 800.0), y0, method="DOP853", rtol=1e-12, atol=1e-10,
                    t_eval=truth.t[idx], max_step=0.1)
    assert np.abs(sol.y[:3].T - truth.r_l[idx]).max() < 1e-3
    assert np.abs(sol.y[3:].T - truth.v_l[idx]).max() < 1e-6


def test_increments_against_adaptive_quadrature(truth):
    """dtheta and dv of intervals at breakpoints and at random against scipy quad."""
    model = B._Model(truth.meta["params"])
    pieces = B._integrate(model, 800.0)
    t = truth.t
    bps = truth.meta["breakpoints"]
    ks = set(int(b / truth.dt) for b in bps if 0 < b < 800) | set(
        np.random.default_rng(7).integers(0, t.size - 1, 40).tolist())
    ks |= {int(np.argmax(np.linalg.norm(np.diff(truth.f_b, axis=0), axis=1)))}
    for k in sorted(ks):
        a, b = t[k], t[k + 1]
        pts = [x for x in bps if a < x < b]
        for j in range(3):
            w = quad(lambda s: model.w_ib_b(np.array([s]))[0, j], a, b, points=pts or None,
                     epsabs=1e-16, epsrel=1e-13)[0]
            assert abs(w - truth.dtheta_b[k, j]) < 1e-13, (k, j)

            def f(s):
                X = B._evaluate(pieces, np.array([s]))
                return model.f_b(np.array([s]), X[:, :3], X[:, 3:])[0, j]
            dv = quad(f, a, b, points=pts or None, epsabs=1e-14, epsrel=1e-13)[0]
            assert abs(dv - truth.dv_b[k, j]) < 1e-11, (k, j)


def test_trapezoid_consistency_order(boost):
    """The increments match the trapezoid rule on the samples to O(dt^3):
    halving dt divides the (smooth-interval) discrepancy by about 8."""
    p = replace(BallisticParams(), duration=150.0)
    fine = ballistic_truth(p, rate_hz=400.0)

    def disc(tr):
        trap = 0.5 * (tr.w_ib_b[1:] + tr.w_ib_b[:-1]) * tr.dt
        trap_f = 0.5 * (tr.f_b[1:] + tr.f_b[:-1]) * tr.dt
        return np.abs(trap - tr.dtheta_b).max(), np.abs(trap_f - tr.dv_b).max()

    c1, f1 = disc(boost)
    c2, f2 = disc(fine)
    assert c1 < 1e-9 and f1 < 1e-5
    assert 6.0 < c1 / c2 < 10.0
    assert 6.0 < f1 / f2 < 10.0


def test_strapdown_reproduces_truth(boost, strapdown_ref):
    """Integrating the increments with a 2-sample coning/sculling strapdown reproduces the
    boost (staging, pitch-over, wobble) far inside the lead's 0.5 m / 5 mm/s / 1 arcsec."""
    er, ev, ea = strapdown_ref(boost)
    assert er < 0.01
    assert ev < 1e-4
    assert ea < 0.01 * ARCSEC


def test_decimated_increments_sum(truth):
    d = truth.decimate(200)
    assert d.n_samples == 801
    assert np.allclose(d.dv_b.sum(0), truth.dv_b.sum(0))


def test_bad_parameters():
    with pytest.raises(ValueError, match="mass_ratio"):
        ballistic_truth(replace(BallisticParams(), stages=(Stage(60.0, 20.0, 1.5),)))
    with pytest.raises(ValueError, match="duration"):
        ballistic_truth(replace(BallisticParams(), pitch_steps=(AngleStep(1.0, 0.0, 0.1),)))
    with pytest.raises(ValueError, match="impact"):
        ballistic_truth(replace(BallisticParams(), stages=(Stage(10.0, 15.0, 0.9),),
                                duration=100.0))
    with pytest.raises(ValueError, match="whole number"):
        ballistic_truth(replace(BallisticParams(), duration=10.0001))


def _throttled(rd=1.0):
    return replace(BallisticParams(), duration=120.0, stages=(
        Stage(burn_time=30.0, accel0=4.0 * G0, mass_ratio=0.9, ramp_up=0.0, ramp_down=rd, throttle_next=True),
        Stage(burn_time=20.0, accel0=8.0 * G0, mass_ratio=0.95, ramp_up=rd, ramp_down=0.8)))


def test_throttled_ramp_between_levels():
    """Stage.throttle_next: the next stage ignites ramp_down before the burnout and the two
    raised-cosine envelopes sum to 1 (r(s) + r(1 - s) = 1), so the thrust goes from the
    first level to the second without passing through zero, with a peak jerk of
    pi |a2 - a1| / (2 ramp) (closed form, the levels' slow growth aside)."""
    rd = 1.0
    p = _throttled(rd)
    ign, bo = B.stage_times(p)
    assert ign == (0.0, 30.0 - rd) and bo == (30.0, 30.0 - rd + 20.0)
    m = B._Model(p)
    t = np.linspace(25.0, 35.0, 20001)
    a = np.array([B._thrust(x, m.stages) for x in t])
    a1_end = 4.0 * G0 / 0.9                     # first stage at burnout (constant mass flow)
    a2_0 = 8.0 * G0
    inside = (t >= 30.0 - rd) & (t <= 30.0)
    s = (t[inside] - (30.0 - rd)) / rd
    r = 0.5 * (1.0 - np.cos(np.pi * s))
    a1 = 4.0 * G0 / (1.0 - 0.1 * (t[inside]) / 30.0)
    a2 = 8.0 * G0 / (1.0 - 0.05 * (t[inside] - (30.0 - rd)) / 20.0)
    np.testing.assert_allclose(a[inside], (1.0 - r) * a1 + r * a2, rtol=1e-12)
    assert a.min() > 0.99 * 4.0 * G0                     # never through zero
    jerk = np.abs(np.diff(a)) / np.diff(t)
    np.testing.assert_allclose(jerk.max(), np.pi * (a2_0 - a1_end) / (2 * rd), rtol=0.02)
    tr = ballistic_truth(p)                              # integrates across the overlap
    assert np.all(np.isfinite(tr.v_l)) and tr.t[-1] == pytest.approx(120.0)


@pytest.mark.parametrize("bad, why", [
    (dict(coast_after=2.0), "coast_after = 0"),
    (dict(ramp_down=0.0), "ramp_down > 0"),
    (dict(ramp_down=0.5), "equal"),
])
def test_throttled_ramp_refused_when_inconsistent(bad, why):
    p = _throttled()
    st = replace(p.stages[0], **bad)
    with pytest.raises(ValueError, match="throttle_next") as e:
        B._Model(replace(p, stages=(st, p.stages[1])))
    assert why in str(e.value)
    with pytest.raises(ValueError, match="needs a next stage"):
        B._Model(replace(p, stages=(p.stages[0],)))
