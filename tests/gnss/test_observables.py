"""Observables: the ECEF (Sagnac) and inertial implementations agree, light time and
rates are self-consistent, error sources behave as configured, visibility, link
budget, receiver clock statistics, table and Parquet output."""
from __future__ import annotations

import datetime as dt
import os
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, DEG, OMEGA_E
from deepnav.earth import ecef_to_geodetic, geodetic_to_ecef
from deepnav.frames import LaunchFrame, ecef_to_eci
from deepnav.gnss.constellation import default_constellation
from deepnav.gnss.linkbudget import LinkBudgetConfig, antenna_gain_dbi, cn0_dbhz, free_space_loss_db, reference_range_m
from deepnav.gnss.observables import (
    OBS_COLUMNS,
    PHASE_COLUMNS,
    GnssErrorConfig,
    ReceiverTrack,
    measurement_indices,
    predict_geometry_ecef,
    predict_geometry_l,
    simulate_observables,
    solve_transmit_eci,
    write_observations_parquet,
)
from deepnav.gnss.rxclock import OCXO, TCXO, ReceiverClockConfig, clock_process_noise, simulate_clock
from deepnav.gnss.visibility import (
    ABOVE_MASK,
    CLEAR_OF_EARTH,
    IN_ANTENNA_FOV,
    VISIBLE,
    VisibilityConfig,
    grazing_height,
    visibility_flags,
)
from deepnav.time import GpsTime

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION_NAV = DATA / "station-0759-2005-04-02" / "07590920.05n"

T0 = GpsTime.from_datetime(dt.datetime(2005, 4, 2, 0, 0, 0))
NAV = default_constellation(T0.week, T0.sow, systems="G")
R_STATION = np.array([-3976219.5082, 3382372.5671, 3652512.9849])


def _frame_at(r_e, azimuth=0.3):
    lat, lon, h = ecef_to_geodetic(r_e)
    return LaunchFrame(float(lat), float(lon), float(h), azimuth)


def _moving_track(frame, t):
    """A fast climbing vehicle in l: 3 g boost then coast (inertial velocity)."""
    a = np.array([20.0, 25.0, 5.0])
    v0 = np.array([100.0, 50.0, -30.0])
    r_l = v0 * t[:, None] + 0.5 * a * t[:, None] ** 2
    v_l = v0 + a * t[:, None]
    a_l = np.broadcast_to(a, r_l.shape).copy()
    return ReceiverTrack(frame, t, r_l, v_l, a_l, None, np.arange(t.size))


def _visible_sats(nav, t0, r_e, n=6):
    st = [(s, nav.sat_state(s, t0.week, np.array([t0.sow])).pos_e[0]) for s in nav.satellites()]
    up = r_e / np.linalg.norm(r_e)
    el = [(float(np.dot((p - r_e) / np.linalg.norm(p - r_e), up)), s) for s, p in st]
    return [s for e, s in sorted(el, reverse=True)[:n]]


# ----------------------------------------------------------------------- frame agreement
@pytest.mark.parametrize("case", ["static", "moving", "space"])
def test_ecef_and_inertial_implementations_agree(case):
    t = np.arange(0.0, 120.0, 0.5)
    if case == "space":
        # a vehicle at 400 km, 7.7 km/s inertial, launched from the station's meridian
        lat, lon, _ = ecef_to_geodetic(R_STATION)
        r_e0 = geodetic_to_ecef(lat, lon, 400e3)
        frame = _frame_at(R_STATION)
        r0_l = frame.from_eci(r_e0)
        r_l = r0_l + np.array([7700.0, 0.0, 0.0]) * t[:, None]
        v_l = np.broadcast_to(np.array([7700.0, 0.0, 0.0]), r_l.shape).copy()
        track = ReceiverTrack(frame, t, r_l, v_l)
    elif case == "moving":
        frame = _frame_at(R_STATION)
        track = _moving_track(frame, t)
    else:
        frame = _frame_at(R_STATION)
        track = ReceiverTrack.static_ecef(frame, t, R_STATION)
    r_e, v_e = frame.to_ecef(t, track.r_l, track.v_l)
    worst_r = worst_rr = 0.0
    for sat in _visible_sats(NAV, T0, R_STATION):
        gl = predict_geometry_l(NAV, sat, T0, frame, t, track.r_l, track.v_l)
        ge = predict_geometry_ecef(NAV, sat, T0, t, r_e, v_e)
        assert gl.valid.all() and ge.valid.all()
        worst_r = max(worst_r, np.max(np.abs(gl.range_m - ge.range_m)))
        worst_rr = max(worst_rr, np.max(np.abs(gl.range_rate - ge.range_rate)))
        # LOS unit vectors: e(t_rx) axes vs l axes
        u_e_from_l = np.einsum("nij,nj->ni", frame.dcm_el(t), gl.u)
        assert np.max(np.abs(u_e_from_l - ge.u)) < 1e-10
    assert worst_r < 1e-3        # < 1 mm
    assert worst_rr < 1e-4       # < 0.1 mm/s


