"""Broadcast ephemeris store (structure of arrays) and Keplerian satellite states.

One row per broadcast record. Supported: GPS LNAV, Galileo I/NAV and F/NAV, BeiDou
D1/D2 (including GEO satellites). All times are GPST (integer week ``*_week``, float
seconds of week ``*_sow``); the broadcast ``toe`` in the satellite system's own time
scale is kept in ``toe_sys`` because the node longitude uses it
(``Omega = Omega0 + ... - Omega_e * toe``, with toe in BDT for BeiDou).

Orbit model (IS-GPS-200 Table 20-IV; Galileo OS SIS ICD sec. 5.1.1; BDS-SIS-ICD
sec. 5.2.4.12 -- the same equations with each system's GM and Omega_e)::

    A = sqrtA^2,  n = sqrt(GM/A^3) + dn,  tk = t - toe,  M = M0 + n tk
    M = E - e sin E                                  (Newton iteration)
    nu = atan2(sqrt(1-e^2) sin E, cos E - e),  Phi = nu + omega
    du = Cus sin 2Phi + Cuc cos 2Phi  (dr, di likewise with Crs/Crc, Cis/Cic)
    u = Phi + du,  r = A (1 - e cos E) + dr,  i = i0 + di + IDOT tk
    x' = r cos u,  y' = r sin u
    Omega = Omega0 + (Omega_dot - Omega_e) tk - Omega_e toe
    r_e = [x' cos Om - y' cos i sin Om,  x' sin Om + y' cos i cos Om,  y' sin i]

Velocity is the analytic time derivative of the same expressions::

    Edot = n / (1 - e cos E),  Phidot = sqrt(1-e^2) Edot / (1 - e cos E)
    udot = Phidot (1 + 2 (Cus cos 2Phi - Cuc sin 2Phi))
    rdot = A e sin E Edot + 2 Phidot (Crs cos 2Phi - Crc sin 2Phi)
    idot = IDOT + 2 Phidot (Cis cos 2Phi - Cic sin 2Phi)
    Omdot = Omega_dot - Omega_e

BeiDou GEO (PRN 1-5, 59-63; BDS-SIS-ICD-B1I-3.0 Table 5-11): the node angle is
inertial, ``Omega = Omega0 + Omega_dot tk - Omega_e toe``, the position computed as
above (``r_GK``) and then ``r_e = R_z(Omega_e tk) R_x(-5 deg) r_GK`` with
``R_x(a) = [[1,0,0],[0,cos a,sin a],[0,-sin a,cos a]]`` and
``R_z(a) = [[cos a,sin a,0],[-sin a,cos a,0],[0,0,1]]``.

Clock (IS-GPS-200 20.3.3.3.3.1)::

    dt_sv = af0 + af1 (t - toc) + af2 (t - toc)^2 + dtr,   dtr = F e sqrtA sin E
    d(dt_sv)/dt = af1 + 2 af2 (t - toc) + F e sqrtA cos E Edot

``clk_s`` includes ``dtr``. ``tgd_s`` is the group delay a single-frequency user
subtracts: ``dt_sv(L1 C/A) = dt_sv - TGD`` (GPS), ``dt_sv(E1) = dt_sv - BGD(E1,E5b)``
for I/NAV and ``- BGD(E1,E5a)`` for F/NAV (Galileo OS SIS ICD 5.1.5), and
``dt_sv(B1I) = dt_sv - TGD1`` (BeiDou, whose broadcast clock refers to B3I).

``t`` is the GPST of signal transmission; positions are in the ECEF frame at that
instant (the Earth rotation during signal flight is the caller's business).
"""
from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..constants import (
    C_LIGHT,
    F_REL_BDS,
    F_REL_GAL,
    F_REL_GPS,
    GM_BDS,
    GM_GAL,
    GM_GPS,
    OMEGA_E_BDS,
    OMEGA_E_GAL,
    OMEGA_E_GPS,
    SECONDS_PER_WEEK,
)
from .errors import EphemerisScreeningWarning

