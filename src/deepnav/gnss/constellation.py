"""Nominal (embedded) GPS, Galileo and BeiDou constellations as synthetic ephemerides.

Used when no navigation file is given: :func:`default_constellation` returns a
:class:`~deepnav.gnss.ephemeris.NavigationData` with one healthy record per
satellite, toe = toc = the chosen epoch, zero clock terms, so that everything
downstream (:meth:`NavigationData.sat_state`, observables, SPP) works unchanged.

GPS (SPS Performance Standard, 4th ed. 2008, Table 3.1-1 "Baseline 24-Slot
Constellation Slot Locations"; identical values in the 2001 edition Table 3-1):
6 planes A-F, RAAN 272.847 + 60 k deg at the defined epoch 1993-07-01 00:00 UTC
(Greenwich hour angle 18 h 36 min 14.4 s, FK5/J2000), inclination 55 deg,
semi-major axis 26 559.7 km, e = 0, and the published argument of latitude of each
slot. Slots A1..F4 become G01..G24 in table order.

Model: circular orbits, ``omega = 0``, ``Omega_dot = 0``; the mean motion is set
through ``delta_n`` to exactly two revolutions per sidereal day of the ICD Earth
rate (``n = 2 Omega_e``), the repeat-ground-track condition the real constellation
is maintained at (the J2-perturbed nodal period at 26 559.7 km). Propagation from
the 1993 epoch to the chosen epoch uses that rate and ``GHA(t) = GHA_0 + Omega_e
(t - t_0)``, so the ground tracks of the table are reproduced at any date (slot
phases are nominal, not today's actual satellites).

Broadcast elements at toe (``Omega = Omega0 - Omega_e toe`` at tk = 0)::

    Omega0 = RAAN - GHA(toe) + Omega_e toe_sow,   M0 = u(toe) = u_0 + n (toe - t_0)

BeiDou (BeiDou Navigation Satellite System Open Service Performance Standard,
version 3.0, CSNO 2021, sec. 2.1): 24 MEO in a Walker 24/3/1 constellation at
21 528 km altitude (a = 27 906.137 km), inclination 55 deg; 3 IGSO at 35 786 km,
inclination 55 deg, ground tracks crossing the equator at 118 deg E; 3 GEO at
80, 110.5 and 140 deg E. The MEO plane RAANs (ascending nodes at ECEF longitudes
0, 120, 240 deg at the epoch) are an arbitrary choice. GEO satellites (C01-C03) are
encoded for the BeiDou GEO algorithm (elements in the frame tilted by +5 deg:
``i0 = 5 deg, Omega0 = pi + Omega_e toe, M0 = lon + pi``); IGSO are C06-C08, MEO
C19-C42. Geosynchronous a = (GM / Omega_e^2)^(1/3) = 42 164.2 km.

Galileo (Galileo Open Service Service Definition Document, issue 1.2, 2021, sec.
2.3.1: the nominal constellation): 24 satellites in a Walker 24/3/1 constellation,
semi-major axis 29 599.8 km, inclination 56 deg, three planes, eight slots per plane
45 deg apart, neighbouring planes phased 15 deg. The ground track repeats after 17
revolutions in 10 sidereal days, so the mean motion is set (through ``delta_n``, as
for GPS) to exactly ``n = 1.7 Omega_e`` (the Keplerian value at 29 599.8 km is 0.009 %
larger: J2 and the nodal drift are not modelled). The plane RAANs (ascending nodes at
ECEF longitudes 60, 180, 300 deg at the epoch, between the BeiDou planes) and the slot
phases are an arbitrary choice, not the SDD's slot table; I/NAV records, GST toe equal
to the GPS seconds of week (GST and GPST share the second of week), E01..E24.
"""
from __future__ import annotations

import datetime as _dt
import math

from ..constants import (
    GM_BDS,
    GM_GAL,
    GM_GPS,
    GPS_BDT_OFFSET_S,
    OMEGA_E_BDS,
    OMEGA_E_GAL,
    OMEGA_E_GPS,
    SECONDS_PER_WEEK,
    WGS84_A,
)
from ..time import GpsTime
from .ephemeris import NavigationData

_DEG = math.pi / 180.0
_TWO_PI = 2.0 * math.pi

#: SPS PS 2008 Table 3.1-1: slot -> (RAAN deg, argument of latitude deg) at the epoch
GPS_SLOTS = {
    "A1": (272.847, 268.126), "A2": (272.847, 161.786), "A3": (272.847, 11.676),
    "A4": (272.847, 41.806),
    "B1": (332.847, 80.956), "B2": (332.847, 173.336), "B3": (332.847, 309.976),
    "B4": (332.847, 204.376),
    "C1": (32.847, 111.876), "C2": (32.847, 11.796), "C3": (32.847, 339.666),
    "C4": (32.847, 241.556),
    "D1": (92.847, 135.226), "D2": (92.847, 265.446), "D3": (92.847, 35.156),
    "D4": (92.847, 167.356),
    "E1": (152.847, 197.046), "E2": (152.847, 302.596), "E3": (152.847, 66.066),
    "E4": (152.847, 333.686),
    "F1": (212.847, 238.886), "F2": (212.847, 345.226), "F3": (212.847, 105.206),
    "F4": (212.847, 135.346),
}
GPS_SLOT_EPOCH_UTC = _dt.datetime(1993, 7, 1)
GPS_SLOT_GHA_RAD = (18.0 + 36.0 / 60.0 + 14.4 / 3600.0) * 15.0 * _DEG
GPS_A_M = 26_559_700.0
GPS_INCLINATION_RAD = 55.0 * _DEG