def test_sagnac_term_is_present_and_first_order_formula_matches():
    """The ECEF range differs from the naive |r_s(t_tx) - r_rx| by the Sagnac term
    w/c (x_s y_r - y_s x_r) (tens of metres), to second order (< 1 mm)."""
    t = np.array([0.0, 100.0])
    biggest = 0.0
    for sat in _visible_sats(NAV, T0, R_STATION):
        ge = predict_geometry_ecef(NAV, sat, T0, t, np.tile(R_STATION, (2, 1)), np.zeros((2, 3)))
        st = NAV.sat_state(sat, T0.week, T0.sow + ge.tx.t_tx)
        naive = np.linalg.norm(st.pos_e - R_STATION, axis=1)
        sagnac = OMEGA_E / C_LIGHT * (st.pos_e[:, 0] * R_STATION[1] - st.pos_e[:, 1] * R_STATION[0])
        assert np.max(np.abs(ge.range_m - (naive + sagnac))) < 1e-3
        biggest = max(biggest, float(np.max(np.abs(sagnac))))
    assert biggest > 5.0   # metres: dropping it would be visible


def test_light_time_solution_is_exact():
    frame = _frame_at(R_STATION)
    t = np.linspace(0.0, 3600.0, 50)
    track = _moving_track(frame, t)
    r_i = frame.to_eci(track.r_l)
    for sat in _visible_sats(NAV, T0, R_STATION, 4):
        tx = solve_transmit_eci(NAV, sat, T0, t, r_i)
        # re-evaluate the ephemeris at the solved transmit time, directly
        st = NAV.sat_state(sat, T0.week, T0.sow + tx.t_tx)
        rs = ecef_to_eci(tx.t_tx, st.pos_e)
        assert np.max(np.linalg.norm(rs - tx.r, axis=1)) < 1e-6
        assert np.max(np.abs(np.linalg.norm(rs - r_i, axis=1) - C_LIGHT * tx.tau)) < 1e-6


def test_range_rate_and_acceleration_are_time_derivatives():
    frame = _frame_at(R_STATION)
    h = 0.05
    t = np.arange(0.0, 60.0 + h / 2, h)
    track = _moving_track(frame, t)
    for sat in _visible_sats(NAV, T0, R_STATION, 4):
        g = predict_geometry_l(NAV, sat, T0, frame, t, track.r_l, track.v_l, track.a_l)
        num_rate = (g.range_m[2:] - g.range_m[:-2]) / (2 * h)
        assert np.max(np.abs(num_rate - g.range_rate[1:-1])) < 1e-4
        num_acc = (g.range_rate[2:] - g.range_rate[:-2]) / (2 * h)
        # the light-time factor is dropped in the acceleration: 3e-6 relative
        assert np.max(np.abs(num_acc - g.range_accel[1:-1])) < 1e-3
        # without the light-time rate factor the rate would be off by mm/s
        u_dv = np.sum(g.u * (g.v_sat - track.v_l), axis=1)
        assert np.max(np.abs(u_dv - g.range_rate)) > 1e-4


