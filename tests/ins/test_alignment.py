"""Coarse / fine alignment and the NED strapdown: synthetic known answers and the real laser-gyro file."""
import math
from pathlib import Path

import numpy as np
import pytest

from deepnav.attitude import dcm_nb_from_euler, rotvec_to_dcm
from deepnav.constants import DEG, DEG_PER_H, MICRO_G, OMEGA_E
from deepnav.earth import normal_gravity
from deepnav.ins.alignment import FineAlignmentConfig, coarse_align, coarse_align_log, fine_align, free_inertial
from deepnav.io.imu_readers import ImuLog

LASER = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "psins-lasergyro-static" / "lasergyro.imu"
LAT, LON, H = 34.246 * DEG, 108.91 * DEG, 380.0


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def earth_rate_n(lat):
    return OMEGA_E * np.array([math.cos(lat), 0.0, -math.sin(lat)])


def static_log(C_nb0, lat=LAT, h=H, T=600.0, rate=100.0, tilt=None, gyro_bias=(0, 0, 0),
               accel_bias=(0, 0, 0), gyro_noise=0.0, accel_noise=0.0, seed=0):
    """Increments of an IMU on a static base, optionally tilting about body x by ``tilt(t)``
    (rad, a smooth function). Gyro: Simpson integral of w_ib_b = C_bn w_ie_n + tilt' e_x;
    accelerometer: Simpson integral of f_b = C_bn [0, 0, -g]. Biases in rad/s, m/s^2,
    white noise sigmas per sample in rad and m/s."""
    n = int(round(T * rate))
    dt = 1.0 / rate
    tk = np.arange(n + 1) * dt
    g = float(normal_gravity(lat, h))
    w_n = earth_rate_n(lat)
    f_n = np.array([0.0, 0.0, -g])
    ex = np.array([1.0, 0.0, 0.0])

    def body(t):
        a = np.zeros_like(t) if tilt is None else tilt(t)
        da = np.zeros_like(t) if tilt is None else (tilt(t + 1e-4) - tilt(t - 1e-4)) / 2e-4
        C = C_nb0 @ rotvec_to_dcm(a[:, None] * ex)           # (m,3,3) C_nb(t)
        Cbn = np.swapaxes(C, -1, -2)
        return Cbn @ w_n + da[:, None] * ex, Cbn @ f_n

    w0, f0 = body(tk[:-1])
    wm, fm = body(tk[:-1] + 0.5 * dt)
    w1, f1 = body(tk[1:])
    dth = dt / 6 * (w0 + 4 * wm + w1) + np.asarray(gyro_bias) * dt
    dv = dt / 6 * (f0 + 4 * fm + f1) + np.asarray(accel_bias) * dt
    rng = np.random.default_rng(seed)
    dth = dth + gyro_noise * rng.standard_normal(dth.shape)
    dv = dv + accel_noise * rng.standard_normal(dv.shape)
    return ImuLog(tk[1:], dth, dv, rate, "rel", None, "frd", "synthetic")


# ---------------------------------------------------------------- coarse
@pytest.mark.parametrize("seed", range(5))
def test_coarse_exact_recovery(seed):
    rng = np.random.default_rng(seed)
    roll, pitch = rng.uniform(-0.5, 0.5, 2)
    yaw = rng.uniform(-math.pi, math.pi)
    lat = rng.uniform(-1.3, 1.3)
    C = dcm_nb_from_euler(roll, pitch, yaw)
    g = 9.79
    f_b = C.T @ [0.0, 0.0, -g]
    w_b = C.T @ earth_rate_n(lat)
    a = coarse_align(f_b, w_b)
    assert a.roll == pytest.approx(roll, abs=1e-12) and a.pitch == pytest.approx(pitch, abs=1e-12)
    assert wrap(a.yaw - yaw) == pytest.approx(0.0, abs=1e-12)
    assert a.lat == pytest.approx(lat, abs=1e-12) and a.g == pytest.approx(g)
    np.testing.assert_allclose(a.C_nb, C, atol=1e-12)


def test_coarse_small_errors_follow_first_order_formulas():
    C = dcm_nb_from_euler(0.01, -0.02, 0.7)
    g, lat = 9.8, LAT
    dfx = 50 * MICRO_G   # body-x accelerometer error -> pitch error ~ dfx / g
    dwe = 0.01 * DEG_PER_H  # east gyro error -> heading error ~ -dwe / (W cos L)
    e_n = np.array([0.0, 1.0, 0.0])
    f_b = C.T @ [0.0, 0.0, -g] + [dfx, 0, 0]
    w_b = C.T @ (earth_rate_n(lat) + dwe * e_n)
    a = coarse_align(f_b, w_b)
    assert a.pitch - (-0.02) == pytest.approx(dfx / g, rel=0.03)
    assert wrap(a.yaw - 0.7) == pytest.approx(-dwe / (OMEGA_E * math.cos(lat)), rel=0.03)


