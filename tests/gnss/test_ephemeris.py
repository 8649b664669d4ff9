"""Broadcast satellite states against independent authorities: IGS final orbits and
clocks (2010-07-01), CODE rapid orbits (Galileo, 2023-03-14), numerical derivatives,
record-to-record consistency (BeiDou GEO/IGSO/MEO) and ICD-level invariants."""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, OMEGA_E_GPS
from deepnav.gnss.clock_file import read_clock_file
from deepnav.gnss.ephemeris import NavigationData, screen_neighbours
from deepnav.gnss.errors import EphemerisScreeningWarning
from deepnav.gnss.rinex_nav import read_rinex_nav
from deepnav.gnss.sp3 import read_sp3

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
ORB = DATA / "orbits-2010-07-01"
EX = DATA / "rinex-nav-examples"
MGX = EX / "multi-gnss-2023-03-14"
WEEK = 1590
DAY0 = 345600.0  # 2010-07-01 00:00 GPST


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared real data not available: {path}")
    return path


@pytest.fixture(scope="module")
def brdc() -> NavigationData:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EphemerisScreeningWarning)
        return read_rinex_nav(need(ORB / "brdc1820.10n"))


@pytest.fixture(scope="module")
def igs_sp3():
    return read_sp3(need(ORB / "igs15904.sp3"))


# ------------------------------------------------------------------ health screening
def test_bad_healthy_record_is_excluded_with_warning():
    p = need(ORB / "brdc1820.10n")
    with pytest.warns(EphemerisScreeningWarning, match=r"G01 record toe 1590 367200 s"):
        nav = read_rinex_nav(p)
    assert nav.excluded.sum() == 1
    k = int(np.flatnonzero(nav.excluded)[0])
    assert nav.prn[k] == 1 and nav.toe_sow[k] == 367200.0 and nav.health[k] == 0
    # G01 has no other healthy record: it is now invalid all day
    assert not nav.sat_state("G01", WEEK, DAY0 + np.arange(0, 86400, 900.0)).valid.any()


def test_the_excluded_record_really_is_wrong(igs_sp3):
    nav = read_rinex_nav(need(ORB / "brdc1820.10n"), screen=False)
    t = np.array([367200.0])
    st = nav.sat_state("G01", WEEK, t)
    assert st.valid[0]
    p, _ = igs_sp3.interpolate("G01", WEEK, t)
    assert np.linalg.norm(st.pos_e - p) > 1e6  # thousands of km off, flagged healthy


def test_screening_keeps_consistent_records(brdc):
    # no other record of the day is excluded, and re-screening changes nothing
    again = screen_neighbours(brdc, warn=False)
    assert np.array_equal(again.excluded, brdc.excluded)
    assert brdc.excluded.sum() == 1


# ------------------------------------------------------------------ orbits vs IGS
def test_broadcast_orbits_vs_igs_final(brdc, igs_sp3):
    sow = igs_sp3.sow
    errs = []
    for sat in brdc.satellites():
        st = brdc.sat_state(sat, WEEK, sow)
        p = igs_sp3.pos_e[igs_sp3.sats.index(sat)]
        d = np.linalg.norm(st.pos_e - p, axis=1)
        errs.append(d[st.valid & np.isfinite(d)])
    d = np.concatenate(errs)
    med, p95 = np.median(d), np.percentile(d, 95)
    # measured: median 1.64 m, 95th percentile 3.30 m, max 5.7 m, 2880 samples (30 sats)
    assert d.size > 2800
    assert med < 2.0, med
    assert p95 < 4.0, p95
    assert d.max() < 10.0


