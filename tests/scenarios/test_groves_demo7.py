"""Groves' Demo 7 (tightly coupled INS/GNSS, consumer-grade IMU, Profile_1) reproduced
from a scenario file alone (examples/groves_demo7.toml); his published rms errors after
t = 10 s (INS_GNSS_Demo_7, one run): velocity 0.023/0.021/0.029 m/s, attitude
0.96/0.74/0.75 deg, NED. See docs/groves_demo7.md for the 20-seed table."""
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "groves_demo7.toml"
PROFILE = ROOT / ".." / "shared" / "data" / "groves-profile-1" / "Profile_1.csv"
GROVES_VEL = np.array([0.023, 0.021, 0.029])     # m/s rms, N E D, t >= 10 s
GROVES_ATT = np.array([0.96, 0.74, 0.75])        # deg rms


def ned_rms(sc, seed, t_min=10.0):
    """(3, 3) rms of position (m), velocity (m/s), attitude (deg) errors in NED over
    t >= t_min of one run (filter output epochs; errors rotated from ECEF with the
    true latitude/longitude)."""
    from deepnav.earth import dcm_en_ned, ecef_to_geodetic
    from deepnav.pipeline import run
    r = run(sc, seed=seed)
    e = r.errors
    j = r.result.out_idx
    r_e, _, _ = r.sim.truth.ecef()
    lat, lon, _ = ecef_to_geodetic(r_e[j])
    C_en = dcm_en_ned(lat, lon)
    m = np.asarray(e["t"]) >= t_min
    out = []
    for k, s in (("pos", 1.0), ("vel", 1.0), ("att", 180.0 / np.pi)):
        x = np.einsum("nji,nj->ni", C_en, e[k]) * s
        out.append(np.sqrt(np.mean(x[m] ** 2, axis=0)))
    return np.array(out)


def _scenario():
    if not PROFILE.exists():
        pytest.skip("shared data groves-profile-1/Profile_1.csv absent")
    from deepnav.scenarios.config import load_scenario
    return load_scenario(EXAMPLE)


def test_example_states_his_configuration():
    """The file loads into his numbers (SI), independently converted here."""
    sc = _scenario()
    from deepnav.constants import C_LIGHT, DEG, G0
    ug, dph = 1e-6 * G0, DEG / 3600.0
    im = sc.imu
    np.testing.assert_allclose(im.fixed_accel_bias, np.array([9000, -13000, 8000]) * ug)
    np.testing.assert_allclose(im.fixed_gyro_bias, np.array([-180, 260, -160]) * dph)
    np.testing.assert_allclose(np.reshape(im.gyro_g_sens, (3, 3)),
                               np.array([[90, -110, -60], [-50, 190, -160], [30, 110, -130]]) * dph / G0)
    np.testing.assert_allclose(np.reshape(im.fixed_accel_matrix, (3, 3))[1], [-7500e-6, -60000e-6, 12500e-6])
    assert im.vrw == pytest.approx(1000 * ug) and im.arw == pytest.approx(DEG / 60)
    assert im.accel_quantum == pytest.approx(0.1 * 0.01) and im.gyro_quantum == pytest.approx(2e-3 * 0.01)
    tu = sc.tuning
    assert tu.pr_sigma == 2.5 and tu.prr_sigma == 0.1 and sc.gnss.errors.pr_sigma_m == 1.0
    # filter-side PSDs as the engine computes them (engine.process_noise)
    assert tu.spec.vrw ** 2 == pytest.approx(0.04) and tu.spec.arw ** 2 == pytest.approx(1e-4)
    assert 2 * tu.spec.accel_bi_sigma ** 2 / tu.spec.accel_bi_tau == pytest.approx(1e-5)
    assert 2 * tu.spec.gyro_bi_sigma ** 2 / tu.spec.gyro_bi_tau == pytest.approx(4e-11)
    assert C_LIGHT ** 2 * sc.filter.clk_h0 / 2 == pytest.approx(1.0)
    assert C_LIGHT ** 2 * 2 * np.pi ** 2 * sc.filter.clk_hm2 == pytest.approx(1.0)
    np.testing.assert_allclose(tu.init_att_ned, np.array([-0.5, 0.4, 2.0]) * DEG)


