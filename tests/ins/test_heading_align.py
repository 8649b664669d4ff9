"""Unknown-heading in-motion alignment (Gaussian sum over yaw): simulated MEMS car runs with
a random true heading in 0-360 deg, the yaw-free strapdown against the truth, an
unobservable straight line, bad input."""
import math

import numpy as np
import pytest
from scipy.stats import chi2

from deepnav.constants import DEG, OMEGA_E
from deepnav.earth import dcm_en_ned
from deepnav.imu import draw_errors, simulate_imu
from deepnav.imu.grades import IMU_GRADES
from deepnav.ins.alignment import coarse_align
from deepnav.ins.heading_align import HeadingSearchConfig, search_heading, wrap, yaw_free_sums
from deepnav.io.errors import InputError
from deepnav.trajectory.segments import Accelerate, Straight, Turn, segment_truth

SPEC = IMU_GRADES["mems"]
CAR = (Straight(10.0), Accelerate(8.0, 8.0), Straight(5.0), Turn(90 * DEG, rate=15 * DEG),
       Straight(10.0), Turn(-60 * DEG, rate=10 * DEG), Straight(20.0))
T_MOTION = 10.0


def _run(seed, segs=CAR, speed0=0.0, gnss_step=20, v_sigma=0.05, cfg_kw=None):
    rng = np.random.default_rng(seed)
    h0 = rng.uniform(0, 2 * np.pi)
    tr = segment_truth(list(segs), 40 * DEG, -105 * DEG, 1600.0, h0, speed0, rate_hz=100.0, bank="none")
    imu = simulate_imu(tr.t[1:], tr.dtheta_b, tr.dv_b, tr.dt, SPEC, draw_errors(SPEC, rng), rng)
    _, v_e, _ = tr.ecef()
    v_n = np.einsum("nji,nj->ni", dcm_en_ned(tr.meta["lat"], tr.meta["lon"]), v_e)
    idx = np.arange(gnss_step, len(tr.t) - 1, gnss_step)      # truth index = IMU sample + 1
    vz = v_n[idx, :2] + v_sigma * rng.standard_normal((len(idx), 2))
    # levelling over the first second (static start) or of the level truth (moving start)
    ca = coarse_align(imu.dv_b[:100].sum(0), imu.dtheta_b[:100].sum(0))
    cfg = HeadingSearchConfig(gyro_bias_sigma=SPEC.gyro_drift / 3, vrw=SPEC.vrw, arw=SPEC.arw,
                              gyro_sf_sigma=SPEC.gyro_sf / 3, gyro_mis_sigma=SPEC.gyro_misalign / 3,
                              **(cfg_kw or {}))
    res = search_heading(imu.dtheta_b, imu.dv_b, tr.dt, idx - 1, vz, roll0=ca.roll, pitch0=ca.pitch,
                         v_sigma=v_sigma, config=cfg, stop_at_handover=False)
    return tr, idx, res


def test_car_random_heading_converges_within_30s_of_motion():
    """20 runs, true heading uniform in 0-360 deg, prior none (24 hypotheses): heading error
    < 2 deg 30 s after the first motion in every run; the normalized errors there are
    not larger than the mixture sigma says (mean square below the chi-square 99 % upper
    bound; it is in fact ~0.4: the level-frame process noise is conservative for a car);
    hand-over (sigma < 3 deg) within 10 s of the motion, its error within 3.5 sigma."""
    z30, zh = [], []
    for seed in range(20):
        tr, idx, res = _run(1000 + seed)
        H = res.history
        e = wrap(H["yaw"] - tr.meta["heading"][idx])
        j = np.searchsorted(tr.t[idx], T_MOTION + 30.0)
        assert abs(e[j]) < 2 * DEG, (seed, e[j] / DEG)
        z30.append(e[j] / H["sigma"][j])
        assert res.converged and res.t_handover < T_MOTION + 10.0
        eh = wrap(res.yaw - tr.meta["heading"][res.i_handover + 1])
        assert abs(eh) < 3.5 * res.sigma_yaw, (seed, eh / DEG, res.sigma_yaw / DEG)
        zh.append(eh / res.sigma_yaw)
        # the heading at the start, carried back through the gyros
        assert abs(wrap(res.yaw0 - tr.meta["heading"][idx[0]])) < 3.5 * res.sigma_yaw + 0.5 * DEG
    m = np.mean(np.square(z30))
    assert m <= chi2.ppf(0.995, 20) / 20, m


