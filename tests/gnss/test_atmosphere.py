"""Atmosphere: Klobuchar against a hand evaluation of IS-GPS-200 20.3.3.5.2.5,
the vehicle-height scaling, Saastamoinen and Niell known values and limits."""
from __future__ import annotations

import math

import numpy as np
import pytest

from deepnav.constants import F_L1, F_L2
from deepnav.gnss.atmosphere import (
    iono_delay_m,
    iono_fraction_above,
    klobuchar_delay_m,
    klobuchar_delay_s,
    niell_mapping,
    saastamoinen_zenith,
    standard_atmosphere,
    tropo_delay_m,
)

ALPHA = (1.118e-08, 1.490e-08, -5.960e-08, -5.960e-08)   # station 0759 header, 2005-04-02
BETA = (8.806e+04, 1.638e+04, -1.966e+05, -1.311e+05)
D = math.pi / 180.0


def _klobuchar_by_hand(lat_deg, lon_deg, az_deg, el_deg, tow):
    """Step-by-step scalar evaluation in semicircles, written from the ICD text."""
    E = el_deg / 180.0
    psi = 0.0137 / (E + 0.11) - 0.022
    phi_i = lat_deg / 180.0 + psi * math.cos(az_deg * D)
    phi_i = max(-0.416, min(0.416, phi_i))
    lam_i = lon_deg / 180.0 + psi * math.sin(az_deg * D) / math.cos(phi_i * math.pi)
    phi_m = phi_i + 0.064 * math.cos((lam_i - 1.617) * math.pi)
    t = (4.32e4 * lam_i + tow) % 86400.0
    F = 1.0 + 16.0 * (0.53 - E) ** 3
    amp = sum(a * phi_m ** n for n, a in enumerate(ALPHA))
    amp = max(amp, 0.0)
    per = sum(b * phi_m ** n for n, b in enumerate(BETA))
    per = max(per, 72000.0)
    x = 2.0 * math.pi * (t - 50400.0) / per
    if abs(x) < 1.57:
        return F * (5e-9 + amp * (1.0 - x * x / 2.0 + x ** 4 / 24.0))
    return F * 5e-9


@pytest.mark.parametrize("lat,lon,az,el,tow", [
    (35.7, 139.5, 120.0, 30.0, 518400.0 + 5 * 3600),   # Japan, 05 UT (14:20 local)
    (40.0, -100.0, 0.0, 90.0, 74400.0),                 # local 14:00 exactly at zenith
    (-33.9, 18.4, 270.0, 10.0, 43200.0),
    (78.0, 15.0, 45.0, 5.0, 12345.0),                   # pierce-point latitude clipped
    (10.0, 100.0, 180.0, 60.0, 0.0),                    # night
])
def test_klobuchar_matches_hand_evaluation(lat, lon, az, el, tow):
    got = float(klobuchar_delay_s(ALPHA, BETA, lat * D, lon * D, az * D, el * D, tow))
    assert got == pytest.approx(_klobuchar_by_hand(lat, lon, az, el, tow), rel=1e-12)


def test_klobuchar_night_floor_and_frequency_scaling():
    # at zenith, night: F * 5 ns with F = 1 + 16 (0.03)^3
    night = float(klobuchar_delay_s(ALPHA, BETA, 0.0, 0.0, 0.0, math.pi / 2, 0.0))
    assert night == pytest.approx((1.0 + 16.0 * 0.03 ** 3) * 5e-9, rel=1e-12)
    m1 = float(klobuchar_delay_m(ALPHA, BETA, 0.6, 2.4, 1.0, 0.5, 20000.0))
    m2 = float(klobuchar_delay_m(ALPHA, BETA, 0.6, 2.4, 1.0, 0.5, 20000.0, F_L2))
    assert m2 / m1 == pytest.approx((F_L1 / F_L2) ** 2)
    assert 1.0 < m1 < 30.0
    # afternoon maximum exceeds night; low elevation exceeds zenith (obliquity)
    day = float(klobuchar_delay_s(ALPHA, BETA, 0.7, 0.0, 0.0, math.pi / 2, 50400.0))
    low = float(klobuchar_delay_s(ALPHA, BETA, 0.7, 0.0, 0.0, 10 * D, 50400.0))
    assert day > 2 * night and low > 2.0 * day


