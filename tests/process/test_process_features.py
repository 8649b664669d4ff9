"""deepnav process: IMU time scales, mounting rotation, left-handed axes refused, loose coupling
from an RTKLIB .pos (Q weights), outage windows (withheld epochs, evaluation), the loose crash
on RINEX without Doppler."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deepnav.attitude import dcm_nb_from_euler
from deepnav.constants import DEG, OMEGA_E
from deepnav.earth import dcm_en_ned, ecef_to_geodetic, geodetic_to_ecef, normal_gravity
from deepnav.io.errors import InputError
from deepnav.io.imu_readers import ImuLayout
from deepnav.io.pos_writer import write_pos
from deepnav.process import ImuSource, load_process_config, process
from deepnav.process.config import GnssSource, OutageConfig
from deepnav.process.loading import load_imu, load_pos_fixes
from deepnav.process.run import in_windows

from .conftest import DATA

WEEK = 2374
SOW0 = 243000.0
LAT, LON, H = 40.0966 * DEG, -105.1474 * DEG, 1601.0


def _csv(path, t, gyro=(0.0, 0.0, 0.0), acc=(0.0, 0.0, -9.8), header="time,gx,gy,gz,ax,ay,az", week=None):
    rows = []
    for ti in t:
        w = f"{week}," if week is not None else ""
        rows.append(w + f"{ti:.6f}," + ",".join(f"{x:.9e}" for x in (*gyro, *acc)))
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


# ----------------------------------------------------------------------------- time scales
@pytest.mark.parametrize("scale,shift,leap", [
    ("gps_sow", 0.0, None), ("gpst_unix", 315964800.0 + WEEK * 604800.0, None),
    ("utc_unix", 315964800.0 + WEEK * 604800.0 - 18.0, None),     # 2025: GPST - UTC = 18 s (table)
    ("utc_unix", 315964800.0 + WEEK * 604800.0 - 17.0, 17),       # leap seconds from a nav header
    ("rel", -SOW0, None),
])
def test_imu_time_scales_to_gps_sow(tmp_path, scale, shift, leap):
    sow = SOW0 + np.arange(1, 201) * 0.01
    p = _csv(tmp_path / "imu.csv", sow + shift)
    lay = ImuLayout(time_scale=scale, rate_hz=100.0)
    src = ImuSource("csv", str(p), layout=lay, time_offset=SOW0 if scale == "rel" else 0.0)
    info = {}
    log = load_imu(src, WEEK, leap, info)
    np.testing.assert_allclose(log.t, sow, atol=2e-6)       # float64 of Unix seconds: ~0.2 us
    if scale == "utc_unix":
        assert info["leap_seconds"] == (leap or 18)
        assert info["leap_seconds_source"] == ("navigation header" if leap else "built-in table")


def test_week_and_sow_columns(tmp_path):
    sow = SOW0 + np.arange(1, 101) * 0.01
    p = _csv(tmp_path / "imu.csv", sow, header="week,time,gx,gy,gz,ax,ay,az", week=WEEK)
    log = load_imu(ImuSource("csv", str(p), layout=ImuLayout(time_scale="gps_week_sow", week="week")), WEEK)
    np.testing.assert_allclose(log.t, sow, atol=1e-6)
    # the GNSS week one later: the same instants are 604800 s earlier in its seconds of week
    log2 = load_imu(ImuSource("csv", str(p), layout=ImuLayout(time_scale="gps_week_sow", week="week")), WEEK + 1)
    np.testing.assert_allclose(log2.t, sow - 604800.0, atol=1e-6)


def test_absolute_scale_needs_the_week(tmp_path):
    p = _csv(tmp_path / "imu.csv", 1.7e9 + np.arange(20) * 0.01)
    with pytest.raises(InputError) as ei:
        load_imu(ImuSource("csv", str(p), layout=ImuLayout(time_scale="gpst_unix")), None)
    assert "GNSS week" in str(ei.value)


# ----------------------------------------------------------------------------- mounting
def test_mount_rpy_rotates_into_body(tmp_path):
    """v_b = C(r, p, y) v_imu (ImuSource doc); mount_inverse uses C^T. Checked on a static
    specific force: a level body sees (0, 0, -g); an IMU pitched nose-up by 10 deg sees
    (+g sin 10, 0, -g cos 10) in its own axes (its x axis leans up, into the reaction to gravity)."""
    g = 9.8
    f_imu = (g * np.sin(10 * DEG), 0.0, -g * np.cos(10 * DEG))
    w_b = np.array([0.01, 0.02, 0.03])
    C = dcm_nb_from_euler(0.0, 10 * DEG, 0.0)
    w_imu = C.T @ w_b
    p = _csv(tmp_path / "imu.csv", SOW0 + np.arange(1, 51) * 0.01, gyro=w_imu, acc=f_imu)
    lay = ImuLayout(time_scale="gps_sow", rate_hz=100.0)
    log = load_imu(ImuSource("csv", str(p), layout=lay, mount_rpy=(0.0, 10 * DEG, 0.0)), WEEK)
    np.testing.assert_allclose(log.dv_b[5] / 0.01, [0.0, 0.0, -g], atol=1e-9)
    np.testing.assert_allclose(log.dtheta_b[5] / 0.01, w_b, atol=1e-12)
    # the same rotation written as "body relative to IMU" (pitch -10 deg, inverse)
    log2 = load_imu(ImuSource("csv", str(p), layout=lay, mount_rpy=(0.0, -10 * DEG, 0.0), mount_inverse=True), WEEK)
    np.testing.assert_allclose(log2.dv_b, log.dv_b, atol=1e-12)
    # a general mounting (roll 180, yaw 180 + small angles) stays a rotation
    C3 = dcm_nb_from_euler(np.pi, -6.79 * DEG, np.pi + 5.35 * DEG)
    log3 = load_imu(ImuSource("csv", str(p), layout=lay, mount_rpy=(np.pi, -6.79 * DEG, np.pi + 5.35 * DEG)), WEEK)
    np.testing.assert_allclose(log3.dv_b[5], C3 @ (np.array(f_imu) * 0.01), atol=1e-12)
    assert np.linalg.det(C3) == pytest.approx(1.0)


def test_left_handed_axes_refused_in_config(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text('[imu]\nformat = "csv"\npath = "imu.csv"\n[imu.layout]\naxes = ["y", "x", "z"]\n'
                   '[gnss]\nformat = "rinex"\nobs = "o"\nnav = "n"\n')
    with pytest.raises(InputError) as ei:
        load_process_config(cfg)
    assert ei.value.file == "p.toml" and ei.value.field == "imu.layout.axes" and "left-handed" in ei.value.reason


# ----------------------------------------------------------------------------- .pos input
def _pos_file(path, sow, r, q, sd=0.01, v=None, sdv=0.02):
    n = len(sow)
    cov = np.zeros((n, 3, 3))
    sd = np.broadcast_to(np.asarray(sd, float).reshape(-1, 1) if np.ndim(sd) == 1 else sd, (n, 3))
    for i in range(3):
        cov[:, i, i] = sd[:, i] ** 2
    kw = {}
    if v is not None:
        cv = np.zeros((n, 3, 3))
        for i in range(3):
            cv[:, i, i] = sdv ** 2
        kw = dict(v_e=v, cov_v=cv)
    write_pos(path, WEEK, sow, r, q=q, ns=12, cov_e=cov, **kw)
    return path


def test_pos_fixes_q_weights_and_limits(tmp_path):
    r0 = geodetic_to_ecef(LAT, LON, H)
    sow = SOW0 + 0.25 * np.arange(6)
    q = np.array([1, 2, 5, 1, 1, 1])
    sd = np.array([0.01, 0.01, 0.01, 0.002, 4.0, 0.01])      # row 3 below the floor, row 4 too large
    p = _pos_file(tmp_path / "x.pos", sow, np.repeat(r0[None], 6, 0), q, sd=sd,
                  v=np.zeros((6, 3)))
    src = GnssSource(format="pos", path=str(p), q_scale=(1.0, 3.0, 10.0), pos_sigma_min=0.005,
                     max_pos_sigma=2.0)
    fx = load_pos_fixes(src)
    assert list(fx.q) == list(q)
    # isotropic ENU sigma -> the same sigma on every ECEF axis
    np.testing.assert_allclose(fx.sigma[:, :3], [[0.01] * 3, [0.03] * 3, [0.10] * 3, [0.005] * 3,
                                                 [0.0] * 3, [0.01] * 3], rtol=1e-3)
    assert list(fx.valid) == [True, True, True, True, False, True]
    np.testing.assert_allclose(fx.sigma[0, 3:], 0.02, rtol=1e-3)
    fx2 = load_pos_fixes(dataclasses.replace(src, use_vel=False))
    assert np.all(fx2.sigma[:, 3:] == 0)


@pytest.fixture(scope="module")
def static_pos_case(tmp_path_factory):
    """An ideal static IMU (level, facing north) and a static RTK-like .pos at the same point
    (antenna 0.5 m above the IMU), with one outage window: the loose-from-.pos path end to end."""
    d = tmp_path_factory.mktemp("pos")
    r0 = geodetic_to_ecef(LAT, LON, H)
    lever = np.array([0.0, 0.0, -0.5])
    r_ant = r0 + dcm_en_ned(LAT, LON) @ lever
    g = normal_gravity(LAT, H)
    w = OMEGA_E * np.array([np.cos(LAT), 0.0, -np.sin(LAT)])
    t = SOW0 + np.arange(1, 120 * 100 + 1) * 0.01
    _csv(d / "imu.csv", t, gyro=w, acc=(0.0, 0.0, -g))
    sow = SOW0 + 1.0 + 0.25 * np.arange(4 * 115)
    rng = np.random.default_rng(5)
    q = np.where(np.arange(sow.size) % 7 == 3, 2, 1)
    _pos_file(d / "rtk.pos", sow, r_ant + rng.normal(0, 0.005, (sow.size, 3)), q, sd=0.01, v=np.zeros((sow.size, 3)))
    (d / "p.toml").write_text("""
