"""Ionospheric and tropospheric group delays (m) on a GNSS signal, for any vehicle height.

All functions are vectorized (NumPy broadcasting), take angles in rad, heights in m
above the WGS-84 ellipsoid, and return the **delay of the code** (pseudorange grows
by the returned value; the carrier phase is advanced by the ionospheric part).

Ionosphere: Klobuchar (IS-GPS-200, 20.3.3.5.2.5)
------------------------------------------------
In semicircles (sc), elevation ``E``, azimuth ``A`` (rad), user ``phi_u, lam_u``::

    psi   = 0.0137 / (E + 0.11) - 0.022                    (Earth-centred angle, sc)
    phi_i = clip(phi_u + psi cos A, -0.416, 0.416)         (pierce point, shell 350 km)
    lam_i = lam_u + psi sin A / cos(phi_i)
    phi_m = phi_i + 0.064 cos(lam_i - 1.617)               (geomagnetic latitude)
    t     = 4.32e4 lam_i + t_gps   (mod 86400 s)           (local time)
    F     = 1 + 16 (0.53 - E)^3                            (obliquity)
    AMP   = max(0, sum alpha_n phi_m^n),  PER = max(72000, sum beta_n phi_m^n)
    x     = 2 pi (t - 50400) / PER
    T_iono = F [5e-9 + AMP (1 - x^2/2 + x^4/24)]  if |x| < 1.57,   F 5e-9 otherwise  (s)

``I = c T_iono`` on L1; another frequency f scales by ``(F_L1/f)^2``.

Ionosphere: BeiDou Klobuchar (BDS-SIS-ICD-B1I-3.0, 5.2.4.7)
------------------------------------------------------------
Eight BDSA/BDSB coefficients, geographic (not geomagnetic) pierce latitude, shell
``h = 375 km``, Earth radius ``R = 6378 km``, BDT seconds of day ``t_E``::

    psi   = pi/2 - E - asin(R/(R+h) cos E)                 (rad)
    phi_M = asin(sin phi_u cos psi + cos phi_u sin psi cos A)
    lam_M = lam_u + asin(sin psi sin A / cos phi_M)
    t     = (t_E + 43200 lam_M / pi)  mod 86400
    A2    = max(0, sum alpha_n |phi_M/pi|^n),   A4 = clip(sum beta_n |phi_M/pi|^n, 72000, 172800)
    I_z   = 5e-9 + A2 cos(2 pi (t - 50400) / A4)  if |t - 50400| < A4/4,  else 5e-9   (s)
    T_iono(B1I) = I_z / sqrt(1 - (R/(R+h) cos E)^2)

(:func:`bds_klobuchar_delay_s`; scaled to another carrier by ``(F_B1I/f)^2``.)

**Vehicles above the ground (documented model).** Klobuchar describes the total
slant electron content seen from the ground. For a receiver at height ``h`` only the
electrons *above* it delay the signal. The vertical electron density is modelled as
a Chapman layer, peak height ``h_m = 350 km`` (the Klobuchar shell), scale height
``H = 70 km``::

    N(z) = N_m exp(0.5 (1 - z - e^-z)),     z = (h - h_m) / H

whose integral from below gives the closed form fraction of the content below ``h``::

    F_below(h) = erfc(exp(-z/2) / sqrt(2))

(0 on the ground, 0.32 at the peak, 0.99 at 1000 km). The delay applied is
``I(h) = (1 - F_below(h)) I_Klobuchar`` with the ground obliquity factor and pierce
point kept (an approximation: for a vehicle above the shell the true slant geometry
differs; the residual content above 1000 km, the plasmasphere, is ignored and the
delay is set to zero above ``h_zero = 1000 km``).

Troposphere: Saastamoinen with a standard atmosphere
----------------------------------------------------
Standard atmosphere up to the tropopause ``h_t = 11 km`` (ICAO), relative humidity
``RH`` (default 0.7 at sea level, as in common SPP practice)::

    P = 1013.25 (1 - 2.2557e-5 h)^5.2568 hPa,   T = 288.15 - 0.0065 h K
    e = RH 6.108 exp((17.15 T - 4684) / (T - 38.45)) hPa   (water vapour pressure)
    ZHD = 0.0022768 P / (1 - 0.00266 cos 2 phi - 0.00028 h_km)   m   (Saastamoinen 1972)
    ZWD = 0.002277 (1255 / T + 0.05) e   m

Above the tropopause the atmosphere is taken isothermal (216.65 K): the hydrostatic
delay decays as ``exp(-(h - h_t)/H_s)`` with ``H_s = R T / g = 6.34 km``, the wet
delay is zero (humidity is also tapered as ``exp(-h/2 km)`` below h_t), and both
are set to zero above ``h_max = 50 km`` (the hydrostatic remainder there is
< 1 cm in the zenith). Slant delay ``T = ZHD m_h(el) + ZWD m_w(el)`` with

* ``mapping='niell'``: Niell (1996) hydrostatic (with the seasonal term and the
  height correction) and wet continued fractions
  ``m(el) = (1 + a/(1 + b/(1 + c))) / (sin el + a/(sin el + b/(sin el + c)))``;
* ``mapping='sine'``: ``m = 1 / sin(el)`` for both parts.

Elevations below ``el_min = 2 deg`` are clamped (negative elevations of a vehicle in
the air would need ray tracing; the visibility mask removes them in practice).
"""
from __future__ import annotations