#: systems whose Keplerian records this module evaluates
SYSTEMS = ("G", "E", "C")
_GM = {"G": GM_GPS, "E": GM_GAL, "C": GM_BDS}
_OMEGA_E = {"G": OMEGA_E_GPS, "E": OMEGA_E_GAL, "C": OMEGA_E_BDS}
_F_REL = {"G": F_REL_GPS, "E": F_REL_GAL, "C": F_REL_BDS}

#: BeiDou PRNs of geostationary satellites (BDS-2 C01-C05, BDS-3 C59-C63)
BDS_GEO_PRNS = frozenset({1, 2, 3, 4, 5, 59, 60, 61, 62, 63})
_GEO_TILT = -5.0 * math.pi / 180.0

#: default fit interval (full width, s) when the record does not give one
DEFAULT_FIT_S = {"G": 4 * 3600.0, "E": 4 * 3600.0, "C": 4 * 3600.0}

#: record preference among equally distant toe (lower is preferred)
_TYPE_RANK = {"LNAV": 0, "INAV": 0, "D1": 0, "D2": 0, "FNAV": 1}

_FLOAT_FIELDS = (
    "toe_sow", "toe_sys", "toc_sow", "sqrt_a", "e", "i0", "omega0", "omega", "m0",
    "delta_n", "omega_dot", "idot", "cuc", "cus", "crc", "crs", "cic", "cis",
    "af0", "af1", "af2", "tgd", "tgd2", "fit_interval_s", "accuracy_m", "ttx_sow",
)
_INT_FIELDS = ("prn", "toe_week", "toc_week", "health", "iode", "iodc")


def median(a) -> float:
    """``numpy.median`` of a 1-D array, the same value (the middle element, or the two
    middle ones added and halved; NaN if any is NaN), without its first-call import of
    ``numpy.ma`` (~10 ms of a short command's start)."""
    a = np.sort(np.asarray(a, dtype=float).ravel())
    n = a.size
    if n == 0 or np.isnan(a[-1]):
        return float("nan")
    h = n // 2
    return float(a[h]) if n % 2 else float((a[h - 1] + a[h]) / 2.0)


def unique(a) -> np.ndarray:
    """``numpy.unique`` of an array (sorted distinct values, one NaN kept at the end),
    without the ``numpy.ma`` import it makes on first use since NumPy 2.3."""
    a = np.sort(np.asarray(a).ravel())
    if a.size == 0:
        return a
    keep = np.empty(a.size, bool)
    keep[0] = True
    keep[1:] = a[1:] != a[:-1]
    if a.dtype.kind in "fc" and np.isnan(a[-1]):
        nan = np.isnan(a)
        keep &= ~nan
        keep[np.argmax(nan)] = True
    return a[keep]


def _parse_sat(sat: str) -> tuple[str, int]:
    if not isinstance(sat, str) or len(sat) < 2 or not sat[1:].strip().isdigit():
        raise ValueError(f"satellite id must look like 'G05', got {sat!r}")
    return sat[0].upper(), int(sat[1:])


@dataclass(frozen=True)
class SatState:
    """Satellite states at N epochs (rows where ``valid`` is False hold NaN).

    pos_e (N,3) m and vel_e (N,3) m/s in ECEF at the transmit epoch; clk_s (N,) s,
    satellite clock offset incl. the relativistic correction and excluding group
    delay; clk_drift (N,) s/s; tgd_s (N,) s, group delay to subtract for the
    single-frequency signal (see module docstring); record (N,) index of the
    ephemeris row used (-1 if none); valid (N,) bool.
    """

    pos_e: np.ndarray
    vel_e: np.ndarray
    clk_s: np.ndarray
    clk_drift: np.ndarray
    tgd_s: np.ndarray
    valid: np.ndarray
    record: np.ndarray

    @property
    def clk_single_freq_s(self) -> np.ndarray:
        """Clock offset for the single-frequency user: ``clk_s - tgd_s`` (s)."""
        return self.clk_s - self.tgd_s