def test_broadcast_clocks_vs_igs_final(brdc):
    clk = read_clock_file(need(ORB / "igs15904.clk"))
    w, sow, _ = clk.clk["G02"]
    sats = [s for s in clk.satellites() if s in brdc.satellites()]
    diffs = []
    for sat in sats:
        st = brdc.sat_state(sat, WEEK, sow)
        k = st.record
        tc = (WEEK - brdc.toc_week[k]) * 604800.0 + (sow - brdc.toc_sow[k])
        poly = brdc.af0[k] + brdc.af1[k] * tc + brdc.af2[k] * tc ** 2
        dtr = st.clk_s - poly                                 # relativistic term
        assert np.all(np.abs(dtr) < 5e-8)                     # |F e sqrtA| < 46 ns here
        # IGS clocks exclude dtr and refer to P1/P2 like af0: compare without TGD
        diffs.append((st.clk_s - dtr - clk.interpolate(sat, WEEK, sow)) * C_LIGHT)
    d = np.array(diffs)
    d -= np.nanmean(d, axis=0)                                # one offset per epoch
    rms = np.sqrt(np.nanmean(d ** 2))
    # measured 1.09 m rms (30 satellites, 00:00-00:55, 5 min); with dtr left in: 5.0 m
    assert rms < 1.5, rms
    d_rel = np.array([(brdc.sat_state(s, WEEK, sow).clk_s - clk.interpolate(s, WEEK, sow))
                      * C_LIGHT for s in sats])
    d_rel -= np.nanmean(d_rel, axis=0)
    assert np.sqrt(np.nanmean(d_rel ** 2)) > 2.0 * rms      # the comparison can tell


# ------------------------------------------------------------------ velocity
@pytest.mark.parametrize("sat", ["G02", "G15", "G24"])
def test_velocity_and_drift_vs_numerical_derivative(brdc, sat):
    t = DAY0 + np.arange(1800.0, 84000.0, 97.0)
    h = 0.05
    st = brdc.sat_state(sat, WEEK, t)
    sp, sm = brdc.sat_state(sat, WEEK, t + h), brdc.sat_state(sat, WEEK, t - h)
    same = (sp.record == sm.record) & st.valid
    num = (sp.pos_e - sm.pos_e) / (2 * h)
    dv = np.linalg.norm(st.vel_e - num, axis=1)[same]
    assert dv.max() < 1e-4, dv.max()                          # 0.1 mm/s (measured ~0.01)
    dd = np.abs(st.clk_drift - (sp.clk_s - sm.clk_s) / (2 * h))[same]
    assert dd.max() < 1e-15
    assert np.all(np.abs(np.linalg.norm(st.vel_e, axis=1) - 3.0e3) < 1.0e3)


def test_velocity_vs_sp3_lagrange_derivative(brdc, igs_sp3):
    t = DAY0 + np.arange(3600.0, 80000.0, 450.0)
    worst = 0.0
    for sat in ["G02", "G05", "G15", "G29"]:
        st = brdc.sat_state(sat, WEEK, t)
        ref = igs_sp3.state(sat, WEEK, t)
        dv = np.linalg.norm(st.vel_e - ref.vel_e, axis=1)
        worst = max(worst, np.nanmax(dv))
    assert worst < 2e-3, worst                                # measured max ~0.4 mm/s


# ------------------------------------------------------------------ time handling
def test_week_crossover_and_fit_interval(brdc):
    t = DAY0 + np.array([3600.0, 40000.0])
    a = brdc.sat_state("G05", WEEK, t)
    b = brdc.sat_state("G05", WEEK + 1, t - 604800.0)       # negative sow
    c = brdc.sat_state("G05", WEEK - 1, t + 604800.0)       # sow past the week
    np.testing.assert_allclose(b.pos_e, a.pos_e, atol=1e-6)
    np.testing.assert_allclose(c.pos_e, a.pos_e, atol=1e-6)
    np.testing.assert_allclose(c.clk_s, a.clk_s, atol=1e-15)
    # last toe of G05 is 2010-07-01 22:00 or later; 4 h fit -> invalid 6 h after midnight
    far = brdc.sat_state("G05", WEEK, np.array([DAY0 + 86400.0 + 6 * 3600.0, DAY0 - 3 * 3600.0]))
    assert not far.valid.any() and np.all(np.isnan(far.pos_e))
    assert np.all(far.record == -1)


def test_unhealthy_satellite_invalid(brdc):
    st = brdc.sat_state("G25", WEEK, DAY0 + np.arange(0, 86400, 3600.0))
    assert not st.valid.any()


def test_selection_nearest_toe(brdc):
    t = DAY0 + np.arange(0, 86400.0, 60.0)
    rec = brdc.select("G13", WEEK, t)
    assert np.all(rec >= 0)
    dt = np.abs(t - brdc.toe_sow[rec])
    assert dt.max() <= 7200.0
    others = brdc.records("G13")
    for i in range(0, len(t), 97):
        assert dt[i] <= np.abs(t[i] - brdc.toe_sow[others]).min() + 1e-9