def test_coarse_from_log_with_noise_and_sway_compensation():
    C0 = dcm_nb_from_euler(0.3 * DEG, 0.9 * DEG, 90.6 * DEG)
    # the base tilts by 600 arcsec about body x (a smooth step at t = 400 s)
    amp = 600 * DEG / 3600

    def tilt(t):
        return amp * 0.5 * (1 + np.tanh((t - 400.0) / 20.0))

    log = static_log(C0, T=1200.0, tilt=tilt, gyro_noise=1e-7, accel_noise=1e-5, seed=3)
    plain = coarse_align_log(log)
    comp = coarse_align_log(log, sway_window_s=20.0)
    # uncompensated: the tilt step biases the east rate by amp / T -> heading error ~2 deg
    assert abs(wrap(plain.yaw - 90.6 * DEG)) > 1.0 * DEG
    assert abs(wrap(comp.yaw - 90.6 * DEG)) < 0.05 * DEG
    assert comp.lat == pytest.approx(LAT, abs=0.05 * DEG)
    still = static_log(C0, T=300.0, gyro_noise=1e-7, seed=4)
    a = coarse_align_log(still)
    assert abs(wrap(a.yaw - 90.6 * DEG)) < 0.2 * DEG and a.lat == pytest.approx(LAT, abs=0.5 * DEG)


# ---------------------------------------------------------------- strapdown / free inertial
def test_free_inertial_static_exact_and_schuler_closed_form():
    C0 = dcm_nb_from_euler(0.0, 0.0, 0.0)
    log = static_log(C0, T=600.0)
    r = free_inertial(log, C0, LAT, LON, H, record_every=500)
    assert r.horizontal_m.max() < 0.01            # exact data stays put (< 1 cm over 10 min)
    # north accelerometer bias b: dN(t) = b / ws^2 (1 - cos ws t), ws^2 = g / R (Schuler)
    b = 1e-4
    log_b = static_log(C0, T=600.0, accel_bias=(b, 0, 0))
    r = free_inertial(log_b, C0, LAT, LON, H, record_every=500)
    g = float(normal_gravity(LAT, H))
    from deepnav.earth import radii_of_curvature
    RN, RE = radii_of_curvature(LAT)
    ws = math.sqrt(g / math.sqrt((RN + H) * (RE + H)))
    el = r.t - 0.0
    expect = b / ws ** 2 * (1 - np.cos(ws * el))
    np.testing.assert_allclose(r.north_m, expect, rtol=0.02, atol=0.02)
    assert abs(r.east_m[-1]) < 0.05 * r.north_m[-1]   # Earth-rate coupling small over 10 min
    assert r.north_m[-1] > 15.0                        # ~ b t^2 / 2 = 18 m: the test can fail


def test_kernel_matches_numpy_reference_while_moving():
    from deepnav.ins.alignment import _strapdown_reference, strapdown_ned
    rng = np.random.default_rng(11)
    n = 400
    dt = np.full(n, 0.01)
    dth = 0.01 * np.array([0.3, -0.2, 0.5]) + 1e-4 * rng.standard_normal((n, 3))   # ~30 deg/s
    dv = 0.01 * np.array([1.0, 0.5, -9.8]) + 1e-3 * rng.standard_normal((n, 3))
    C0 = dcm_nb_from_euler(0.1, -0.2, 1.0)
    kw = dict(gyro_bias=[1e-5, 0, -1e-5], accel_bias=[1e-3, 2e-3, 0])
    C1, v1, p1, _, _ = strapdown_ned(C0, [10.0, -5.0, 0.3], LAT, LON, H, dth, dv, dt, **kw)
    C2, v2, p2 = _strapdown_reference(C0, [10.0, -5.0, 0.3], LAT, LON, H, dth, dv, dt, **kw)
    np.testing.assert_allclose(C1, C2, atol=1e-12)
    np.testing.assert_allclose(v1, v2, atol=1e-9)
    np.testing.assert_allclose(p1[:2], p2[:2], atol=1e-13)
    assert p1[2] == pytest.approx(p2[2], abs=1e-7)


