"""Nominal constellations: geometry against the published design (radii, periods,
plane spacing, inclination, GEO longitudes, IGSO crossing) and GPS coverage."""
from __future__ import annotations

import math

import numpy as np
import pytest

from deepnav.constants import OMEGA_E_BDS, OMEGA_E_GPS, WGS84_A, WGS84_E2
from deepnav.gnss.constellation import GPS_SLOTS, default_constellation

WEEK, SOW = 2300, 200000.0
T_SID = 2.0 * math.pi / OMEGA_E_GPS          # sidereal day of the ICD Earth rate, s


@pytest.fixture(scope="module")
def nav():
    return default_constellation(WEEK, SOW)


def _eci(pos_e, vel_e, dt, we):
    """ECEF -> an inertial frame aligned with ECEF at the reference epoch (dt = 0)."""
    a = we * dt
    c, s = np.cos(a), np.sin(a)
    x, y = c * pos_e[:, 0] - s * pos_e[:, 1], s * pos_e[:, 0] + c * pos_e[:, 1]
    r = np.stack([x, y, pos_e[:, 2]], axis=1)
    v_e = vel_e + np.cross([0.0, 0.0, we], pos_e)
    vx, vy = c * v_e[:, 0] - s * v_e[:, 1], s * v_e[:, 0] + c * v_e[:, 1]
    return r, np.stack([vx, vy, v_e[:, 2]], axis=1)


def test_satellites_and_health(nav):
    sats = nav.satellites()
    assert sum(s.startswith("G") for s in sats) == 24
    assert sum(s.startswith("C") for s in sats) == 30
    assert np.all(nav.usable)
    assert len(GPS_SLOTS) == 24


def test_radii(nav):
    t = SOW + np.array([0.0, 3600.0, 43200.0])
    for sat, r0 in [("G01", 26559.7e3), ("G24", 26559.7e3), ("C19", WGS84_A + 21528e3),
                    ("C42", WGS84_A + 21528e3), ("C01", 42164.17e3), ("C07", 42164.17e3)]:
        r = np.linalg.norm(nav.sat_state(sat, WEEK, t).pos_e, axis=1)
        np.testing.assert_allclose(r, r0, atol=20.0)


def test_gps_period_is_half_a_sidereal_day(nav):
    t = SOW + np.array([0.0, 0.5 * T_SID, T_SID])
    for sat in ["G01", "G13"]:
        st = nav.sat_state(sat, WEEK, t)
        r_i, _ = _eci(st.pos_e, st.vel_e, t - SOW, OMEGA_E_GPS)
        assert np.linalg.norm(r_i[1] - r_i[0]) < 1.0        # inertial period T_sid / 2
        assert np.linalg.norm(st.pos_e[2] - st.pos_e[0]) < 1.0   # ground track repeats
        quarter = nav.sat_state(sat, WEEK, np.array([SOW + 0.25 * T_SID]))
        r_q, _ = _eci(quarter.pos_e, quarter.vel_e, np.array([0.25 * T_SID]), OMEGA_E_GPS)
        assert np.linalg.norm(r_q[0] + r_i[0]) < 1.0         # half a revolution later


def _planes(nav, prefix, ids, we):
    """(RAAN rad, inclination rad) from the inertial angular momentum of each satellite."""
    out = []
    for k in ids:
        st = nav.sat_state(f"{prefix}{k:02d}", WEEK, np.array([SOW]))
        r, v = _eci(st.pos_e, st.vel_e, np.zeros(1), we)
        h = np.cross(r[0], v[0])
        inc = math.acos(h[2] / np.linalg.norm(h))
        raan = math.atan2(h[0], -h[1])
        out.append((raan, inc))
    return np.array(out)


def test_gps_planes_spacing_and_inclination(nav):
    pl = _planes(nav, "G", range(1, 25), OMEGA_E_GPS)
    np.testing.assert_allclose(np.degrees(pl[:, 1]), 55.0, atol=1e-6)
    raan = np.degrees(pl[:, 0]).reshape(6, 4)
    assert np.ptp(raan, axis=1).max() < 1e-6                  # 4 slots per plane
    step = np.mod(np.diff(raan[:, 0]), 360.0)
    np.testing.assert_allclose(step, 60.0, atol=1e-6)         # planes A..F 60 deg apart