@pytest.mark.skipif(not STATION_NAV.exists(), reason=f"shared real data not available: {STATION_NAV}")
def test_frames_agree_on_real_broadcast_ephemeris():
    from deepnav.gnss.rinex_nav import read_rinex_nav
    nav = read_rinex_nav(STATION_NAV)
    frame = _frame_at(R_STATION)
    t = np.arange(0.0, 600.0, 1.0)
    track = _moving_track(frame, t)
    r_e, v_e = frame.to_ecef(t, track.r_l, track.v_l)
    for sat in ("G07", "G11", "G20", "G24", "G28"):
        gl = predict_geometry_l(nav, sat, T0, frame, t, track.r_l, track.v_l)
        ge = predict_geometry_ecef(nav, sat, T0, t, r_e, v_e)
        assert np.max(np.abs(gl.range_m - ge.range_m)) < 1e-3
        assert np.max(np.abs(gl.range_rate - ge.range_rate)) < 1e-4


# ----------------------------------------------------------------------- error simulation
def _static_track(rate=10.0, duration=60.0):
    frame = _frame_at(R_STATION)
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    return ReceiverTrack.static_ecef(frame, t, R_STATION)


def test_perfect_config_gives_pure_geometry():
    tr = _static_track()
    tb = simulate_observables(tr, NAV, T0, GnssErrorConfig.perfect(), np.random.default_rng(0),
                              rate_hz=1.0)
    assert len(tb) > 0
    assert np.array_equal(np.unique(tb["k"]), np.arange(0, tr.t.size, 10))
    np.testing.assert_allclose(tb["pr_m"], tb["range_m"] - C_LIGHT * tb["sat_clk_s"], atol=1e-6)
    np.testing.assert_allclose(tb["prr_m_s"], tb["range_rate_m_s"], atol=1e-9)
    assert np.all(tb["iono_m"] == 0) and np.all(tb["tropo_m"] == 0)


def test_paper_noise_and_clock_statistics():
    tr = _static_track(rate=10.0, duration=200.0)
    cfg = GnssErrorConfig.paper()
    tb = simulate_observables(tr, NAV, T0, cfg, np.random.default_rng(7), rate_hz=10.0)
    det = tb["range_m"] + C_LIGHT * (tb["rx_clk_s"] - tb["sat_clk_s"]) + tb["iono_m"] + tb["tropo_m"]
    npr = tb["pr_m"] - det
    assert abs(np.std(npr) - 10.0 / 3.0) < 0.1
    assert abs(np.mean(npr)) < 0.1
    # rate noise (the atmosphere rate of a static receiver is < 1 mm/s)
    nprr = tb["prr_m_s"] - (tb["range_rate_m_s"] + C_LIGHT * tb["rx_clk_drift"])
    assert abs(np.std(nprr) - 0.1) < 0.005
    # atmosphere is on and plausible on the ground
    assert 1.0 < np.min(tb["iono_m"]) and np.max(tb["iono_m"]) < 40.0
    assert 2.2 < np.min(tb["tropo_m"]) and np.max(tb["tropo_m"]) < 30.0
    # the same seed reproduces the table exactly, another seed does not
    tb2 = simulate_observables(tr, NAV, T0, cfg, np.random.default_rng(7), rate_hz=10.0)
    tb3 = simulate_observables(tr, NAV, T0, cfg, np.random.default_rng(8), rate_hz=10.0)
    assert np.array_equal(tb["pr_m"], tb2["pr_m"])
    assert not np.array_equal(tb["pr_m"], tb3["pr_m"])


def test_multipath_and_synthetic_orbit_errors_switch_on():
    tr = _static_track(rate=1.0, duration=300.0)
    base = GnssErrorConfig(white_noise=False, iono=False, tropo=False)
    tb0 = simulate_observables(tr, NAV, T0, base, np.random.default_rng(3), rate_hz=1.0)
    cfg = GnssErrorConfig(white_noise=False, iono=False, tropo=False, multipath=True,
                          orbit_clock="synthetic")
    tb1 = simulate_observables(tr, NAV, T0, cfg, np.random.default_rng(3), rate_hz=1.0)
    assert np.all(tb0["multipath_m"] == 0)
    mp = tb1["multipath_m"]
    assert 0.1 < np.std(mp) < 3.0
    # Gauss-Markov with tau = 10 s: strongly correlated at 1 s lag per satellite
    s = tb1["sat"] == tb1["sat"][0]
    x = mp[s]
    assert np.corrcoef(x[:-1], x[1:])[0, 1] > 0.8
    # orbit/clock offsets change the range/clock per satellite (constant within ~m)
    d = (tb1["range_m"] - C_LIGHT * tb1["sat_clk_s"]) - (tb0["range_m"] - C_LIGHT * tb0["sat_clk_s"])
    assert np.max(np.abs(d)) > 0.05 and np.max(np.abs(d)) < 10.0
    with pytest.raises(ValueError, match="orbit_clock"):
        GnssErrorConfig(orbit_clock="sp3")