@dataclass(frozen=True, eq=False)
class NavigationData:
    """Broadcast ephemerides, one row per record (structure of arrays, all (M,)).

    Identification: ``system`` ('G', 'E', 'C'), ``prn``, ``nav_type`` ('LNAV',
    'INAV', 'FNAV', 'D1', 'D2'). Times (GPST): ``toe_week``/``toe_sow``,
    ``toc_week``/``toc_sow``; ``toe_sys`` is toe in the system's own time (s of
    week; BDT for BeiDou); ``ttx_sow`` transmission time as written (system time).
    Keplerian: ``sqrt_a`` m^0.5, ``e``, ``i0``, ``omega0``, ``omega``, ``m0`` rad,
    ``delta_n``, ``omega_dot``, ``idot`` rad/s, ``cuc``, ``cus``, ``cic``, ``cis`` rad,
    ``crc``, ``crs`` m. Clock: ``af0`` s, ``af1`` s/s, ``af2`` s/s^2; ``tgd`` s (GPS
    TGD, Galileo BGD for this record's clock pair, BeiDou TGD1), ``tgd2`` s (BeiDou
    TGD2, Galileo BGD(E1,E5a) of an I/NAV record, else NaN). ``health`` (0 =
    healthy), ``iode`` (IODE / IODnav / AODE), ``iodc`` (IODC / AODC, -1 if none),
    ``fit_interval_s`` (full width, centred on toe), ``accuracy_m`` (URA / SISA),
    ``excluded`` (set by :func:`screen_neighbours`).
    Header: ``iono`` maps RINEX 3 labels ('GPSA', 'GPSB', 'GAL', 'BDSA', 'BDSB', ...)
    to coefficient arrays (RINEX 2 ION ALPHA/BETA become 'GPSA'/'GPSB');
    ``time_corr`` maps labels ('GPUT', 'GAGP', ...) to (a0 s, a1 s/s, t_ref s,
    week); ``leap_seconds`` GPST-UTC in s or None. ``rejected``: records the reader
    dropped as implausible, ``(line, sat, field, reason)`` tuples.
    """

    system: np.ndarray
    prn: np.ndarray
    nav_type: np.ndarray
    toe_week: np.ndarray
    toe_sow: np.ndarray
    toe_sys: np.ndarray
    toc_week: np.ndarray
    toc_sow: np.ndarray
    sqrt_a: np.ndarray
    e: np.ndarray
    i0: np.ndarray
    omega0: np.ndarray
    omega: np.ndarray
    m0: np.ndarray
    delta_n: np.ndarray
    omega_dot: np.ndarray
    idot: np.ndarray
    cuc: np.ndarray
    cus: np.ndarray
    crc: np.ndarray
    crs: np.ndarray
    cic: np.ndarray
    cis: np.ndarray
    af0: np.ndarray
    af1: np.ndarray
    af2: np.ndarray
    tgd: np.ndarray
    tgd2: np.ndarray
    health: np.ndarray
    iode: np.ndarray
    iodc: np.ndarray
    fit_interval_s: np.ndarray
    accuracy_m: np.ndarray
    ttx_sow: np.ndarray
    excluded: np.ndarray
    iono: Mapping[str, np.ndarray] = field(default_factory=dict)
    time_corr: Mapping[str, tuple] = field(default_factory=dict)
    leap_seconds: int | None = None
    version: float | None = None
    source: str = ""
    rejected: tuple = ()

    def __post_init__(self):
        m = len(self.system)
        conv = {"system": "<U1", "nav_type": "<U4", "excluded": bool}
        conv.update({k: np.float64 for k in _FLOAT_FIELDS})
        conv.update({k: np.int64 for k in _INT_FIELDS})
        for name, dt in conv.items():
            a = np.array(getattr(self, name), dtype=dt)  # own copy (made read-only)
            if a.shape != (m,):
                raise ValueError(f"NavigationData.{name}: shape {a.shape}, expected ({m},)")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        # per-satellite index cache (not part of the value)
        object.__setattr__(self, "_cache", {})

    # ------------------------------------------------------------------ building
    @classmethod
    def from_records(cls, records: list[dict], **header) -> "NavigationData":
        """Build from a list of per-record dicts (keys = field names; missing
        ``tgd2``/``iodc``/``accuracy_m``/``ttx_sow``/``excluded`` get defaults)."""
        defaults = {"tgd2": np.nan, "iodc": -1, "accuracy_m": np.nan, "ttx_sow": np.nan,
                    "excluded": False, "tgd": 0.0, "health": 0, "iode": 0}
        names = ("system", "nav_type") + _FLOAT_FIELDS + _INT_FIELDS + ("excluded",)
        cols = {}
        for n in names:
            cols[n] = [r.get(n, defaults.get(n)) if n in defaults else r[n] for r in records]
        if not records:
            cols = {n: np.zeros(0) for n in names}
        return cls(**cols, **header)

    def subset(self, mask) -> "NavigationData":
        """A new store with the rows selected by a boolean mask or index array."""
        arrays = {f.name: getattr(self, f.name)[mask] for f in dataclasses.fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)}
        return dataclasses.replace(self, **arrays)

    # ------------------------------------------------------------------ queries
    def __len__(self) -> int:
        return len(self.system)

    @property
    def usable(self) -> np.ndarray:
        """(M,) bool: healthy, not excluded by screening, and a supported system."""
        return (self.health == 0) & ~self.excluded & np.isin(self.system, SYSTEMS)

    def satellites(self) -> list[str]:
        """Sorted satellite ids ('C01', 'E11', 'G05', ...) having any record."""
        return sorted({f"{s}{p:02d}" for s, p in zip(self.system, self.prn)})

    def records(self, sat: str) -> np.ndarray:
        """Row indices of a satellite's records, sorted by toe."""
        sys_, prn = _parse_sat(sat)
        idx = np.flatnonzero((self.system == sys_) & (self.prn == prn))
        t = (self.toe_week[idx] - (self.toe_week[idx].min() if len(idx) else 0)) \
            * float(SECONDS_PER_WEEK) + self.toe_sow[idx]
        return idx[np.argsort(t, kind="stable")]

    @property
    def klobuchar(self) -> tuple[np.ndarray, np.ndarray] | None:
        """GPS Klobuchar (alpha (4,) s, s/sc, ...; beta (4,) s, ...) or None."""
        if "GPSA" in self.iono and "GPSB" in self.iono:
            return self.iono["GPSA"], self.iono["GPSB"]
        return None

    def _candidates(self, sat: str) -> np.ndarray:
        """Usable rows of ``sat`` in preference order (for ties in |t - toe|)."""
        c = self._cache
        if sat not in c:
            sys_, prn = _parse_sat(sat)
            idx = np.flatnonzero((self.system == sys_) & (self.prn == prn) & self.usable)
            rank = np.array([_TYPE_RANK.get(t, 2) for t in self.nav_type[idx]], dtype=float)
            ttx = np.nan_to_num(self.ttx_sow[idx], nan=0.0)
            order = np.lexsort((-ttx, rank))
            c[sat] = idx[order]
        return c[sat]

    def select(self, sat: str, week: int, sow) -> np.ndarray:
        """Ephemeris row per epoch: the usable record with the nearest toe whose fit
        interval (``|t - toe| <= fit/2``) covers the epoch; -1 where none does.

        week: GPST week; sow (N,) GPST seconds of ``week`` (may be < 0 or >= 604800).
        """
        sow = np.atleast_1d(np.asarray(sow, dtype=np.float64))
        cand = self._candidates(sat)
        out = np.full(sow.shape, -1, dtype=np.int64)
        if len(cand) == 0 or sow.size == 0:
            return out
        toe = (self.toe_week[cand] - int(week)) * float(SECONDS_PER_WEEK) + self.toe_sow[cand]
        half = 0.5 * self.fit_interval_s[cand] + 1e-6
        # nearest toe by bisection over the distinct toe (first = preferred record)
        o = np.argsort(toe, kind="stable")
        ts, cs, hs = toe[o], cand[o], half[o]
        first = np.ones(len(ts), dtype=bool)
        first[1:] = ts[1:] != ts[:-1]
        ts, cs, hs = ts[first], cs[first], hs[first]
        i = np.searchsorted(ts, sow)
        lo = np.clip(i - 1, 0, len(ts) - 1)
        hi = np.clip(i, 0, len(ts) - 1)
        dlo = np.abs(sow - ts[lo])
        dhi = np.abs(sow - ts[hi])
        j = np.where(dhi <= dlo, hi, lo)          # equidistant: the later toe
        dj = np.minimum(dlo, dhi)
        ok = dj <= hs[j]
        out[ok] = cs[j[ok]]
        bad = np.flatnonzero(~ok)
        if bad.size and np.ptp(hs) > 0:
            # fit intervals differ: a farther record with a longer fit may cover
            dt = np.abs(sow[bad, None] - ts[None, :])
            score = np.where(dt <= hs[None, :], dt, np.inf)
            k = np.argmin(score, axis=1)
            got = np.isfinite(score[np.arange(len(k)), k])
            out[bad[got]] = cs[k[got]]
        return out

    def sat_state(self, sat: str, week: int, sow) -> SatState:
        """Satellite position, velocity and clock at GPST transmit epochs.

        sat: 'G05', 'E11', 'C01', ...; week: GPST week; sow (N,) GPST seconds of
        week (values outside [0, 604800) roll into neighbouring weeks).
        """
        sow = np.atleast_1d(np.asarray(sow, dtype=np.float64))
        rec = self.select(sat, week, sow)
        return self.state_from_records(rec, week, sow)

    def sat_clock(self, sat: str, week: int, sow) -> np.ndarray:
        """The clock offset (N,) s of :meth:`sat_state` (same record, same numbers; NaN
        where no record covers the epoch), without the orbit's positions and velocities:
        the first of SPP's two transmit-time evaluations needs only the clock."""
        sow = np.atleast_1d(np.asarray(sow, dtype=np.float64))
        rec = self.select(sat, week, sow)
        valid = rec >= 0
        if not valid.any():
            return np.full(rec.shape, np.nan)
        r = rec if valid.all() else rec[valid]
        s = sow if valid.all() else sow[valid]
        tk = (int(week) - self.toe_week[r]) * float(SECONDS_PER_WEEK) + (s - self.toe_sow[r])
        tc = (int(week) - self.toc_week[r]) * float(SECONDS_PER_WEEK) + (s - self.toc_sow[r])
        c = _states(self, r, tk, tc, clock_only=True)
        if valid.all():
            return c
        clk = np.full(rec.shape, np.nan)
        clk[valid] = c
        return clk

    def state_from_records(self, rec, week: int, sow) -> SatState:
        """States from explicitly chosen rows ``rec`` (N,) (-1 = none) at (week, sow (N,))."""
        rec = np.asarray(rec, dtype=np.int64)
        sow = np.broadcast_to(np.asarray(sow, dtype=np.float64), rec.shape)
        n = rec.shape[0]
        pos = np.full((n, 3), np.nan)
        vel = np.full((n, 3), np.nan)
        clk = np.full(n, np.nan)
        drift = np.full(n, np.nan)
        tgd = np.full(n, np.nan)
        valid = rec >= 0
        if n and valid.all():
            r, s = rec, sow
            tk = (int(week) - self.toe_week[r]) * float(SECONDS_PER_WEEK) + (s - self.toe_sow[r])
            tc = (int(week) - self.toc_week[r]) * float(SECONDS_PER_WEEK) + (s - self.toc_sow[r])
            pos, vel, clk, drift = _states(self, r, tk, tc)
            return SatState(pos, vel, clk, drift, self.tgd[r], valid, rec)
        if valid.any():
            r = rec[valid]
            s = sow[valid]
            tk = (int(week) - self.toe_week[r]) * float(SECONDS_PER_WEEK) + (s - self.toe_sow[r])
            tc = (int(week) - self.toc_week[r]) * float(SECONDS_PER_WEEK) + (s - self.toc_sow[r])
            p, v, c, d = _states(self, r, tk, tc)
            pos[valid], vel[valid], clk[valid], drift[valid] = p, v, c, d
            tgd[valid] = self.tgd[r]
        return SatState(pos, vel, clk, drift, tgd, valid, rec)


