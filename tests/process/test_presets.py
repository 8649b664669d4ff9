"""Platform and grade presets (process.presets), the honest still-span gyro prior
(ins.static_detect.mean_rate_sigma), the receiver clock model from the SPP drift, the
declared reference (process.reference_frame) and the output epochs (process.output):
checks against closed forms and synthetic data with known answers."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, DEG, DEG_PER_H, MG
from deepnav.io.errors import InputError
from deepnav.process import load_process_config
from deepnav.process.presets import GRADES, PLATFORMS, apply_presets, clock_model_from_spp, infer_grade, infer_platform

BASE = """
[run]
plots = false
{run}
[imu]
format = "csv"
path = "imu.csv"
{imu}
[imu.layout]
time_scale = "gps_sow"
[gnss]
format = "rinex"
obs = "x.o"
nav = "x.n"
[init]
{init}
[filter]
{filt}
"""


def _cfg(tmp_path, run="", imu="", init="", filt=""):
    p = tmp_path / "p.toml"
    p.write_text(BASE.format(run=run, imu=imu, init=init, filt=filt))
    return load_process_config(p)


def test_grade_table_is_the_documented_one():
    """The consumer class covers the issue's consumer ranges at 1 sigma (gyro bias 0.3 deg/s,
    accelerometer 30 mg, scale factors 1 %, cross-axis 1 deg), and the classes are ordered."""
    c = GRADES["consumer"]
    assert math.isclose(c.gyro_bias, 0.3 * DEG) and math.isclose(c.accel_bias, 30 * MG)
    assert c.gyro_sf == 0.01 and math.isclose(c.gyro_mis, 1 * DEG) and c.layout == "sf29"
    order = ["navigation", "tactical", "industrial", "consumer"]
    for f in ("gyro_bias", "accel_bias", "arw", "vrw", "gyro_bi"):
        vals = [getattr(GRADES[g], f) for g in order]
        assert vals == sorted(vals), f


def test_explicit_keys_win_over_presets(tmp_path):
    cfg = _cfg(tmp_path, run='platform = "pedestrian"', imu='grade = "consumer"\narw = "0.1 deg/sqrt(h)"',
               init='min_speed = "1.2 m/s"', filt='layout = "bias17"')
    assert cfg.platform == "pedestrian" and cfg.grade == "consumer"
    out = apply_presets(cfg, cfg.platform, cfg.grade)
    assert math.isclose(out.imu.arw, 0.1 * DEG / 60)                   # the user's
    assert math.isclose(out.imu.vrw, GRADES["consumer"].vrw)           # the grade's
    assert out.init.min_speed == 1.2 and out.filter.layout == "bias17"
    assert out.init.heading == "search" and out.init.min_static == 5.0  # the platform's


def test_inferred_platform_sets_no_constraint(tmp_path):
    """A vehicle's NHC or a static antenna's ZUPT/ZARU need the user's word: an inferred
    platform sets initialisation keys only; a declared one sets its constraints."""
    cfg = _cfg(tmp_path)
    inf = apply_presets(cfg, "vehicle", "industrial", declared=False)
    assert inf.filter.nhc is False and inf.init.heading == "search"
    dec = apply_presets(cfg, "vehicle", "industrial", declared=True)
    assert dec.filter.nhc is True
    st = apply_presets(cfg, "static", "tactical", declared=True)
    assert st.filter.zupt and st.filter.zaru and st.init.mode == "static"
    assert set(PLATFORMS) == {"pedestrian", "vehicle", "aircraft", "static"}


@pytest.mark.parametrize("speeds,heights,expect", [
    (np.full(100, 0.05), None, "static"),
    (np.r_[np.full(50, 0.1), np.full(50, 1.3)], None, "pedestrian"),
    (np.r_[np.full(30, 0.0), np.full(70, 12.0)], None, "vehicle"),
    (np.r_[np.full(10, 5.0), np.full(90, 120.0)], None, "aircraft"),
    (np.full(100, 20.0), np.linspace(0, 900, 100), "aircraft"),
])
def test_platform_inference(speeds, heights, expect):
    assert infer_platform(speeds, heights)[0] == expect


def _rates(n, rate, arw, bias, seed=0):
    rng = np.random.default_rng(seed)
    dt = np.full(n, 1.0 / rate)
    w = bias + arw * math.sqrt(rate) * rng.standard_normal((n, 3))
    return w * dt[:, None], np.zeros((n, 3)), dt


@pytest.mark.parametrize("arw_dsh,bias_dh,expect", [(0.002, 0.01, "navigation"), (0.04, 1.0, "tactical"),
                                                   (0.1, 30.0, "industrial"), (0.1, 600.0, "consumer"),
                                                   (0.4, 30.0, "consumer")])
def test_grade_inference(arw_dsh, bias_dh, expect):
    """Noise floor and the quietest seconds' mean rate; a low-noise gyro with a 600 deg/h
    bias is no better than consumer."""
    dth, dv, dt = _rates(20000, 100.0, arw_dsh * DEG / 60, np.array([bias_dh, 0, 0]) * DEG_PER_H)
    assert infer_grade(dth, dv, dt)[0] == expect


def test_mean_rate_sigma_white_noise_and_wander():
    """White noise only: of order ARW / sqrt(T); a hand's slow wander (0.8 deg over
    seconds) makes the mean rate err by ~0.1 deg/s, and the sigma must cover it: over 200
    draws the error / sigma has an rms <= 1.2 (white noise alone gives <= the white bound)."""
    from scipy.ndimage import gaussian_filter1d

    from deepnav.ins.static_detect import mean_rate_sigma
    rate, T, arw = 156.0, 12.0, 0.3 * DEG / 60
    n = int(rate * T)
    dt = np.full(n, 1.0 / rate)
    s_white = mean_rate_sigma(*_rates(n, rate, arw, np.zeros(3))[::2], np.array([[0, n]]))
    assert np.all(s_white < 3 * arw / math.sqrt(T)) and np.all(s_white > 0.3 * arw / math.sqrt(T))
    z, z_old = [], []
    for s in range(200):
        rng = np.random.default_rng(s)
        ang = gaussian_filter1d(rng.standard_normal((n + 1, 3)), 1.5 * rate, axis=0)
        ang *= 0.8 * DEG / ang.std(0)
        w = np.diff(ang, axis=0) / dt[:, None] + arw * math.sqrt(rate) * rng.standard_normal((n, 3))
        sig = mean_rate_sigma(w * dt[:, None], dt, np.array([[0, n]]))
        err = w.mean(0)                               # the true bias is 0: the mean is the error
        z.append(err / sig)
        z_old.append(err / (arw / math.sqrt(T)))     # the standard error of the mean (the old prior)
    z = np.asarray(z)
    assert np.sqrt(np.mean(z ** 2)) <= 1.2, np.sqrt(np.mean(z ** 2, 0))
    assert np.sqrt(np.mean(np.square(z_old))) > 5.0    # the old prior was far too tight


def test_clock_model_from_a_drift_ramp():
    """A drift ramping at 0.16 m/s^2 (a TCXO warming in a hand) gives q2 = a^2 x 10 s, i.e.
    h_-2 = q2 / (c^2 2 pi^2); white Doppler noise alone keeps the default."""
    t = np.arange(0, 130, 0.25)
    rng = np.random.default_rng(3)
    d = -60.0 - 0.16 * t + 0.1 * rng.standard_normal(t.size)
    h, a = clock_model_from_spp(t, d, 2e-20)
    assert abs(a - 0.16) < 0.01
    assert math.isclose(h, a * a * 10.0 / (C_LIGHT ** 2 * 2 * math.pi ** 2), rel_tol=1e-9)
    h0, a0 = clock_model_from_spp(t, -60.0 + 0.1 * rng.standard_normal(t.size), 2e-20)
    assert h0 == 2e-20 and a0 < 0.02


def test_reference_declared_msl_needs_the_geoid(tmp_path):
    """msl with a .pos input that is not the reference: nothing to estimate the geoid
    height from, so reference_undulation is required (with raw GNSS it is estimated)."""
    (tmp_path / "r.pos").write_text("")
    (tmp_path / "in.pos").write_text("")
    posin = BASE.replace('format = "rinex"\nobs = "x.o"\nnav = "x.n"', 'format = "pos"\npath = "in.pos"')
    p = tmp_path / "q.toml"
    p.write_text(posin.format(run='reference = "r.pos"\nreference_height = "msl"', imu="", init="",
                              filt='coupling = "loose"'))
    with pytest.raises(InputError, match="reference_undulation"):
        load_process_config(p)
    assert _cfg(tmp_path, run='reference = "r.pos"\nreference_height = "msl"').reference_height == "msl"
    cfg = _cfg(tmp_path, run='reference = "r.pos"\nreference_height = "msl"\nreference_undulation = "-21.4 m"')
    assert cfg.reference_undulation == -21.4
    with pytest.raises(InputError, match="run.output"):
        _cfg(tmp_path, run='output = "fast"')
    assert _cfg(tmp_path, run='output = "5 Hz"').output == "5 Hz"


def test_reference_heights_and_datum_offset():
    """msl + undulation: h = H + N (the ECEF points move along the normal by N); estimate:
    a constant ENU offset of the fixes against the reference is recovered and removed."""
    from deepnav.earth import ecef_to_geodetic, geodetic_to_ecef
    from deepnav.io.reference import ReferenceTrajectory
    from deepnav.process.geometry import _enu_of
    from deepnav.process.reference_frame import declare_reference
    t = np.arange(0.0, 60.0, 0.25) + 1000.0
    lat = np.radians(40.097) + 1e-7 * np.sin(t / 10)
    lon = np.radians(-105.147) + 1e-7 * np.cos(t / 10)
    H = np.full(t.size, 1650.0)
    ref = ReferenceTrajectory(t=t, lat=lat, lon=lon, h=H, r_e=geodetic_to_ecef(lat, lon, H),
                              v_n=np.full((t.size, 3), np.nan), rpy=np.full((t.size, 3), np.nan),
                              time_scale="gps_sow", week0=2381)

    class C:
        reference_height, reference_undulation, reference_offset, source = "msl", -21.4, "none", "x.toml"
    r1, info = declare_reference(C, ref)
    np.testing.assert_allclose(ecef_to_geodetic(r1.r_e)[2], H - 21.4, atol=1e-6)
    assert info["undulation_m"] == -21.4
    off = np.array([6.6, 4.3, -4.7])
    rng = np.random.default_rng(2)
    Cq = _enu_of(ref.r_e)
    fixes = ref.r_e + np.einsum("kij,kj->ki", Cq, off + rng.normal(0, 0.5, (t.size, 3)))

    # msl without a given undulation: estimated from broadcast fixes at the ellipsoidal heights
    rng0 = np.random.default_rng(5)
    fix_e = geodetic_to_ecef(lat, lon, H - 21.4 + rng0.normal(0, 1.0, t.size))

    class C3(C):
        reference_undulation = None
    r3, info3 = declare_reference(C3, ref, t, fix_e)
    assert info3["undulation_estimated"] and abs(info3["undulation_m"] + 21.4) < 0.3
    np.testing.assert_allclose(ecef_to_geodetic(r3.r_e)[2], H + info3["undulation_m"], atol=1e-6)

    class C2(C):
        reference_height, reference_undulation, reference_offset = "ellipsoidal", None, "estimate"
    r2, info2 = declare_reference(C2, ref, t, fixes)
    np.testing.assert_allclose(info2["offset_enu_m"], off, atol=0.15)
    d = np.einsum("kji,kj->ki", Cq, fixes - r2.r_e)
    assert np.all(np.abs(d.mean(0)) < 0.15)


def test_output_epochs_modes():
    from deepnav.process.output import _pos_epochs
    t = 100.0 + np.array([0.003, 0.251, 0.498, 0.752, 1.004])
    r = np.stack([t * 2.0, t * 0, t * 0], 1)
    v = np.tile([2.0, 0.0, 0.0], (t.size, 1))
    sig = np.ones((t.size, 9))
    q = np.array([1, 1, 5, 5, 1])

    class R:
        pass
    res = R()
    res.config = dataclasses.make_dataclass("Cf", [("output", str)])("imu")
    res.ep_tags = np.array([100.0, 100.25, 100.5, 100.75, 101.0])
    assert _pos_epochs(res, t, r, v, sig, q)[0] is t
    res.config = dataclasses.replace(res.config, output="gnss")
    tg, rg, *_ = _pos_epochs(res, t, r, v, sig, q)
    np.testing.assert_allclose(tg, res.ep_tags)
    np.testing.assert_allclose(rg[:, 0], 2.0 * tg, atol=1e-9)         # moved along v to the tags
    res.config = dataclasses.replace(res.config, output="2 Hz")
    tg, rg, vg, sg, qg = _pos_epochs(res, t, r, v, sig, q)
    np.testing.assert_allclose(tg, [100.5, 101.0])
    np.testing.assert_allclose(rg[:, 0], 2.0 * tg, atol=1e-9)
    assert list(qg) == [5, 5]                                       # Q of the epoch before each grid time