def test_measurement_rate_must_divide_sample_rate():
    t = np.arange(0, 1.0, 0.005)
    assert np.array_equal(measurement_indices(t, 100.0), np.arange(0, t.size, 2))
    with pytest.raises(ValueError, match="not a whole divisor"):
        measurement_indices(t, 30.0)


def test_table_writes_parquet_with_units(tmp_path):
    import pyarrow.parquet as pq
    tr = _static_track(rate=1.0, duration=10.0)
    tb = simulate_observables(tr, NAV, T0, GnssErrorConfig.paper(), np.random.default_rng(1),
                              rate_hz=1.0)
    p = tmp_path / "obs.parquet"
    write_observations_parquet(tb, p)
    assert [x.name for x in tmp_path.iterdir()] == ["obs.parquet"]
    back = pq.read_table(p)
    assert set(back.column_names) == set(OBS_COLUMNS) - set(PHASE_COLUMNS)   # phase off: no phase columns
    assert b"unit.adr_m" not in back.schema.metadata
    md = back.schema.metadata
    assert md[b"unit.pr_m"] == b"m" and md[b"unit.prr_m_s"] == b"m/s"
    np.testing.assert_array_equal(back.column("pr_m").to_numpy(), tb["pr_m"])
    assert back.column("sat").to_pylist()[0].startswith("G")


# ----------------------------------------------------------------------- receiver clock
def test_receiver_clock_matches_allan_model():
    dt = 0.01
    n = 200_000
    for osc in (TCXO, OCXO):
        b, d = simulate_clock(ReceiverClockConfig(osc, 0.0, 0.0), n, dt, np.random.default_rng(5))
        Q = clock_process_noise(osc, dt)
        dd = np.diff(d)
        db = b[1:] - b[:-1] - d[:-1] * dt
        assert abs(np.var(dd) / Q[1, 1] - 1.0) < 0.02
        assert abs(np.var(db) / Q[0, 0] - 1.0) < 0.02
    assert TCXO.q1 == pytest.approx(1e-19) and TCXO.q2 == pytest.approx(2 * np.pi ** 2 * 2e-20)
    b, d = simulate_clock(ReceiverClockConfig(enabled=False), 5, 1.0, np.random.default_rng(0))
    assert not b.any() and not d.any()


# ----------------------------------------------------------------------- visibility
def test_visibility_rules():
    cfg = VisibilityConfig(el_mask=10 * DEG, space_height_m=80e3, atmosphere_margin_m=80e3)
    # ground receiver: mask decides
    f = visibility_flags(cfg, R_STATION, R_STATION * 4, 50.0, np.array([5 * DEG, 20 * DEG]))
    assert not (f[0] & VISIBLE) and (f[1] & VISIBLE)
    # vehicle at 1000 km above the equator at lon 0; satellites behind and beside the Earth
    r = np.array([6378137.0 + 1000e3, 0, 0])
    behind = np.array([-26.56e6, 0, 0])
    assert grazing_height(r, behind) < 0
    # a ray grazing at ~40 km (blocked by the atmosphere margin) and one at ~300 km
    def sat_grazing(hg):
        # tangent point at radius a + hg on the ray from r: choose direction
        a = 6378137.0 + hg
        ang = np.arccos(a / np.linalg.norm(r))
        d = np.array([-np.sin(ang), np.cos(ang), 0.0])   # tangent direction
        t_dist = np.sqrt(np.linalg.norm(r) ** 2 - a ** 2)
        return r + d * (t_dist + 2.0e7)
    s40, s300 = sat_grazing(40e3), sat_grazing(300e3)
    assert abs(grazing_height(r, s40) - 40e3) < 2e3
    el = np.array([-20 * DEG, -20 * DEG, -20 * DEG])
    f = visibility_flags(cfg, np.tile(r, (3, 1)), np.stack([behind, s40, s300]), 1000e3, el)
    assert [bool(x & VISIBLE) for x in f] == [False, False, True]
    assert [bool(x & CLEAR_OF_EARTH) for x in f] == [False, False, True]
    assert all(x & ABOVE_MASK for x in f)   # the mask does not apply in space