_CHUNK = 4096
_PARAMS = ("sqrt_a", "e", "m0", "delta_n", "omega", "cus", "cuc", "crs", "crc", "cis", "cic",
           "i0", "idot", "omega_dot", "omega0", "toe_sys", "af0", "af1", "af2")


def _states(nav: NavigationData, r: np.ndarray, tk: np.ndarray, tc: np.ndarray,
            clock_only: bool = False):
    """Vectorized Keplerian states for rows r (K,) at tk, tc (K,) s since toe, toc;
    ``clock_only``: the clock offset (K,) alone (the same numbers).

    When few runs of equal rows serve many epochs (the usual case), each run is
    evaluated with scalar elements broadcast over its epochs (no per-epoch gathering)."""
    cuts = np.flatnonzero(r[1:] != r[:-1]) + 1
    if (len(cuts) + 1) * 256 < len(r):
        bounds = np.concatenate(([0], cuts, [len(r)]))
        pos = np.empty((len(r), 3))
        vel = np.empty((len(r), 3))
        clk = np.empty(len(r))
        drift = np.empty(len(r))
        for a0, b in zip(bounds[:-1], bounds[1:]):
            j = r[a0]
            s = str(nav.system[j])
            par = {n: float(getattr(nav, n)[j]) for n in _PARAMS}
            geo = np.array([s == "C" and int(nav.prn[j]) in BDS_GEO_PRNS])
            # chunks small enough for the temporaries to stay in cache
            for a in range(a0, b, _CHUNK):
                c = min(a + _CHUNK, b)
                if clock_only:
                    clk[a:c] = _kepler(par, _GM[s], _OMEGA_E[s], _F_REL[s], geo, tk[a:c], tc[a:c],
                                       clock_only=True)
                else:
                    pos[a:c], vel[a:c], clk[a:c], drift[a:c] = _kepler(
                        par, _GM[s], _OMEGA_E[s], _F_REL[s], geo, tk[a:c], tc[a:c])
        return clk if clock_only else (pos, vel, clk, drift)
    sys_ = nav.system[r]
    gm = np.empty(len(r))
    we = np.empty(len(r))
    frel = np.empty(len(r))
    for s in unique(sys_):
        m = sys_ == s
        gm[m], we[m], frel[m] = _GM[s], _OMEGA_E[s], _F_REL[s]
    geo = (sys_ == "C") & np.isin(nav.prn[r], list(BDS_GEO_PRNS))
    par = {n: getattr(nav, n)[r] for n in _PARAMS}
    return _kepler(par, gm, we, frel, geo, tk, tc, clock_only=clock_only)


