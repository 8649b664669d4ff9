"""Satellite visibility: elevation mask, Earth/atmosphere blockage, body-fixed antenna.

Geometry is pure (no noise). Positions in ECEF ``e`` (m) at one common instant, or
any frame as long as the inputs agree; ``u`` is the unit line of sight **satellite
minus receiver**.

Rules (:func:`visibility_flags`), each one a bit of the returned flag word:

* ``ABOVE_MASK``: elevation above the local geodetic horizon >= ``el_mask`` (used
  while the receiver is below ``space_height_m``; near the ground this is the usual
  mask);
* ``CLEAR_OF_EARTH``: the straight receiver-satellite segment stays higher than
  ``atmosphere_margin_m`` above the ellipsoid (grazing height, see
  :func:`grazing_height`); for a receiver above ``space_height_m`` this replaces the
  elevation mask, so satellites below the local horizon are tracked as long as the
  ray does not cross the Earth or the dense atmosphere (ionosphere/troposphere
  refraction of grazing rays is not modelled);
* ``IN_ANTENNA_FOV``: the off-boresight angle ``acos(u . b)`` is <= the antenna
  half-angle (``b`` the boresight resolved in the frame of ``u``,
  ``b = C_xb @ boresight_b`` for any frame x: l with C_lb, e with C_eb);
* ``VISIBLE`` = all applicable rules pass (and the ephemeris is valid, bit
  ``EPH_VALID``, set by the caller).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import DEG, WGS84_A, WGS84_B
from ..earth import dcm_en_enu, ecef_to_geodetic

__all__ = ["VisibilityConfig", "elevation_azimuth", "grazing_height", "off_boresight",
           "visibility_flags", "EPH_VALID", "ABOVE_MASK", "CLEAR_OF_EARTH",
           "IN_ANTENNA_FOV", "VISIBLE", "FLAG_DOC"]

EPH_VALID = 1
ABOVE_MASK = 2
CLEAR_OF_EARTH = 4
IN_ANTENNA_FOV = 8
VISIBLE = 16
FLAG_DOC = {EPH_VALID: "ephemeris valid", ABOVE_MASK: "elevation above the mask (or receiver in space)",
            CLEAR_OF_EARTH: "line of sight clear of Earth + atmosphere margin",
            IN_ANTENNA_FOV: "inside the antenna field of view", VISIBLE: "visible (all rules)"}


@dataclass(frozen=True)
class VisibilityConfig:
    """Visibility rules (angles in rad, heights in m).

    el_mask: elevation mask near the ground; space_height_m: receiver height above
    which the mask is replaced by the grazing-height rule; atmosphere_margin_m: the
    minimum grazing height of the ray above the ellipsoid; boresight_b: antenna
    boresight in body axes (None = omnidirectional); fov_half_angle: antenna
    half-angle (rad).
    """

    el_mask: float = 5.0 * DEG
    space_height_m: float = 80e3
    atmosphere_margin_m: float = 80e3
    boresight_b: tuple[float, float, float] | None = None
    fov_half_angle: float = 90.0 * DEG


def elevation_azimuth(r_rx_e, r_sat_e):
    """Elevation and azimuth (rad) of satellites seen from receivers, ECEF inputs (...,3).

    Local ENU at the receiver's geodetic latitude/longitude; azimuth from north,
    positive toward east, in [0, 2 pi)."""
    r_rx_e = np.asarray(r_rx_e, dtype=float)
    d = np.asarray(r_sat_e, dtype=float) - r_rx_e
    lat, lon, _ = ecef_to_geodetic(r_rx_e)
    C = dcm_en_enu(lat, lon)                  # ENU -> ECEF
    enu = np.einsum("...ji,...j->...i", C, d)  # C^T d
    el = np.arctan2(enu[..., 2], np.hypot(enu[..., 0], enu[..., 1]))
    az = np.mod(np.arctan2(enu[..., 0], enu[..., 1]), 2.0 * np.pi)
    return el, az


def grazing_height(r_rx_e, r_sat_e):
    """Minimum height above the ellipsoid (m) of the segment receiver -> satellite.

    The ellipsoid is mapped to a sphere of radius a by scaling z by a/b; the point
    of the segment closest to the centre in that space is taken (exact for a
    sphere, within tens of metres for the ellipsoid) and its geodetic height
    returned. When the closest point is the receiver itself (the ray climbs), the
    receiver's height is returned. Shapes (...,3) -> (...).
    """
    r1 = np.asarray(r_rx_e, dtype=float)
    r2 = np.asarray(r_sat_e, dtype=float)
    s = np.array([1.0, 1.0, WGS84_A / WGS84_B])
    p1, p2 = r1 * s, r2 * s
    d = p2 - p1
    tau = -np.sum(p1 * d, axis=-1) / np.sum(d * d, axis=-1)
    tau = np.clip(tau, 0.0, 1.0)
    pc = r1 + tau[..., None] * (r2 - r1)
    return ecef_to_geodetic(pc)[2]


def off_boresight(u_x, C_xb, boresight_b):
    """Angle (rad) between line of sight u_x (...,3) and the antenna boresight
    ``C_xb @ boresight_b`` (C_xb (...,3,3), the same frame x as u)."""
    b = np.asarray(boresight_b, dtype=float)
    b = b / np.linalg.norm(b)
    b_x = np.einsum("...ij,j->...i", np.asarray(C_xb, dtype=float), b)
    cosang = np.clip(np.sum(np.asarray(u_x) * b_x, axis=-1), -1.0, 1.0)
    return np.arccos(cosang)


def visibility_flags(cfg: VisibilityConfig, r_rx_e, r_sat_e, h_rx, el,
                     off_bore=None, eph_valid=None) -> np.ndarray:
    """Flag word (int16, bits of the module doc) per sample.

    r_rx_e, r_sat_e (...,3) ECEF at reception (satellite Sagnac-rotated, i.e. the
    straight ray in the receiver's ECEF); h_rx receiver height (m); el elevation
    (rad); off_bore off-boresight angle (rad) or None (no antenna rule);
    eph_valid bool or None (all valid).
    """
    el = np.asarray(el, dtype=float)
    h_rx = np.broadcast_to(np.asarray(h_rx, dtype=float), el.shape)
    in_space = h_rx >= cfg.space_height_m
    above = (el >= cfg.el_mask) | in_space
    clear = grazing_height(r_rx_e, r_sat_e) > np.where(in_space, cfg.atmosphere_margin_m, -np.inf)
    # on the ground the mask already excludes the Earth; still refuse rays through it
    clear &= (el >= 0.0) | in_space
    fov = np.ones(el.shape, bool) if off_bore is None else (np.asarray(off_bore) <= cfg.fov_half_angle)
    ok = np.ones(el.shape, bool) if eph_valid is None else np.asarray(eph_valid, bool)
    flags = (ok * EPH_VALID + above * ABOVE_MASK + clear * CLEAR_OF_EARTH + fov * IN_ANTENNA_FOV)
    vis = ok & above & clear & fov
    return (flags + vis * VISIBLE).astype(np.int16)