def test_tgd_is_the_single_frequency_correction(brdc):
    st = brdc.sat_state("G02", WEEK, np.array([DAY0 + 100.0]))
    assert st.tgd_s[0] == brdc.tgd[st.record[0]]
    assert st.clk_single_freq_s[0] == pytest.approx(st.clk_s[0] - st.tgd_s[0], abs=0)


def test_earth_rotation_term_in_velocity(brdc):
    # the inertial speed differs from the ECEF speed by the Omega_e x r term
    st = brdc.sat_state("G02", WEEK, np.array([DAY0 + 5000.0]))
    w = np.array([0.0, 0.0, OMEGA_E_GPS])
    v_i = st.vel_e[0] + np.cross(w, st.pos_e[0])
    r = np.linalg.norm(st.pos_e[0])
    a = (brdc.sqrt_a[st.record[0]]) ** 2
    vis_viva = np.sqrt(3.986005e14 * (2.0 / r - 1.0 / a))
    assert abs(np.linalg.norm(v_i) - vis_viva) < 2.0          # m/s (harmonic terms)


# ------------------------------------------------------------------ Galileo
def test_galileo_broadcast_vs_code_rapid():
    sp3 = read_sp3(need(MGX / "COD0OPSRAP_20230730000_01D_05M_ORB.SP3"))
    nav = read_rinex_nav(need(MGX / "BRDM00DLR_S_20230730000_01D_MN.rnx"))
    week = int(sp3.week[0])
    d = []
    for sat in ["E01", "E02"]:
        st = nav.sat_state(sat, week, sp3.sow)
        p, _ = sp3.interpolate(sat, week, sp3.sow)
        assert st.valid.all()
        d.append(np.linalg.norm(st.pos_e - p, axis=1))
    d = np.concatenate(d)
    # measured 0.80-0.85 m (IGS20 centre of mass vs broadcast, no antenna offset)
    assert np.all(d < 1.5), d


def test_galileo_inav_fnav_choice():
    nav = read_rinex_nav(need(MGX / "BRDC00WRD_S_20230730000_01D_MN.rnx"))
    t = np.array([172800.0 + 60.0])
    st = nav.sat_state("E01", 2253, t)
    assert nav.nav_type[st.record[0]] == "INAV"                # I/NAV preferred
    fn = nav.subset(nav.nav_type != "INAV").sat_state("E01", 2253, t)
    assert fn.valid[0]
    assert np.linalg.norm(fn.pos_e - st.pos_e) < 0.5
    # the clocks refer to different frequency pairs: they differ by ns, not by us
    assert 0 < abs(fn.clk_s[0] - st.clk_s[0]) < 5e-9


# ------------------------------------------------------------------ BeiDou
def _geodetic_lon_lat(p):
    r = np.linalg.norm(p, axis=1)
    return np.degrees(np.arctan2(p[:, 1], p[:, 0])), np.degrees(np.arcsin(p[:, 2] / r)), r


def test_beidou_geo_igso_meo_sanity():
    nav = read_rinex_nav(need(EX / "Example_Beidou_Rinex400.n"))
    k = nav.records("C01")[0]
    assert nav.nav_type[k] == "D2"
    w = int(nav.toe_week[k])
    t = nav.toe_sow[k] + np.arange(0.0, 3601.0, 60.0)
    geo = nav.sat_state("C01", w, t)
    lon, lat, r = _geodetic_lon_lat(geo.pos_e)
    assert geo.valid.all()
    assert np.all(np.abs(r - 42164e3) < 100e3)
    assert np.ptp(lon) < 0.1 and np.all(np.abs(lat) < 3.0)     # stationary over an hour
    assert np.all(np.linalg.norm(geo.vel_e, axis=1) < 300.0)    # m/s in ECEF
    igso = nav.sat_state("C06", w, t)
    _, lat6, r6 = _geodetic_lon_lat(igso.pos_e)
    assert np.all(np.abs(r6 - 42164e3) < 200e3) and np.ptp(lat6) > 5.0
    meo = read_rinex_nav(need(EX / "Example_Beidou_Rinex304.n"))
    km = meo.records("C19")[0]
    st = meo.sat_state("C19", int(meo.toe_week[km]), meo.toe_sow[km] + np.arange(0, 3601.0, 600))
    assert np.all(np.abs(np.linalg.norm(st.pos_e, axis=1) - 27906e3) < 60e3)