def test_iono_fraction_above_vehicle():
    f = iono_fraction_above(np.array([0.0, 100e3, 350e3, 600e3, 999e3, 1000e3, 5e6]))
    assert f[0] > 0.999999
    assert f[2] == pytest.approx(1.0 - math.erfc(1.0 / math.sqrt(2.0)))   # 0.6827 above the peak
    assert np.all(np.diff(f) <= 0)
    assert f[5] == 0.0 and f[6] == 0.0
    full = float(klobuchar_delay_m(ALPHA, BETA, 0.6, 2.4, 1.0, 0.5, 20000.0))
    assert float(iono_delay_m(ALPHA, BETA, 0.6, 2.4, 0.0, 1.0, 0.5, 20000.0)) == pytest.approx(full)
    assert float(iono_delay_m(ALPHA, BETA, 0.6, 2.4, 2000e3, 1.0, 0.5, 20000.0)) == 0.0


def test_saastamoinen_known_values():
    zhd, zwd = saastamoinen_zenith(45 * D, 0.0)
    assert float(zhd) == pytest.approx(0.0022768 * 1013.25, abs=1e-9)       # 2.3070 m
    # standard atmosphere at sea level: 15 C, RH 0.7 -> e = 12.00 hPa, ZWD 0.1204 m
    P, T, e = standard_atmosphere(0.0)
    assert float(T) == 288.15 and float(P) == 1013.25
    assert float(e) == pytest.approx(12.004, abs=0.01)
    assert float(zwd) == pytest.approx(0.1204, abs=5e-4)
    # pressure at 5 km in the standard atmosphere: 540.2 hPa
    assert float(standard_atmosphere(5000.0)[0]) == pytest.approx(540.2, abs=0.5)


def test_tropo_decays_with_height_and_vanishes_above_50km():
    h = np.array([0.0, 2e3, 5e3, 10.999e3, 11.001e3, 20e3, 40e3, 49.9e3, 50.1e3, 300e3])
    z = tropo_delay_m(0.7, h, math.pi / 2)
    assert np.all(np.diff(z) <= 0)
    assert abs(z[3] - z[4]) < 1e-3          # continuous at the tropopause
    assert z[5] == pytest.approx(z[4] * math.exp(-9e3 / 6341.6), rel=1e-3)
    assert 0.0 < z[7] < 0.01 and z[8] == 0.0 and z[9] == 0.0


def test_niell_mapping_known_values():
    mh, mw = niell_mapping(math.pi / 2, 45 * D, 0.0, 28.0)
    assert float(mh) == pytest.approx(1.0, abs=1e-12) and float(mw) == pytest.approx(1.0, abs=1e-12)
    mh5, mw5 = niell_mapping(5 * D, 45 * D, 0.0, 28.0)
    assert 10.0 < float(mh5) < 10.3 and 10.5 < float(mw5) < 10.9   # Niell (1996): ~10.15, ~10.75
    mh30, _ = niell_mapping(30 * D, 45 * D, 0.0, 28.0)
    assert float(mh30) == pytest.approx(2.0, rel=0.01)
    # seasonal term: opposite sign in the two hemispheres; none at the equator band
    n = float(niell_mapping(5 * D, 60 * D, 0.0, 28.0)[0])
    s = float(niell_mapping(5 * D, -60 * D, 0.0, 28.0)[0])
    assert n != s
    assert float(niell_mapping(5 * D, 10 * D, 0.0, 28.0)[0]) == float(niell_mapping(5 * D, 10 * D, 0.0, 200.0)[0])
    # the sine variant is 1/sin(el)
    zhd, zwd = saastamoinen_zenith(0.3, 100.0)
    assert float(tropo_delay_m(0.3, 100.0, 20 * D, mapping="sine")) == pytest.approx(
        float(zhd + zwd) / math.sin(20 * D))
    with pytest.raises(ValueError, match="mapping"):
        tropo_delay_m(0.3, 0.0, 0.5, mapping="gmf")
