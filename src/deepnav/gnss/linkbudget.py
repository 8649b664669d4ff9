"""GPS L1 C/A link budget: carrier-to-noise density C/N0 (dB-Hz) per satellite.

Model (all in dB)::

    C/N0 = EIRP - L_fs(R) - L_atm + G_rx(theta) - 10 log10(k T_sys) - L_impl
    L_fs(R) = 20 log10(4 pi R / lambda),   lambda = c / f_L1
    10 log10 k = -228.6 dBW/K/Hz,   T_sys = T_ant + T_0 (NF - 1),  T_0 = 290 K

The EIRP is **calibrated** so that the IS-GPS-200 (Table 3-Va) minimum received
L1 C/A power, -158.5 dBW into a 3 dBi linearly polarized antenna at 5 deg
elevation on the Earth's surface, is reproduced: with the nominal orbit radius
26 560 km the slant range at 5 deg elevation is 25 232 km, free-space loss
184.4 dB, hence ``EIRP_min = -158.5 - 3 + L_fs + L_atm``. ``power_excess_db``
(default 2 dB) adds the margin by which real satellites exceed the specified
minimum (measured L1 C/A powers are typically 1-5 dB above it).

Antenna gain vs off-boresight angle theta (a simple patch, RHCP)::

    G(theta) = G_bs - (G_bs - G_90) (theta / 90 deg)^2               for theta <= 90 deg
    G(theta) = G_90 + (G_back - G_90) (theta - 90 deg) / 90 deg       beyond (back lobe)

defaults G_bs = +4 dBi (zenith), G_90 = -4 dBi (horizon), G_back = -20 dBi.
With T_sys = 290 K (antenna 130 K plus a 2 dB noise-figure front end gives ~300 K),
2 dB implementation loss this gives about 45 dB-Hz at zenith and 37 dB-Hz at
5 deg elevation on the ground (the 40-50 dB-Hz of a typical receiver).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import C_LIGHT, F_L1, WGS84_A

__all__ = ["LinkBudgetConfig", "free_space_loss_db", "antenna_gain_dbi", "cn0_dbhz",
           "K_BOLTZMANN_DBW", "reference_range_m"]

K_BOLTZMANN_DBW = -228.6          # 10 log10(1.380649e-23 J/K)
GPS_ORBIT_RADIUS_M = 26_560e3     # nominal GPS orbit radius


def reference_range_m(el_rad: float = 5.0 * math.pi / 180.0, r_orbit: float = GPS_ORBIT_RADIUS_M,
                      r_earth: float = WGS84_A) -> float:
    """Slant range (m) from the Earth's surface to a satellite at radius r_orbit seen
    at elevation el: ``-R sin el + sqrt(r^2 - R^2 cos^2 el)``."""
    return -r_earth * math.sin(el_rad) + math.sqrt(r_orbit ** 2 - (r_earth * math.cos(el_rad)) ** 2)


def free_space_loss_db(range_m, freq_hz: float = F_L1):
    """``20 log10(4 pi R f / c)`` (dB)."""
    return 20.0 * np.log10(4.0 * np.pi * np.asarray(range_m, dtype=float) * freq_hz / C_LIGHT)


@dataclass(frozen=True)
class LinkBudgetConfig:
    """Link budget parameters (dB, dBW, dBi, K). See the module doc for the model."""

    min_received_dbw: float = -158.5      # IS-GPS-200 L1 C/A minimum, 3 dBi antenna, el 5 deg
    ref_antenna_gain_dbi: float = 3.0
    ref_elevation_rad: float = 5.0 * math.pi / 180.0
    atm_loss_db: float = 0.5              # atmospheric loss allowance (used in calibration too)
    power_excess_db: float = 2.0          # real satellites above the specified minimum
    gain_boresight_dbi: float = 4.0
    gain_horizon_dbi: float = -4.0
    gain_back_dbi: float = -20.0
    t_sys_k: float = 290.0
    implementation_loss_db: float = 2.0

    @property
    def eirp_dbw(self) -> float:
        """EIRP (dBW) reproducing ``min_received_dbw`` at the reference geometry, plus excess."""
        lfs = float(free_space_loss_db(reference_range_m(self.ref_elevation_rad)))
        return (self.min_received_dbw - self.ref_antenna_gain_dbi + lfs + self.atm_loss_db
                + self.power_excess_db)


def antenna_gain_dbi(theta, cfg: LinkBudgetConfig = LinkBudgetConfig()):
    """Patch antenna gain (dBi) vs off-boresight angle theta (rad), module doc."""
    th = np.asarray(theta, dtype=float)
    x = th / (np.pi / 2.0)
    front = cfg.gain_boresight_dbi - (cfg.gain_boresight_dbi - cfg.gain_horizon_dbi) * x * x
    back = cfg.gain_horizon_dbi + (cfg.gain_back_dbi - cfg.gain_horizon_dbi) * np.clip(x - 1.0, 0.0, 1.0)
    return np.where(x <= 1.0, front, back)


def cn0_dbhz(range_m, theta, cfg: LinkBudgetConfig = LinkBudgetConfig(), in_atmosphere=True):
    """C/N0 (dB-Hz) at slant range range_m (m) and off-boresight angle theta (rad).

    in_atmosphere: bool or array, apply ``atm_loss_db`` (False for rays above the
    atmosphere)."""
    atm = np.where(np.asarray(in_atmosphere, bool), cfg.atm_loss_db, 0.0)
    pr = cfg.eirp_dbw - free_space_loss_db(range_m) - atm + antenna_gain_dbi(theta, cfg)
    return pr - (K_BOLTZMANN_DBW + 10.0 * np.log10(cfg.t_sys_k)) - cfg.implementation_loss_db