def _cos_sin_small(x, bound):
    """cos x, sin x by series when ``|x| <= bound < 1e-3`` (error < 1e-17), else directly."""
    if bound < 1e-3:
        x2 = x * x
        return 1.0 - x2 * (0.5 - x2 / 24.0), x * (1.0 - x2 / 6.0)
    return np.cos(x), np.sin(x)


def _kepler(par, gm, we, frel, geo, tk, tc, clock_only: bool = False):
    """Core of :func:`_states`: elements ``par`` (scalars or (K,)), ``geo`` (1,) or (K,);
    ``clock_only``: return the clock offset alone, computed by the same operations."""
    sqrt_a = par["sqrt_a"]
    e = par["e"]
    a = sqrt_a * sqrt_a
    n = np.sqrt(gm / (a * a * a)) + par["delta_n"]
    mean = par["m0"] + n * tk
    # Newton on E - e sin E = M from E = M. Error bound eps_{k+1} <= c eps_k^2 with
    # c = e / (2 (1 - e)), eps_0 = e / (1 - e): iterate until the bound before the last
    # step is < 1e-6 rad, so the final error is < c 1e-12 < 1e-13 rad (no data-dependent
    # convergence test needed). sin E, cos E of the final E = E_last - dE follow from the
    # last evaluation by the angle-difference series to dE^2 (error < dE^3 < 1e-18).
    emax = float(np.max(e))
    if not 0.0 <= emax < 0.9:
        raise ValueError(f"eccentricity {emax} outside [0, 0.9)")
    c_newton = emax / (2.0 * (1.0 - emax))
    eps = emax / (1.0 - emax)
    n_iter = 1
    while eps >= 1e-6 and n_iter < 30:
        eps = c_newton * eps * eps
        n_iter += 1
    ecc = mean
    for _ in range(n_iter):
        sin_e, cos_e = np.sin(ecc), np.cos(ecc)
        de = (ecc - e * sin_e - mean) / (1.0 - e * cos_e)
        ecc = ecc - de
    h = 1.0 - 0.5 * de * de
    sin_e, cos_e = sin_e * h - cos_e * de, cos_e * h + sin_e * de
    if clock_only:
        dtr = frel * e * sqrt_a * sin_e
        return par["af0"] + par["af1"] * tc + par["af2"] * tc * tc + dtr
    den = 1.0 - e * cos_e
    sq = np.sqrt(1.0 - e * e)
    e_dot = n / den
    # true anomaly and argument of latitude by sums of angles (no arctan2)
    sin_nu = sq * sin_e / den
    cos_nu = (cos_e - e) / den
    cw, sw = np.cos(par["omega"]), np.sin(par["omega"])
    sin_phi = sin_nu * cw + cos_nu * sw
    cos_phi = cos_nu * cw - sin_nu * sw
    s2 = 2.0 * sin_phi * cos_phi
    c2 = cos_phi * cos_phi - sin_phi * sin_phi
    cus, cuc, crs, crc, cis, cic = (par["cus"], par["cuc"], par["crs"], par["crc"],
                                    par["cis"], par["cic"])
    du = cus * s2 + cuc * c2
    rad = a * den + crs * s2 + crc * c2
    di = cis * s2 + cic * c2 + par["idot"] * tk
    cdu, sdu = _cos_sin_small(du, float(np.max(np.abs(cus) + np.abs(cuc))))
    cu = cos_phi * cdu - sin_phi * sdu
    su = sin_phi * cdu + cos_phi * sdu
    ci0, si0 = np.cos(par["i0"]), np.sin(par["i0"])
    tk_max = float(np.max(np.abs(tk))) if np.size(tk) else 0.0
    cdi, sdi = _cos_sin_small(
        di, float(np.max(np.abs(cis) + np.abs(cic) + np.abs(par["idot"]) * tk_max)))
    ci = ci0 * cdi - si0 * sdi
    si = si0 * cdi + ci0 * sdi
    phi_dot = sq * e_dot / den
    u_dot = phi_dot * (1.0 + 2.0 * (cus * c2 - cuc * s2))
    r_dot = a * e * sin_e * e_dot + 2.0 * phi_dot * (crs * c2 - crc * s2)
    i_dot = par["idot"] + 2.0 * phi_dot * (cis * c2 - cic * s2)
    xp, yp = rad * cu, rad * su
    xpd = r_dot * cu - rad * u_dot * su
    ypd = r_dot * su + rad * u_dot * cu

    om_dot = par["omega_dot"] - np.where(geo, 0.0, we)
    om = par["omega0"] + om_dot * tk - we * par["toe_sys"]
    co, so = np.cos(om), np.sin(om)
    x = xp * co - yp * ci * so
    y = xp * so + yp * ci * co
    z = yp * si
    xd = xpd * co - ypd * ci * so + yp * si * so * i_dot - y * om_dot
    yd = xpd * so + ypd * ci * co - yp * si * co * i_dot + x * om_dot
    zd = ypd * si + yp * ci * i_dot

    if np.any(geo):
        g = geo if np.shape(geo) == np.shape(tk) else slice(None)
        ct, st = math.cos(_GEO_TILT), math.sin(_GEO_TILT)
        # R_x(-5 deg)
        y1 = ct * y[g] + st * z[g]
        z1 = -st * y[g] + ct * z[g]
        y1d = ct * yd[g] + st * zd[g]
        z1d = -st * yd[g] + ct * zd[g]
        x1, x1d = x[g], xd[g]
        w = we[g] if np.ndim(we) else we
        ang = w * tk[g]
        ca, sa = np.cos(ang), np.sin(ang)
        x2 = ca * x1 + sa * y1
        y2 = -sa * x1 + ca * y1
        x2d = ca * x1d + sa * y1d + w * y2
        y2d = -sa * x1d + ca * y1d - w * x2
        x[g], y[g], z[g] = x2, y2, z1
        xd[g], yd[g], zd[g] = x2d, y2d, z1d

    pos = np.stack([x, y, z], axis=-1)
    vel = np.stack([xd, yd, zd], axis=-1)
    dtr = frel * e * sqrt_a * sin_e
    clk = par["af0"] + par["af1"] * tc + par["af2"] * tc * tc + dtr
    drift = par["af1"] + 2.0 * par["af2"] * tc + frel * e * sqrt_a * cos_e * e_dot
    return pos, vel, clk, drift


