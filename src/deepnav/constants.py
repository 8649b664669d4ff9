"""Physical constants and unit conversions (SI inside the library).

Unit names are multipliers *to* SI: ``x_rad = x_deg * DEG``;
``drift_rad_s = 0.1 * DEG_PER_H``; ``bias_m_s2 = 2e-4 * G0``.
"""
from __future__ import annotations

import math

# --- speed of light and Earth (WGS-84; IS-GPS-200 values where the ICD fixes them)
C_LIGHT = 299_792_458.0            # m/s
WGS84_A = 6_378_137.0              # semi-major axis, m
WGS84_F = 1.0 / 298.257223563      # flattening
WGS84_B = WGS84_A * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)   # first eccentricity squared
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared
WGS84_GM = 3.986004418e14          # m^3/s^2 (WGS-84 with atmosphere)
OMEGA_E = 7.2921151467e-5          # Earth rotation rate, rad/s (IS-GPS-200, WGS-84)
# Normal gravity (Somigliana), WGS-84 (NIMA TR8350.2, 2000, eq. 4-1 and Table 3.4)
GAMMA_EQ = 9.7803253359            # m/s^2 at the equator
GAMMA_POLE = 9.8321849378          # m/s^2 at the poles
SOMIGLIANA_K = 0.00193185265241
# Even zonal harmonics of the WGS-84 *normal* gravity field (the field of the
# level ellipsoid; NIMA TR8350.2 Table 3.5, unnormalized J_n = -C_n0*sqrt(2n+1)).
# Truncated at J6 the series reproduces Somigliana's closed form to ~1e-7 m/s^2.
J2 = 1.082629821313e-3
J4 = -2.37091222e-6
J6 = 6.08347e-9

# --- system-specific constants of the GNSS ICDs
GM_GPS = 3.986005e14               # IS-GPS-200 mu
GM_GAL = 3.986004418e14            # Galileo OS SIS ICD
GM_BDS = 3.986004418e14            # BDS-SIS-ICD (CGCS2000)
OMEGA_E_GPS = 7.2921151467e-5
OMEGA_E_GAL = 7.2921151467e-5
OMEGA_E_BDS = 7.292115e-5
F_REL_GPS = -4.442807633e-10       # relativistic clock constant, s/m^0.5
F_REL_GAL = -4.442807309e-10
F_REL_BDS = -4.442807309e-10

# GNSS carriers and chipping rates
F_L1 = 1_575.42e6                  # Hz (GPS L1, Galileo E1)
F_L2 = 1_227.60e6
F_L5 = 1_176.45e6
F_B1I = 1_561.098e6                # BeiDou B1I
CA_CHIP_RATE = 1.023e6             # chips/s
CA_CODE_LEN = 1023
B1I_CHIP_RATE = 2.046e6
B1I_CODE_LEN = 2046

# --- unit multipliers to SI
G0 = 9.80665                       # standard gravity, m/s^2
DEG = math.pi / 180.0
ARCMIN = DEG / 60.0
ARCSEC = DEG / 3600.0
DEG_PER_H = DEG / 3600.0           # deg/h -> rad/s
DEG_PER_SQRT_H = DEG / 60.0        # deg/sqrt(h) -> rad/sqrt(s)  (angle random walk)
PPM = 1e-6
MICRO_G = 1e-6 * G0
MG = 1e-3 * G0
UG_PER_SQRT_HZ = 1e-6 * G0         # micro-g/sqrt(Hz) -> m/s^2/sqrt(Hz) = m/s/sqrt(s)
M_PER_S_PER_SQRT_H = 1.0 / 60.0    # m/s/sqrt(h) -> m/s/sqrt(s) (velocity random walk)
KM = 1000.0

# --- GNSS time
SECONDS_PER_WEEK = 604_800
GPS_BDT_OFFSET_S = 14              # BDT = GPST - 14 s (BDT epoch 2006-01-01)
BDT_WEEK_OFFSET = 1356             # GPS week of the BDT epoch