@pytest.mark.slow
def test_walk_random_heading():
    """Hand-held walk (2 Hz steps, 90/180 deg turns in 2-3 s, stops), MEMS, GNSS velocity
    at 5 Hz with 0.1 m/s: hand-over within 30 s of the first step, heading error 30 s after
    it below 4 deg and within 3 sigma, and the normalized error never beyond 3.5 after
    20 s (8 runs, random true heading; the first 68.5 s of the demo walk: start, 90 deg
    turn, stop, restart, 180 deg turn)."""
    from deepnav.trajectory.segments import pedestrian_demo_segments
    segs = pedestrian_demo_segments()[0][:10]
    for seed in range(8):
        tr, idx, res = _run(2000 + seed, segs=segs, v_sigma=0.1)
        H = res.history
        e = wrap(H["yaw"] - tr.meta["heading"][idx])
        assert res.converged and res.t_handover < T_MOTION + 30.0
        j = np.searchsorted(tr.t[idx], T_MOTION + 30.0)
        assert abs(e[j]) < 4 * DEG and abs(e[j]) < 3 * H["sigma"][j], (seed, e[j] / DEG, H["sigma"][j] / DEG)
        late = tr.t[idx] > 20.0
        assert np.max(np.abs(e[late]) / H["sigma"][late]) < 3.5, seed


def test_yaw_free_strapdown_matches_truth():
    """Ideal increments: R3(psi0) C_mb(t) = C_nb(t) up to the ignored rotation of the NED frame,
    which at a car's speed is the Earth rate: angle = W_E T (0.313 deg after 75 s)."""
    tr = segment_truth(list(CAR), 40 * DEG, -105 * DEG, 1600.0, 123 * DEG, 0.0, rate_hz=100.0, bank="none")
    C_m0 = np.eye(3)
    Cm, cdv, cdt = yaw_free_sums(C_m0, tr.dtheta_b, tr.dv_b, tr.dt)
    _, _, C_eb = tr.ecef()
    C_nb = np.einsum("nji,njk->nik", dcm_en_ned(tr.meta["lat"], tr.meta["lon"]), C_eb)
    c, s = math.cos(123 * DEG), math.sin(123 * DEG)
    R3 = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    D = (R3 @ Cm[-1]) @ C_nb[-1].T
    ang = math.acos(min(1.0, (np.trace(D) - 1) / 2))
    T = tr.t[-1]
    assert abs(ang - OMEGA_E * T) < 0.005 * DEG, (ang / DEG, OMEGA_E * T / DEG)


def test_straight_constant_speed_is_not_observable():
    """Moving start on a straight at constant speed: no horizontal specific force, every
    hypothesis explains the GNSS velocity; the search must not hand over."""
    tr, idx, res = _run(7, segs=(Straight(40.0),), speed0=10.0)
    assert not res.converged
    assert res.history["sigma"][-1] > 30 * DEG


def test_bad_input():
    tr, idx, _ = _run(1, segs=(Straight(3.0),))
    n = len(tr.dtheta_b)
    with pytest.raises(InputError, match="i_epoch"):
        search_heading(tr.dtheta_b, tr.dv_b, tr.dt, [5, 5, 9], np.zeros((3, 2)))
    with pytest.raises(InputError, match="shapes"):
        search_heading(tr.dtheta_b, tr.dv_b, tr.dt, [5, 9], np.zeros((3, 2)))
    with pytest.raises(InputError, match="non-finite"):
        search_heading(tr.dtheta_b, tr.dv_b, tr.dt, [5, 9], np.array([[0, 0], [np.nan, 0]]))
    with pytest.raises(InputError, match="i_epoch"):
        search_heading(tr.dtheta_b, tr.dv_b, tr.dt, [5, n], np.zeros((2, 2)))