def test_body_fixed_antenna_pointing_down_sees_nothing_on_the_ground():
    tr = _static_track(rate=1.0, duration=5.0)
    # C_lb identity: body y axis = launch-frame up; boresight -y (down) vs +y (up)
    C = np.broadcast_to(np.eye(3), (tr.t.size, 3, 3)).copy()
    tr = ReceiverTrack(tr.frame, tr.t, tr.r_l, tr.v_l, tr.a_l, C, tr.index)
    cfg = GnssErrorConfig.perfect()
    up = simulate_observables(tr, NAV, T0, cfg, np.random.default_rng(0), rate_hz=1.0,
                              vis=VisibilityConfig(boresight_b=(0, 1, 0), fov_half_angle=80 * DEG))
    down = simulate_observables(tr, NAV, T0, cfg, np.random.default_rng(0), rate_hz=1.0,
                                vis=VisibilityConfig(boresight_b=(0, -1, 0), fov_half_angle=80 * DEG))
    assert len(up) >= 4 * 6 and len(down) == 0
    assert np.all(up["flags"] & IN_ANTENNA_FOV)


# ----------------------------------------------------------------------- link budget
def test_link_budget_reproduces_icd_minimum_and_typical_cn0():
    cfg = LinkBudgetConfig(power_excess_db=0.0)
    r5 = reference_range_m()
    assert 25.0e6 < r5 < 25.5e6
    assert float(free_space_loss_db(r5)) == pytest.approx(184.4, abs=0.1)
    p_ref = cfg.eirp_dbw - free_space_loss_db(r5) - cfg.atm_loss_db + cfg.ref_antenna_gain_dbi
    assert float(p_ref) == pytest.approx(-158.5, abs=1e-9)
    assert float(antenna_gain_dbi(0.0)) == 4.0 and float(antenna_gain_dbi(np.pi / 2)) == -4.0
    zen = float(cn0_dbhz(20.2e6, 0.0))
    low = float(cn0_dbhz(r5, 85 * DEG))
    assert 35.0 < low < 42.0 and 44.0 < zen < 50.0


# ----------------------------------------------------------------------- cache for the filter
def test_satellite_cache_matches_ephemeris_and_epoch_geometry():
    from deepnav.gnss.observables import SatelliteCache, predict_epoch_l
    sats = _visible_sats(NAV, T0, R_STATION, 8)
    cache = SatelliteCache(NAV, sats, T0, 0.0, 900.0, step=5.0)
    tt = np.linspace(-0.1, 900.0, 3001)
    for s in sats:
        a = NAV.sat_state(s, T0.week, T0.sow + tt)
        b = cache.sat_state(s, T0.week, T0.sow + tt)
        assert b.valid.all()
        assert np.max(np.abs(a.pos_e - b.pos_e)) < 1e-4
        assert np.max(np.abs(a.vel_e - b.vel_e)) < 1e-6
    assert not cache.sat_state(sats[0], T0.week, T0.sow + np.array([5000.0])).valid[0]
    frame = _frame_at(R_STATION)
    t = np.arange(0.0, 50.0, 5.0)
    track = _moving_track(frame, t)
    for k in range(t.size):
        ge = predict_epoch_l(cache, frame, t[k], track.r_l[k], track.v_l[k], track.a_l[k])
        for j, s in enumerate(sats):
            g = predict_geometry_l(NAV, s, T0, frame, t[k:k + 1], track.r_l[k:k + 1],
                                   track.v_l[k:k + 1], track.a_l[k:k + 1])
            assert abs(g.range_m[0] - ge.range_m[j]) < 1e-4
            assert abs(g.range_rate[0] - ge.range_rate[j]) < 1e-6
            assert abs(g.range_accel[0] - ge.range_accel[j]) < 1e-6
            np.testing.assert_allclose(g.u[0], ge.u[j], atol=1e-12)