def test_gps_slot_arguments_of_latitude(nav):
    # relative phases within a plane are those of SPS PS Table 3.1-1
    t = np.array([SOW])
    for plane, base in [("A", 1), ("D", 13)]:
        u = []
        for k in range(4):
            st = nav.sat_state(f"G{base + k:02d}", WEEK, t)
            r, v = _eci(st.pos_e, st.vel_e, np.zeros(1), OMEGA_E_GPS)
            h = np.cross(r[0], v[0])
            n = np.cross([0, 0, 1.0], h)
            n /= np.linalg.norm(n)
            cu = np.dot(n, r[0]) / np.linalg.norm(r[0])
            su = np.dot(np.cross(h / np.linalg.norm(h), n), r[0]) / np.linalg.norm(r[0])
            u.append(math.degrees(math.atan2(su, cu)))
        tab = [GPS_SLOTS[f"{plane}{k + 1}"][1] for k in range(4)]
        got = np.mod(np.array(u) - u[0], 360.0)
        want = np.mod(np.array(tab) - tab[0], 360.0)
        np.testing.assert_allclose(got, want, atol=1e-6)


def _ecef_of(lat_deg, lon_deg):
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    p = np.stack([n * np.cos(lat) * np.cos(lon), n * np.cos(lat) * np.sin(lon),
                  n * (1.0 - WGS84_E2) * np.sin(lat)], axis=-1)
    up = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)
    return p, up


def test_gps_at_least_four_above_10_deg_everywhere(nav):
    lat, lon = np.meshgrid(np.arange(-90.0, 90.1, 7.5), np.arange(-180.0, 180.0, 7.5),
                           indexing="ij")
    site, up = _ecef_of(lat.ravel(), lon.ravel())
    times = SOW + np.arange(0.0, 86400.0, 3 * 3600.0 + 17.0)
    sats = np.stack([nav.sat_state(f"G{k:02d}", WEEK, times).pos_e for k in range(1, 25)])
    counts = []
    for ti in range(len(times)):
        los = sats[:, ti, None, :] - site[None, :, :]             # (24, G, 3)
        sin_el = np.einsum("sgk,gk->sg", los, up) / np.linalg.norm(los, axis=2)
        counts.append((sin_el > math.sin(math.radians(10.0))).sum(axis=0))
    counts = np.array(counts)
    assert counts.min() >= 4, counts.min()
    assert counts.mean() > 7.0                                 # typical 8-9 above 10 deg


def test_beidou_geo_longitudes_and_stationarity(nav):
    t = SOW + np.arange(0.0, 86400.0, 3600.0)
    for sat, lon0 in [("C01", 80.0), ("C02", 110.5), ("C03", 140.0)]:
        p = nav.sat_state(sat, WEEK, t).pos_e
        lon = np.degrees(np.arctan2(p[:, 1], p[:, 0]))
        lat = np.degrees(np.arcsin(p[:, 2] / np.linalg.norm(p, axis=1)))
        np.testing.assert_allclose(lon, lon0, atol=1e-6)
        np.testing.assert_allclose(lat, 0.0, atol=1e-6)