def test_drive_0708_unknown_heading():
    """Real car (drive-0708, MEMS, RTK .pos as the loose input, the author's 11 outage windows):
    started with the heading unknown (prior sigma 180 deg, init.heading = 'search'), the
    search hands over within 30 s of the first motion and from first motion + 30 s on the
    filter heading stays within 2 deg of the converged solution of the run initialised the
    usual way (GNSS course back-propagated); so does the searched start heading."""
    import dataclasses
    from pathlib import Path

    from deepnav.attitude import euler_from_dcm_nb
    from deepnav.earth import ecef_to_geodetic
    from deepnav.process import load_process_config, process

    from ..conftest import data_path
    data_path("drive-0708", "imu_1934.csv")
    ex = Path(__file__).resolve().parents[2] / "examples" / "process_drive_0708.toml"
    cfg = load_process_config(ex)
    cfg = dataclasses.replace(cfg, filter=dataclasses.replace(cfg.filter, smoother=False))
    cfg_s = dataclasses.replace(cfg, init=dataclasses.replace(cfg.init, heading="search",
                                                              att_sigma=(1 * DEG, 1 * DEG, 180 * DEG)),
                                gnss=dataclasses.replace(cfg.gnss, vel_lag=0.1))   # the .pos velocities lag ~0.1 s (example config)
    r0, rs = process(cfg), process(cfg_s)

    def heading(res):
        fw = res.forward
        lat, lon, _ = ecef_to_geodetic(fw.r[0])
        C_nb = np.einsum("ij,njk->nik", dcm_en_ned(lat, lon).T, fw.C_nb)
        return fw.t, np.array([euler_from_dcm_nb(C)[2] for C in C_nb])

    t0, y0 = heading(r0)
    ts, ys = heading(rs)
    assert np.array_equal(t0, ts)
    speed = np.linalg.norm(r0.spp.v_e, axis=1)
    t_move = float(r0.spp.sow[np.argmax(speed > 0.5)] - r0.sow0)
    info = rs.init_info
    assert info["heading_source"].startswith("search")
    assert info["search_handover_s"] <= t_move + 30.0, (info["search_handover_s"], t_move)
    assert abs(wrap(info["heading_deg"] * DEG - y0[0])) < 2 * DEG
    late = t0 >= t_move + 30.0
    assert np.max(np.abs(wrap(ys[late] - y0[late]))) < 2 * DEG


def test_drive_0708_unknown_heading_moving_start():
    """Same drive, started moving (first fix above 2 m/s, no static part used, gyro bias
    unknown), heading prior sigma 180 deg, GNSS everywhere: the search hands over within
    30 s of its start and 30 s after the start the filter heading is within 2 deg of the
    converged solution of the static-start run, to the end."""
    import dataclasses
    from pathlib import Path

    from deepnav.attitude import euler_from_dcm_nb
    from deepnav.earth import ecef_to_geodetic
    from deepnav.process import load_process_config, process

    from ..conftest import data_path
    data_path("drive-0708", "imu_1934.csv")
    cfg = load_process_config(Path(__file__).resolve().parents[2] / "examples" / "process_drive_0708.toml")
    cfg = dataclasses.replace(cfg, filter=dataclasses.replace(cfg.filter, smoother=False),
                              outage=dataclasses.replace(cfg.outage, count=0))
    cfg_s = dataclasses.replace(cfg, init=dataclasses.replace(cfg.init, mode="moving", heading="search", min_speed=2.0,
                                                              att_sigma=(2 * DEG, 2 * DEG, 180 * DEG)),
                                gnss=dataclasses.replace(cfg.gnss, vel_lag=0.1))
    r0, rs = process(cfg), process(cfg_s)

    def heading(res):
        fw = res.forward
        lat, lon, _ = ecef_to_geodetic(fw.r[0])
        C_nb = np.einsum("ij,njk->nik", dcm_en_ned(lat, lon).T, fw.C_nb)
        return res.sow0 + fw.t, np.array([euler_from_dcm_nb(C)[2] for C in C_nb])

    t0, y0 = heading(r0)
    ts, ys = heading(rs)
    info = rs.init_info
    assert info["mode"] == "moving" and info["heading_source"].startswith("search")
    assert info["search_handover_s"] - info["search_start_s"] <= 30.0
    y0i = np.interp(ts, t0, np.unwrap(y0))
    late = ts - r0.sow0 >= info["search_start_s"] + 30.0
    assert late.sum() > 1000
    assert np.max(np.abs(wrap(ys[late] - y0i[late]))) < 2 * DEG