def screen_neighbours(nav: NavigationData, threshold_m: float = 100.0,
                      n_sigma: float = 50.0, warn: bool = True) -> NavigationData:
    """Exclude healthy-flagged records that disagree with their neighbours.

    For each satellite, every usable record j is compared with up to two records of
    different toe on each side, healthy or not (an unhealthy-flagged record still
    carries a usable orbit for this purpose), with ``|toe_j - toe_k| <= fit``: both are
    evaluated at the midpoint ``t_m = (toe_j + toe_k)/2`` and the disagreement is
    ``d_jk = max(|r_j(t_m) - r_k(t_m)|, c |dt_j(t_m) - dt_k(t_m)|)`` (m). With
    ``sigma = 1.4826 median(d)`` over all pairs of the file, record j is excluded when
    ``min_k d_jk > max(threshold_m, n_sigma * sigma)`` -- it disagrees with every
    neighbour, while its neighbours still agree with each other. A record with a
    single neighbour cannot be judged and is kept. Returns a new store with
    ``excluded`` set; warns (:class:`EphemerisScreeningWarning`) per exclusion.
    """
    usable = nav.usable.tolist()
    pj, pk = [], []
    for sat in nav.satellites():
        idx = nav.records(sat)
        if len(idx) < 2 or nav.system[idx[0]] not in SYSTEMS:
            continue
        t = (nav.toe_week[idx] - nav.toe_week[idx[0]]) * float(SECONDS_PER_WEEK) \
            + nav.toe_sow[idx]
        ut = unique(t)
        pos_of = np.searchsorted(ut, t)
        # the same pairs, in the same order, with plain lists: records b with t[b] ==
        # ut[q] gathered once per distinct toe instead of a comparison per pair
        tl, utl, posl, idxl = t.tolist(), ut.tolist(), pos_of.tolist(), idx.tolist()
        fit = nav.fit_interval_s[idx].tolist()
        members = {}
        for b, u in enumerate(posl):
            if u < len(utl) and tl[b] == utl[u]:
                members.setdefault(u, []).append(idxl[b])
        for a, j in enumerate(idxl):
            if not usable[j]:
                continue
            p = posl[a]
            lim = max(fit[a], 1.0)
            for q in (p - 2, p - 1, p + 1, p + 2):
                if 0 <= q < len(utl) and abs(utl[q] - tl[a]) <= lim:
                    for k in members.get(q, ()):
                        pj.append(j)
                        pk.append(k)
    if not pj:
        return nav
    pj = np.asarray(pj)
    pk = np.asarray(pk)
    # midpoint in the week of record j
    tk_mid_j = 0.5 * ((nav.toe_week[pk] - nav.toe_week[pj]) * float(SECONDS_PER_WEEK)
                      + nav.toe_sow[pk] - nav.toe_sow[pj])
    week = nav.toe_week[pj]
    sow = nav.toe_sow[pj] + tk_mid_j
    d = np.empty(len(pj))
    for w in unique(week):
        m = week == w
        sj = nav.state_from_records(pj[m], int(w), sow[m])
        sk = nav.state_from_records(pk[m], int(w), sow[m])
        dpos = np.linalg.norm(sj.pos_e - sk.pos_e, axis=1)
        dclk = C_LIGHT * np.abs(sj.clk_s - sk.clk_s)
        d[m] = np.maximum(dpos, dclk)
    sigma = 1.4826 * median(d)
    thr = max(threshold_m, n_sigma * sigma)
    excluded = nav.excluded.copy()
    for j in unique(pj):
        m = pj == j
        if m.sum() < 2:
            continue
        dmin = d[m].min()
        if dmin > thr:
            excluded[j] = True
            if warn:
                warnings.warn(
                    f"{nav.system[j]}{nav.prn[j]:02d} record toe {nav.toe_week[j]} "
                    f"{nav.toe_sow[j]:.0f} s (IODE {nav.iode[j]}) excluded: disagrees with "
                    f"all neighbours by >= {dmin:.0f} m (threshold {thr:.0f} m)",
                    EphemerisScreeningWarning, stacklevel=2)
    return dataclasses.replace(nav, excluded=excluded)
