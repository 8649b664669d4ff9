"""Frames of the run: ECI ``i``, ECEF ``e``, launch-inertial ``l``; conversions at time t.

ECI of a run
------------
``i`` is the inertial frame that coincides with ECEF at the run epoch (processing
time ``t = 0``) and does not rotate (precession, nutation and polar motion are
ignored: over a flight they are far below the navigation errors studied here).
ECEF turns about the common z axis at ``OMEGA_E``::

    C_ei(t) = R3(OMEGA_E t)         (frame rotation, see attitude.rot_z)
    r_e = C_ei r_i
    v_e = C_ei (v_i - w_ie x r_i),  w_ie = [0, 0, OMEGA_E]

Launch-inertial frame ``l`` (the paper's)
-----------------------------------------
Origin at the launch point ``r0`` (geodetic ``lat0, lon0, h0``), axes fixed in
inertial space at the launch time (``t = 0``): ``y`` up along the geodetic
normal, ``x`` horizontal along the launch azimuth ``A`` (from north, positive
toward east), ``z = x cross y`` (for ``A = 0``: x north, y up, z east). Hence::

    C_il = C_el(t=0) = [x_e  y_e  z_e]  (columns: the l axes resolved in e at t = 0)
    r_i = r0_e + C_il r_l,      v_i = C_il v_l

``v_l`` is the inertial velocity resolved in ``l`` (the time derivative of
``r_l``), which is what the launch-frame mechanization integrates.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .attitude import rot_z
from .constants import OMEGA_E
from .earth import dcm_en_enu, ecef_to_geodetic, geodetic_to_ecef, gravitation

__all__ = ["LaunchFrame", "dcm_ei", "eci_to_ecef", "ecef_to_eci", "W_IE_E"]

W_IE_E = np.array([0.0, 0.0, OMEGA_E])


def dcm_ei(t):
    """``C_ei(t)`` (...,3,3): ECI (run epoch) -> ECEF at processing time t (s)."""
    return rot_z(OMEGA_E * np.asarray(t, dtype=float))


def _rot3(t, x, inverse=False):
    """Apply ``C_ei(t) = R3(w t)`` (or its transpose) to vectors x (..., 3) without
    building matrices: ``[c x + s y, -s x + c y, z]``."""
    a = OMEGA_E * np.asarray(t, dtype=float)
    c, s = np.cos(a), np.sin(a)
    if inverse:
        s = -s
    x = np.asarray(x, dtype=float)
    out = np.empty(np.broadcast_shapes(x.shape, np.shape(c) + (3,)))
    out[..., 0] = c * x[..., 0] + s * x[..., 1]
    out[..., 1] = -s * x[..., 0] + c * x[..., 1]
    out[..., 2] = x[..., 2]
    return out


def _w_cross(r):
    """``w_ie x r`` for w_ie = [0, 0, OMEGA_E]: ``[-w y, w x, 0]``."""
    r = np.asarray(r, dtype=float)
    out = np.zeros(r.shape)
    out[..., 0] = -OMEGA_E * r[..., 1]
    out[..., 1] = OMEGA_E * r[..., 0]
    return out


def eci_to_ecef(t, r_i, v_i=None):
    """ECI -> ECEF position (and velocity, with the transport term ``-w_ie x r``)."""
    r_e = _rot3(t, r_i)
    if v_i is None:
        return r_e
    return r_e, _rot3(t, np.asarray(v_i, dtype=float) - _w_cross(r_i))


def ecef_to_eci(t, r_e, v_e=None):
    """ECEF -> ECI: ``r_i = C_ie r_e``, ``v_i = C_ie v_e + w_ie x r_i``."""
    r_i = _rot3(t, r_e, inverse=True)
    if v_e is None:
        return r_i
    return r_i, _rot3(t, v_e, inverse=True) + _w_cross(r_i)


@dataclass(frozen=True)
class LaunchFrame:
    """The launch-inertial frame of a run (angles in rad, height in m)."""

    lat0: float
    lon0: float
    h0: float
    azimuth: float

    @cached_property
    def r0_e(self) -> np.ndarray:
        """Launch point in ECEF (= in ECI, since they coincide at t = 0), (3,) m."""
        return geodetic_to_ecef(self.lat0, self.lon0, self.h0)

    @cached_property
    def C_il(self) -> np.ndarray:
        """``C_il`` (3,3): l -> ECI (= l -> ECEF at the launch time)."""
        C_eg = dcm_en_enu(self.lat0, self.lon0)        # ENU -> ECEF
        east, north, up = C_eg[:, 0], C_eg[:, 1], C_eg[:, 2]
        x = np.cos(self.azimuth) * north + np.sin(self.azimuth) * east
        y = up
        z = np.cross(x, y)
        return np.stack([x, y, z], axis=-1)

    @property
    def C_li(self) -> np.ndarray:
        return self.C_il.T

    @cached_property
    def w_ie_l(self) -> np.ndarray:
        """Earth rate resolved in l, (3,) rad/s."""
        return self.C_li @ W_IE_E

    @cached_property
    def r0_l(self) -> np.ndarray:
        """Earth-centre-to-launch-point vector resolved in l, (3,) m (``r_i = C_il (r0_l + r_l)``)."""
        return self.C_li @ self.r0_e

    # --- conversions -----------------------------------------------------------------
    def to_eci(self, r_l, v_l=None):
        r_i = self.r0_e + np.einsum("ij,...j->...i", self.C_il, r_l)
        if v_l is None:
            return r_i
        return r_i, np.einsum("ij,...j->...i", self.C_il, v_l)

    def from_eci(self, r_i, v_i=None):
        r_l = np.einsum("ij,...j->...i", self.C_li, np.asarray(r_i, dtype=float) - self.r0_e)
        if v_i is None:
            return r_l
        return r_l, np.einsum("ij,...j->...i", self.C_li, v_i)

    def to_ecef(self, t, r_l, v_l=None):
        """l at processing time t -> ECEF position (and Earth-relative velocity)."""
        if v_l is None:
            return eci_to_ecef(t, self.to_eci(r_l))
        r_i, v_i = self.to_eci(r_l, v_l)
        return eci_to_ecef(t, r_i, v_i)

    def from_ecef(self, t, r_e, v_e=None):
        if v_e is None:
            return self.from_eci(ecef_to_eci(t, r_e))
        r_i, v_i = ecef_to_eci(t, r_e, v_e)
        return self.from_eci(r_i, v_i)

    def to_geodetic(self, t, r_l):
        """(lat, lon, h) of l-frame positions at processing time t."""
        return ecef_to_geodetic(self.to_ecef(t, r_l))

    def from_geodetic(self, t, lat, lon, h):
        return self.from_ecef(t, geodetic_to_ecef(lat, lon, h))

    def gravitation_l(self, r_l):
        """Gravitational acceleration resolved in l at l-frame position ``r_l`` (...,3)."""
        return np.einsum("ij,...j->...i", self.C_li, gravitation(self.to_eci(r_l)))

    def dcm_el(self, t):
        """``C_el(t) = C_ei(t) C_il`` (...,3,3)."""
        return dcm_ei(t) @ self.C_il