def test_initial_attitude_error_is_his():
    """Fixed NED Euler error: the filter's first attitude is C(-delta) C_nb (Groves,
    Initialize_NED_attitude), i.e. for small angles phi_n = -delta."""
    sc = _scenario()
    from deepnav.earth import dcm_en_ned, ecef_to_geodetic
    from deepnav.pipeline import initial_state, seed_streams, simulate
    sim = simulate(sc, 1)
    init = initial_state(sim, seed_streams(1)["init"], None)
    r_e, _, C_eb = sim.truth.ecef()
    lat, lon, _ = ecef_to_geodetic(r_e[0])
    C_en = dcm_en_ned(lat, lon)
    D = C_en.T @ init.C_nb @ C_eb[0].T @ C_en          # C_hat_nb C_nb^T, must be C(-delta)
    # his error measure (Calculate_errors_NED): delta = -CTM_to_Euler(C_hat_nb C_nb^T),
    # CTM_to_Euler(C) = [atan2(C23, C33), -asin(C13), atan2(C12, C11)]
    delta = -np.array([np.arctan2(D[1, 2], D[2, 2]), -np.arcsin(D[0, 2]), np.arctan2(D[0, 1], D[0, 0])])
    np.testing.assert_allclose(np.degrees(delta), [-0.5, 0.4, 2.0], atol=1e-9)
    phi = np.array([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]]) / 2   # D ~ I + [delta x]
    np.testing.assert_allclose(np.degrees(phi), [-0.5, 0.4, 2.0], atol=0.02)   # 2nd order: 2 deg x 0.5 deg
    # position/velocity: the receiver's first single-point fix (his GNSS_LS_position_velocity)
    from deepnav.pipeline import receiver_spp
    sol = receiver_spp(sim)
    i = int(np.flatnonzero(sol.valid)[0])
    assert sim.scenario.tuning.init_pos_ned == "spp" and np.asarray(sol.meta["k"])[i] == 0
    np.testing.assert_allclose(init.r, sol.r_e[i], atol=1e-9)
    assert 0.1 < np.linalg.norm(init.r - r_e[0]) < 30.0       # a fix with his biases, not the truth


@pytest.mark.slow
def test_demo7_rms_against_groves():
    """5 seeds: the mean per-run rms against his single published run."""
    sc = _scenario()
    R = np.array([ned_rms(sc, s) for s in range(1, 6)])
    vel, att = R[:, 1].mean(0), R[:, 2].mean(0)
    print("vel", vel, "att", att)
    assert np.all(np.abs(vel / GROVES_VEL - 1) < TOL_VEL)
    assert np.all(np.abs(att / GROVES_ATT - 1) < TOL_ATT)


TOL_VEL = 0.2
TOL_ATT = 0.2


