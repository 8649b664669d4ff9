import numpy as np
import pytest

from deepnav.attitude import (
    dcm_lb_from_euler,
    dcm_nb_from_euler,
    dcm_to_quat,
    dcm_to_rotvec,
    euler_from_dcm_lb,
    euler_from_dcm_nb,
    quat_mult,
    quat_to_dcm,
    rotvec_to_dcm,
    rotvec_to_quat,
    skew,
)
from deepnav.constants import DEG, OMEGA_E
from deepnav.earth import (
    dcm_en_ned,
    ecef_to_geodetic,
    geodetic_to_ecef,
    gravitation,
    gravitation_nb,
    gravity_ecef,
    normal_gravity,
)
from deepnav.frames import LaunchFrame, ecef_to_eci, eci_to_ecef
from deepnav.time import GpsTime, bdt_to_gpst


def test_normal_gravity_published_values():
    # NIMA TR8350.2: 9.7803253359 (equator), 9.8321849378 (pole) m/s^2
    assert normal_gravity(0.0) == pytest.approx(9.7803253359, abs=1e-10)
    assert normal_gravity(np.pi / 2) == pytest.approx(9.8321849378, abs=1e-9)
    # free-air gradient near the surface about -3.086e-6 s^-2
    assert (normal_gravity(0.7, 1000.0) - normal_gravity(0.7)) / 1000 == pytest.approx(-3.086e-6, rel=2e-3)


def test_harmonic_field_reproduces_somigliana():
    # The J2..J6 potential + centrifugal term must give Somigliana's closed form on the ellipsoid
    lat = np.radians(np.linspace(-90, 90, 37))
    g = gravity_ecef(geodetic_to_ecef(lat, 0.3 + 0 * lat, 0 * lat))
    assert np.abs(np.linalg.norm(g, axis=-1) - normal_gravity(lat)).max() < 1e-7
    # and its direction is the ellipsoid normal (down of NED)
    down = dcm_en_ned(lat, 0.3 + 0 * lat)[..., :, 2]
    sinang = np.linalg.norm(np.cross(g / np.linalg.norm(g, axis=-1)[:, None], down), axis=-1)
    assert sinang.max() < 1e-8


def test_gravitation_numba_matches_numpy(rng):
    r = rng.standard_normal((50, 3)) * 7e6
    g = gravitation(r)
    gn = np.array([gravitation_nb(*ri) for ri in r])
    assert np.abs(g - gn).max() < 1e-12


def test_gravitation_is_gradient_of_potential():
    from deepnav.constants import J2, J4, J6, WGS84_A, WGS84_GM
    def V(r):
        rn = np.linalg.norm(r); u = r[2] / rn
        P2 = 1.5 * u * u - 0.5; P4 = (35 * u**4 - 30 * u**2 + 3) / 8
        P6 = (231 * u**6 - 315 * u**4 + 105 * u**2 - 5) / 16
        return WGS84_GM / rn * (1 - J2 * (WGS84_A / rn)**2 * P2 - J4 * (WGS84_A / rn)**4 * P4
                                - J6 * (WGS84_A / rn)**6 * P6)
    r = np.array([3.1e6, -4.2e6, 3.9e6]); h = 1.0
    num = np.array([(V(r + h * e) - V(r - h * e)) / (2 * h) for e in np.eye(3)])
    assert np.abs(num - gravitation(r)).max() < 1e-8


def test_geodetic_round_trip_and_pymap3d():
    pm = pytest.importorskip("pymap3d")
    lat = np.radians(np.linspace(-89.9, 89.9, 25))
    lon = np.radians(np.linspace(-180, 179, 25))
    LA, LO = np.meshgrid(lat, lon)
    for h in (-400.0, 0.0, 8848.0, 3.5e5, 2.0e7):
        r = geodetic_to_ecef(LA, LO, h + 0 * LA)
        la, lo, hh = ecef_to_geodetic(r)
        r2 = geodetic_to_ecef(la, lo, hh)
        assert np.abs(r2 - r).max() < 1e-6
        assert np.abs(la - LA).max() < 1e-12 and np.abs(hh - h).max() < 1e-6
        x, y, z = pm.geodetic2ecef(np.degrees(LA), np.degrees(LO), h + 0 * LA)
        assert np.abs(np.stack([x, y, z], -1) - r).max() < 1e-6
        if h <= 1e4:
            # pymap3d's inverse loses precision with height (1e-6 rad at 20 000 km),
            # so it is an authority for the inverse only near the ground
            la3, lo3, h3 = pm.ecef2geodetic(r[..., 0], r[..., 1], r[..., 2])
            assert np.abs(np.radians(la3) - la).max() < 1e-12
            assert np.abs(h3 - hh).max() < 1e-5


def test_ned_against_pymap3d():
    pm = pytest.importorskip("pymap3d")
    lat0, lon0 = 34.2, 108.9
    C = dcm_en_ned(lat0 * DEG, lon0 * DEG)
    d_ned = np.array([120.0, -45.0, 10.0])
    de = C @ d_ned
    x0, y0, z0 = pm.geodetic2ecef(lat0, lon0, 0.0)
    n, e, d = pm.ecef2ned(x0 + de[0], y0 + de[1], z0 + de[2], lat0, lon0, 0.0)
    assert np.allclose([n, e, d], d_ned, atol=1e-6)


