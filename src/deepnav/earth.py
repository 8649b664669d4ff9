"""WGS-84 Earth: geodetic <-> ECEF, local-level frames, gravity.

Frames
------
* ``e`` (ECEF): WGS-84, z along the mean spin axis, x through (0 N, 0 E).
* ``n`` local level, **NED** (north, east, down) at geodetic latitude ``lat`` and
  longitude ``lon``; ENU is also provided. ``C_en`` takes NED coordinates to ECEF.

Gravity model
-------------
Gravitation (mass attraction only, what an inertial mechanization needs) from
the WGS-84 normal potential truncated at J6 (even zonal harmonics of the level
ellipsoid)::

    V(r, u) = GM/r * [1 - sum_{n=2,4,6} J_n (a/r)^n P_n(u)],   u = z/r = sin(geocentric lat)

    grad V = -GM/r^2 r_hat
             + sum_n GM J_n a^n / r^(n+2) * [((n+1) P_n(u) + u P_n'(u)) r_hat - P_n'(u) z_hat]

The field is symmetric about the spin axis, so the same expression holds in
any frame whose z axis is the spin axis (ECEF or the ECI of :mod:`deepnav.frames`).
Gravity (``g = gravitation - w x (w x r)``) in ECEF adds the centrifugal term.
At the ellipsoid surface this reproduces Somigliana's normal gravity (equator
9.7803253359, pole 9.8321849378 m/s^2) to about 1e-7 m/s^2, which the tests check.
"""
from __future__ import annotations

import numpy as np

from .constants import GAMMA_EQ, J2, J4, J6, OMEGA_E, SOMIGLIANA_K, WGS84_A, WGS84_B, WGS84_E2, WGS84_F, WGS84_GM

__all__ = [
    "geodetic_to_ecef", "ecef_to_geodetic", "dcm_en_ned", "dcm_en_enu", "normal_gravity",
    "gravitation", "gravity_ecef", "gravitation_nb", "radii_of_curvature",  # noqa: F822 (module __getattr__)
]


def geodetic_to_ecef(lat, lon, h):
    """Geodetic latitude, longitude (rad) and ellipsoidal height (m) -> ``r_e`` (...,3) m.

    ``N = a / sqrt(1 - e^2 sin^2 lat)``;
    ``r_e = [(N+h) cos lat cos lon, (N+h) cos lat sin lon, (N(1-e^2)+h) sin lat]``.
    """
    lat, lon, h = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (lat, lon, h)))
    sl = np.sin(lat)
    N = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    cl = np.cos(lat)
    return np.stack([(N + h) * cl * np.cos(lon), (N + h) * cl * np.sin(lon),
                     (N * (1.0 - WGS84_E2) + h) * sl], axis=-1)


