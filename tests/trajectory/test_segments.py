"""Segment profiles: Earth-fixed (static) known answers, manoeuvre geometry, self-consistency."""
import numpy as np
import pytest
from scipy.integrate import quad

from deepnav.attitude import euler_from_dcm_nb
from deepnav.constants import DEG, G0, OMEGA_E
from deepnav.earth import dcm_en_ned, normal_gravity
from deepnav.frames import dcm_ei
from deepnav.trajectory import Accelerate, Climb, Maneuver, Straight, Truth, Turn, ground_demo_segments, segment_truth
from deepnav.trajectory import segments as S

START = (34.0 * DEG, 108.0 * DEG, 500.0, 30.0 * DEG)


def ned_euler(tr):
    r_e, _, C_eb = tr.ecef()
    lat, lon, _ = tr.geodetic()
    C_nb = np.swapaxes(dcm_en_ned(lat, lon), -1, -2) @ C_eb
    return euler_from_dcm_nb(C_nb)


@pytest.mark.parametrize("lat_deg,h", [(0.0, 0.0), (30.0, 0.0), (45.0, 100.0), (89.0, 0.0),
                                       (-60.0, 1500.0)])
def test_static_is_normal_gravity_and_earth_rate(lat_deg, h):
    tr = segment_truth([Straight(10.0)], lat_deg * DEG, 10.0 * DEG, h, 0.3, rate_hz=100.0)
    assert isinstance(tr, Truth)
    fn = np.linalg.norm(tr.f_b, axis=1)
    assert np.abs(fn - normal_gravity(lat_deg * DEG, h)).max() < 1e-6
    assert np.abs(np.linalg.norm(tr.w_ib_b, axis=1) - OMEGA_E).max() < 1e-15
    # specific force points up (-z of a level body); Earth-fixed position and zero velocity
    assert np.all(tr.f_b[:, 2] < -9.7)
    r_e, v_e, _ = tr.ecef()
    assert np.abs(r_e - r_e[0]).max() < 1e-6
    assert np.abs(v_e).max() < 1e-9
    # increments of a constant: exact
    assert np.abs(tr.dv_b - tr.f_b[:-1] * tr.dt).max() < 1e-12
    assert np.abs(tr.dtheta_b - tr.w_ib_b[:-1] * tr.dt).max() < 1e-18


def test_turn_heading_change_and_bank():
    V = 100.0
    tr = segment_truth([Straight(2.0), Turn(90 * DEG, rate=3 * DEG), Straight(2.0)], *START,
                       speed0=V)
    roll, pitch, yaw = ned_euler(tr)
    assert np.unwrap(yaw)[-1] - yaw[0] == pytest.approx(90 * DEG, abs=1e-9)
    assert tr.t[-1] == pytest.approx(2 + 30 + 5 + 2, abs=1e-9)
    mid = np.argmin(np.abs(tr.t - 19.0))
    assert roll[mid] == pytest.approx(np.arctan(V * 3 * DEG / G0), abs=1e-9)
    # coordinated: almost no lateral specific force (Earth-rate terms only)
    assert abs(tr.f_b[mid, 1]) < 0.05
    assert np.abs(pitch).max() < 1e-9


def test_turn_on_radius_and_by_duration():
    V = 50.0
    segs = [Turn(-60 * DEG, radius=500.0, ramp=3.0)]
    tr = segment_truth(segs, *START, speed0=V, bank="none")
    roll, _, yaw = ned_euler(tr)
    assert np.unwrap(yaw)[-1] - yaw[0] == pytest.approx(-60 * DEG, abs=1e-9)
    assert np.abs(roll).max() < 1e-12
    assert tr.meta["duration"] == pytest.approx(60 * DEG / (V / 500.0) + 3.0)
    # during the hold the horizontal acceleration is V^2 / R
    mid = np.argmin(np.abs(tr.t - tr.meta["duration"] / 2))
    a_lat = np.abs(tr.f_b[mid, 1])
    assert a_lat == pytest.approx(V * V / 500.0, rel=1e-3)
    tr2 = segment_truth([Maneuver(10.0, d_heading=20 * DEG)], *START, speed0=V)
    assert np.unwrap(ned_euler(tr2)[2])[-1] - START[3] == pytest.approx(20 * DEG, abs=1e-9)


def test_climb_and_accelerate():
    V = 80.0
    tr = segment_truth([Climb(300.0, fpa=6 * DEG), Accelerate(20.0, 30.0), Climb(-100.0)],
                       *START, speed0=V)
    h = tr.meta["h"]
    assert h[-1] - START[2] == pytest.approx(200.0, abs=1e-6)
    assert h.max() - START[2] == pytest.approx(300.0, abs=1e-6)
    _, v_e, _ = tr.ecef()
    assert np.linalg.norm(v_e[-1]) == pytest.approx(V + 30.0, abs=1e-9)
    _, pitch, _ = ned_euler(tr)
    assert pitch.max() == pytest.approx(6 * DEG, abs=1e-9)
    assert abs(pitch[-1]) < 1e-9


