"""Pseudorange and pseudorange rate (paper eqs. 3 and 4): pure geometry and simulated errors.

Time and frames
---------------
``t`` is processing time (s since the run epoch ``t0``, a :class:`~deepnav.time.GpsTime`);
the GPST of an epoch is ``t0 + t``. The receiver follows a track in the
launch-inertial frame ``l`` (:class:`~deepnav.frames.LaunchFrame`): ``r_l`` and the
inertial velocity ``v_l``. ``i`` is the ECI of the run (= ECEF at ``t = 0``).
Satellite sources (broadcast :class:`~deepnav.gnss.ephemeris.NavigationData`,
:class:`PreciseSource` for SP3) give ECEF states at the transmit epoch.

Geometry (pure, no noise; the filter side uses the same functions)
------------------------------------------------------------------
Reception at ``t_r`` (true GPST), transmission at ``t_s = t_r - tau``, solved by
light-time iteration ``tau = |S| / c`` with, in the inertial frame,

    S = r_sat_i(t_s) - r_rx_i(t_r),   rho = |S|,   u = S / rho   (satellite minus receiver)

Two implementations that the tests require to agree (< 1 mm, < 0.1 mm/s):

(a) :func:`predict_geometry_ecef` -- satellite at ``t_s`` in ECEF(t_s), rotated into
    ECEF(t_r) by the Earth's turn during the flight (Sagnac):
    ``r_sat = R3(OMEGA_E tau) r_sat_e(t_s)``; receiver in ECEF(t_r); inertial
    velocities in ECEF(t_r) axes ``R3(OMEGA_E tau)(v_sat_e + w x r_sat_e)`` and
    ``v_rx_e + w x r_rx_e``.
(b) :func:`predict_geometry_l` -- satellite converted to ECI with
    ``ecef_to_eci(t_s)``, receiver ``LaunchFrame.to_eci``; geometric range in the
    inertial frame (no Sagnac term), then resolved in ``l``.

Range rate, keeping the light-time rate factor (``d tau/dt_r = rhodot / c``)::

    rhodot = u . (v_sat - v_rx) / (1 + u . v_sat / c)          (inertial velocities)

Range acceleration (for deep-coupling aiding; the light-time factor is dropped
here, a 3e-6 relative effect)::

    rhoddot = u . (a_sat - a_rx) + (|v_sat - v_rx|^2 - (u . (v_sat - v_rx))^2) / rho

with ``a_sat`` the satellite's inertial gravitation (WGS-84 J2-J6 field).

Measurement model (simulation, :func:`simulate_observables`)
------------------------------------------------------------
::

    rho_meas    = rho + c (dt_r - dt_s) + I + T + MP + v_rho
    rhodot_meas = rhodot + c (ddt_r - ddt_s) - dI/dt + dT/dt + v_rhodot

``dt_r, ddt_r`` receiver clock bias and drift (:mod:`deepnav.gnss.rxclock`);
``dt_s = clk_s - TGD`` the satellite L1 C/A clock, ``ddt_s`` its drift; ``I``
ionosphere (Klobuchar scaled by the electron content above the vehicle), ``T``
troposphere (Saastamoinen + mapping), see :mod:`deepnav.gnss.atmosphere`; ``MP``
optional multipath; ``v`` white noise. ``rhodot_meas`` is the carrier (Doppler)
rate ``-lambda f_D``, so the ionospheric term enters with the phase-advance sign.
Measurement epochs are the true reception instants ``t_k``; the receiver's own
time tag is ``t_k + dt_r`` (column ``t_rx_clock_s``). Antenna lever arm: the
antenna is at ``r_l + C_lb l_b`` (default ``l_b = 0``).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import os
import tempfile
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..attitude import rot_z
from ..constants import C_LIGHT, DEG, OMEGA_E, SECONDS_PER_WEEK
from ..earth import ecef_to_geodetic, gravitation
from ..frames import W_IE_E, LaunchFrame, ecef_to_eci, eci_to_ecef
from ..time import GpsTime
from . import atmosphere as atm
from .ephemeris import SatState
from .linkbudget import LinkBudgetConfig, cn0_dbhz
from .rxclock import ReceiverClockConfig, simulate_clock
from .visibility import VISIBLE, VisibilityConfig, elevation_azimuth, off_boresight, visibility_flags

__all__ = [
    "SatelliteSource", "PreciseSource", "SatelliteCache", "predict_epoch_l", "ReceiverTrack", "TransmitSolution", "SatGeometry",
    "solve_transmit_eci", "solve_transmit_ecef", "los_geometry", "predict_geometry_l",
    "predict_geometry_ecef", "GnssErrorConfig", "ObservationTable", "simulate_observables",
    "measurement_indices", "write_observations_parquet", "OBS_COLUMNS", "TAU_NOMINAL_S",
    "DEFAULT_KLOBUCHAR",
]

TAU_NOMINAL_S = 0.075       # initial light time for the iteration (s)

#: Klobuchar (alpha, beta) used when neither the config nor the source provides one:
#: the GPS broadcast set of 2005-04-02 (station 0759 navigation file header)
DEFAULT_KLOBUCHAR = ((1.118e-08, 1.490e-08, -5.960e-08, -5.960e-08),
                     (8.806e+04, 1.638e+04, -1.966e+05, -1.311e+05))


class SatelliteSource(Protocol):
    """Anything with ``sat_state(sat, week, sow) -> SatState`` (ECEF at transmit time)."""

    def sat_state(self, sat: str, week: int, sow) -> SatState: ...


@dataclass(frozen=True, eq=False)
class PreciseSource:
    """SP3 orbit (and optional RINEX clock file) as a :class:`SatelliteSource`.

    Positions/velocities from ``sp3.state`` (satellite centre of mass; the broadcast
    orbit refers to the antenna phase centre, an offset of ~1-2.6 m that is not
    modelled); clock from ``clock.interpolate`` if given, else from the SP3 clock, plus
    the relativistic correction ``-2 r.v / c^2`` that IGS clocks exclude; clock drift
    and TGD from the broadcast ``broadcast`` (drift differences are ~1e-13 s/s)."""

    sp3: object
    broadcast: object
    clock: object | None = None

    def sat_state(self, sat: str, week: int, sow) -> SatState:
        sow = np.atleast_1d(np.asarray(sow, dtype=float))
        b = self.broadcast.sat_state(sat, week, sow)
        try:
            st = self.sp3.state(sat, week, sow)
            clk = None if self.clock is None else np.asarray(
                self.clock.interpolate(sat, week, sow), dtype=float)
        except KeyError:   # satellite absent from the precise products: invalid
            nan3 = np.full(sow.shape + (3,), np.nan)
            return SatState(nan3, nan3, np.full(sow.shape, np.nan), b.clk_drift, b.tgd_s,
                            np.zeros(sow.shape, bool), np.full(sow.shape, -1, dtype=np.int64))
        if clk is None:
            clk = st.clk_s
        rel = -2.0 * np.sum(st.pos_e * st.vel_e, axis=-1) / C_LIGHT ** 2
        valid = st.valid & np.isfinite(clk) & b.valid
        return SatState(st.pos_e, st.vel_e, clk + rel, b.clk_drift, b.tgd_s, valid,
                        np.full(sow.shape, -1, dtype=np.int64))


# ------------------------------------------------------------------------- receiver track
@dataclass(frozen=True)
class ReceiverTrack:
    """Receiver (antenna) positions in l: t (N,) s, r_l, v_l (N,3) m, m/s (inertial
    velocity), optional a_l (N,3) m/s^2 inertial acceleration, C_lb (N,3,3)."""

    frame: LaunchFrame
    t: np.ndarray
    r_l: np.ndarray
    v_l: np.ndarray
    a_l: np.ndarray | None = None
    C_lb: np.ndarray | None = None
    index: np.ndarray | None = None     # sample index k into the source truth

    @classmethod
    def from_truth(cls, truth, idx=None, lever_arm_b=None) -> "ReceiverTrack":
        """From a :class:`~deepnav.trajectory.base.Truth` at sample indices ``idx``
        (default all). Lever arm ``l_b`` (3,) m: ``r = r_l + C_lb l_b``,
        ``v = v_l + C_lb (w_ib_b x l_b)`` (the acceleration is left unchanged)."""
        idx = np.arange(truth.n_samples) if idx is None else np.asarray(idx)
        r, v = truth.r_l[idx], truth.v_l[idx]
        C = truth.C_lb[idx]
        if lever_arm_b is not None:
            lb = np.asarray(lever_arm_b, dtype=float)
            r = r + C @ lb
            v = v + np.einsum("nij,nj->ni", C, np.cross(truth.w_ib_b[idx], lb))
        a = None if truth.a_l is None else truth.a_l[idx]
        return cls(truth.frame, truth.t[idx], r, v, a, C, idx)

    @classmethod
    def static_ecef(cls, frame: LaunchFrame, t, r_e) -> "ReceiverTrack":
        """A receiver fixed on the Earth at ECEF r_e (3,), as an l-frame track."""
        t = np.asarray(t, dtype=float)
        r_e = np.broadcast_to(np.asarray(r_e, dtype=float), t.shape + (3,))
        r_l, v_l = frame.from_ecef(t, r_e, np.zeros_like(r_e))
        r_i = frame.to_eci(r_l)
        a_i = np.cross(W_IE_E, np.cross(W_IE_E, r_i))  # centripetal, w x (w x r)
        a_l = np.einsum("ij,nj->ni", frame.C_li, a_i)
        return cls(frame, t, r_l, v_l, a_l, None, np.arange(t.size))


# ------------------------------------------------------------------------- light time
@dataclass(frozen=True)
class TransmitSolution:
    """Satellite at the transmit epoch: ``t_tx`` (N,) processing time (s), ``tau`` (N,)
    light time (s), ``r``/``v`` (N,3) satellite position and *inertial* velocity in the
    solver's frame (ECI of the run, or ECEF(t_rx) axes for the ECEF solver), clocks
    ``clk_s`` (incl. relativistic), ``clk_drift``, ``tgd_s`` (N,), ``valid`` (N,)."""

    t_tx: np.ndarray
    tau: np.ndarray
    r: np.ndarray
    v: np.ndarray
    clk_s: np.ndarray
    clk_drift: np.ndarray
    tgd_s: np.ndarray
    valid: np.ndarray


def _sow(t0: GpsTime, t):
    return t0.sow + np.asarray(t, dtype=float)


def _solve_eci(eval_fn, t_rx, r_rx_i, n_eval: int, n_refine: int) -> TransmitSolution:
    """Light-time iteration in ECI; ``eval_fn(t_tx)`` returns a SatState (ECEF) at the
    processing times t_tx (same shape as t_rx)."""
    tau = np.full(t_rx.shape, TAU_NOMINAL_S)
    for _ in range(n_eval):
        t_tx = t_rx - tau
        st = eval_fn(t_tx)
        r_i, v_i = ecef_to_eci(t_tx, st.pos_e, st.vel_e)
        tau_e = tau
        tau = np.linalg.norm(r_i - r_rx_i, axis=-1) / C_LIGHT
    for _ in range(n_refine):
        tau = np.linalg.norm(r_i + v_i * (tau_e - tau)[:, None] - r_rx_i, axis=-1) / C_LIGHT
    d = (tau_e - tau)                       # t_tx(final) - t_tx(evaluated)
    r = r_i + v_i * d[:, None]
    return TransmitSolution(t_rx - tau, tau, r, v_i, st.clk_s + st.clk_drift * d, st.clk_drift,
                            st.tgd_s, np.asarray(st.valid, bool) & np.all(np.isfinite(r), axis=-1))


def solve_transmit_eci(source, sat: str, t0: GpsTime, t_rx, r_rx_i, n_eval: int = 2,
                       n_refine: int = 3) -> TransmitSolution:
    """Light-time solution in the run's ECI (implementation (b)).

    ``n_eval`` evaluations of the ephemeris (the iteration contracts by ~|v|/c = 1e-5
    per step, so two evaluations from ``tau0 = 75 ms`` leave < 1e-7 s), then
    ``n_refine`` fixed-point steps on the satellite linearized about the last
    evaluation (``r(t_s') = r(t_s) + v (t_s' - t_s)``, error ``a dt^2/2 < 1e-14`` m).
    t_rx (N,) processing time of reception; r_rx_i (N,3) receiver in ECI at t_rx.
    """
    t_rx = np.atleast_1d(np.asarray(t_rx, dtype=float))
    r_rx_i = np.asarray(r_rx_i, dtype=float)
    return _solve_eci(lambda tt: source.sat_state(sat, t0.week, _sow(t0, tt)), t_rx, r_rx_i,
                      n_eval, n_refine)


class SatelliteCache:
    """Satellite ECEF states of several satellites pre-evaluated on a uniform grid of
    processing time and interpolated, vectorized over satellites (for a sequential
    filter that needs every satellite at one epoch).

    Position: cubic Hermite from the gridded position and velocity; velocity: its
    derivative; clock: cubic Hermite from clock and drift; TGD: left grid node.
    Interpolation error ``<= h^4 max|d4r/dt4| / 384``, sub-millimetre for GPS at the
    default ``step = 5 s`` (the tests check it against the ephemeris). A broadcast
    record change inside a grid interval (a cm-level jump) is smoothed over that
    interval. Also usable as a :class:`SatelliteSource` (``sat_state``).
    """

    def __init__(self, source, sats, t0: GpsTime, t_start: float, t_end: float, step: float = 5.0):
        self.sats = tuple(sats)
        self.t0 = t0
        self.step = float(step)
        self.t_first = float(t_start) - 2 * TAU_NOMINAL_S - self.step
        n = int(np.ceil((float(t_end) + self.step - self.t_first) / self.step)) + 1
        self.grid = self.t_first + self.step * np.arange(n)
        S = len(self.sats)
        self.pos = np.full((S, n, 3), np.nan)
        self.vel = np.full((S, n, 3), np.nan)
        self.clk = np.full((S, n), np.nan)
        self.drift = np.full((S, n), np.nan)
        self.tgd = np.full((S, n), np.nan)
        self.ok = np.zeros((S, n), bool)
        for j, sat in enumerate(self.sats):
            st = source.sat_state(sat, t0.week, _sow(t0, self.grid))
            self.pos[j], self.vel[j], self.clk[j] = st.pos_e, st.vel_e, st.clk_s
            self.drift[j], self.tgd[j] = st.clk_drift, st.tgd_s
            self.ok[j] = np.asarray(st.valid, bool)
        self._index = {s: j for j, s in enumerate(self.sats)}

    def states(self, t_tx, rows=None) -> SatState:
        """States at processing times t_tx (K,) for satellite rows ``rows`` (K,)
        (default: all satellites, one time each)."""
        t_tx = np.asarray(t_tx, dtype=float)
        rows = np.arange(len(self.sats)) if rows is None else np.asarray(rows)
        x = (t_tx - self.t_first) / self.step
        i = np.clip(np.floor(x).astype(np.int64), 0, len(self.grid) - 2)
        s = x - i
        inside = (x >= 0.0) & (x <= len(self.grid) - 1)
        h = self.step
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        d00, d10, d01, d11 = (6 * s2 - 6 * s) / h, 3 * s2 - 4 * s + 1, (-6 * s2 + 6 * s) / h, 3 * s2 - 2 * s
        p0, p1 = self.pos[rows, i], self.pos[rows, i + 1]
        v0, v1 = self.vel[rows, i], self.vel[rows, i + 1]
        pos = h00[:, None] * p0 + (h10 * h)[:, None] * v0 + h01[:, None] * p1 + (h11 * h)[:, None] * v1
        vel = d00[:, None] * p0 + d10[:, None] * v0 + d01[:, None] * p1 + d11[:, None] * v1
        k0, k1 = self.clk[rows, i], self.clk[rows, i + 1]
        f0, f1 = self.drift[rows, i], self.drift[rows, i + 1]
        clk = h00 * k0 + h10 * h * f0 + h01 * k1 + h11 * h * f1
        drift = d00 * k0 + d10 * f0 + d01 * k1 + d11 * f1
        valid = inside & self.ok[rows, i] & self.ok[rows, i + 1]
        return SatState(pos, vel, clk, drift, self.tgd[rows, i], valid,
                        np.full(t_tx.shape, -1, dtype=np.int64))

    def sat_state(self, sat: str, week: int, sow) -> SatState:
        sow = np.atleast_1d(np.asarray(sow, dtype=float))
        t = (int(week) - self.t0.week) * float(SECONDS_PER_WEEK) + sow - self.t0.sow
        j = self._index[sat]
        return self.states(t, np.full(t.shape, j))


def predict_epoch_l(cache: SatelliteCache, frame: LaunchFrame, t: float, r_l, v_l,
                    a_l=None) -> SatGeometry:
    """Geometry of every satellite of ``cache`` at one epoch, resolved in l (the same
    equations as :func:`predict_geometry_l`, vectorized over satellites).

    t processing time (s); r_l, v_l (3,) receiver position and inertial velocity,
    a_l (3,) inertial acceleration or None. Outputs are (S,) / (S,3) in cache order.
    """
    S = len(cache.sats)
    r_l = np.broadcast_to(np.asarray(r_l, dtype=float), (S, 3))
    v_l = np.broadcast_to(np.asarray(v_l, dtype=float), (S, 3))
    r_i = frame.to_eci(r_l)
    tx = _solve_eci(cache.states, np.full(S, float(t)), r_i, 2, 3)
    rs_l, vs_l = frame.from_eci(tx.r, tx.v)
    as_l = np.einsum("ij,nj->ni", frame.C_li, gravitation(tx.r))
    a = None if a_l is None else np.broadcast_to(np.asarray(a_l, dtype=float), (S, 3))
    rho, u, rr, acc = los_geometry(r_l, v_l, rs_l, vs_l, a, as_l)
    return SatGeometry(rho, u, rr, acc, rs_l, vs_l, tx)


def solve_transmit_ecef(source, sat: str, t0: GpsTime, t_rx, r_rx_e, n_eval: int = 2,
                        n_refine: int = 3) -> TransmitSolution:
    """Light-time solution in ECEF with the Sagnac rotation (implementation (a)).

    The satellite ECEF state at ``t_s`` is rotated into ECEF(t_r) axes by
    ``R3(OMEGA_E tau)``; returned ``r`` is that rotated position and ``v`` the
    satellite *inertial* velocity ``R3(OMEGA_E tau)(v_e + w x r_e)`` in the same axes.
    r_rx_e (N,3) receiver in ECEF at t_rx.
    """
    t_rx = np.atleast_1d(np.asarray(t_rx, dtype=float))
    r_rx_e = np.asarray(r_rx_e, dtype=float)
    tau = np.full(t_rx.shape, TAU_NOMINAL_S)
    for _ in range(n_eval):
        st = source.sat_state(sat, t0.week, _sow(t0, t_rx - tau))
        pos, vel = st.pos_e, st.vel_e
        tau_e = tau
        tau = np.linalg.norm(np.einsum("nij,nj->ni", rot_z(OMEGA_E * tau), pos) - r_rx_e,
                             axis=-1) / C_LIGHT
    for _ in range(n_refine):
        p = pos + vel * (tau_e - tau)[:, None]
        tau = np.linalg.norm(np.einsum("nij,nj->ni", rot_z(OMEGA_E * tau), p) - r_rx_e,
                             axis=-1) / C_LIGHT
    d = tau_e - tau
    p = pos + vel * d[:, None]
    R = rot_z(OMEGA_E * tau)
    r = np.einsum("nij,nj->ni", R, p)
    v = np.einsum("nij,nj->ni", R, vel + np.cross(W_IE_E, p))
    return TransmitSolution(t_rx - tau, tau, r, v, st.clk_s + st.clk_drift * d, st.clk_drift,
                            st.tgd_s, np.asarray(st.valid, bool) & np.all(np.isfinite(r), axis=-1))


# ------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class SatGeometry:
    """Predicted geometry for one satellite at N epochs (frame named by the producer).

    range_m (N,), u (N,3) unit LOS satellite minus receiver, range_rate (N,) m/s,
    range_accel (N,) m/s^2 (NaN without receiver acceleration), r_sat, v_sat (N,3)
    satellite at transmit time (inertial velocity), and the TransmitSolution clocks."""

    range_m: np.ndarray
    u: np.ndarray
    range_rate: np.ndarray
    range_accel: np.ndarray
    r_sat: np.ndarray
    v_sat: np.ndarray
    tx: TransmitSolution

    @property
    def valid(self) -> np.ndarray:
        return self.tx.valid


def los_geometry(r_rx, v_rx, r_sat, v_sat, a_rx=None, a_sat=None, light_time_rate: bool = True):
    """Range, LOS unit vector, range rate, range acceleration (module doc equations).

    All inputs (N,3) in one inertial frame (ECI or l): receiver at reception,
    satellite at transmission, inertial velocities/accelerations.
    Returns (rho (N,), u (N,3), rhodot (N,), rhoddot (N,) or NaN if a_rx is None).
    """
    d = np.asarray(r_sat, dtype=float) - np.asarray(r_rx, dtype=float)
    rho = np.linalg.norm(d, axis=-1)
    u = d / rho[..., None]
    dv = np.asarray(v_sat, dtype=float) - np.asarray(v_rx, dtype=float)
    udv = np.sum(u * dv, axis=-1)
    rr = udv / (1.0 + np.sum(u * v_sat, axis=-1) / C_LIGHT) if light_time_rate else udv
    if a_rx is None or a_sat is None:
        acc = np.full(rho.shape, np.nan)
    else:
        da = np.asarray(a_sat, dtype=float) - np.asarray(a_rx, dtype=float)
        acc = np.sum(u * da, axis=-1) + (np.sum(dv * dv, axis=-1) - udv * udv) / rho
    return rho, u, rr, acc


def predict_geometry_l(source, sat: str, t0: GpsTime, frame: LaunchFrame, t, r_l, v_l,
                       a_l=None) -> SatGeometry:
    """Geometry resolved in the launch frame l (implementation (b), inertial, no Sagnac).

    t (N,) processing time of reception; r_l, v_l (N,3) receiver position and
    inertial velocity in l; a_l (N,3) inertial acceleration (optional, for the range
    acceleration). Outputs in l: ``u`` satellite minus receiver.
    """
    r_l = np.asarray(r_l, dtype=float)
    v_l = np.asarray(v_l, dtype=float)
    r_i = frame.to_eci(r_l)
    tx = solve_transmit_eci(source, sat, t0, t, r_i)
    rs_l, vs_l = frame.from_eci(tx.r, tx.v)
    as_l = np.einsum("ij,nj->ni", frame.C_li, gravitation(tx.r))
    rho, u, rr, acc = los_geometry(r_l, v_l, rs_l, vs_l, a_l, as_l)
    return SatGeometry(rho, u, rr, acc, rs_l, vs_l, tx)


def predict_geometry_ecef(source, sat: str, t0: GpsTime, t, r_rx_e, v_rx_e) -> SatGeometry:
    """Geometry in ECEF at reception (implementation (a), Sagnac by rotation).

    r_rx_e (N,3) receiver ECEF, v_rx_e (N,3) Earth-relative velocity. ``u`` and
    ``r_sat`` are in ECEF(t_rx) axes; ``v_sat`` is the inertial velocity in those axes.
    """
    r_rx_e = np.asarray(r_rx_e, dtype=float)
    tx = solve_transmit_ecef(source, sat, t0, t, r_rx_e)
    v_rx_inert = np.asarray(v_rx_e, dtype=float) + np.cross(W_IE_E, r_rx_e)
    rho, u, rr, acc = los_geometry(r_rx_e, v_rx_inert, tx.r, tx.v)
    return SatGeometry(rho, u, rr, acc, tx.r, tx.v, tx)


# ------------------------------------------------------------------------- error model
@dataclass(frozen=True)
class GnssErrorConfig:
    """Switchable measurement error sources of the simulation (SI units).

    * ``white_noise``: ``pr_sigma_m`` / ``prr_sigma_m_s`` 1-sigma white noise (the
      paper's 10 m and 0.3 m/s are 3-sigma: preset :meth:`paper`).
    * ``clock``: receiver clock (:class:`~deepnav.gnss.rxclock.ReceiverClockConfig`).
    * ``orbit_clock``: satellite orbit/clock error of the *truth* relative to what the
      receiver decodes (broadcast): ``'none'`` (truth = broadcast), ``'precise'``
      (truth = the ``precise`` source passed to :func:`simulate_observables`, e.g.
      :class:`PreciseSource` on an SP3), ``'synthetic'`` (a constant radial / along /
      cross-track offset and clock offset per satellite, 1-sigma
      ``orbit_sigma_rac_m`` and ``sat_clock_sigma_m``, typical broadcast SISRE).
    * ``iono``: Klobuchar from the broadcast header (``nav.klobuchar``), or
      ``klobuchar`` = (alpha (4,), beta (4,)) if given, or, when neither exists (the
      embedded nominal constellation), :data:`DEFAULT_KLOBUCHAR` (the broadcast set of
      2 April 2005, a mid-solar-cycle day); scaled by the electron content above the
      vehicle (zero above 1000 km). ``tropo``: Saastamoinen, standard
      atmosphere, mapping ``tropo_mapping`` ('niell' or 'sine'), decaying above the
      tropopause, zero above 50 km. ``atmosphere_rates``: include ``-dI/dt + dT/dt``
      in the pseudorange rate.
    * ``multipath``: per-satellite first-order Gauss-Markov on the pseudorange,
      correlation time ``multipath_tau_s``, elevation-dependent 1-sigma
      ``s(el) = s90 + (s0 - s90) exp(-el / el_scale)``.
    """

    white_noise: bool = True
    pr_sigma_m: float = 10.0 / 3.0
    prr_sigma_m_s: float = 0.1
    clock: ReceiverClockConfig = ReceiverClockConfig()
    orbit_clock: str = "none"
    orbit_sigma_rac_m: tuple[float, float, float] = (0.3, 1.0, 0.6)
    sat_clock_sigma_m: float = 0.5
    iono: bool = True
    klobuchar: tuple | None = None
    tropo: bool = True
    tropo_mapping: str = "niell"
    atmosphere_rates: bool = True
    multipath: bool = False
    multipath_sigma0_m: float = 2.0
    multipath_sigma90_m: float = 0.2
    multipath_el_scale: float = 15.0 * DEG
    multipath_tau_s: float = 10.0

    def __post_init__(self):
        if self.orbit_clock not in ("none", "precise", "synthetic"):
            raise ValueError(f"GnssErrorConfig.orbit_clock: {self.orbit_clock!r}, expected "
                             "'none', 'precise' or 'synthetic'")
        if self.tropo_mapping not in ("niell", "sine"):
            raise ValueError(f"GnssErrorConfig.tropo_mapping: {self.tropo_mapping!r}")

    @classmethod
    def paper(cls) -> "GnssErrorConfig":
        """The paper's receiver: 10 m / 0.3 m/s at 3-sigma white noise, TCXO clock,
        Klobuchar and Saastamoinen/Niell atmosphere, no orbit error, no multipath."""
        return cls()

    @classmethod
    def perfect(cls) -> "GnssErrorConfig":
        """Every error source off: measurements equal the geometry (plus nothing)."""
        return cls(white_noise=False, clock=ReceiverClockConfig(enabled=False), iono=False,
                   tropo=False, atmosphere_rates=False)


#: column -> (unit, description) of :class:`ObservationTable` (and its Parquet file)
OBS_COLUMNS = {
    "k": ("-", "index of the epoch in the truth sample grid (int64)"),
    "t_s": ("s", "processing time of the true reception epoch, since t0"),
    "week": ("-", "GPST week of reception (int32)"),
    "sow_s": ("s", "GPST seconds of week of reception"),
    "t_rx_clock_s": ("s", "receiver time tag t_s + dt_r (s since t0)"),
    "sat": ("-", "satellite id, e.g. 'G05'"),
    "pr_m": ("m", "pseudorange rho + c(dt_r - dt_s) + I + T + MP + noise"),
    "prr_m_s": ("m/s", "pseudorange rate rhodot + c(ddt_r - ddt_s) - dI/dt + dT/dt + noise"),
    "cn0_dbhz": ("dB-Hz", "carrier-to-noise density"),
    "el_rad": ("rad", "elevation above the local geodetic horizon"),
    "az_rad": ("rad", "azimuth from north toward east"),
    "flags": ("-", "visibility bit word, see deepnav.gnss.visibility.FLAG_DOC (int16)"),
    "range_m": ("m", "true geometric range (inertial, light-time solved)"),
    "range_rate_m_s": ("m/s", "true geometric range rate"),
    "rx_clk_s": ("s", "true receiver clock bias dt_r"),
    "rx_clk_drift": ("s/s", "true receiver clock drift"),
    "sat_clk_s": ("s", "true satellite L1 clock dt_s (incl. relativistic, minus TGD)"),
    "iono_m": ("m", "true ionospheric code delay"),
    "tropo_m": ("m", "true tropospheric delay"),
    "multipath_m": ("m", "true multipath error"),
}


@dataclass(frozen=True)
class ObservationTable:
    """Simulated measurements, one row per (epoch, satellite); ``columns`` maps the
    names of :data:`OBS_COLUMNS` to (M,) arrays. ``t0`` the run epoch."""

    columns: dict
    t0: GpsTime
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self):
        return len(self.columns["t_s"])

    def to_arrow(self):
        import pyarrow as pa
        md = {f"unit.{k}": v[0] for k, v in OBS_COLUMNS.items()}
        md.update({f"doc.{k}": v[1] for k, v in OBS_COLUMNS.items()})
        md.update({"t0_week": str(self.t0.week), "t0_sow": repr(self.t0.sow)})
        md.update({str(k): str(v) for k, v in self.meta.items()})
        arrays = {k: pa.array(np.asarray(self.columns[k])) for k in OBS_COLUMNS if k in self.columns}
        tbl = pa.table(arrays)
        return tbl.replace_schema_metadata({k.encode(): v.encode() for k, v in md.items()})


def write_observations_parquet(table: ObservationTable, path) -> None:
    """Write the table to Parquet atomically (temporary file in the same directory,
    then ``os.replace``). Units and descriptions go into the schema metadata."""
    import pyarrow.parquet as pq
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".obs_", suffix=".parquet.tmp", dir=d)
    os.close(fd)
    try:
        pq.write_table(table.to_arrow(), tmp)
        m = os.umask(0o022)
        os.umask(m)
        os.chmod(tmp, 0o666 & ~m)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def measurement_indices(t, rate_hz: float | None) -> np.ndarray:
    """Indices k of a uniform grid t (N,) that fall on a measurement grid of rate_hz
    (every ``step = 1/(rate dt)`` samples, which must be an integer); None = all."""
    t = np.asarray(t, dtype=float)
    if rate_hz is None or t.size < 2:
        return np.arange(t.size)
    dt = float(t[1] - t[0])
    step = 1.0 / (rate_hz * dt)
    istep = int(round(step))
    if istep < 1 or abs(step - istep) > 1e-6 * step:
        raise ValueError(f"measurement rate {rate_hz} Hz is not a whole divisor of the "
                         f"sample rate {1.0 / dt:.9g} Hz")
    return np.arange(0, t.size, istep)


def _rac_offset(r, v, rac):
    """ECI/ECEF offset from (radial, along, cross) components, (N,3)."""
    er = r / np.linalg.norm(r, axis=-1, keepdims=True)
    h = np.cross(r, v)
    ec = h / np.linalg.norm(h, axis=-1, keepdims=True)
    ea = np.cross(ec, er)
    return rac[0] * er + rac[1] * ea + rac[2] * ec


def _gauss_markov(n, dt, tau, rng):
    from scipy.signal import lfilter
    phi = np.exp(-dt / tau)
    w = rng.standard_normal(n) * np.sqrt(1.0 - phi * phi)
    x0 = rng.standard_normal()
    return lfilter([1.0], [1.0, -phi], w, zi=[phi * x0])[0]


_GEOMETRY_CACHE: dict = {}


def _fingerprint(*arrays):
    """A content key for large arrays (shape + a strided sample + the sum)."""
    key = []
    for a in arrays:
        a = np.ascontiguousarray(a)
        flat = a.reshape(-1)
        key.append((a.shape, float(flat.sum()), flat[:: max(1, flat.size // 64)].tobytes()))
    return tuple(key)


def _sat_geometry(tx, t, r_i, v_i, r_rx_e, lat, lon, h, C_lb, frame, vis, link, cfg, klob, tow, doy, dt_meas, n):
    """Deterministic part of one satellite's measurements: (rho, rhodot, el, az, flags,
    C/N0, iono, tropo, d(tropo - iono)/dt, dt_s - TGD, satellite clock drift)."""
    valid = tx.valid
    rho, u_i, rr, _ = los_geometry(r_i, v_i, tx.r, tx.v)
    rs_e = eci_to_ecef(t, tx.r)             # satellite in ECEF(t_rx) axes (Sagnac-rotated)
    with np.errstate(invalid="ignore"):
        el, az = elevation_azimuth(r_rx_e, rs_e)
    if vis.boresight_b is not None and C_lb is not None:
        u_l = np.einsum("ij,nj->ni", frame.C_li, u_i)
        theta = off_boresight(u_l, C_lb, vis.boresight_b)
        fov_theta = theta
    else:
        theta = np.pi / 2.0 - el                # antenna pointing up
        fov_theta = None
    flags = visibility_flags(vis, r_rx_e, rs_e, h, el, fov_theta, valid)
    cn0 = cn0_dbhz(rho, theta, link, in_atmosphere=h < atm.TROPO_TOP_M)
    iono = np.zeros(n)
    if klob is not None:
        iono = atm.iono_delay_m(klob[0], klob[1], lat, lon, h, az, el, tow)
    tropo = atm.tropo_delay_m(lat, h, el, doy, cfg.tropo_mapping) if cfg.tropo else np.zeros(n)
    if cfg.atmosphere_rates and n > 1:
        d_atm = np.gradient(tropo - iono, dt_meas)
    else:
        d_atm = np.zeros(n)
    return rho, rr, el, az, flags, cn0, iono, tropo, d_atm, tx.clk_s - tx.tgd_s, tx.clk_drift


def simulate_observables(track: ReceiverTrack, nav, t0: GpsTime, cfg: GnssErrorConfig,
                         rng: np.random.Generator, rate_hz: float | None = 100.0,
                         sats=None, precise=None, vis: VisibilityConfig = VisibilityConfig(),
                         link: LinkBudgetConfig = LinkBudgetConfig(),
                         keep_invisible: bool = False) -> ObservationTable:
    """Simulate pseudorange and pseudorange rate for every satellite at ``rate_hz``.

    track: receiver in l (see :class:`ReceiverTrack`; a Truth can be wrapped with
    :meth:`ReceiverTrack.from_truth`); nav: broadcast source (``sat_state``,
    ``satellites()``, ``klobuchar``); t0 the run epoch; sats: ids to simulate
    (default all GPS satellites of ``nav``); precise: truth satellite source for
    ``orbit_clock='precise'``. Vectorized over time per satellite; rows are sorted
    by epoch then satellite, and only visible rows are kept unless
    ``keep_invisible``. Random draws in a fixed order from ``rng``: receiver clock,
    then per satellite (sorted) orbit offset, multipath, pseudorange noise, rate noise.
    """
    if cfg.orbit_clock == "precise" and precise is None:
        raise ValueError("GnssErrorConfig.orbit_clock='precise' needs a precise source")
    idx = measurement_indices(track.t, rate_hz)
    t = track.t[idx]
    n = t.size
    k_index = idx if track.index is None else np.asarray(track.index)[idx]
    r_l, v_l = track.r_l[idx], track.v_l[idx]
    frame = track.frame
    r_i, v_i = frame.to_eci(r_l, v_l)
    r_rx_e = eci_to_ecef(t, r_i)
    lat, lon, h = ecef_to_geodetic(r_rx_e)
    C_lb = None if track.C_lb is None else track.C_lb[idx]
    dt_meas = float(t[1] - t[0]) if n > 1 else 1.0
    clk_b, clk_d = simulate_clock(cfg.clock, n, dt_meas, rng)

    gps = t0 + 0.0
    tow = np.mod(gps.sow + t, SECONDS_PER_WEEK)
    day0 = gps.to_datetime()
    doy = (day0 - _dt.datetime(day0.year, 1, 1)).total_seconds() / 86400.0 + 1.0 + t / 86400.0
    klob = None
    if cfg.iono:
        klob = cfg.klobuchar or getattr(nav, "klobuchar", None) or DEFAULT_KLOBUCHAR

    if sats is None:
        sats = [s for s in nav.satellites() if s.startswith("G")]
    sats = sorted(sats)
    truth_src = precise if cfg.orbit_clock == "precise" else nav
    out = {k: [] for k in OBS_COLUMNS}
    # The noise-free geometry of a satellite depends only on the receiver track, the
    # truth ephemeris, t0 and the visibility/link/atmosphere settings: Monte Carlo runs
    # over the same trajectory share it (memoized), and only the random error terms are
    # drawn per run. Synthetic orbit errors change the geometry, so they bypass the cache.
    cache_key = None
    if cfg.orbit_clock != "synthetic":
        cache_key = (_fingerprint(t, r_i, v_i), id(truth_src), t0, vis, link, cfg.iono,
                     repr(klob), cfg.tropo, cfg.tropo_mapping, cfg.atmosphere_rates,
                     None if C_lb is None else _fingerprint(C_lb))
    for sat in sats:
        g = _GEOMETRY_CACHE.get((cache_key, sat)) if cache_key is not None else None
        if g is None or g[0] is not truth_src:
            tx = solve_transmit_eci(truth_src, sat, t0, t, r_i)
            if cfg.orbit_clock == "synthetic":
                rac = np.asarray(cfg.orbit_sigma_rac_m) * rng.standard_normal(3)
                dclk = cfg.sat_clock_sigma_m * rng.standard_normal() / C_LIGHT
                off = _rac_offset(tx.r, tx.v, rac)
                tx = dataclasses.replace(tx, r=tx.r + off, clk_s=tx.clk_s + dclk)
            geo = _sat_geometry(tx, t, r_i, v_i, r_rx_e, lat, lon, h, C_lb, frame, vis, link, cfg, klob,
                                tow, doy, dt_meas, n)
            if cache_key is not None:
                if len(_GEOMETRY_CACHE) > 256:
                    _GEOMETRY_CACHE.clear()
                _GEOMETRY_CACHE[(cache_key, sat)] = (truth_src, geo)
        else:
            geo = g[1]
        rho, rr, el, az, flags, cn0, iono, tropo, d_atm, dts, clk_drift = geo
        mp = np.zeros(n)
        if cfg.multipath:
            s_el = cfg.multipath_sigma90_m + (cfg.multipath_sigma0_m - cfg.multipath_sigma90_m) \
                * np.exp(-np.maximum(el, 0.0) / cfg.multipath_el_scale)
            mp = s_el * _gauss_markov(n, dt_meas, cfg.multipath_tau_s, rng)
        if cfg.white_noise:
            npr = cfg.pr_sigma_m * rng.standard_normal(n)
            nprr = cfg.prr_sigma_m_s * rng.standard_normal(n)
        else:
            npr = nprr = np.zeros(n)
        pr = rho + C_LIGHT * (clk_b - dts) + iono + tropo + mp + npr
        prr = rr + C_LIGHT * (clk_d - clk_drift) + d_atm + nprr

        keep = np.ones(n, bool) if keep_invisible else (flags & VISIBLE).astype(bool)
        cols = dict(k=k_index, t_s=t, week=np.full(n, gps.week, np.int32) + ((gps.sow + t) // SECONDS_PER_WEEK).astype(np.int32),
                    sow_s=tow, t_rx_clock_s=t + clk_b, sat=np.full(n, sat), pr_m=pr,
                    prr_m_s=prr, cn0_dbhz=cn0, el_rad=el, az_rad=az, flags=flags,
                    range_m=rho, range_rate_m_s=rr, rx_clk_s=clk_b, rx_clk_drift=clk_d,
                    sat_clk_s=dts, iono_m=iono, tropo_m=tropo, multipath_m=mp)
        for kk, vv in cols.items():
            out[kk].append(np.asarray(vv)[keep])
    cat = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in out.items()}
    order = np.lexsort((cat["sat"], cat["k"])) if len(cat["k"]) else np.zeros(0, int)
    cat = {k: v[order] for k, v in cat.items()}
    cat["k"] = cat["k"].astype(np.int64)
    cat["flags"] = cat["flags"].astype(np.int16)
    cat["week"] = cat["week"].astype(np.int32)
    if "sat" in cat:
        cat["sat"] = cat["sat"].astype(str)
    meta = {"rate_hz": rate_hz, "error_config": repr(cfg),
            "klobuchar": repr(None if klob is None else [list(map(float, klob[0])), list(map(float, klob[1]))])}
    return ObservationTable(cat, t0, meta)