@pytest.mark.parametrize("sat", ["C01", "C06"])
def test_beidou_consecutive_records_agree(sat):
    # two hourly records of the same satellite agree at their midpoint: a wrong GEO
    # rotation or BDT/GPST mix-up would make them disagree by km
    nav = read_rinex_nav(need(EX / "Example_Beidou_Rinex400.n"))
    r = nav.records(sat)
    assert len(r) == 2
    w = int(nav.toe_week[r[0]])
    tm = np.array([0.5 * (nav.toe_sow[r[0]] + nav.toe_sow[r[1]])])
    a = nav.state_from_records(r[:1], w, tm)
    b = nav.state_from_records(r[1:], w, tm)
    assert np.linalg.norm(a.pos_e - b.pos_e) < 10.0
    assert np.linalg.norm(a.vel_e - b.vel_e) < 0.01
    assert abs(a.clk_s[0] - b.clk_s[0]) * C_LIGHT < 3.0


def test_beidou_geo_records_agree_over_the_day_file():
    nav = read_rinex_nav(need(MGX / "BRDM00DLR_S_20230730000_01D_MN.rnx"))
    for sat in ["C01", "C02"]:
        r = nav.records(sat)
        w = int(nav.toe_week[r[0]])
        for a, b in zip(r[:-1], r[1:]):
            tm = np.array([0.5 * (nav.toe_sow[a] + nav.toe_sow[b])])
            d = nav.state_from_records([a], w, tm).pos_e - nav.state_from_records([b], w, tm).pos_e
            assert np.linalg.norm(d) < 10.0


@pytest.mark.parametrize("sat", ["C01", "C06"])
def test_beidou_velocity_vs_numerical_derivative(sat):
    nav = read_rinex_nav(need(EX / "Example_Beidou_Rinex400.n"))
    k = nav.records(sat)[0]
    w = int(nav.toe_week[k])
    t = nav.toe_sow[k] + np.arange(-1800.0, 1800.0, 131.0)
    h = 0.05
    st = nav.state_from_records(np.full(t.size, k), w, t)
    num = (nav.state_from_records(np.full(t.size, k), w, t + h).pos_e
           - nav.state_from_records(np.full(t.size, k), w, t - h).pos_e) / (2 * h)
    assert np.abs(st.vel_e - num).max() < 1e-4


def test_vectorized_equals_per_epoch(brdc):
    # the grouped (scalar-element) path and the gathered path give the same numbers
    t = DAY0 + np.linspace(0, 86399, 30000)
    st = brdc.sat_state("G07", WEEK, t)
    idx = np.arange(0, 30000, 3001)
    per = [brdc.state_from_records(st.record[i:i + 1], WEEK, t[i:i + 1]) for i in idx]
    np.testing.assert_allclose(np.array([p.pos_e[0] for p in per]), st.pos_e[idx], atol=1e-6)
    np.testing.assert_allclose(np.array([p.vel_e[0] for p in per]), st.vel_e[idx], atol=1e-9)
    np.testing.assert_allclose(np.array([p.clk_s[0] for p in per]), st.clk_s[idx], atol=1e-18)


def test_relativistic_term_equals_minus_2_r_dot_v_over_c2(brdc):
    # dtr = F e sqrtA sin E is the Keplerian form of -2 r.v / c^2 (inertial r, v)
    t = DAY0 + np.arange(3600.0, 80000.0, 1000.0)
    st = brdc.sat_state("G10", WEEK, t)
    k = st.record
    tc = (WEEK - brdc.toc_week[k]) * 604800.0 + (t - brdc.toc_sow[k])
    dtr = st.clk_s - (brdc.af0[k] + brdc.af1[k] * tc + brdc.af2[k] * tc ** 2)
    v_i = st.vel_e + np.cross([0.0, 0.0, OMEGA_E_GPS], st.pos_e)
    ref = -2.0 * np.einsum("ij,ij->i", st.pos_e, v_i) / C_LIGHT ** 2
    assert np.abs(ref).max() > 5e-9                            # a real signal, not zeros
    assert np.abs(dtr - ref).max() < 2e-10                     # 6 cm (perturbations)