def _model_for(segs, speed0):
    path = S._Path(segs, speed0, START[3])
    m = S._Model(path, *START[:3], "coordinated")
    m.integrate(path.t_end)
    return m


def test_rates_and_acceleration_are_derivatives():
    segs = [Straight(3.0), Turn(50 * DEG, rate=4 * DEG), Climb(150.0), Accelerate(10, 20.0)]
    tr = segment_truth(segs, *START, speed0=120.0)
    m = _model_for(segs, 120.0)
    frame = tr.frame
    t = np.linspace(0.2, tr.t[-1] - 0.2, 801)
    h = 1e-5

    def C_lb(ts):
        return frame.C_li @ np.swapaxes(dcm_ei(ts), -1, -2) @ m.full(ts)[3]

    Cp, Cm, C0 = C_lb(t + h), C_lb(t - h), C_lb(t)
    Om = np.swapaxes(C0, 1, 2) @ (Cp - Cm) / (2 * h)
    w_fd = np.stack([Om[:, 2, 1], Om[:, 0, 2], Om[:, 1, 0]], axis=1)
    assert np.abs(w_fd - m.full(t)[4]).max() < 1e-8
    # a_l = dv_l/dt, f = C_bl (a_l - G)
    v = tr.v_l
    k = np.arange(2, tr.n_samples - 2, 7)
    bp = tr.meta["breakpoints"]
    k = k[np.all(np.abs(bp[:, None] - tr.t[k]) > 0.05, axis=0)]
    a_fd = (-v[k + 2] + 8 * v[k + 1] - 8 * v[k - 1] + v[k - 2]) / (12 * tr.dt)
    assert np.abs(a_fd - tr.a_l[k]).max() < 1e-6
    f_l = np.einsum("nij,nj->ni", tr.C_lb, tr.f_b)
    assert np.abs(tr.a_l - tr.frame.gravitation_l(tr.r_l) - f_l).max() < 1e-9


def test_increments_against_adaptive_quadrature():
    segs = [Straight(1.0), Turn(30 * DEG, rate=6 * DEG, ramp=1.0), Accelerate(3.0, 5.0)]
    tr = segment_truth(segs, *START, speed0=60.0)
    m = _model_for(segs, 60.0)
    rng = np.random.default_rng(3)
    bp = tr.meta["breakpoints"]
    ks = sorted(set(rng.integers(0, tr.n_samples - 1, 15).tolist())
                | {int(b / tr.dt) for b in bp if 0 < b < tr.t[-1]})
    for k in ks:
        a, b = tr.t[k], tr.t[k + 1]
        pts = [x for x in bp if a < x < b] or None
        for j in range(3):
            w = quad(lambda s: m.full(np.array([s]))[4][0, j], a, b, points=pts,
                     epsabs=1e-17, epsrel=1e-13)[0]
            f = quad(lambda s: m.full(np.array([s]))[5][0, j], a, b, points=pts,
                     epsabs=1e-14, epsrel=1e-13)[0]
            assert abs(w - tr.dtheta_b[k, j]) < 1e-14
            assert abs(f - tr.dv_b[k, j]) < 1e-12


def test_strapdown_converges_on_segment_truth(strapdown_ref):
    """The reference strapdown error falls as dt^2 (its own order): the truth is consistent."""
    segs = [Straight(2.0), Turn(60 * DEG, rate=5 * DEG, ramp=3.0), Accelerate(5.0, 20.0),
            Climb(100.0, fpa=8 * DEG, transition=3.0)]
    e = []
    for hz in (100.0, 200.0):
        tr = segment_truth(segs, *START, speed0=120.0, rate_hz=hz)
        e.append(strapdown_ref(tr))
    assert e[1][0] < 5e-3 and e[1][1] < 2e-4 and e[1][2] < 1e-9
    assert 3.0 < e[0][1] / e[1][1] < 5.0


def test_ground_vehicle_demo():
    segs, start = ground_demo_segments()
    tr = segment_truth(segs, *start, bank="none", rate_hz=50.0)
    roll, pitch, _ = ned_euler(tr)
    assert np.abs(roll).max() < 1e-12 and np.abs(pitch).max() < 1e-12
    assert np.abs(tr.meta["h"] - start[2]).max() < 1e-6


def test_bad_segments():
    with pytest.raises(ValueError, match=r"segments\[1\].*exactly one"):
        segment_truth([Straight(1.0), Turn(1.0)], *START, speed0=10.0)
    with pytest.raises(ValueError, match="negative"):
        segment_truth([Accelerate(5.0, -20.0)], *START, speed0=10.0)
    with pytest.raises(ValueError, match="duration"):
        segment_truth([Straight(0.0)], *START)
    with pytest.raises(TypeError, match=r"segments\[0\]"):
        segment_truth([3.0], *START)
    with pytest.raises(ValueError, match="bank"):
        segment_truth([Straight(1.0)], *START, bank="banana")
    with pytest.raises(ValueError, match="Climb"):
        segment_truth([Climb(1.0, fpa=10 * DEG)], *START, speed0=100.0)