def test_beidou_igso_crossing_and_meo_walker(nav):
    # IGSO: inclination 55 deg, each crosses the equator northbound at 118 E
    t = SOW + np.arange(0.0, 86400.0, 60.0)
    for k in (6, 7, 8):
        p = nav.sat_state(f"C{k:02d}", WEEK, t).pos_e
        up = np.flatnonzero((p[:-1, 2] < 0) & (p[1:, 2] >= 0))
        assert len(up) == 1
        j = up[0]
        lon = np.degrees(np.arctan2(p[j, 1], p[j, 0]))
        assert abs(lon - 118.0) < 0.5
    pl = _planes(nav, "C", range(6, 9), OMEGA_E_BDS)
    np.testing.assert_allclose(np.degrees(pl[:, 1]), 55.0, atol=1e-6)
    # MEO Walker 24/3/1: three planes 120 deg apart, 8 satellites each, 55 deg
    pl = _planes(nav, "C", range(19, 43), OMEGA_E_BDS)
    np.testing.assert_allclose(np.degrees(pl[:, 1]), 55.0, atol=1e-6)
    raan = np.degrees(pl[:, 0]).reshape(3, 8)
    assert np.ptp(raan, axis=1).max() < 1e-6
    np.testing.assert_allclose(np.mod(np.diff(raan[:, 0]), 360.0), 120.0, atol=1e-6)
    # period 12 h 53 min (7 revolutions in 13 sidereal days)
    a = WGS84_A + 21528e3
    period = 2 * math.pi * math.sqrt(a ** 3 / 3.986004418e14)
    assert abs(period - (12 * 3600 + 53 * 60)) < 120.0


def test_downstream_unchanged_week_rollover():
    nav = default_constellation(WEEK, 604000.0, systems="G")
    a = nav.sat_state("G05", WEEK, np.array([604700.0]))
    b = nav.sat_state("G05", WEEK + 1, np.array([-100.0]))
    assert a.valid[0] and b.valid[0]
    np.testing.assert_allclose(a.pos_e, b.pos_e, atol=1e-6)
    assert a.clk_s[0] == 0.0 and a.tgd_s[0] == 0.0
    with pytest.raises(ValueError, match="no nominal constellation"):
        default_constellation(WEEK, 0.0, systems="R")


def test_galileo_walker_24_3_1():
    """Galileo nominal constellation against the OS SDD design (sec. 2.3.1): 24 satellites,
    a = 29 599.8 km, i = 56 deg, 3 planes 120 deg apart in RAAN, 8 slots 45 deg apart,
    ground track repeating after 17 revolutions in 10 sidereal days (checked in ECEF)."""
    from deepnav.constants import OMEGA_E_GAL
    nav = default_constellation(WEEK, SOW, systems="GEC", fit_interval_s=4 * 604800.0)
    sats = [s for s in nav.satellites() if s.startswith("E")]
    assert sats == [f"E{k:02d}" for k in range(1, 25)]
    t0 = np.array([SOW])
    st = {s: nav.sat_state(s, WEEK, t0) for s in sats}
    for s in sats:
        np.testing.assert_allclose(np.linalg.norm(st[s].pos_e[0]), 29_599.8e3, atol=20.0)
    # orbit normals from the inertial velocity: inclination and RAAN spacing
    normals = []
    for s in sats:
        r_i, v_i = _eci(st[s].pos_e, st[s].vel_e, np.zeros(1), OMEGA_E_GAL)
        h = np.cross(r_i[0], v_i[0])
        normals.append(h / np.linalg.norm(h))
    normals = np.array(normals)
    np.testing.assert_allclose(np.degrees(np.arccos(normals[:, 2])), 56.0, atol=1e-6)
    raan = np.degrees(np.arctan2(normals[:, 0], -normals[:, 1])) % 360.0
    planes = np.round(raan.reshape(3, 8), 6)
    assert np.all(np.ptp(planes, axis=1) < 1e-6)               # 8 satellites per plane
    d = np.diff(planes[:, 0]) % 360.0
    np.testing.assert_allclose(d, 120.0, atol=1e-6)
    # repeat ground track: 10 sidereal days of the Galileo Earth rate
    T10 = 10 * 2.0 * math.pi / OMEGA_E_GAL
    for s in ("E01", "E13"):
        a = nav.sat_state(s, WEEK, np.array([SOW, SOW + T10])).pos_e
        assert np.linalg.norm(a[1] - a[0]) < 5.0
    # GPS and BeiDou unchanged by asking for Galileo too
    ref = default_constellation(WEEK, SOW, systems="GC", fit_interval_s=4 * 604800.0)
    for s in ("G05", "C20"):
        np.testing.assert_array_equal(nav.sat_state(s, WEEK, t0).pos_e, ref.sat_state(s, WEEK, t0).pos_e)