ORBITS = DATA / "orbits-2010-07-01"


@pytest.mark.skipif(not (ORBITS / "igs15904.sp3").exists(), reason=f"shared real data not available: {ORBITS}")
def test_precise_truth_vs_broadcast_gives_sisre_level_errors():
    """Truth from IGS precise orbit + clock, receiver decoding broadcast: the
    pseudorange difference is the broadcast signal-in-space error (m level)."""
    import warnings

    from deepnav.gnss.clock_file import read_clock_file
    from deepnav.gnss.observables import PreciseSource
    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.gnss.sp3 import read_sp3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nav = read_rinex_nav(ORBITS / "brdc1820.10n")
    src = PreciseSource(read_sp3(ORBITS / "igs15904.sp3"), nav, read_clock_file(ORBITS / "igs15904.clk"))
    t0 = GpsTime(1590, 345600.0 + 60.0)
    frame = _frame_at(R_STATION)
    tr = ReceiverTrack.static_ecef(frame, np.arange(0.0, 3000.0, 30.0), R_STATION)
    base = GnssErrorConfig.perfect()
    tb0 = simulate_observables(tr, nav, t0, base, np.random.default_rng(0), rate_hz=None)
    prec = GnssErrorConfig(white_noise=False, clock=base.clock, iono=False, tropo=False,
                           atmosphere_rates=False, orbit_clock="precise")
    tb1 = simulate_observables(tr, nav, t0, prec, np.random.default_rng(0), rate_hz=None,
                               precise=src)
    assert len(tb0) == len(tb1) > 100
    assert np.array_equal(tb0["sat"], tb1["sat"]) and np.array_equal(tb0["k"], tb1["k"])
    d = tb1["pr_m"] - tb0["pr_m"]
    # remove the per-epoch common part (clock datum of the IGS products)
    for k in np.unique(tb0["k"]):
        m = tb0["k"] == k
        d[m] -= np.mean(d[m])
    rms = float(np.sqrt(np.mean(d * d)))
    assert 0.1 < rms < 3.0
    assert np.max(np.abs(tb1["prr_m_s"] - tb0["prr_m_s"])) < 0.01
    with pytest.raises(ValueError, match="precise source"):
        simulate_observables(tr, nav, t0, prec, np.random.default_rng(0))


def test_ballistic_truth_in_space_sees_below_the_horizon_and_leaves_the_atmosphere():
    """A Truth of the ballistic preset (apogee ~600 km): measurements on the truth
    grid, no troposphere above 50 km, ionosphere shrinking with height, satellites
    below the local horizon tracked in space but not near the ground."""
    from deepnav.trajectory.ballistic import ballistic_truth
    truth = ballistic_truth(rate_hz=10.0)
    track = ReceiverTrack.from_truth(truth)
    tb = simulate_observables(track, NAV, T0, GnssErrorConfig.paper(), np.random.default_rng(11),
                              rate_hz=1.0)
    k = tb["k"]
    assert np.all(k % 10 == 0)
    lat, lon, h = truth.geodetic()
    hk = h[k]
    assert np.all(tb["tropo_m"][hk > 50e3] == 0.0)
    low, high = hk < h[0] + 500.0, hk > 500e3      # launch pad at 1200 m
    assert low.sum() > 10 and high.sum() > 100
    assert np.all(tb["tropo_m"][low] > 1.9)
    assert np.median(tb["iono_m"][high]) < 0.5 * np.median(tb["iono_m"][low])
    assert np.any(tb["el_rad"][hk > 200e3] < 0.0)
    assert np.all(tb["el_rad"][hk < 80e3] >= 5 * DEG - 1e-12)
    # more satellites in view from space than from the pad
    n_pad = np.sum(k == 0)
    n_top = np.sum(k == k[np.argmax(hk)])
    assert n_top > n_pad >= 5
    # geometry at the truth samples equals the table's true range
    sat = tb["sat"][0]
    m = tb["sat"] == sat
    g = predict_geometry_l(NAV, sat, T0, truth.frame, truth.t[k[m]], truth.r_l[k[m]],
                           truth.v_l[k[m]], truth.a_l[k[m]])
    np.testing.assert_allclose(g.range_m, tb["range_m"][m], atol=1e-6)