def test_kernel_one_specialization_for_any_layout():
    """An F-ordered attitude (a transpose) or read-only biases give the same result and
    no second numba specialization (which the first run after `deepnav warmup` compiled)."""
    from deepnav.ins.alignment import _strapdown_kernel, strapdown_ned
    rng = np.random.default_rng(3)
    n = 50
    dt = np.full(n, 0.01)
    dth = 1e-3 * rng.standard_normal((n, 3))
    dv = 0.01 * np.array([0.0, 0.0, -9.8]) + 1e-3 * rng.standard_normal((n, 3))
    C0 = dcm_nb_from_euler(0.1, -0.2, 1.0)
    bg = np.array([1e-5, 0.0, -1e-5])
    a = strapdown_ned(C0, [1.0, 0.0, 0.0], LAT, LON, H, dth, dv, dt, gyro_bias=bg)
    k = len(_strapdown_kernel.signatures)
    bg.setflags(write=False)
    b = strapdown_ned(np.asfortranarray(C0), [1.0, 0.0, 0.0], LAT, LON, H, dth, dv, dt, gyro_bias=bg)
    assert len(_strapdown_kernel.signatures) == k
    for x, y in zip(a[:2] + (np.array(a[2]),), b[:2] + (np.array(b[2]),)):
        np.testing.assert_array_equal(x, y)


# ---------------------------------------------------------------- fine
def test_fine_alignment_synthetic_heading_and_sigma():
    yaw_true = 90.6 * DEG
    C0 = dcm_nb_from_euler(0.3 * DEG, 0.9 * DEG, yaw_true)
    bg = np.array([0.0, 0.0, 0.005]) * DEG_PER_H
    ba = np.array([0.0, 0.0, 50.0]) * MICRO_G
    log = static_log(C0, T=600.0, gyro_bias=bg, accel_bias=ba, gyro_noise=0.1e-6,
                     accel_noise=2e-5, seed=7)
    C_start = dcm_nb_from_euler(0.2 * DEG, 0.8 * DEG, yaw_true + 2.0 * DEG)  # 2 deg off
    res = fine_align(log, LAT, LON, H, C_nb0=C_start)
    err = wrap(res.yaw - yaw_true)
    assert res.sigma_yaw < 0.1 * DEG
    assert abs(err) < 3 * res.sigma_yaw and abs(err) < 0.1 * DEG
    assert res.roll == pytest.approx(0.3 * DEG, abs=0.005 * DEG)
    assert res.pitch == pytest.approx(0.9 * DEG, abs=0.005 * DEG)
    assert np.linalg.norm(res.v_n) < 0.01
    assert res.accel_bias[2] == pytest.approx(ba[2], abs=10 * MICRO_G)   # vertical: observable
    # the heading sigma decreases as the filter gyrocompasses
    assert res.history["sigma_yaw"][-1] < res.history["sigma_yaw"][10]


def test_fine_alignment_heading_consistent_over_seeds():
    """Biases drawn from the filter's own priors and noise at its own densities: the
    heading errors divided by the reported sigma must look like unit normals."""
    cfg = FineAlignmentConfig()
    yaw_true = 40.0 * DEG
    C0 = dcm_nb_from_euler(0.5 * DEG, -0.3 * DEG, yaw_true)
    z = []
    seeds = np.random.SeedSequence(2024).spawn(8)
    for ss in seeds:
        rng = np.random.default_rng(ss)
        bg = cfg.sigma_bg0 * rng.standard_normal(3)
        ba = cfg.sigma_ba0 * rng.standard_normal(3)
        log = static_log(C0, T=300.0, gyro_bias=bg, accel_bias=ba,
                         gyro_noise=cfg.arw * math.sqrt(0.01), accel_noise=cfg.vrw * math.sqrt(0.01),
                         seed=int(rng.integers(1 << 31)))
        C_start = dcm_nb_from_euler(0.5 * DEG, -0.3 * DEG, yaw_true + rng.normal(0, 1.0) * DEG)
        res = fine_align(log, LAT, LON, H, C_nb0=C_start, config=cfg)
        z.append(wrap(res.yaw - yaw_true) / res.sigma_yaw)
    z = np.asarray(z)
    # sum of 8 squared unit normals: chi2(8) 99.5 % interval [1.34, 22.0]
    print("\nheading error / sigma:", np.round(z, 2))
    assert 1.34 < np.sum(z ** 2) < 22.0, z


# ---------------------------------------------------------------- real laser-gyro data
@pytest.fixture(scope="module")
def laser():
    if not LASER.exists():
        pytest.skip(f"real data absent: {LASER}")
    from deepnav.io.psins import read_psins_imu
    return read_psins_imu(LASER)


def test_real_laser_coarse_gyrocompass_latitude(laser):
    log, h = laser
    plain = coarse_align_log(log)
    comp = coarse_align_log(log, sway_window_s=20.0)
    print(f"\ncoarse (plain, 1847 s): roll {plain.roll / DEG:.4f} pitch {plain.pitch / DEG:.4f} "
          f"yaw {plain.yaw / DEG:.4f} lat {plain.lat / DEG:.4f} deg")
    print(f"coarse (sway-compensated): yaw {comp.yaw / DEG:.4f} lat {comp.lat / DEG:.4f} deg")
    assert abs(comp.lat / DEG - 34.246) < 0.5 and abs(plain.lat / DEG - 34.246) < 0.5
    assert abs(comp.yaw / DEG - 90.6) < 0.2