import math

import numpy as np

from ..constants import C_LIGHT, F_L1

_erfc = np.vectorize(math.erfc, otypes=[float])   # scipy.special costs ~0.2 s to import

__all__ = [
    "bds_klobuchar_delay_s", "iono_obliquity", "klobuchar_delay_s", "klobuchar_delay_m", "iono_fraction_above", "iono_delay_m",
    "standard_atmosphere", "saastamoinen_zenith", "niell_mapping", "tropo_delay_m",
    "IONO_SHELL_M", "IONO_SCALE_M", "IONO_ZERO_M", "TROPO_TOP_M",
]

IONO_SHELL_M = 350e3       # Chapman peak height = Klobuchar shell height (m)
IONO_SCALE_M = 70e3        # Chapman scale height (m)
IONO_ZERO_M = 1000e3       # above this height no ionospheric delay (m)
TROPOPAUSE_M = 11e3        # ICAO standard atmosphere tropopause (m)
STRAT_SCALE_M = 287.05287 * 216.65 / 9.80665   # isothermal scale height above 11 km (m)
WET_SCALE_M = 2e3          # humidity taper scale height (m)
TROPO_TOP_M = 50e3         # above this height no tropospheric delay (m)
EL_MIN_TROPO = np.deg2rad(2.0)


# ---------------------------------------------------------------------------- ionosphere
def klobuchar_delay_s(alpha, beta, lat, lon, az, el, tow):
    """Klobuchar L1 ionospheric delay (s) per IS-GPS-200 20.3.3.5.2.5 (see module doc).

    alpha, beta: (4,) broadcast coefficients (s, s/sc, s/sc^2, s/sc^3; s, ...);
    lat, lon (rad) of the user; az, el (rad) of the satellite; tow GPS seconds of week.
    """
    alpha = np.asarray(alpha, dtype=float)
    beta = np.asarray(beta, dtype=float)
    lat, lon, az, el, tow = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                                  for v in (lat, lon, az, el, tow)))
    E = np.maximum(el, 0.0) / np.pi                      # sc
    psi = 0.0137 / (E + 0.11) - 0.022
    phi_i = np.clip(lat / np.pi + psi * np.cos(az), -0.416, 0.416)
    lam_i = lon / np.pi + psi * np.sin(az) / np.cos(phi_i * np.pi)
    phi_m = phi_i + 0.064 * np.cos((lam_i - 1.617) * np.pi)
    t = np.mod(4.32e4 * lam_i + tow, 86400.0)
    F = 1.0 + 16.0 * (0.53 - E) ** 3
    amp = alpha[0] + phi_m * (alpha[1] + phi_m * (alpha[2] + phi_m * alpha[3]))
    amp = np.maximum(amp, 0.0)
    per = beta[0] + phi_m * (beta[1] + phi_m * (beta[2] + phi_m * beta[3]))
    per = np.maximum(per, 72000.0)
    x = 2.0 * np.pi * (t - 50400.0) / per
    x2 = x * x
    day = F * (5e-9 + amp * (1.0 - x2 / 2.0 + x2 * x2 / 24.0))
    return np.where(np.abs(x) < 1.57, day, F * 5e-9)


_BDS_R = 6378e3
_BDS_H = 375e3


def iono_obliquity(el, shell_m: float = _BDS_H, radius_m: float = _BDS_R):
    """Single-layer slant factor ``1 / sqrt(1 - (R/(R+h) cos el)^2)`` (el rad)."""
    c = radius_m / (radius_m + shell_m) * np.cos(np.maximum(np.asarray(el, dtype=float), 0.0))
    return 1.0 / np.sqrt(1.0 - c * c)


