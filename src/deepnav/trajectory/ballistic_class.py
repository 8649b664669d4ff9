"""A declared class of ballistic trajectories for excitation design, and a fast flight
evaluation of any :class:`~deepnav.trajectory.ballistic.BallisticParams`.

The class (:class:`ExcitationClass`)
------------------------------------
A candidate is a :class:`BallisticParams` of the paper's vehicle (same launch site,
drag, roll programme, wobble, duration) whose thrust and pitch programme (and, on
request, its boost yaw programme and the receiver) are free within declared limits. Thrust is a sequence of ``n_pulses`` powered
segments, each a :class:`~deepnav.trajectory.ballistic.Stage` of the existing model
(so every candidate is an ordinary scenario file)::

    pulse i:  burn time T_i, thrust-to-mass at its end  a_i = x_i g_max G0,
              growth (mass ratio) mu_i: a_T rises from mu_i a_i to a_i (constant mass flow)
              coast c_i after it (0 = throttle change: tail-off then re-ignition)
    ramps:    raised cosine, ramp = pi a / (2 jerk_max)  ->  peak thrust jerk = jerk_max
              (the first pulse ignites at liftoff as a step, as in the paper preset:
              the hold-down release; the jerk limit applies from t = 1 s)
    pitch:    kick of d1 (deg) from 6 s over tau1 s, then d2 over tau2 s starting at
              6 + tau1 s; d1 >= -30 deg and d2 >= -50 deg keep the launch-frame pitch
              >= 10 deg through the boost (the paper preset: 12 deg / 30 s, then 26 deg /
              110 s); the preset's exo-atmospheric reorientation (from 240 s) is kept
    yaw:      (``yaw_programme``) a step of dy in [-45, 45] deg from t_y in [6, 100] s over
              tau_y in [5, 60] s, then back by a fraction q in [0, 1] of it over tau_y (the
              base's boost yaw steps before 200 s replaced, later ones kept); peak yaw
              rate 2 |dy| / tau_y <= 18 deg/s
    throttle: (``throttle``) a coast drawn in [throttle_coast, 0] is a throttled ramp:
              the thrust moves from a_i to the next level a_{i+1} through a raised
              cosine of pi |a_{i+1} - a_i| / (2 jerk_max) s (at least 0.2 s), never
              through zero (:attr:`~deepnav.trajectory.ballistic.Stage.throttle_next`)
    receiver: (``systems``, ``rates`` with more than one choice) one categorical
              component each, ``choice = floor(z n)``: the constellations tracked and the
              GNSS measurement rate; the search itself does not trade them against a cost

The design vector ``z`` in ``[0, 1]^d`` maps linearly onto declared bounds
(:meth:`ExcitationClass.bounds`), ``d = 4 n_pulses + 4`` (+ 4 with the yaw programme,
+ 1 per receiver choice). Limits checked on the
candidate's flight: peak |f_b| <= g_max G0 (thrust and drag), thrust jerk <= jerk_max
(by construction), end of the last burn <= t_powered_max, liftoff thrust-to-weight >=
``min_liftoff_g``, no impact before ``duration`` (height stays above the launch height).

Fast flight (:func:`fast_flight`)
---------------------------------
Equation (1) of :mod:`deepnav.trajectory.ballistic` (the same compiled right-hand side
``_rhs``: thrust, drag, J2..J6 gravitation) integrated by classical RK4 with half-steps
of ``dt/2``; at every step end the attitude ``C_lb`` (analytic programme), position and
velocity; per step the mean ``f_b`` and ``w_ib_b`` by Simpson's rule on the analytic
functions. It is a linearization point for the covariance, not a truth for the
strapdown: against ``ballistic_truth`` (DOP853, rtol 1e-12) the position differs by
centimetres at 100 s for ``dt = 0.1 s`` (tested), far below what moves a covariance.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..attitude import dcm_lb_from_euler
from ..constants import DEG, G0
from .ballistic import AngleStep, BallisticParams, Stage, _Model, _rhs, stage_times

__all__ = ["ExcitationClass", "FastFlight", "fast_flight", "coast_min_height", "MIN_THROTTLE_RAMP"]

#: s, shortest throttled ramp between two thrust levels (two nearly equal levels would
#: otherwise ask for a ramp of zero length)
MIN_THROTTLE_RAMP = 0.2


@njit(cache=True)
def _rk4(t0, y0, h, nsteps, stages, P, Y, R, misc, C_il, r0_l, w_ie_l, out):
    """RK4 with step h; out (nsteps+1, 6) the state at every step."""
    y = y0.copy()
    t = t0
    out[0] = y
    for i in range(nsteps):
        k1 = _rhs(t, y, stages, P, Y, R, misc, C_il, r0_l, w_ie_l)
        k2 = _rhs(t + 0.5 * h, y + 0.5 * h * k1, stages, P, Y, R, misc, C_il, r0_l, w_ie_l)
        k3 = _rhs(t + 0.5 * h, y + 0.5 * h * k2, stages, P, Y, R, misc, C_il, r0_l, w_ie_l)
        k4 = _rhs(t + h, y + h * k3, stages, P, Y, R, misc, C_il, r0_l, w_ie_l)
        y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t += h
        out[i + 1] = y
    return y


@dataclass(frozen=True)
class FastFlight:
    """Step ends ``t (J+1,)``; ``C_lb (J+1,3,3)``, ``r_l, v_l (J+1,3)``; step means
    ``f_b, w_b (J,3)``; ``f_peak`` max |f_b| (m/s^2, on the half-step grid);
    ``jerk_peak`` max |d f_l / dt| for t >= 1 s (m/s^3, finite differences, half steps)."""

    t: np.ndarray
    C_lb: np.ndarray
    r_l: np.ndarray
    v_l: np.ndarray
    f_b: np.ndarray
    w_b: np.ndarray
    f_peak: float
    jerk_peak: float
    model: object


def fast_flight(p: BallisticParams, t_end: float, dt: float = 0.1) -> FastFlight:
    """Flight of ``p`` from 0 to ``t_end`` on a grid of ``dt`` (module doc)."""
    m = _Model(p)
    J = int(round(t_end / dt))
    if J < 1 or abs(J * dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"fast_flight: t_end = {t_end} s is not a whole number of steps of {dt} s")
    h = 0.5 * dt
    y0 = np.concatenate([np.zeros(3), np.cross(m.w_ie_l, m.r0_l)])
    Y = np.empty((2 * J + 1, 6))
    _rk4(0.0, y0, h, 2 * J, m.stages, m.P, m.Y, m.R, m.misc, m.C_il, m.r0_l, m.w_ie_l, Y)
    th = np.arange(2 * J + 1) * h
    fh = m.f_b(th, Y[:, :3], Y[:, 3:])
    wh = m.w_ib_b(th)
    fb = (fh[0:-1:2] + 4 * fh[1::2] + fh[2::2]) / 6.0
    wb = (wh[0:-1:2] + 4 * wh[1::2] + wh[2::2]) / 6.0
    ang = m.angles(th[::2])
    C = dcm_lb_from_euler(ang[:, 0], ang[:, 1], ang[:, 2])
    angh = m.angles(th)
    Ch = dcm_lb_from_euler(angh[:, 0], angh[:, 1], angh[:, 2])
    fl = np.einsum("nij,nj->ni", Ch, fh)
    jerk = np.linalg.norm(np.diff(fl, axis=0), axis=1) / h
    late = th[1:] >= 1.0
    return FastFlight(th[::2], C, Y[::2, :3].copy(), Y[::2, 3:].copy(), fb, wb,
                      float(np.max(np.linalg.norm(fh, axis=1))),
                      float(np.max(jerk[late])) if late.any() else 0.0, m)


def coast_min_height(ff: FastFlight, duration: float, dt: float = 1.0) -> float:
    """Lowest height above the launch sphere (m, ``|r0 + r| - |r0|``) from the end of
    ``ff`` to ``duration`` (RK4 at ``dt``, same right-hand side, thrust and drag
    included)."""
    m = ff.model
    t0 = float(ff.t[-1])
    n = int(math.ceil((duration - t0) / dt))
    r0n = float(np.linalg.norm(m.r0_l))
    hmin = float(np.min(np.linalg.norm(m.r0_l + ff.r_l[ff.t > 1.0], axis=1)) - r0n) \
        if np.any(ff.t > 1.0) else 0.0
    if n < 1:
        return hmin
    Y = np.empty((n + 1, 6))
    y0 = np.concatenate([ff.r_l[-1], ff.v_l[-1]])
    _rk4(t0, y0, (duration - t0) / n, n, m.stages, m.P, m.Y, m.R, m.misc, m.C_il, m.r0_l, m.w_ie_l, Y)
    return min(hmin, float(np.min(np.linalg.norm(m.r0_l + Y[:, :3], axis=1)) - r0n))


@dataclass(frozen=True)
class ExcitationClass:
    """Declared trajectory class (module doc). Limits in SI except ``g_max`` and
    ``min_liftoff_g`` (in g0). Bounds are (low, high) pairs: burn time (s), end
    thrust-to-mass as a fraction of g_max, mass ratio (-), coast (s), pitch kick (deg),
    kick duration (s), second pitch step (deg), its duration (s); with ``yaw_programme``
    a yaw step (deg) from ``yaw_t0`` (s) over ``yaw_dur`` (s) and a return of a fraction
    (0-1) of it over the same duration right after; with ``throttle`` a coast drawn at or
    below 0 (down to ``throttle_coast``) is a throttled ramp to the next level
    (:attr:`Stage.throttle_next`) instead of a tail-off and re-ignition. ``systems`` and
    ``rates``: the receiver's choices (constellation letters, GNSS rate in Hz), one
    categorical component each when more than one is offered (:meth:`receiver`)."""

    n_pulses: int = 3
    g_max: float = 10.0
    jerk_max: float = 150.0          # m/s^3 (the paper preset's tail-off reaches 144)
    t_powered_max: float = 150.0     # s, end of the last pulse at the latest
    min_liftoff_g: float = 1.3
    duration: float = 800.0
    burn: tuple = (4.0, 60.0)
    level: tuple = (0.15, 1.0)
    mass_ratio: tuple = (0.3, 1.0)
    coast: tuple = (0.0, 40.0)
    kick: tuple = (-30.0, -2.0)
    kick_dur: tuple = (5.0, 40.0)
    pitch2: tuple = (-50.0, 0.0)
    pitch2_dur: tuple = (10.0, 120.0)
    yaw_programme: bool = False
    yaw: tuple = (-45.0, 45.0)
    yaw_t0: tuple = (6.0, 100.0)
    yaw_dur: tuple = (5.0, 60.0)
    throttle: bool = False
    throttle_coast: float = -10.0
    systems: tuple = ()
    rates: tuple = ()
    base: BallisticParams = dataclasses.field(default_factory=BallisticParams)

    def __post_init__(self):
        if not (1 <= self.n_pulses <= 8):
            raise ValueError(f"ExcitationClass.n_pulses: expected 1..8, got {self.n_pulses}")
        if not (self.g_max > self.min_liftoff_g > 1.0):
            raise ValueError("ExcitationClass: need g_max > min_liftoff_g > 1")
        if self.jerk_max <= 0 or self.t_powered_max <= 0:
            raise ValueError("ExcitationClass: jerk_max and t_powered_max must be positive")
        if any(not (r > 0 and math.isfinite(r)) for r in self.rates):
            raise ValueError(f"ExcitationClass.rates: positive rates in Hz, got {self.rates}")

    @property
    def dim(self) -> int:
        return 4 * self.n_pulses + 4 + 4 * self.yaw_programme + (len(self.systems) > 1) + (len(self.rates) > 1)

    def bounds(self) -> np.ndarray:
        coast = (self.throttle_coast, self.coast[1]) if self.throttle else self.coast
        b = [self.burn, self.level, self.mass_ratio, coast] * self.n_pulses
        b += [self.kick, self.kick_dur, self.pitch2, self.pitch2_dur]
        if self.yaw_programme:
            b += [self.yaw, self.yaw_t0, self.yaw_dur, (0.0, 1.0)]
        b += [(0.0, 1.0)] * ((len(self.systems) > 1) + (len(self.rates) > 1))
        return np.array(b, dtype=float)

    def physical(self, z) -> np.ndarray:
        b = self.bounds()
        z = np.clip(np.asarray(z, dtype=float), 0.0, 1.0)
        return b[:, 0] + z * (b[:, 1] - b[:, 0])

    def receiver(self, z) -> tuple[str | None, float | None]:
        """(systems, rate) of the candidate: a choice of :attr:`systems` / :attr:`rates`
        (the last components of ``z``, ``floor(z n)``), or None for the scenario's own."""
        z = np.clip(np.asarray(z, dtype=float), 0.0, 1.0)
        j = 4 * self.n_pulses + 4 + 4 * self.yaw_programme
        out = []
        for ch in (self.systems, self.rates):
            if len(ch) > 1:
                out.append(ch[min(int(z[j] * len(ch)), len(ch) - 1)])
                j += 1
            else:
                out.append(ch[0] if ch else None)
        return out[0], out[1]

    def _pulses(self, x) -> tuple:
        """Stages of the thrust programme ``x`` (physical units)."""
        lv = []
        for i in range(self.n_pulses):
            T, lev, mu, c = x[4 * i: 4 * i + 4]
            a_end = lev * self.g_max * G0
            a0 = mu * a_end
            if i == 0:
                a0 = max(a0, self.min_liftoff_g * G0)
                mu = min(1.0, a0 / a_end) if a_end > a0 else 1.0
                a_end = a0 / mu
            lv.append((float(T), a0, a_end, float(mu), float(c) if i < self.n_pulses - 1 else 0.0))
        # ramps sized so the thrust jerk is jerk_max: to zero and back, or (throttle) the
        # direct change between the two levels (never shorter than MIN_THROTTLE_RAMP)
        ramps = []
        for i, (T, a0, a_end, mu, c) in enumerate(lv):
            thr = self.throttle and i < self.n_pulses - 1 and c <= 0.0
            rd = max(MIN_THROTTLE_RAMP, math.pi * abs(lv[i + 1][1] - a_end) / (2 * self.jerk_max)) if thr \
                else math.pi * a_end / (2 * self.jerk_max)
            ramps.append([rd, thr])
        stages = []
        for i, (T, a0, a_end, mu, c) in enumerate(lv):
            ru = 0.0 if i == 0 else (ramps[i - 1][0] if ramps[i - 1][1] else math.pi * a0 / (2 * self.jerk_max))
            rd, thr = ramps[i]
            T = max(T, 1.05 * (ru + rd))
            stages.append(Stage(burn_time=T, accel0=float(a0), mass_ratio=mu, ramp_up=float(ru),
                                ramp_down=float(rd), coast_after=0.0 if thr else max(c, 0.0),
                                throttle_next=bool(thr)))
        return tuple(stages)

    def params(self, z) -> BallisticParams:
        """The candidate's :class:`BallisticParams` (ramps from the jerk limit; a pulse
        too short for its ramps is lengthened to hold them)."""
        x = self.physical(z)
        kick, kd, p2, p2d = x[4 * self.n_pulses: 4 * self.n_pulses + 4]
        pitch = (AngleStep(6.0, float(kd), float(kick) * DEG),
                 AngleStep(6.0 + float(kd), float(p2d), float(p2) * DEG)) \
            + tuple(s for s in self.base.pitch_steps if s.t0 >= 200.0)
        yaw = self.base.yaw_steps
        if self.yaw_programme:
            dy, y0, yd, back = x[4 * self.n_pulses + 4: 4 * self.n_pulses + 8]
            yaw = (AngleStep(float(y0), float(yd), float(dy) * DEG),
                   AngleStep(float(y0 + yd), float(yd), -float(back * dy) * DEG)) \
                + tuple(s for s in self.base.yaw_steps if s.t0 >= 200.0)
        return dataclasses.replace(self.base, stages=self._pulses(x), pitch_steps=pitch, yaw_steps=yaw,
                                   duration=self.duration)

    def powered_end(self, p: BallisticParams) -> float:
        """End of the last stage's burn, s."""
        return float(stage_times(p)[1][-1])