def test_real_laser_fine_alignment_and_drift(laser):
    log, h = laser
    n_align = 60000  # 600 s
    c = coarse_align_log(log, 0, n_align, sway_window_s=20.0)
    fa = fine_align(log, h.lat, h.lon, h.h, C_nb0=c.C_nb, stop=n_align)
    yaw_doc = h.euler_ned0()[2] / DEG  # +90.6: NED heading of the header's PSINS yaw -90.6
    print(f"\nfine (600 s): roll {fa.roll / DEG:.4f} pitch {fa.pitch / DEG:.4f} yaw {fa.yaw / DEG:.4f} "
          f"+- {fa.sigma_yaw / DEG:.4f} deg (header {yaw_doc:.2f}); gyro bias "
          f"{np.round(fa.gyro_bias / DEG_PER_H, 4)} deg/h, accel bias {np.round(fa.accel_bias / MICRO_G, 1)} ug")
    assert abs(fa.yaw / DEG - yaw_doc) < 0.1
    assert fa.sigma_yaw < 0.1 * DEG
    r = free_inertial(log, fa.C_nb, h.lat, h.lon, h.h, start=fa.stop, gyro_bias=fa.gyro_bias,
                      accel_bias=fa.accel_bias, prev=fa.prev)
    hours = (r.t[-1] - log.t[fa.stop - 1]) / 3600
    print(f"pure INS {hours * 60:.1f} min after the alignment: final error {r.horizontal_m[-1]:.1f} m "
          f"(N {r.north_m[-1]:.1f}, E {r.east_m[-1]:.1f}), {r.drift_nmi_h:.3f} nmi/h, "
          f"max {r.horizontal_m.max():.1f} m")
    assert 0.0 < r.drift_nmi_h < 3.0   # laser-gyro grade: ~1 nmi/h or better; plausibility only


# ---------------------------------------------------------------- irregular sampling
def test_fine_alignment_irregular_sampling():
    """Hand-held-log-like steps (6-9 ms) with a dropped sample and a bridged 2 s gap, static
    base, exact increments (rates held over each sample's own interval). The fine
    alignment integrates each sample over its own ``dt``: no velocity, no bias appears.
    The same increments read as if uniformly spaced at the nominal rate leave the
    gravity integration short and show up as a vertical accelerometer 'bias' of
    ``g (mean dt / T - 1)`` (the -97 mg of the hand-held log had this cause)."""
    rate = 1.0 / 0.006
    rng = np.random.default_rng(3)
    dt = rng.choice([0.006, 0.007, 0.008, 0.009], size=20000, p=[0.6, 0.2, 0.1, 0.1])
    dt[5000] += dt[5001]
    dt = np.delete(dt, 5001)
    dt[12000] = 2.0
    yaw = 30.0 * DEG
    C0 = dcm_nb_from_euler(0.4 * DEG, -0.2 * DEG, yaw)
    g = float(normal_gravity(LAT, H))
    w_b = C0.T @ earth_rate_n(LAT)
    f_b = C0.T @ np.array([0.0, 0.0, -g])
    t = np.cumsum(dt)
    log = ImuLog(t, np.outer(dt, w_b), np.outer(dt, f_b), rate, "rel", None, "frd", "synthetic")
    np.testing.assert_allclose(log.intervals[1:], dt[1:], rtol=0, atol=1e-9)
    res = fine_align(log, LAT, LON, H, C_nb0=C0)
    assert np.linalg.norm(res.v_n) < 1e-3
    assert np.abs(res.accel_bias).max() < 5 * MICRO_G, res.accel_bias
    assert res.roll == pytest.approx(0.4 * DEG, abs=0.002 * DEG)
    assert res.pitch == pytest.approx(-0.2 * DEG, abs=0.002 * DEG)
    uniform = ImuLog(np.arange(1, dt.size + 1) / rate, log.dtheta_b, log.dv_b, rate, "rel", None, "frd", "x")
    bad = fine_align(uniform, LAT, LON, H, C_nb0=C0)
    # body z is down: the up 'bias' g (mean dt / T - 1) is -that along z (small tilts)
    # (with the 2 s gap the mean interval is long: the whole record's mean is what counts)
    expect = -g * (dt[1:].mean() * rate - 1)
    print("\nirregular fine alignment: bias", res.accel_bias, "uniform-read bias", bad.accel_bias, "expected", expect)
    assert bad.accel_bias[2] == pytest.approx(expect, rel=0.2), (bad.accel_bias, expect)