def bds_klobuchar_delay_s(alpha, beta, lat, lon, az, el, t_bdt_sow):
    """BeiDou Klobuchar B1I ionospheric delay (s), BDS-SIS-ICD-B1I-3.0 5.2.4.7 (module doc).

    alpha, beta (4,) BDSA/BDSB (s, s/sc, ...); lat, lon (rad) user; az, el (rad);
    t_bdt_sow BDT seconds of week (``GPST - 14 s``)."""
    alpha = np.asarray(alpha, dtype=float)
    beta = np.asarray(beta, dtype=float)
    lat, lon, az, el, t = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                                for v in (lat, lon, az, el, t_bdt_sow)))
    el = np.maximum(el, 0.0)
    k = _BDS_R / (_BDS_R + _BDS_H) * np.cos(el)
    psi = 0.5 * np.pi - el - np.arcsin(k)
    phi_m = np.arcsin(np.clip(np.sin(lat) * np.cos(psi) + np.cos(lat) * np.sin(psi) * np.cos(az),
                              -1.0, 1.0))
    lam_m = lon + np.arcsin(np.clip(np.sin(psi) * np.sin(az) / np.cos(phi_m), -1.0, 1.0))
    tl = np.mod(np.mod(t, 86400.0) + 43200.0 * lam_m / np.pi, 86400.0)
    x = np.abs(phi_m / np.pi)
    a2 = np.maximum(alpha[0] + x * (alpha[1] + x * (alpha[2] + x * alpha[3])), 0.0)
    a4 = np.clip(beta[0] + x * (beta[1] + x * (beta[2] + x * beta[3])), 72000.0, 172800.0)
    dt = tl - 50400.0
    iz = np.where(np.abs(dt) < a4 / 4.0, 5e-9 + a2 * np.cos(2.0 * np.pi * dt / a4), 5e-9)
    return iz / np.sqrt(1.0 - k * k)


def klobuchar_delay_m(alpha, beta, lat, lon, az, el, tow, freq_hz: float = F_L1):
    """Klobuchar delay in metres at carrier ``freq_hz`` (scaled by (F_L1/f)^2)."""
    return C_LIGHT * klobuchar_delay_s(alpha, beta, lat, lon, az, el, tow) * (F_L1 / freq_hz) ** 2


def iono_fraction_above(h):
    """Fraction of the vertical electron content above height h (m): Chapman layer,
    ``1 - erfc(exp(-z/2)/sqrt 2)``, ``z = (h - 350 km)/70 km``; 0 above 1000 km."""
    h = np.asarray(h, dtype=float)
    z = (h - IONO_SHELL_M) / IONO_SCALE_M
    below = _erfc(np.exp(-0.5 * np.minimum(z, 50.0)) / np.sqrt(2.0))
    return np.where(h >= IONO_ZERO_M, 0.0, 1.0 - below)


def iono_delay_m(alpha, beta, lat, lon, h, az, el, tow, freq_hz: float = F_L1):
    """Ionospheric code delay (m) for a receiver at height h: Klobuchar times
    :func:`iono_fraction_above` (module doc, "documented model")."""
    return klobuchar_delay_m(alpha, beta, lat, lon, az, el, tow, freq_hz) * iono_fraction_above(h)


# ---------------------------------------------------------------------------- troposphere
def standard_atmosphere(h, rh0: float = 0.7):
    """(P hPa, T K, e hPa) of the standard atmosphere at height h (m), see module doc.
    Valid formulae up to the tropopause; above it P decays isothermally, e = 0."""
    h = np.asarray(h, dtype=float)
    hc = np.clip(h, -500.0, TROPOPAUSE_M)
    P = 1013.25 * (1.0 - 2.2557e-5 * hc) ** 5.2568
    P = P * np.exp(-np.maximum(h - TROPOPAUSE_M, 0.0) / STRAT_SCALE_M)
    T = 288.15 - 0.0065 * hc
    rh = rh0 * np.exp(-np.maximum(hc, 0.0) / WET_SCALE_M)
    e = rh * 6.108 * np.exp((17.15 * T - 4684.0) / (T - 38.45))
    e = np.where(h > TROPOPAUSE_M, 0.0, e)
    return P, T, e