[run]
plots = false
reference = "rtk.pos"
[imu]
format = "csv"
path = "imu.csv"
gyro_bias = "0.01 deg/h"
accel_bias = "0.05 mg"
arw = "0.003 deg/sqrt(h)"
vrw = "0.001 m/s/sqrt(h)"
gyro_bi = "0.001 deg/h"
accel_bi = "0.001 mg"
[imu.layout]
time_scale = "gps_sow"
rate_hz = "100 Hz"
[gnss]
format = "pos"
path = "rtk.pos"
q_scale = [1.0, 3.0, 10.0]
[init]
mode = "static"
heading = "gyrocompass"
min_static = "30 s"
att_sigma = ["0.05 deg", "0.05 deg", "0.5 deg"]
[filter]
coupling = "loose"
cov_rate = "100 Hz"
lever_arm = ["0 m", "0 m", "-0.5 m"]
[outage]
windows = [[243060.0, 243075.0]]
""")
    cfg = load_process_config(d / "p.toml")
    return process(cfg), r_ant


def test_loose_from_pos_withholds_window(static_pos_case):
    res, r_ant = static_pos_case
    rec = res.forward
    sow = res.sow0 + rec.meas_idx * res.T
    inw = (sow >= 243060.0 - 0.006) & (sow <= 243075.0 + 0.006)
    assert res.withheld.sum() == inw.sum() == 61                  # 15 s at 4 Hz, both ends included
    assert np.all(rec.nmeas[res.withheld] == 0)                   # no update inside the window
    assert np.all(rec.nmeas[~res.withheld] == 6)                  # position + velocity outside
    o = res.stats["outage"]
    w = o["windows"][0]
    # ideal static IMU: 15 s of coasting stays within a few cm; the smoother pins it to the fixes
    assert w["forward_h_m"] < 0.05 and w["smoothed_h_m"] < 0.02
    assert o["outside"]["rms_h_m"] < 0.01
    # antenna solution against the (antenna) fixes: the lever arm is applied
    ra = rec.ep_r[-1] + rec.ep_C[-1] @ np.array([0.0, 0.0, -0.5])
    assert np.linalg.norm(ra - r_ant) < 0.02


def test_float_fixes_weighted_less(static_pos_case):
    res, _ = static_pos_case
    spp = res.spp
    rows = res.ep_rows
    s = spp.sigma[rows, 0]
    qq = spp.q[rows]
    np.testing.assert_allclose(s[qq == 2] / s[qq == 1].mean(), 3.0, rtol=1e-6)


def test_outage_pattern_and_window_test():
    oc = OutageConfig(windows=((10.0, 12.0),), start=100.0, length=5.0, period=20.0, count=3)
    assert oc.all_windows() == ((10.0, 12.0), (100.0, 105.0), (120.0, 125.0), (140.0, 145.0))
    m = in_windows([9.9, 10.0, 12.0, 12.01, 104.0, 130.0], oc.all_windows())
    assert list(m) == [False, True, True, False, True, False]


def test_bad_outage_config(tmp_path):
    cfg = tmp_path / "p.toml"
    base = '[imu]\nformat = "csv"\npath = "imu.csv"\n[gnss]\nformat = "rinex"\nobs = "o"\nnav = "n"\n'
    for text, field in (('[outage]\nwindows = [[5.0, 3.0]]\n', "outage.windows"),
                        ('[outage]\nwindows = [1.0, 2.0]\n', "outage.windows"),
                        ('[outage]\ncount = 3\nlength = "5 s"\n', "outage.length")):
        cfg.write_text(base + text)
        with pytest.raises(InputError) as ei:
            load_process_config(cfg)
        assert ei.value.field == field, (text, str(ei.value))


def test_pos_input_needs_loose(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text('[imu]\nformat = "csv"\npath = "imu.csv"\n[gnss]\nformat = "pos"\npath = "x.pos"\n')
    with pytest.raises(InputError) as ei:
        load_process_config(cfg)
    assert ei.value.field == "filter.coupling"


# ----------------------------------------------------------------------------- the loose crash
def test_loose_on_rinex_without_doppler(tmp_path):
    """Issue 11: ``coupling = "loose"`` on the station-0759 RINEX (no Doppler) + CSV raised
    ``IndexError`` (the statistics assumed every SPP epoch had a velocity and a filter
    epoch). Now: position-only loose updates, one filter epoch per valid fix."""
    station = (DATA / "station-0759-2005-04-02").resolve()
    obs, nav = station / "07590920.05o", station / "07590920.05n"
    if not obs.is_file() or not nav.is_file():
        pytest.skip(f"real data absent: {station}")
    from .conftest import station_toml
    toml = station_toml(obs, nav, filter_='coupling = "loose"')     # the RINEX test's case, loose
    R = np.array([-3976219.5082, 3382372.5671, 3652512.9849])
    lat, lon, h = ecef_to_geodetic(R)
    t = 6 * 86400.0 - 1.0 + np.arange(1, 301 * 50 + 1) / 50.0
    g = normal_gravity(lat, h)
    w = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    _csv(tmp_path / "imu.csv", t, gyro=w, acc=(0.0, 0.0, -g), header="t,gx,gy,gz,ax,ay,az")
    (tmp_path / "p.toml").write_text(toml)
    res = process(load_process_config(tmp_path / "p.toml"))
    rec = res.forward
    assert rec.meas_idx.size == 11 and np.all(rec.nmeas == 3)       # 3 position rows, no velocity
    assert np.all(np.isnan(rec.innov[..., 1]))
    assert np.linalg.norm(rec.ep_r[-1] - R) < 5.0
    assert res.stats["spp_minus_filter_post"]["n"] == 11


def test_outage_errors_closed_form(static_pos_case):
    """Shift the forward solution by a known ENU vector: the window-end error is that vector
    (horizontal norm, vertical), independently of the filter."""
    from deepnav.process.geometry import _enu_of
    from deepnav.process.outage import outage_stats
    res, _ = static_pos_case
    C = _enu_of(res.forward.r[0])
    shift = C @ np.array([3.0, -4.0, 0.5])                     # E, N, U -> ECEF
    f2 = dataclasses.replace(res.forward, r=res.forward.r + shift, ep_r=res.forward.ep_r + shift)
    o0 = outage_stats(res)
    o = outage_stats(dataclasses.replace(res, forward=f2))
    w0, w = o0["windows"][0], o["windows"][0]
    assert w["forward_h_m"] == pytest.approx(5.0, abs=w0["forward_h_m"] + 1e-6)
    assert w["forward_u_m"] == pytest.approx(w0["forward_u_m"] + 0.5, abs=1e-6)
    assert o["outside"]["rms_h_m"] == pytest.approx(5.0, abs=o0["outside"]["rms_h_m"] + 1e-6)