def test_eci_ecef_round_trip(rng):
    t = rng.uniform(0, 86400, 20)
    r = rng.standard_normal((20, 3)) * 7e6
    v = rng.standard_normal((20, 3)) * 1e3
    ri, vi = ecef_to_eci(t, r, v)
    r2, v2 = eci_to_ecef(t, ri, vi)
    assert np.abs(r2 - r).max() < 1e-6 and np.abs(v2 - v).max() < 1e-9
    # a point fixed on the Earth has inertial speed w * distance from the axis
    _, vi0 = ecef_to_eci(t, r, np.zeros_like(r))
    assert np.allclose(np.linalg.norm(vi0, axis=1), OMEGA_E * np.hypot(r[:, 0], r[:, 1]), rtol=1e-12)


def test_launch_frame_axes():
    L = LaunchFrame(30 * DEG, 120 * DEG, 10.0, 0.0)
    C = L.C_il
    assert np.allclose(C.T @ C, np.eye(3), atol=1e-15)
    assert np.isclose(np.linalg.det(C), 1.0)
    Cn = dcm_en_ned(30 * DEG, 120 * DEG)
    north, east, up = Cn[:, 0], Cn[:, 1], -Cn[:, 2]
    assert np.allclose(C[:, 0], north) and np.allclose(C[:, 1], up) and np.allclose(C[:, 2], east)
    L2 = LaunchFrame(30 * DEG, 120 * DEG, 10.0, 90 * DEG)   # azimuth 90: x east, z south
    assert np.allclose(L2.C_il[:, 0], east) and np.allclose(L2.C_il[:, 2], -north)


def test_point_fixed_on_earth_moves_in_l_at_earth_rate():
    L = LaunchFrame(34 * DEG, 108 * DEG, 400.0, 37 * DEG)
    t = np.linspace(0, 7200, 9)
    r_e = np.broadcast_to(L.r0_e, (9, 3))
    r_l, v_l = L.from_ecef(t, r_e, np.zeros((9, 3)))
    rc = r_l + L.r0_l       # from the Earth's centre, in l
    w_l = L.w_ie_l
    # the vector rotates about w_ie at OMEGA_E: v = w x r, |r| constant, angle = w t about the axis
    assert np.abs(v_l - np.cross(w_l, rc)).max() < 1e-9
    assert np.abs(np.linalg.norm(rc, axis=1) - np.linalg.norm(L.r0_e)).max() < 1e-6
    perp = rc - np.outer(rc @ (w_l / OMEGA_E), w_l / OMEGA_E)
    ang = np.arctan2(np.cross(perp[0], perp) @ (w_l / OMEGA_E), perp @ perp[0])
    assert np.allclose(np.unwrap(ang), OMEGA_E * t, atol=1e-12)
    # geodetic round trip through l at any time
    la, lo, h = L.to_geodetic(t, r_l)
    assert np.allclose(la, 34 * DEG, atol=1e-12) and np.allclose(h, 400.0, atol=1e-6)


def test_rotations_consistent(rng):
    phi = rng.standard_normal((30, 3))
    C = rotvec_to_dcm(phi)
    assert np.allclose(C @ np.swapaxes(C, 1, 2), np.eye(3), atol=1e-14)
    assert np.allclose(quat_to_dcm(rotvec_to_quat(phi)), C, atol=1e-14)
    assert np.allclose(quat_to_dcm(dcm_to_quat(C)), C, atol=1e-13)
    q1, q2 = rotvec_to_quat(phi[:15]), rotvec_to_quat(phi[15:])
    assert np.allclose(quat_to_dcm(quat_mult(q1, q2)), C[:15] @ C[15:], atol=1e-13)
    small = rng.standard_normal((10, 3)) * 1e-6
    assert np.allclose(dcm_to_rotvec(rotvec_to_dcm(small)), small, atol=1e-18, rtol=1e-9)
    v, w = rng.standard_normal(3), rng.standard_normal(3)
    assert np.allclose(skew(v) @ w, np.cross(v, w))
    p, y, r = 0.3, -0.2, 1.1
    assert np.allclose(euler_from_dcm_lb(dcm_lb_from_euler(p, y, r)), (p, y, r))
    assert np.allclose(euler_from_dcm_nb(dcm_nb_from_euler(r, y, p)), (r, y, p))
    # vertical launch: body x along y_l at pitch 90 deg
    assert np.allclose(dcm_lb_from_euler(np.pi / 2, 0, 0)[:, 0], [0, 1, 0], atol=1e-15)


def test_gps_time():
    import datetime as dt
    t = GpsTime.from_datetime(dt.datetime(2010, 7, 1))
    assert (t.week, t.sow) == (1590, 345600.0)
    assert GpsTime.from_datetime(dt.datetime(2010, 7, 1), "utc") - t == 15.0
    assert bdt_to_gpst(0, 0.0) == GpsTime(1356, 14.0)
    assert (t + 604800.5).week == 1591
