"""Aircraft and ground-vehicle truths built from a list of manoeuvre segments.

Kinematics (relative to the Earth, local NED)
---------------------------------------------
The path is described by speed ``V``, heading ``psi`` (from north, toward
east) and flight-path angle ``gamma`` (positive up), all functions of time::

    v_n = V [cos(gamma) cos(psi), cos(gamma) sin(psi), -sin(gamma)]
    dlat/dt = v_N / (R_N + h),  dlon/dt = v_E / ((R_E + h) cos(lat)),  dh/dt = -v_D

Each segment changes ``(V, psi, gamma)`` by ``(dV, dpsi, dgamma)`` with the
same smooth-trapezoid profile ``q(t) = q0 + dq P(tau)``: the rate ``dq P'``
rises over ``ramp`` s as a raised cosine, holds, and falls back over ``ramp`` s
(``ramp = duration / 2`` gives a raised-cosine bell). ``P`` is C2, so the
rates are C1, accelerations are continuous and the jerk is finite.

Pedestrian legs (:class:`Walk`) add step oscillations at ``step_hz`` on top of the
trapezoid: forward speed ``V += e(tau) surge sin(w tau)`` and flight-path angle
``gamma += e(tau) (bounce w / V_ref) cos(w tau)`` (a vertical bounce of about ``bounce`` m,
vertical specific force ``bounce w^2``), ``w = 2 pi step_hz``, ``V_ref`` the leg's mean speed;
the device does not pitch with the bounce (pitch = gamma minus its oscillation) and rolls
side to side, ``roll += e(tau) sway sin(w tau / 2)`` (one sway per stride). The envelope
``e`` is a raised-cosine ramp over ``min(0.5 s, T/4)`` at both ends, so speed, rates and the
specific force stay continuous across legs.

Attitude follows the velocity: yaw = ``psi``, pitch = ``gamma`` and, for an
aircraft (``bank="coordinated"``), the coordinated-turn bank
``phi = atan(V dpsi/dt / G0)``; a ground vehicle (``bank="none"``) keeps zero
roll. ``C_nb = dcm_nb_from_euler(phi, gamma, psi)``.

Inertial quantities
-------------------
With ``C_en(lat, lon)`` (NED -> ECEF) and ``w_en_n = [v_E/(R_E+h), -v_N/(R_N+h),
-v_E tan(lat)/(R_E+h)]``::

    v_e = C_en v_n,                 a_e = C_en (dv_n/dt + w_en_n x v_n)
    a_i (in e) = a_e + 2 w_ie x v_e + w_ie x (w_ie x r_e)
    f_b = C_be (a_i - G(r_e))                         (G: WGS-84 to J6)
    w_ib_b = C_bn (C_ne w_ie_e + w_en_n) + w_nb_b     (w_nb_b from the Euler rates)

and the truth is expressed in the launch-inertial frame of the start point
(origin at the start, ``azimuth = heading0``): ``C_lb = C_li C_ie(t) C_en C_nb``.
Latitude, longitude and height come from DOP853 (rtol 1e-12) between
breakpoints, with dense output; increments are Gauss-Legendre quadratures of
the continuous ``w_ib_b(t)`` and ``f_b(t)`` (intervals containing a breakpoint
are split there), as in :mod:`deepnav.trajectory.ballistic`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..attitude import dcm_nb_from_euler
from ..constants import DEG, G0, OMEGA_E
from ..earth import dcm_en_ned, geodetic_to_ecef, gravitation, radii_of_curvature
from ..frames import LaunchFrame, dcm_ei
from ._quadrature import euler_lb_rates_to_w_b, integrate_intervals
from .base import Truth

__all__ = ["Maneuver", "Straight", "Accelerate", "Turn", "Climb", "Walk", "segment_truth",
           "aircraft_demo_segments", "ground_demo_segments", "pedestrian_demo_segments"]


# ----------------------------------------------------------------------------- segments
@dataclass(frozen=True)
class Maneuver:
    """Primitive segment: over ``duration`` s change speed by ``d_speed`` m/s, heading by
    ``d_heading`` rad and flight-path angle by ``d_fpa`` rad with the smooth-trapezoid
    profile whose rate ramps take ``ramp`` s at each end (None: ``duration / 2``, a bell)."""

    duration: float
    d_speed: float = 0.0
    d_heading: float = 0.0
    d_fpa: float = 0.0
    ramp: float | None = None
    osc: tuple | None = None        # (step_hz, bounce m, surge m/s, sway rad): see Walk

    def resolve(self, speed, fpa):
        return [self]


@dataclass(frozen=True)
class Straight:
    """Constant speed, heading and flight-path angle for ``duration`` s (speed 0: static)."""

    duration: float

    def resolve(self, speed, fpa):
        return [Maneuver(self.duration)]


@dataclass(frozen=True)
class Accelerate:
    """Change the speed by ``d_speed`` m/s over ``duration`` s (acceleration ramps of
    ``ramp`` s, None: a raised-cosine bell over the whole segment)."""

    duration: float
    d_speed: float
    ramp: float | None = None

    def resolve(self, speed, fpa):
        if speed + self.d_speed < 0:
            raise ValueError(f"Accelerate: final speed {speed + self.d_speed} m/s is negative")
        return [Maneuver(self.duration, d_speed=self.d_speed, ramp=self.ramp)]


@dataclass(frozen=True)
class Turn:
    """Change the heading by ``d_heading`` rad (positive: to the right, clockwise seen
    from above) at a turn rate ``rate`` rad/s, or on a ``radius`` m at the current speed,
    or over a given ``duration`` s. The rate ramps in and out over ``ramp`` s; the
    heading change of the ramps is included (duration = |d_heading| / rate + ramp)."""

    d_heading: float
    rate: float | None = None
    radius: float | None = None
    duration: float | None = None
    ramp: float = 5.0

    def resolve(self, speed, fpa):
        given = [x is not None for x in (self.rate, self.radius, self.duration)]
        if sum(given) != 1:
            raise ValueError("Turn: give exactly one of rate, radius, duration")
        if self.duration is not None:
            return [Maneuver(self.duration, d_heading=self.d_heading,
                             ramp=min(self.ramp, self.duration / 2))]
        rate = self.rate
        if self.radius is not None:
            if speed <= 0 or self.radius <= 0:
                raise ValueError("Turn: a radius needs a positive speed and radius")
            rate = speed * math.cos(fpa) / self.radius
        if rate <= 0:
            raise ValueError("Turn: rate must be positive (the sign of d_heading gives the side)")
        T = abs(self.d_heading) / rate + self.ramp
        return [Maneuver(T, d_heading=self.d_heading, ramp=min(self.ramp, T / 2))]


@dataclass(frozen=True)
class Climb:
    """Climb (``d_height`` > 0) or descend by ``d_height`` m at flight-path angle ``fpa``
    rad (magnitude; the sign follows d_height), at constant speed: pitch-up transition of
    ``transition`` s, straight climb, pitch-down transition. Starts and ends level."""

    d_height: float
    fpa: float = 5.0 * DEG
    transition: float = 4.0

    def resolve(self, speed, fpa):
        if abs(fpa) > 1e-12:
            raise ValueError("Climb: must start from level flight")
        if speed <= 0:
            raise ValueError("Climb: needs a positive speed")
        g1 = math.copysign(abs(self.fpa), self.d_height)
        T = self.transition
        # height gained in one transition (bell profile, exact by Gauss-Legendre)
        x, w = np.polynomial.legendre.leggauss(24)
        s = 0.5 * (x + 1.0)
        P = s - np.sin(2 * np.pi * s) / (2 * np.pi)
        dh_tr = speed * T * 0.5 * float(np.sum(w * np.sin(g1 * P)))
        # the pitch-down transition gains the same by symmetry
        hold = (self.d_height - 2.0 * dh_tr) / (speed * math.sin(g1))
        if hold < 0:
            raise ValueError(f"Climb: d_height {self.d_height} m too small for fpa "
                             f"{self.fpa} rad and transitions of {T} s")
        return [Maneuver(T, d_fpa=g1), Maneuver(hold), Maneuver(T, d_fpa=-g1)]


@dataclass(frozen=True)
class Walk:
    """Pedestrian leg of ``duration`` s: steps at ``step_hz`` (module doc: vertical bounce of
    ``bounce`` m, forward surge of ``surge`` m/s, side sway of ``sway`` rad), while changing
    the speed by ``d_speed`` m/s (start walking, stop) and the heading by ``d_heading`` rad
    (a tight turn: 90 deg in 2 s), with trapezoid ramps of ``ramp`` s (None: a bell). The
    mean speed over the leg must be >= 0.2 m/s; stand still with :class:`Straight`."""

    duration: float
    d_speed: float = 0.0
    d_heading: float = 0.0
    step_hz: float = 2.0
    bounce: float = 0.02
    surge: float = 0.1
    sway: float = 2.0 * DEG
    ramp: float | None = None

    def resolve(self, speed, fpa):
        if abs(fpa) > 1e-12:
            raise ValueError("Walk: must start level")
        if speed + 0.5 * self.d_speed < 0.2:
            raise ValueError(f"Walk: mean speed {speed + 0.5 * self.d_speed} m/s below 0.2 m/s")
        if not (0.5 <= self.step_hz <= 4.0) or min(self.bounce, self.surge, self.sway) < 0:
            raise ValueError("Walk: step_hz in [0.5, 4] Hz, bounce, surge, sway >= 0")
        return [Maneuver(self.duration, d_speed=self.d_speed, d_heading=self.d_heading, ramp=self.ramp,
                         osc=(float(self.step_hz), float(self.bounce), float(self.surge),
                              float(self.sway)))]


def _envelope(tau, T):
    """Raised-cosine ramps of min(0.5, T/4) s at both ends: (e, e') arrays."""
    Tr = min(0.5, T / 4.0)
    tau = np.clip(tau, 0.0, T)
    u = np.minimum(tau, T - tau)
    sgn = np.where(tau <= T - tau, 1.0, -1.0)
    r = u < Tr
    e = np.where(r, 0.5 * (1 - np.cos(np.pi * u / Tr)), 1.0)
    de = np.where(r, sgn * 0.5 * np.pi / Tr * np.sin(np.pi * u / Tr), 0.0)
    return e, de


# ----------------------------------------------------------------------------- profile
def _profile(tau, T, Tr):
    """Smooth-trapezoid step P(tau) on [0, T] with rate ramps Tr: (P, P', P'') arrays."""
    tau = np.clip(tau, 0.0, T)
    L = T - Tr                                  # integral of the unnormalized rate

    def ramp_int(u):                            # int_0^u (1 - cos(pi x / Tr)) / 2 dx
        return 0.5 * u - Tr / (2 * np.pi) * np.sin(np.pi * u / Tr)

    r = np.ones_like(tau)
    dr = np.zeros_like(tau)
    I = ramp_int(Tr) + (tau - Tr)
    a = tau < Tr
    r[a] = 0.5 * (1 - np.cos(np.pi * tau[a] / Tr))
    dr[a] = 0.5 * np.pi / Tr * np.sin(np.pi * tau[a] / Tr)
    I[a] = ramp_int(tau[a])
    b = tau > T - Tr
    u = T - tau[b]
    r[b] = 0.5 * (1 - np.cos(np.pi * u / Tr))
    dr[b] = -0.5 * np.pi / Tr * np.sin(np.pi * u / Tr)
    I[b] = L - ramp_int(u)
    return I / L, r / L, dr / L


class _Path:
    """Table of resolved segments, with vectorized (V, psi, gamma) and derivatives."""

    def __init__(self, segments, speed0, heading0):
        self.t0, self.T, self.Tr, self.q0, self.dq, self.osc = [], [], [], [], [], []
        t, q = 0.0, np.array([speed0, heading0, 0.0])
        for i, seg in enumerate(segments):
            try:
                prims = seg.resolve(q[0], q[2])
            except AttributeError:
                raise TypeError(f"segments[{i}]: not a segment ({type(seg).__name__})") from None
            except ValueError as e:
                raise ValueError(f"segments[{i}] ({type(seg).__name__}): {e}") from None
            for m in prims:
                if m.duration <= 0:
                    raise ValueError(f"segments[{i}] ({type(seg).__name__}): duration must be "
                                     f"> 0, got {m.duration}")
                Tr = m.duration / 2 if m.ramp is None else m.ramp
                if not (0 < Tr <= m.duration / 2):
                    raise ValueError(f"segments[{i}] ({type(seg).__name__}): ramp must be in "
                                     f"(0, duration/2], got {m.ramp}")
                dq = np.array([m.d_speed, m.d_heading, m.d_fpa])
                if q[0] + dq[0] < -1e-12:
                    raise ValueError(f"segments[{i}]: the speed would become negative")
                if abs(q[2] + dq[2]) >= np.pi / 2:
                    raise ValueError(f"segments[{i}]: flight-path angle out of (-90, 90) deg")
                self.t0.append(t)
                self.T.append(m.duration)
                self.Tr.append(Tr)
                self.q0.append(q.copy())
                self.dq.append(dq)
                self.osc.append(m.osc if m.osc is not None else (0.0, 0.0, 0.0, 0.0))
                t += m.duration
                q = q + dq
        if not self.t0:
            raise ValueError("segments: empty list")
        self.t0 = np.array(self.t0)
        self.T = np.array(self.T)
        self.Tr = np.array(self.Tr)
        self.q0 = np.array(self.q0)
        self.dq = np.array(self.dq)
        self.osc = np.array(self.osc, dtype=float)
        self.has_osc = bool(np.any(self.osc[:, 0] > 0))
        self.t_end = t
        bps = [self.t0, self.t0 + self.Tr, self.t0 + self.T - self.Tr, self.t0 + self.T]
        self.breakpoints = np.unique(np.concatenate(bps))

    def eval(self, ts):
        """q, dq/dt, d2q/dt2, each (M, 3) for q = (V, psi, gamma)."""
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        k = np.clip(np.searchsorted(self.t0, ts, side="right") - 1, 0, len(self.t0) - 1)
        T, Tr = self.T[k], self.Tr[k]
        P = np.empty_like(ts)
        dP = np.empty_like(ts)
        d2P = np.empty_like(ts)
        for j in np.unique(k):
            m = k == j
            P[m], dP[m], d2P[m] = _profile(ts[m] - self.t0[j], T[m][0], Tr[m][0])
        dq = self.dq[k]
        q, dq1, dq2 = self.q0[k] + dq * P[:, None], dq * dP[:, None], dq * d2P[:, None]
        if self.has_osc:
            o = self.oscillation(ts, k)
            q[:, 0] += o[0]
            dq1[:, 0] += o[1]
            q[:, 2] += o[2]
            dq1[:, 2] += o[3]
        return q, dq1, dq2

    def oscillation(self, ts, k=None):
        """Step oscillations (module doc): (dV, dV', dgamma, dgamma', droll, droll') arrays."""
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        if k is None:
            k = np.clip(np.searchsorted(self.t0, ts, side="right") - 1, 0, len(self.t0) - 1)
        out = np.zeros((6, ts.size))
        for j in np.unique(k):
            f, bounce, surge, sway = self.osc[j]
            if f <= 0:
                continue
            m = k == j
            tau = ts[m] - self.t0[j]
            e, de = _envelope(tau, self.T[j])
            w = 2 * np.pi * f
            vref = self.q0[j][0] + 0.5 * self.dq[j][0]
            s1, c1 = np.sin(w * tau), np.cos(w * tau)
            s2, c2 = np.sin(0.5 * w * tau), np.cos(0.5 * w * tau)
            g = bounce * w / vref
            out[0, m] = e * surge * s1
            out[1, m] = de * surge * s1 + e * surge * w * c1
            out[2, m] = e * g * c1
            out[3, m] = de * g * c1 - e * g * w * s1
            out[4, m] = e * sway * s2
            out[5, m] = de * sway * s2 + e * sway * 0.5 * w * c2
        return out


# ----------------------------------------------------------------------------- truth
class _Model:
    def __init__(self, path: _Path, lat0, lon0, h0, bank):
        if bank not in ("coordinated", "none"):
            raise ValueError(f"bank: 'coordinated' or 'none', got {bank!r}")
        self.path, self.bank = path, bank
        self.y0 = np.array([lat0, lon0, h0], dtype=float)

    def v_n(self, ts):
        q, dq, _ = self.path.eval(ts)
        V, psi, gam = q.T
        return V[:, None] * np.stack([np.cos(gam) * np.cos(psi), np.cos(gam) * np.sin(psi),
                                      -np.sin(gam)], -1)

    def rhs(self, t, y):
        vn = self.v_n(np.array([t]))[0]
        RN, RE = radii_of_curvature(y[0])
        return np.array([vn[0] / (RN + y[2]), vn[1] / ((RE + y[2]) * math.cos(y[0])), -vn[2]])

    def integrate(self, t_end):
        edges = np.concatenate([[0.0], self.path.breakpoints[(self.path.breakpoints > 0)
                                                             & (self.path.breakpoints < t_end)],
                                [t_end]])
        y = self.y0.copy()
        self.pieces = []
        for a, b in zip(edges[:-1], edges[1:]):
            sol = solve_ivp(self.rhs, (a, b), y, method="DOP853", rtol=1e-12,
                            atol=[1e-15, 1e-15, 1e-9], dense_output=True)
            if not sol.success:
                raise RuntimeError(f"segment_truth: ODE solver failed on [{a}, {b}] s: "
                                   f"{sol.message}")
            self.pieces.append((a, sol.sol))
            y = sol.y[:, -1]
        self.starts = np.array([p[0] for p in self.pieces])

    def geodetic(self, ts):
        out = np.empty((ts.shape[0], 3))
        idx = np.clip(np.searchsorted(self.starts, ts, side="right") - 1, 0,
                      len(self.pieces) - 1)
        for j in np.unique(idx):
            m = idx == j
            out[m] = self.pieces[j][1](ts[m]).T
        return out

    def full(self, ts):
        """Everything at times ts: r_e, v_e, a_i (in e), C_eb, w_ib_b, f_b."""
        ts = np.asarray(ts, dtype=float)
        lat, lon, h = self.geodetic(ts).T
        q, dq, d2q = self.path.eval(ts)
        V, psi, gam = q.T
        dV, dpsi, dgam = dq.T
        d2psi = d2q[:, 1]
        cg, sg, cp, sp = np.cos(gam), np.sin(gam), np.cos(psi), np.sin(psi)
        u = np.stack([cg * cp, cg * sp, -sg], -1)
        du = np.stack([-sg * dgam * cp - cg * sp * dpsi, -sg * dgam * sp + cg * cp * dpsi,
                       -cg * dgam], -1)
        v_n = V[:, None] * u
        dv_n = dV[:, None] * u + V[:, None] * du
        RN, RE = radii_of_curvature(lat)
        w_en_n = np.stack([v_n[:, 1] / (RE + h), -v_n[:, 0] / (RN + h),
                           -v_n[:, 1] * np.tan(lat) / (RE + h)], -1)
        C_en = dcm_en_ned(lat, lon)
        r_e = geodetic_to_ecef(lat, lon, h)
        v_e = np.einsum("nij,nj->ni", C_en, v_n)
        a_e = np.einsum("nij,nj->ni", C_en, dv_n + np.cross(w_en_n, v_n))
        w = np.array([0.0, 0.0, OMEGA_E])
        a_i = a_e + 2.0 * np.cross(w, v_e) + np.cross(w, np.cross(w, r_e))
        f_e = a_i - gravitation(r_e)
        # attitude
        if self.bank == "coordinated":
            x = V * dpsi / G0
            roll = np.arctan(x)
            droll = (dV * dpsi + V * d2psi) / G0 / (1.0 + x * x)
        else:
            roll = np.zeros_like(V)
            droll = np.zeros_like(V)
        pitch, dpitch = gam, dgam
        if self.path.has_osc:                  # pedestrian: no pitch with the bounce; side sway
            o = self.path.oscillation(ts)
            pitch, dpitch = gam - o[2], dgam - o[3]
            roll, droll = roll + o[4], droll + o[5]
        C_nb = dcm_nb_from_euler(roll, pitch, psi)
        C_eb = C_en @ C_nb
        f_b = np.einsum("nji,nj->ni", C_eb, f_e)
        w_nb_b = euler_lb_rates_to_w_b(psi, pitch, roll, dpsi, dpitch, droll)   # same z-y-x order
        w_in_n = np.einsum("nji,j->ni", C_en, w) + w_en_n
        w_ib_b = np.einsum("nji,nj->ni", C_nb, w_in_n) + w_nb_b
        return r_e, v_e, a_i, C_eb, w_ib_b, f_b


def segment_truth(segments, lat0, lon0, h0, heading0, speed0=0.0, rate_hz=200.0,
                  bank="coordinated", name="segments", n_nodes=4) -> Truth:
    """Truth of a segment profile.

    segments: sequence of :class:`Straight`, :class:`Accelerate`, :class:`Turn`,
        :class:`Climb`, :class:`Maneuver` (anything with ``resolve(speed, fpa)``).
    lat0, lon0 (rad), h0 (m), heading0 (rad from north), speed0 (m/s): start state
        (level, flight-path angle 0).
    rate_hz: sample rate; the grid ends at the last sample not after the profile's end.
    bank: ``"coordinated"`` (aircraft) or ``"none"`` (ground vehicle).
    The launch frame of the truth has its origin at the start and azimuth ``heading0``.
    ``meta``: ``lat``, ``lon``, ``h`` (rad, rad, m on the grid), ``heading``, ``fpa``,
    ``speed``, ``roll`` (on the grid), ``breakpoints``, ``duration``.
    """
    path = _Path(list(segments), float(speed0), float(heading0))
    model = _Model(path, lat0, lon0, h0, bank)
    dt = 1.0 / rate_hz
    n = int(math.floor(path.t_end * rate_hz + 1e-9))
    if n < 1:
        raise ValueError(f"segment_truth: profile of {path.t_end} s is shorter than one sample")
    t = np.arange(n + 1) * dt
    model.integrate(max(path.t_end, float(t[-1])))
    frame = LaunchFrame(float(lat0), float(lon0), float(h0), float(heading0))
    r_e, v_e, a_i, C_eb, w_ib_b, f_b = model.full(t)
    r_l, v_l = frame.from_ecef(t, r_e, v_e)
    C_li_ie = frame.C_li @ np.swapaxes(dcm_ei(t), -1, -2)          # C_li C_ie(t)
    C_lb = C_li_ie @ C_eb
    a_l = np.einsum("nij,nj->ni", C_li_ie, a_i)
    inc = integrate_intervals(lambda s: np.concatenate(model.full(s)[4:], axis=1), t, n_nodes,
                              path.breakpoints)
    dtheta, dv = inc[:, :3].copy(), inc[:, 3:].copy()
    geo = model.geodetic(t)
    q, _, _ = path.eval(t)
    meta = dict(lat=geo[:, 0], lon=geo[:, 1], h=geo[:, 2], speed=q[:, 0], heading=q[:, 1],
                fpa=q[:, 2], breakpoints=path.breakpoints, duration=path.t_end, bank=bank)
    if path.has_osc:
        o = path.oscillation(t)
        meta.update(pitch=q[:, 2] - o[2], roll_sway=o[4])
    return Truth(frame, t, r_l, v_l, C_lb, f_b, w_ib_b, dtheta, dv, a_l, name=name, meta=meta)


# ----------------------------------------------------------------------------- demos
def aircraft_demo_segments():
    """A ~17 min aircraft profile: (segments, (lat0, lon0, h0, heading0, speed0))."""
    segs = [Straight(60.0), Accelerate(30.0, 40.0), Turn(90 * DEG, rate=3 * DEG),
            Climb(1000.0, fpa=6 * DEG), Straight(120.0), Turn(-180 * DEG, radius=4000.0),
            Accelerate(40.0, -60.0), Climb(-800.0, fpa=4 * DEG), Turn(45 * DEG, rate=2 * DEG),
            Straight(300.0)]
    return segs, (34.0 * DEG, 108.0 * DEG, 2000.0, 30.0 * DEG, 150.0)


def ground_demo_segments():
    """A ~10 min ground-vehicle profile from rest: (segments, start tuple)."""
    segs = [Straight(30.0), Accelerate(20.0, 15.0), Straight(60.0), Turn(90 * DEG, radius=50.0),
            Straight(120.0), Turn(-90 * DEG, rate=10 * DEG), Accelerate(15.0, -15.0),
            Straight(60.0)]
    return segs, (40.0 * DEG, 116.0 * DEG, 50.0, 0.0, 0.0)


def pedestrian_demo_segments():
    """A 120 s hand-held walk from rest: start, straight walking, tight turns (90 deg in 2 s,
    180 deg in 3 s), two stops: (segments, start tuple); ground attitude (``bank='none'``)."""
    segs = [Straight(10.0), Walk(3.0, d_speed=1.4), Walk(15.0), Walk(2.0, d_heading=90 * DEG),
            Walk(12.0), Walk(2.5, d_speed=-1.4), Straight(8.0), Walk(3.0, d_speed=1.3),
            Walk(10.0), Walk(3.0, d_heading=-180 * DEG), Walk(15.0), Walk(2.0, d_heading=-90 * DEG),
            Walk(10.0), Walk(2.5, d_speed=-1.3), Straight(22.0)]
    return segs, (40.097 * DEG, -105.147 * DEG, 1600.0, 30.0 * DEG, 0.0)