def test_empty_and_scalar_queries(brdc):
    st = brdc.sat_state("G02", WEEK, np.zeros(0))
    assert st.pos_e.shape == (0, 3) and st.valid.shape == (0,)
    one = brdc.sat_state("G02", WEEK, DAY0 + 100.0)
    assert one.pos_e.shape == (1, 3) and one.valid[0]
    with pytest.raises(ValueError, match="satellite id"):
        brdc.sat_state("GPS2", WEEK, DAY0)
    assert not brdc.sat_state("E01", WEEK, np.array([DAY0])).valid[0]  # no such records


def test_kepler_solution_high_eccentricity():
    # Galileo E14/E18 fly e = 0.16: check the solver against scipy's root finder
    from scipy.optimize import brentq
    rec = {"system": "E", "prn": 14, "nav_type": "INAV", "toe_week": 2000, "toe_sow": 0.0,
           "toe_sys": 0.0, "toc_week": 2000, "toc_sow": 0.0, "sqrt_a": 5440.6, "e": 0.16,
           "i0": 0.87, "omega0": 0.3, "omega": 0.9, "m0": 0.2, "delta_n": 0.0,
           "omega_dot": 0.0, "idot": 0.0, "cuc": 0.0, "cus": 0.0, "crc": 0.0, "crs": 0.0,
           "cic": 0.0, "cis": 0.0, "af0": 0.0, "af1": 0.0, "af2": 0.0, "tgd": 0.0,
           "health": 0, "iode": 1, "fit_interval_s": 1e6}
    nav = NavigationData.from_records([rec])
    t = np.linspace(-40000.0, 40000.0, 41)
    st = nav.sat_state("E14", 2000, t)
    a = 5440.6 ** 2
    n = np.sqrt(3.986004418e14 / a ** 3)
    for ti, p in zip(t, st.pos_e):
        m = 0.2 + n * ti
        ecc = brentq(lambda x: x - 0.16 * np.sin(x) - m, m - 1.0, m + 1.0, xtol=1e-15)
        assert abs(np.linalg.norm(p) - a * (1 - 0.16 * np.cos(ecc))) < 1e-5
    # relativistic term is large here: F e sqrtA sin E up to ~390 ns
    assert np.abs(st.clk_s).max() > 3e-7


def test_median_and_unique_are_numpys():
    """ephemeris.median / unique (written out to avoid numpy.ma's first-call import) give
    numpy's values bit for bit: odd and even sizes, ties, NaN, strings, integers."""
    from deepnav.gnss.ephemeris import median, unique
    rng = np.random.default_rng(7)
    for n in list(range(1, 25)) + [421, 1000]:
        a = rng.normal(size=n) * 10.0 ** rng.integers(-9, 9)
        for b in (a, np.round(a), np.r_[a, np.nan]):
            m, ref = median(b), float(np.median(b))
            assert m == ref or (np.isnan(m) and np.isnan(ref))
            u, v = unique(b), np.unique(b)
            assert u.dtype == v.dtype and np.array_equal(u, v, equal_nan=True)
        for b in (rng.integers(0, 4, n), np.array(list("GECGGC"[: n % 6 + 1]))):
            u, v = unique(b), np.unique(b)
            assert u.dtype == v.dtype and np.array_equal(u, v)


def test_sat_clock_is_sat_states_clock(brdc):
    """NavigationData.sat_clock (SPP's first transmit-time pass) gives sat_state's clock
    bit for bit: GPS over the day and beyond its coverage (NaN), the systems of the
    multi-GNSS file, both the run-per-record and the gathered evaluation."""
    navs = [(brdc, WEEK, DAY0 + np.arange(-7200.0, 93600.0, 30.0), brdc.satellites())]
    if (MGX / "BRDM00DLR_S_20230730000_01D_MN.rnx").exists():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EphemerisScreeningWarning)
            mg = read_rinex_nav(MGX / "BRDM00DLR_S_20230730000_01D_MN.rnx")
        navs.append((mg, 2253, 172800.0 + np.arange(0.0, 86400.0, 30.0), mg.satellites()))
    for nav, week, sow, sats in navs:
        for sat in sats:
            for t in (sow, sow[::97]):                    # long runs / gathered rows
                a = nav.sat_clock(sat, week, t)
                b = nav.sat_state(sat, week, t).clk_s
                assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), sat
    assert np.isnan(brdc.sat_clock("G05", WEEK, [DAY0 - 86400.0 * 3]))[0]