def saastamoinen_zenith(lat, h, rh0: float = 0.7):
    """(ZHD, ZWD) zenith delays (m) at geodetic latitude lat (rad), height h (m);
    zero above 50 km."""
    lat = np.asarray(lat, dtype=float)
    h = np.asarray(h, dtype=float)
    P, T, e = standard_atmosphere(h, rh0)
    hk = np.clip(h, -500.0, TROPOPAUSE_M) / 1e3
    zhd = 0.0022768 * P / (1.0 - 0.00266 * np.cos(2.0 * lat) - 0.00028 * hk)
    zwd = 0.002277 * (1255.0 / T + 0.05) * e
    top = h > TROPO_TOP_M
    return np.where(top, 0.0, zhd), np.where(top, 0.0, zwd)


_NMF_LAT = np.array([15.0, 30.0, 45.0, 60.0, 75.0])
# Niell (1996) Table 3: hydrostatic average a, b, c; amplitude a, b, c; wet a, b, c
_NMF = np.array([
    [1.2769934e-3, 1.2683230e-3, 1.2465397e-3, 1.2196049e-3, 1.2045996e-3],
    [2.9153695e-3, 2.9152299e-3, 2.9288445e-3, 2.9022565e-3, 2.9024912e-3],
    [62.610505e-3, 62.837393e-3, 63.721774e-3, 63.824265e-3, 64.258455e-3],
    [0.0, 1.2709626e-5, 2.6523662e-5, 3.4000452e-5, 4.1202191e-5],
    [0.0, 2.1414979e-5, 3.0160779e-5, 7.2562722e-5, 11.723375e-5],
    [0.0, 9.0128400e-5, 4.3497037e-5, 84.795348e-5, 170.37206e-5],
    [5.8021897e-4, 5.6794847e-4, 5.8118019e-4, 5.9727542e-4, 6.1641693e-4],
    [1.4275268e-3, 1.5138625e-3, 1.4572752e-3, 1.5007428e-3, 1.7599082e-3],
    [4.3472961e-2, 4.6729510e-2, 4.3908931e-2, 4.4626982e-2, 5.4736038e-2],
])
_NMF_HT = (2.53e-5, 5.49e-3, 1.14e-3)


def _cfrac(s, a, b, c):
    return (1.0 + a / (1.0 + b / (1.0 + c))) / (s + a / (s + b / (s + c)))


def niell_mapping(el, lat, h, doy):
    """Niell (1996) hydrostatic and wet mapping functions ``(m_h, m_w)``.

    el, lat (rad); h (m, height correction, clamped to [0, 11 km]); doy day of year
    (fractional allowed). Seasonal phase ``cos(2 pi (doy - 28)/365.25)``, shifted by
    half a year in the southern hemisphere; coefficients interpolated linearly in
    |lat| between 15 and 75 deg (constant outside).
    """
    lat0 = np.asarray(lat, dtype=float)
    el, lat, h, doy = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (el, lat0, h, doy)))
    # the latitude coefficients at lat's own shape (one per epoch, not per satellite), then
    # broadcast: the same numbers, element by element, for a twelfth of the interpolations
    alat = np.abs(np.rad2deg(lat0))
    coef = [np.broadcast_to(np.interp(alat, _NMF_LAT, row), el.shape) for row in _NMF]
    phase = np.cos(2.0 * np.pi * (doy - 28.0) / 365.25 + np.where(lat < 0.0, np.pi, 0.0))
    ah = [coef[i] - coef[i + 3] * phase for i in range(3)]
    s = np.sin(np.maximum(el, EL_MIN_TROPO))
    mh = _cfrac(s, *ah)
    hk = np.clip(h, 0.0, TROPOPAUSE_M) / 1e3
    mh = mh + (1.0 / s - _cfrac(s, *_NMF_HT)) * hk
    mw = _cfrac(s, coef[6], coef[7], coef[8])
    return mh, mw


def tropo_delay_m(lat, h, el, doy=180.0, mapping: str = "niell", rh0: float = 0.7):
    """Slant tropospheric delay (m): ``ZHD m_h + ZWD m_w`` (see module doc).

    lat (rad), h (m), el (rad), doy day of year (Niell seasonal term);
    mapping 'niell' or 'sine'.
    """
    zhd, zwd = saastamoinen_zenith(lat, h, rh0)
    if mapping == "niell":
        mh, mw = niell_mapping(el, lat, h, doy)
    elif mapping == "sine":
        mh = mw = 1.0 / np.sin(np.maximum(np.asarray(el, dtype=float), EL_MIN_TROPO))
    else:
        raise ValueError(f"tropo mapping {mapping!r}: expected 'niell' or 'sine'")
    return zhd * mh + zwd * mw
