"""High-dynamic ballistic truth (the paper's vehicle): vertical launch, pitch-over,
two-stage powered boost, burnout, long exo-atmospheric flight.

Equations
---------
Everything is written in the launch-inertial frame ``l`` of
:class:`deepnav.frames.LaunchFrame` (inertial, so ``w_ib_b = w_lb_b``)::

    dr_l/dt = v_l
    dv_l/dt = a_l = C_lb(t) f_b(t) + G_l(r_l)                      (1)
    f_b     = [a_T(t), 0, 0] + C_bl(t) a_D,l(r_l, v_l, t)          (2)

* ``G_l`` is WGS-84 gravitation to J6 (:func:`deepnav.earth.gravitation_nb`,
  the same field as :meth:`LaunchFrame.gravitation_l`), evaluated at
  ``r_i = C_il (r0_l + r_l)``.
* Thrust acts along body x. The thrust-to-mass ratio of a stage ignited at
  ``t_i`` with burn time ``T_b``, ignition value ``a0`` and burnout/ignition
  mass ratio ``mu`` is (constant mass flow)::

      a_T(t) = e(t) * a0 / (1 - (1 - mu) (t - t_i) / T_b),   t_i <= t <= t_i + T_b

  ``e(t)`` is 1 except over the ignition ramp (``ramp_up`` s) and the tail-off
  (``ramp_down`` s), where it is a raised cosine: thrust is C1, so the jerk is
  finite (it peaks at ``pi a / (2 ramp)``) and visible.
* A **throttled ramp** (``Stage.throttle_next``): the next stage ignites at
  ``t_i + T_b - ramp_down``, its ``ramp_up`` equal to this stage's ``ramp_down``.
  Since the raised cosine ``r(s) = (1 - cos pi s) / 2`` has ``r(s) + r(1 - s) = 1``,
  the sum of the two envelopes is 1 over the overlap and the thrust moves smoothly
  from this stage's level ``a_k`` to the next one's ``a_{k+1}`` without going through
  zero: ``a_T = (1 - r) a_k + r a_{k+1}``, peak jerk ``pi |a_{k+1} - a_k| / (2 ramp)``
  (plus the slow growth of each level).
* Optional drag from an exponential atmosphere, ``rho = rho0 exp(-h / H)``
  with ``h = |r0_l + r_l| - |r0_l| + h0`` (height above the sphere through the
  launch point: adequate for a drag model), air velocity
  ``v_rel = v_l - w_ie_l x (r0_l + r_l)`` (atmosphere rotating with the Earth)::

      a_D,l = -1/2 rho k_D |v_rel| v_rel,    k_D = C_D A / m  (m^2/kg, constant)

  With ``k_D = 0`` (``drag_area_per_mass=0``) the specific force after
  burnout is exactly zero.
* Attitude: launch-frame Euler angles (:func:`deepnav.attitude.dcm_lb_from_euler`,
  pitch about z_l, yaw about y, roll about x_b)::

      angle(t) = angle0 + sum_k delta_k S((t - t0_k) / T_k)  (+ wobble)

  with the C2 step ``S(s) = s - sin(2 pi s)/(2 pi)``
  (:func:`deepnav.trajectory._quadrature.cosine_step`). A small "wobble"
  ``pitch += A e(t) sin(w t)``, ``yaw += A e(t) cos(w t)`` (``e`` a C2 onset)
  makes the nose cone about its mean direction so the rotation is never about
  a single axis (coning and sculling are exercised). The body rate follows
  analytically from the Euler rates
  (:func:`deepnav.trajectory._quadrature.euler_lb_rates_to_w_b`)::

      w_ib_b = [droll - sin(yaw) dpitch,
                cos(roll) dyaw + sin(roll) cos(yaw) dpitch,
                -sin(roll) dyaw + cos(roll) cos(yaw) dpitch]

Numerics
--------
(1) is integrated with DOP853 (rtol 1e-12) separately between consecutive
breakpoints (every ignition, ramp end, burnout, programme-step start and end),
so the integrator never steps across a kink, and sampled from its dense
output. The increments ``dtheta_b = int w_ib_b dt`` and ``dv_b = int f_b dt``
are Gauss-Legendre quadratures (4 nodes per interval, intervals holding a
breakpoint split there) of the analytic ``w_ib_b(t)`` and of ``f_b(t)`` from
(2) with the dense-output state, i.e. the true integrals, not the inverse of a
strapdown algorithm.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from ..attitude import dcm_lb_from_euler
from ..constants import DEG, G0
from ..earth import gravitation_nb
from ..frames import LaunchFrame
from ._quadrature import cosine_step, euler_lb_rates_to_w_b, integrate_intervals, raised_cosine
from .base import Truth

__all__ = ["Stage", "AngleStep", "BallisticParams", "ballistic_truth", "stage_times", "throttle_problem"]


@dataclass(frozen=True)
class Stage:
    """One powered stage.

    burn_time: s, from ignition to end of tail-off.
    accel0: thrust-to-mass ratio at ignition at full thrust, m/s^2.
    mass_ratio: burnout mass / ignition mass (0 < mass_ratio <= 1); the thrust-to-mass
        ratio grows to ``accel0 / mass_ratio`` at burnout (constant mass flow).
    ramp_up, ramp_down: raised-cosine ignition and tail-off durations, s (0 = step).
    coast_after: unpowered time before the next stage ignites, s.
    throttle_next: the next stage ignites ``ramp_down`` s before this one burns out and
        its ignition ramp overlaps this tail-off (module doc: a throttled ramp from this
        level to the next, never through zero); needs ``coast_after = 0``,
        ``ramp_down > 0`` and the next stage's ``ramp_up == ramp_down``.
    """

    burn_time: float
    accel0: float
    mass_ratio: float
    ramp_up: float = 0.5
    ramp_down: float = 0.8
    coast_after: float = 0.0
    throttle_next: bool = False


@dataclass(frozen=True)
class AngleStep:
    """A smooth (C2) change of a programme angle by ``delta`` (rad) from ``t0`` over
    ``duration`` (s); the rate profile is a raised cosine peaking at ``2 delta / duration``."""

    t0: float
    duration: float
    delta: float


def _default_stages():
    return (Stage(burn_time=62.0, accel0=1.8 * G0, mass_ratio=0.32, ramp_up=0.0,
                  ramp_down=0.8, coast_after=3.0),
            Stage(burn_time=80.0, accel0=2.0 * G0, mass_ratio=0.26, ramp_up=0.6,
                  ramp_down=0.8, coast_after=0.0))


def _default_pitch():
    return (AngleStep(6.0, 30.0, -12.0 * DEG),       # pitch-over kick
            AngleStep(30.0, 110.0, -26.0 * DEG),     # gravity-turn-like continuation
            AngleStep(240.0, 80.0, -50.0 * DEG))     # exo-atmospheric reorientation


def _default_yaw():
    return (AngleStep(20.0, 40.0, 1.5 * DEG), AngleStep(70.0, 40.0, -1.0 * DEG))


def _default_roll():
    return (AngleStep(2.0, 8.0, 15.0 * DEG), AngleStep(400.0, 60.0, -40.0 * DEG))


@dataclass(frozen=True)
class BallisticParams:
    """Parameters of the ballistic preset (SI: rad, m, s).

    lat0, lon0, h0, azimuth: launch site (geodetic, rad, rad, m) and launch azimuth
        (rad from north toward east); they define the launch frame ``l``.
    stages: powered stages in firing order; stage 1 ignites at t = 0 (liftoff).
    pitch0, yaw0, roll0: initial launch-frame Euler angles (rad); pitch0 = 90 deg is
        a vertical launch (body x along y_l, up).
    pitch_steps, yaw_steps, roll_steps: the attitude programme (see :class:`AngleStep`);
        the vertical rise lasts until the first pitch step.
    wobble_amp (rad), wobble_freq (Hz), wobble_t0, wobble_rise (s): small coning of the
        nose about its programmed direction, switched on smoothly at wobble_t0.
    drag_area_per_mass: C_D A / m, m^2/kg (0 = no drag); rho0 (kg/m^3), scale_height (m).
    duration: length of the truth, s (it must end before impact).
    """

    lat0: float = 40.0 * DEG
    lon0: float = 100.0 * DEG
    h0: float = 1200.0
    azimuth: float = 75.0 * DEG
    stages: tuple = field(default_factory=_default_stages)
    pitch0: float = 90.0 * DEG
    yaw0: float = 0.0
    roll0: float = 0.0
    pitch_steps: tuple = field(default_factory=_default_pitch)
    yaw_steps: tuple = field(default_factory=_default_yaw)
    roll_steps: tuple = field(default_factory=_default_roll)
    wobble_amp: float = 0.05 * DEG
    wobble_freq: float = 0.5
    wobble_t0: float = 1.0
    wobble_rise: float = 5.0
    drag_area_per_mass: float = 5e-5
    rho0: float = 1.225
    scale_height: float = 7200.0
    duration: float = 800.0

    @property
    def frame(self) -> LaunchFrame:
        return LaunchFrame(self.lat0, self.lon0, self.h0, self.azimuth)


def throttle_problem(stages) -> tuple[int, str] | None:
    """(index, reason) of the first stage whose ``throttle_next`` cannot hold (no next
    stage, a coast, no tail-off, or a next ignition ramp of another length), else None."""
    for i, st in enumerate(stages):
        if not st.throttle_next:
            continue
        if i + 1 >= len(stages):
            return i, "needs a next stage (the last stage cannot throttle into another)"
        nxt = stages[i + 1]
        if st.coast_after != 0:
            return i, f"needs coast_after = 0 (got {st.coast_after:g} s)"
        if st.ramp_down <= 0:
            return i, "needs ramp_down > 0 (the length of the throttled ramp)"
        if abs(nxt.ramp_up - st.ramp_down) > 1e-9 * max(1.0, st.ramp_down):
            return i, (f"needs the next stage's ramp_up equal to this ramp_down ({nxt.ramp_up:g} s "
                       f"vs {st.ramp_down:g} s)")
    return None


def stage_times(params: BallisticParams):
    """(ignition, burnout) times (s) of each stage, as two tuples (a stage with
    ``throttle_next`` has the next ignite ``ramp_down`` before its burnout)."""
    t, ign, bo = 0.0, [], []
    for st in params.stages:
        ign.append(t)
        bo.append(t + st.burn_time)
        t += st.burn_time - st.ramp_down if st.throttle_next else st.burn_time + st.coast_after
    return tuple(ign), tuple(bo)


# ----------------------------------------------------------------------------- numba kernels
@njit(cache=True)
def _steps(t, steps):
    v = 0.0
    d = 0.0
    for k in range(steps.shape[0]):
        T = steps[k, 1]
        S, dS, _ = cosine_step((t - steps[k, 0]) / T)
        v += steps[k, 2] * S
        d += steps[k, 2] * dS / T
    return v, d


@njit(cache=True)
def _angles(t, P, Y, R, misc):
    """Launch-frame Euler angles and rates at t: (pitch, yaw, roll, dpitch, dyaw, droll)."""
    p, dp = _steps(t, P)
    y, dy = _steps(t, Y)
    r, dr = _steps(t, R)
    p += misc[0]
    y += misc[1]
    r += misc[2]
    amp = misc[3]
    if amp != 0.0:
        e, de, _ = cosine_step((t - misc[5]) / misc[6])
        de /= misc[6]
        om = 2.0 * math.pi * misc[4]
        s = math.sin(om * t)
        c = math.cos(om * t)
        p += amp * e * s
        dp += amp * (de * s + e * om * c)
        y += amp * e * c
        dy += amp * (de * c - e * om * s)
    return p, y, r, dp, dy, dr


@njit(cache=True)
def _thrust(t, stages):
    """Thrust-to-mass ratio a_T(t), m/s^2. stages rows: t_ign, burn, a0, mu, ramp_up, ramp_down."""
    a = 0.0
    for k in range(stages.shape[0]):
        ti, T, a0, mu, ru, rd = stages[k, 0], stages[k, 1], stages[k, 2], stages[k, 3], \
            stages[k, 4], stages[k, 5]
        tau = t - ti
        if tau < 0.0 or tau > T:
            continue
        env = 1.0
        if ru > 0.0 and tau < ru:
            env = raised_cosine(tau / ru)[0]
        if rd > 0.0 and tau > T - rd:
            env *= raised_cosine((T - tau) / rd)[0]
        a += env * a0 / (1.0 - (1.0 - mu) * tau / T)
    return a


@njit(cache=True)
def _drag_l(r, v, w_ie_l, r0_l, misc):
    k = misc[7]
    out = np.zeros(3)
    if k == 0.0:
        return out
    rc0 = r0_l[0] + r[0]
    rc1 = r0_l[1] + r[1]
    rc2 = r0_l[2] + r[2]
    h = math.sqrt(rc0 * rc0 + rc1 * rc1 + rc2 * rc2) - misc[11] + misc[10]
    rho = misc[8] * math.exp(-h / misc[9])
    vr0 = v[0] - (w_ie_l[1] * rc2 - w_ie_l[2] * rc1)
    vr1 = v[1] - (w_ie_l[2] * rc0 - w_ie_l[0] * rc2)
    vr2 = v[2] - (w_ie_l[0] * rc1 - w_ie_l[1] * rc0)
    q = -0.5 * rho * k * math.sqrt(vr0 * vr0 + vr1 * vr1 + vr2 * vr2)
    out[0] = q * vr0
    out[1] = q * vr1
    out[2] = q * vr2
    return out


@njit(cache=True)
def _rhs(t, y, stages, P, Y, R, misc, C_il, r0_l, w_ie_l):
    r = y[:3]
    v = y[3:]
    p, yw, _, _, _, _ = _angles(t, P, Y, R, misc)
    aT = _thrust(t, stages)
    cy = math.cos(yw)
    a = _drag_l(r, v, w_ie_l, r0_l, misc)
    a[0] += aT * cy * math.cos(p)
    a[1] += aT * cy * math.sin(p)
    a[2] -= aT * math.sin(yw)
    # gravitation at r_i = C_il (r0_l + r_l), rotated back to l
    rc0 = r0_l[0] + r[0]
    rc1 = r0_l[1] + r[1]
    rc2 = r0_l[2] + r[2]
    xi = C_il[0, 0] * rc0 + C_il[0, 1] * rc1 + C_il[0, 2] * rc2
    yi = C_il[1, 0] * rc0 + C_il[1, 1] * rc1 + C_il[1, 2] * rc2
    zi = C_il[2, 0] * rc0 + C_il[2, 1] * rc1 + C_il[2, 2] * rc2
    gx, gy, gz = gravitation_nb(xi, yi, zi)
    out = np.empty(6)
    out[:3] = v
    for j in range(3):
        out[3 + j] = a[j] + C_il[0, j] * gx + C_il[1, j] * gy + C_il[2, j] * gz
    return out


@njit(cache=True)
def _C_bl(p, y, r):
    """C_bl = R1(roll) R2(yaw) R3(pitch) (same as attitude.dcm_lb_from_euler(...).T)."""
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    cr, sr = math.cos(r), math.sin(r)
    C = np.empty((3, 3))
    C[0, 0] = cy * cp
    C[0, 1] = cy * sp
    C[0, 2] = -sy
    C[1, 0] = -cr * sp + sr * sy * cp
    C[1, 1] = cr * cp + sr * sy * sp
    C[1, 2] = sr * cy
    C[2, 0] = sr * sp + cr * sy * cp
    C[2, 1] = -sr * cp + cr * sy * sp
    C[2, 2] = cr * cy
    return C


@njit(cache=True)
def _angles_batch(ts, P, Y, R, misc):
    out = np.empty((ts.shape[0], 6))
    for i in range(ts.shape[0]):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5] = \
            _angles(ts[i], P, Y, R, misc)
    return out


@njit(cache=True)
def _wb_batch(ts, P, Y, R, misc):
    """w_ib_b (M, 3) from the Euler rates (equation in the module doc)."""
    out = np.empty((ts.shape[0], 3))
    for i in range(ts.shape[0]):
        p, y, r, dp, dy, dr = _angles(ts[i], P, Y, R, misc)
        sr, cr = math.sin(r), math.cos(r)
        sy, cy = math.sin(y), math.cos(y)
        out[i, 0] = dr - sy * dp
        out[i, 1] = cr * dy + sr * cy * dp
        out[i, 2] = -sr * dy + cr * cy * dp
    return out


@njit(cache=True)
def _fb_batch(ts, rs, vs, stages, P, Y, R, misc, w_ie_l, r0_l):
    """f_b (M, 3) = [a_T, 0, 0] + C_bl a_D,l (equation (2))."""
    out = np.zeros((ts.shape[0], 3))
    for i in range(ts.shape[0]):
        out[i, 0] = _thrust(ts[i], stages)
        if misc[7] != 0.0:
            d = _drag_l(rs[i], vs[i], w_ie_l, r0_l, misc)
            p, y, r, _, _, _ = _angles(ts[i], P, Y, R, misc)
            C = _C_bl(p, y, r)
            for j in range(3):
                out[i, j] += C[j, 0] * d[0] + C[j, 1] * d[1] + C[j, 2] * d[2]
    return out


# ----------------------------------------------------------------------------- the model
class _Model:
    """Packed parameters and vectorized truth functions of a :class:`BallisticParams`."""

    def __init__(self, p: BallisticParams):
        if not p.stages:
            raise ValueError("BallisticParams.stages: at least one stage is needed")
        for i, st in enumerate(p.stages):
            if not (0.0 < st.mass_ratio <= 1.0):
                raise ValueError(f"BallisticParams.stages[{i}].mass_ratio: must be in (0, 1], "
                                 f"got {st.mass_ratio}")
            if st.burn_time <= 0 or st.ramp_up < 0 or st.ramp_down < 0 \
                    or st.ramp_up + st.ramp_down > st.burn_time or st.coast_after < 0:
                raise ValueError(f"BallisticParams.stages[{i}]: need burn_time > 0, ramps >= 0 "
                                 f"fitting in the burn, coast_after >= 0; got {st}")
        bad = throttle_problem(p.stages)
        if bad is not None:
            raise ValueError(f"BallisticParams.stages[{bad[0]}].throttle_next: {bad[1]}")
        for name in ("pitch_steps", "yaw_steps", "roll_steps"):
            for i, s in enumerate(getattr(p, name)):
                if s.duration <= 0:
                    raise ValueError(f"BallisticParams.{name}[{i}].duration must be > 0")
        if p.wobble_amp != 0 and p.wobble_rise <= 0:
            raise ValueError("BallisticParams.wobble_rise must be > 0")
        self.p = p
        self.frame = p.frame
        ign, bo = stage_times(p)
        self.ignition, self.burnout = ign, bo
        self.stages = np.array([[ti, st.burn_time, st.accel0, st.mass_ratio, st.ramp_up,
                                 st.ramp_down] for ti, st in zip(ign, p.stages)], dtype=float)

        def steps(seq):
            return np.array([[s.t0, s.duration, s.delta] for s in seq], dtype=float).reshape(-1, 3)

        self.P, self.Y, self.R = steps(p.pitch_steps), steps(p.yaw_steps), steps(p.roll_steps)
        self.C_il = np.ascontiguousarray(self.frame.C_il)
        self.r0_l = np.ascontiguousarray(self.frame.r0_l)
        self.w_ie_l = np.ascontiguousarray(self.frame.w_ie_l)
        self.misc = np.array([p.pitch0, p.yaw0, p.roll0, p.wobble_amp, p.wobble_freq,
                              p.wobble_t0, max(p.wobble_rise, 1e-9), p.drag_area_per_mass,
                              p.rho0, p.scale_height, p.h0, float(np.linalg.norm(self.r0_l))])
        bps = []
        for ti, st in zip(ign, p.stages):
            bps += [ti, ti + st.ramp_up, ti + st.burn_time - st.ramp_down, ti + st.burn_time]
        for arr in (self.P, self.Y, self.R):
            for t0, T, _ in arr:
                bps += [t0, t0 + T]
        if p.wobble_amp != 0:
            bps += [p.wobble_t0, p.wobble_t0 + p.wobble_rise]
        self.breakpoints = np.unique(np.array(bps, dtype=float))

    # continuous truth functions (vectorized over t)
    def angles(self, ts):
        return _angles_batch(np.ascontiguousarray(ts, dtype=float), self.P, self.Y, self.R,
                             self.misc)

    def w_ib_b(self, ts):
        return _wb_batch(np.ascontiguousarray(ts, dtype=float), self.P, self.Y, self.R, self.misc)

    def C_lb(self, ts):
        a = self.angles(ts)
        return dcm_lb_from_euler(a[:, 0], a[:, 1], a[:, 2])

    def f_b(self, ts, r_l, v_l):
        return _fb_batch(np.ascontiguousarray(ts, dtype=float), np.ascontiguousarray(r_l),
                         np.ascontiguousarray(v_l), self.stages, self.P, self.Y, self.R,
                         self.misc, self.w_ie_l, self.r0_l)

    def rhs(self, t, y):
        return _rhs(t, y, self.stages, self.P, self.Y, self.R, self.misc, self.C_il,
                    self.r0_l, self.w_ie_l)


def _integrate(model: _Model, t_end: float, rtol: float = 1e-12):
    """Solve (1) piecewise between breakpoints; returns a list of (t0, t1, dense_sol)."""
    edges = np.concatenate([[0.0], model.breakpoints[(model.breakpoints > 0)
                                                      & (model.breakpoints < t_end)], [t_end]])
    r0 = np.zeros(3)
    v0 = np.cross(model.w_ie_l, model.r0_l)          # on the pad: moving with the Earth
    y = np.concatenate([r0, v0])
    pieces = []
    for a, b in zip(edges[:-1], edges[1:]):
        sol = solve_ivp(model.rhs, (a, b), y, method="DOP853", rtol=rtol, atol=1e-9,
                        dense_output=True)
        if not sol.success:
            raise RuntimeError(f"ballistic_truth: ODE solver failed on [{a}, {b}] s: "
                               f"{sol.message}")
        pieces.append((a, b, sol.sol))
        y = sol.y[:, -1]
    return pieces


def _evaluate(pieces, ts):
    """State (M, 6) at times ts from the piecewise dense output."""
    ts = np.asarray(ts, dtype=float)
    out = np.empty((ts.shape[0], 6))
    starts = np.array([p[0] for p in pieces])
    idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(pieces) - 1)
    for j in np.unique(idx):
        m = idx == j
        out[m] = pieces[j][2](ts[m]).T
    return out


def ballistic_truth(params: BallisticParams | None = None, rate_hz: float = 200.0,
                    n_nodes: int = 4) -> Truth:
    """Truth of the ballistic preset sampled at ``rate_hz`` over ``params.duration`` s.

    ``meta`` holds: ``ignition``, ``burnout`` (s, per stage), ``burnout_time`` (s, last
    stage), ``peak_g`` (max |f_b| / G0), ``apogee_m`` (max geodetic height on the grid),
    ``max_jerk`` (m/s^3, max |d(C_lb f_b)/dt|, central differences on the grid),
    ``params``. Raises ValueError if the vehicle goes below the launch height
    (impact) within the duration.
    """
    p = BallisticParams() if params is None else params
    model = _Model(p)
    n = int(round(p.duration * rate_hz))
    if n < 2 or abs(n / rate_hz - p.duration) > 1e-9 * max(1.0, p.duration):
        raise ValueError(f"ballistic_truth: duration {p.duration} s is not a whole number of "
                         f"samples at {rate_hz} Hz")
    dt = 1.0 / rate_hz
    t = np.arange(n + 1) * dt
    pieces = _integrate(model, float(t[-1]))
    X = _evaluate(pieces, t)
    r_l, v_l = X[:, :3].copy(), X[:, 3:].copy()
    ang = model.angles(t)
    C_lb = dcm_lb_from_euler(ang[:, 0], ang[:, 1], ang[:, 2])
    w_b = euler_lb_rates_to_w_b(ang[:, 0], ang[:, 1], ang[:, 2], ang[:, 3], ang[:, 4], ang[:, 5])
    f_b = model.f_b(t, r_l, v_l)
    a_l = np.einsum("nij,nj->ni", C_lb, f_b) + model.frame.gravitation_l(r_l)

    def f_nodes(ts):
        Xn = _evaluate(pieces, ts)
        return model.f_b(ts, Xn[:, :3], Xn[:, 3:])

    dtheta = integrate_intervals(model.w_ib_b, t, n_nodes, model.breakpoints)
    dv = integrate_intervals(f_nodes, t, n_nodes, model.breakpoints)

    _, _, h = model.frame.to_geodetic(t, r_l)
    after = t > 1.0
    if np.any(h[after] < p.h0):
        k = int(np.argmax(after & (h < p.h0)))
        raise ValueError(f"ballistic_truth: the vehicle is below the launch height at "
                         f"t = {t[k]:.2f} s (impact before duration = {p.duration} s)")
    f_l = np.einsum("nij,nj->ni", C_lb, f_b)
    jerk = np.linalg.norm(np.gradient(f_l, dt, axis=0), axis=1)
    meta = dict(params=p, ignition=model.ignition, burnout=model.burnout,
                burnout_time=float(model.burnout[-1]),
                peak_g=float(np.max(np.linalg.norm(f_b, axis=1)) / G0),
                apogee_m=float(np.max(h)), max_jerk=float(np.max(jerk)),
                breakpoints=model.breakpoints, n_nodes=n_nodes)
    return Truth(model.frame, t, r_l, v_l, C_lb, f_b, w_b, dtheta, dv, a_l,
                 name="ballistic", meta=meta)