BDS_MEO_A_M = WGS84_A + 21_528_000.0
BDS_INCLINATION_RAD = 55.0 * _DEG
BDS_GEO_LON_DEG = (80.0, 110.5, 140.0)
BDS_IGSO_NODE_LON_DEG = 118.0
BDS_GSO_A_M = (GM_BDS / OMEGA_E_BDS ** 2) ** (1.0 / 3.0)

#: constellation letters the embedded source can simulate
EMBEDDED_SYSTEMS = "GEC"


def embedded_systems_ok(systems: str) -> bool:
    """``systems`` is a non-empty string of distinct letters of :data:`EMBEDDED_SYSTEMS`."""
    return bool(systems) and all(c in EMBEDDED_SYSTEMS for c in systems) and len(set(systems)) == len(systems)


GAL_A_M = 29_599_800.0
GAL_INCLINATION_RAD = 56.0 * _DEG
GAL_NODE_LON_DEG = (60.0, 180.0, 300.0)


def _base_record(system, prn, week, sow, toe_sys, sqrt_a, i0, omega0, m0, delta_n, fit):
    return {"system": system, "prn": prn, "nav_type": {"G": "LNAV", "E": "INAV"}.get(system, "D1"),
            "toe_week": week, "toe_sow": sow, "toe_sys": toe_sys, "toc_week": week,
            "toc_sow": sow, "sqrt_a": sqrt_a, "e": 0.0, "i0": i0, "omega0": omega0,
            "omega": 0.0, "m0": m0, "delta_n": delta_n, "omega_dot": 0.0, "idot": 0.0,
            "cuc": 0.0, "cus": 0.0, "crc": 0.0, "crs": 0.0, "cic": 0.0, "cis": 0.0,
            "af0": 0.0, "af1": 0.0, "af2": 0.0, "tgd": 0.0, "health": 0, "iode": 0,
            "fit_interval_s": fit, "accuracy_m": 2.0}


def _wrap(x):
    return math.remainder(x, _TWO_PI)


def gps_nominal_records(week: int, sow: float, fit_interval_s: float) -> list[dict]:
    """Synthetic LNAV records (dicts) of the 24-slot GPS constellation at toe = (week, sow)."""
    t0 = GpsTime.from_datetime(GPS_SLOT_EPOCH_UTC, scale="utc")
    dt = GpsTime(int(week), float(sow)) - t0                    # s since the slot epoch
    n = 2.0 * OMEGA_E_GPS
    n0 = math.sqrt(GM_GPS / GPS_A_M ** 3)
    gha = GPS_SLOT_GHA_RAD + OMEGA_E_GPS * dt
    recs = []
    for k, (slot, (raan_deg, u_deg)) in enumerate(GPS_SLOTS.items()):
        omega0 = _wrap(raan_deg * _DEG - gha + OMEGA_E_GPS * sow)
        u = _wrap(u_deg * _DEG + n * dt)
        r = _base_record("G", k + 1, week, sow, sow, math.sqrt(GPS_A_M), GPS_INCLINATION_RAD,
                         omega0, u, n - n0, fit_interval_s)
        recs.append(r)
    return recs


def galileo_nominal_records(week: int, sow: float, fit_interval_s: float) -> list[dict]:
    """Synthetic I/NAV records of the nominal Galileo constellation (module doc): Walker
    24/3/1 at a = 29 599.8 km, i = 56 deg, n = 1.7 Omega_e."""
    we = OMEGA_E_GAL
    n = 1.7 * we
    n0 = math.sqrt(GM_GAL / GAL_A_M ** 3)
    recs = []
    for p, node_lon in enumerate(GAL_NODE_LON_DEG):
        for s in range(8):
            u = _wrap((45.0 * s + 15.0 * p) * _DEG)
            recs.append(_base_record("E", 1 + 8 * p + s, week, sow, sow, math.sqrt(GAL_A_M),
                                     GAL_INCLINATION_RAD, _wrap(node_lon * _DEG + we * sow), u,
                                     n - n0, fit_interval_s))
    return recs