def ecef_to_geodetic(r_e):
    """``r_e`` (...,3) m -> (lat, lon, h) rad, rad, m.

    Bowring's initial value followed by Newton-type fixed-point iterations on
    latitude; converges to < 1e-12 rad (sub-micrometre) from the Earth's
    centre region excluded (|r| > 1 km) out to beyond GEO.
    """
    r_e = np.asarray(r_e, dtype=float)
    x, y, z = r_e[..., 0], r_e[..., 1], r_e[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    # Bowring initial guess
    th = np.arctan2(z * WGS84_A, p * WGS84_B)
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    lat = np.arctan2(z + ep2 * WGS84_B * np.sin(th) ** 3, p - WGS84_E2 * WGS84_A * np.cos(th) ** 3)
    for _ in range(4):
        sl = np.sin(lat)
        N = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
        lat = np.arctan2(z + WGS84_E2 * N * sl, p)
    sl, cl = np.sin(lat), np.cos(lat)
    N = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    # height formula stable at all latitudes
    h = p * cl + z * sl - N * (1.0 - WGS84_E2 * sl * sl)
    return lat, lon, h


def radii_of_curvature(lat):
    """Meridian ``R_N`` (north-south) and prime-vertical ``R_E`` radii (m)."""
    sl2 = np.sin(lat) ** 2
    den = 1.0 - WGS84_E2 * sl2
    return WGS84_A * (1.0 - WGS84_E2) / den ** 1.5, WGS84_A / np.sqrt(den)


def dcm_en_ned(lat, lon):
    """``C_en``: NED -> ECEF. Columns are north, east, down resolved in ECEF."""
    lat = np.asarray(lat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    sL, cL, sl, cl = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    z = np.zeros_like(sL * sl)
    return np.stack([
        np.stack([-sL * cl, -sl + z, -cL * cl], -1),
        np.stack([-sL * sl, cl + z, -cL * sl], -1),
        np.stack([cL + z, z, -sL + z], -1),
    ], -2)


def dcm_en_enu(lat, lon):
    """``C_e,enu``: ENU -> ECEF. Columns are east, north, up resolved in ECEF."""
    C = dcm_en_ned(lat, lon)
    return np.stack([C[..., :, 1], C[..., :, 0], -C[..., :, 2]], axis=-1)


def normal_gravity(lat, h=0.0):
    """Magnitude of WGS-84 normal gravity (m/s^2), Somigliana with the 2nd-order height term.

    ``g0(lat) = g_e (1 + k sin^2 lat) / sqrt(1 - e^2 sin^2 lat)`` (NIMA TR8350.2 eq. 4-1);
    ``g(h) = g0 [1 - 2/a (1 + f + m - 2 f sin^2 lat) h + 3 h^2 / a^2]`` (eq. 4-3),
    ``m = w^2 a^2 b / GM``.
    """
    lat = np.asarray(lat, dtype=float)
    h = np.asarray(h, dtype=float)
    s2 = np.sin(lat) ** 2
    g0 = GAMMA_EQ * (1.0 + SOMIGLIANA_K * s2) / np.sqrt(1.0 - WGS84_E2 * s2)
    m = OMEGA_E ** 2 * WGS84_A ** 2 * WGS84_B / WGS84_GM
    return g0 * (1.0 - 2.0 / WGS84_A * (1.0 + WGS84_F + m - 2.0 * WGS84_F * s2) * h
                 + 3.0 * h * h / WGS84_A ** 2)


def _legendre(u):
    """P_n(u) and P_n'(u) for n = 2, 4, 6."""
    u2 = u * u
    P2 = 1.5 * u2 - 0.5
    dP2 = 3.0 * u
    P4 = (35.0 * u2 * u2 - 30.0 * u2 + 3.0) / 8.0
    dP4 = (140.0 * u2 * u - 60.0 * u) / 8.0
    P6 = (231.0 * u2 ** 3 - 315.0 * u2 * u2 + 105.0 * u2 - 5.0) / 16.0
    dP6 = (1386.0 * u2 * u2 * u - 1260.0 * u2 * u + 210.0 * u) / 16.0
    return (P2, dP2), (P4, dP4), (P6, dP6)


def gravitation(r):
    """Gravitational acceleration (...,3) m/s^2 at ``r`` (...,3) m, in ECEF or the ECI of
    :mod:`deepnav.frames` (any frame with z on the spin axis). Equation in the module doc."""
    r = np.asarray(r, dtype=float)
    rn = np.linalg.norm(r, axis=-1)
    rhat = r / rn[..., None]
    u = rhat[..., 2]
    radial = -WGS84_GM / rn ** 2
    axial = np.zeros_like(rn)
    for (Pn, dPn), n, Jn in zip(_legendre(u), (2, 4, 6), (J2, J4, J6)):
        k = WGS84_GM * Jn * WGS84_A ** n / rn ** (n + 2)
        radial = radial + k * ((n + 1) * Pn + u * dPn)
        axial = axial - k * dPn
    g = radial[..., None] * rhat
    g[..., 2] += axial
    return g


def gravity_ecef(r_e):
    """Gravity (gravitation + centrifugal) in ECEF: ``g_e = G(r_e) - w_ie x (w_ie x r_e)``.

    With ``w_ie_e = [0, 0, OMEGA_E]`` the centrifugal term is ``OMEGA_E^2 [x, y, 0]``.
    """
    r_e = np.asarray(r_e, dtype=float)
    g = gravitation(r_e)
    g[..., 0] += OMEGA_E ** 2 * r_e[..., 0]
    g[..., 1] += OMEGA_E ** 2 * r_e[..., 1]
    return g


def __getattr__(name):
    # the numba kernel lives in deepnav._earth_nb: importing numba (~0.2 s) is left to the
    # kernels that call it, so `deepnav spp` and the readers do not pay it
    if name == "gravitation_nb":
        from ._earth_nb import gravitation_nb
        return gravitation_nb
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