def test_per_satellite_biases_follow_his_obliquity_model():
    """b / sd(el0) over satellites and seeds is N(0, 1), sd(el0)^2 = 1 + 4/(1 - 0.899 cos^2)
    + 0.04/(1 - 0.998 cos^2) (his eqs. 9.79-9.80); constant per satellite."""
    sc = _scenario()
    from deepnav.pipeline import simulate
    z = []
    for seed in range(1, 9):
        obs = simulate(sc, seed).obs
        sat, el, b = np.asarray(obs["sat"]), np.asarray(obs["el_rad"]), np.asarray(obs["sat_bias_m"])
        for s in np.unique(sat):
            m = sat == s
            assert np.ptp(b[m]) == 0.0
            e0 = el[m][np.argmax(el[m] >= sc.gnss.el_mask)]
            c2 = np.cos(e0) ** 2
            z.append(b[m][0] / np.sqrt(1 + 4 / (1 - 0.899 * c2) + 0.04 / (1 - 0.998 * c2)))
    z = np.array(z)
    assert len(z) >= 60
    # chi-square(n) / n within its 99.9 % band for n ~ 60-100: [0.55, 1.6]
    assert 0.55 < np.mean(z ** 2) < 1.6


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, match", [
    ("[imu]\naccel_bias = [1, 2]\n", "accel_bias"),
    ("[imu]\nfixed_accel_matrix = [[1, 2, 3], [4, 5, 6]]\n", "fixed_accel_matrix.*3x3"),
    ("[imu]\ngyro_g_sens = [[1, 2, 3], [4, 5, 6], [7, 8, '9 m']]\n", r"gyro_g_sens'\[2\]\[2\].*unit"),
    ("[imu]\nfixed_gyro_bias = ['1 m', 0, 0]\n", "fixed_gyro_bias"),
    ("[filter.tuning]\npr_sigma = 0\n", "pr_sigma"),
    ("[filter.tuning]\nbogus = 1\n", "unknown key 'bogus'"),
    ("[filter.initial_errors]\natt_ned = ['1 deg', 0]\n", "att_ned.*3 values"),
    ("[trajectory]\nformat = 'rinex'\n", "format"),
    ("[gnss]\nclock = 'off'\nclock_bias0 = 10\n", "clock_bias0"),
])
def test_bad_keys_name_the_key(tmp_path, text, match):
    from deepnav.scenarios.config import ScenarioError, load_scenario
    with pytest.raises(ScenarioError, match=match):
        load_scenario(_write(tmp_path, text))


def test_per_axis_sigma_and_tuning_keys_load(tmp_path):
    from deepnav.constants import G0
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario(_write(tmp_path, "[imu]\naccel_bias = ['1 mg', '2 mg', '3 mg']\n"
                                        "[filter.tuning]\npr_sigma = '4 m'\n"))
    np.testing.assert_allclose(sc.imu.sigma_vector()[:3], np.array([1, 2, 3]) * 1e-3 * G0 / 3)
    assert sc.tuning.pr_sigma == 4.0 and sc.tuning.spec is None


def test_iono_on_a_source_without_klobuchar_is_modelled_by_the_receiver():
    """Issue 14: iono = true on a constellation without a broadcast Klobuchar set made the
    truth apply a delay the receiver never modelled. The receiver's ephemeris now carries
    the set the truth uses; the position rms with iono on stays that of iono off."""
    import dataclasses
    sc = _scenario()
    from deepnav.gnss.observables import DEFAULT_KLOBUCHAR
    from deepnav.pipeline import make_nav, run
    from deepnav.time import GpsTime
    g = dataclasses.replace(sc.gnss, sat_bias_sis=0.0, sat_bias_iono_zenith=0.0, sat_bias_tropo_zenith=0.0)
    base = dataclasses.replace(sc, gnss=g)
    on = dataclasses.replace(base, gnss=dataclasses.replace(g, errors=dataclasses.replace(g.errors, iono=True)))
    t0 = GpsTime.from_datetime(sc.gnss.start, "gpst")
    assert make_nav(base, t0).klobuchar is None
    np.testing.assert_allclose(make_nav(on, t0).klobuchar[0], DEFAULT_KLOBUCHAR[0])
    rms = []
    for s in (base, on):
        r = run(s, seed=3)
        m = r.errors["t"] >= 10
        rms.append(np.sqrt(np.mean(np.sum(r.errors["pos"][m] ** 2, axis=1))))
    iono_m = np.abs(np.asarray(run(on, seed=3).sim.obs["iono_m"])).mean()
    assert iono_m > 1.0                       # the truth does apply a delay of metres
    assert rms[1] < rms[0] + 0.3, rms