def beidou_nominal_records(week: int, sow: float, fit_interval_s: float) -> list[dict]:
    """Synthetic D1/D2 records of the nominal BDS-3 constellation (3 GEO, 3 IGSO, 24 MEO)."""
    we = OMEGA_E_BDS
    toe_sys = (sow - GPS_BDT_OFFSET_S) % SECONDS_PER_WEEK         # BDT seconds of week
    recs = []
    sqrt_gso = math.sqrt(BDS_GSO_A_M)
    for k, lon in enumerate(BDS_GEO_LON_DEG):
        r = _base_record("C", k + 1, week, sow, toe_sys, sqrt_gso, 5.0 * _DEG,
                         _wrap(math.pi + we * toe_sys), _wrap(lon * _DEG + math.pi), 0.0,
                         fit_interval_s)
        r["nav_type"] = "D2"
        recs.append(r)
    for k in range(3):  # IGSO: nodes 120 deg apart in RAAN, satellites 120 deg apart in u
        node_lon = BDS_IGSO_NODE_LON_DEG * _DEG + k * 120.0 * _DEG
        u = _wrap(-k * 120.0 * _DEG)
        recs.append(_base_record("C", 6 + k, week, sow, toe_sys, sqrt_gso, BDS_INCLINATION_RAD,
                                 _wrap(node_lon + we * toe_sys), u, 0.0, fit_interval_s))
    sqrt_meo = math.sqrt(BDS_MEO_A_M)
    for p in range(3):      # Walker 24/3/1: 3 planes, 8 per plane, phasing 360 F / T = 15 deg
        for s in range(8):
            u = _wrap((45.0 * s + 15.0 * p) * _DEG)
            node = p * 120.0 * _DEG
            recs.append(_base_record("C", 19 + 8 * p + s, week, sow, toe_sys, sqrt_meo,
                                     BDS_INCLINATION_RAD, _wrap(node + we * toe_sys), u, 0.0,
                                     fit_interval_s))
    return recs


def default_constellation(week: int, sow: float, systems: str = "GC",
                          fit_interval_s: float = 2.0 * SECONDS_PER_WEEK) -> NavigationData:
    """Nominal constellation(s) as :class:`NavigationData` with toe = (week, sow) GPST.

    systems: any of 'G' (GPS 24-slot), 'E' (Galileo 24 MEO) and 'C' (BeiDou 3 GEO +
    3 IGSO + 24 MEO).
    fit_interval_s: full validity window centred on toe (default two weeks).
    """
    t = GpsTime(int(week), float(sow))
    week, sow = t.week, t.sow
    recs = []
    for s in systems:
        if s == "G":
            recs += gps_nominal_records(week, sow, fit_interval_s)
        elif s == "E":
            recs += galileo_nominal_records(week, sow, fit_interval_s)
        elif s == "C":
            recs += beidou_nominal_records(week, sow, fit_interval_s)
        else:
            raise ValueError(f"no nominal constellation for system {s!r}; expected 'G', 'E' or 'C'")
    return NavigationData.from_records(recs, source="nominal constellation")


# Groves (2013), book software GNSS_config of the INS/GNSS demos: 30 satellites in
# circular orbits of radius 2.656175e7 m, inclination 55 deg, 6 planes (satellite j
# in plane mod(j, 6)), const_delta_lambda = const_delta_t = 0.
GROVES_R_OS_M = 2.656175e7
GROVES_MU = 3.986004418e14          # his WGS-84 mu (GPS ephemerides use 3.986005e14)
GROVES_N_SAT = 30


def groves_records(week: int, sow: float, fit_interval_s: float) -> list[dict]:
    """Groves' circular constellation as LNAV-like records with toe = (week, sow) = his t = 0.

    His model (book eqs. 8.14-8.16) for satellite ``j = 1..30`` at time ``t``::

        u_j(t)     = 2 pi (j - 1) / 30 + n t,   n = sqrt(mu / r^3)
        Omega_j(t) = pi mod(j, 6) / 3 - omega_ie t          (node longitude, ECEF)

    Broadcast form (e = 0, omega = 0, no harmonics): ``M0 = u_j(0)``, ``delta_n = n -
    sqrt(GM_GPS / A^3)`` (his mu differs from the ICD's), and, since the ICD gives
    ``Omega = Omega0 - omega_e (t_k + toe)``, ``Omega0 = Omega_j(0) + omega_e toe``.
    """
    n = math.sqrt(GROVES_MU / GROVES_R_OS_M ** 3)
    n0 = math.sqrt(GM_GPS / GROVES_R_OS_M ** 3)
    recs = []
    for j in range(1, GROVES_N_SAT + 1):
        u = _wrap(2.0 * math.pi * (j - 1) / GROVES_N_SAT)
        omega0 = _wrap(math.pi * (j % 6) / 3.0 + OMEGA_E_GPS * sow)
        recs.append(_base_record("G", j, week, sow, sow, math.sqrt(GROVES_R_OS_M), 55.0 * _DEG,
                                 omega0, u, n - n0, fit_interval_s))
    return recs


def groves_constellation(week: int, sow: float,
                         fit_interval_s: float = 2.0 * SECONDS_PER_WEEK) -> NavigationData:
    """Groves' 30-satellite demo constellation (:func:`groves_records`), GPS letter 'G'."""
    t = GpsTime(int(week), float(sow))
    return NavigationData.from_records(groves_records(t.week, t.sow, fit_interval_s),
                                       source="Groves demo constellation")
