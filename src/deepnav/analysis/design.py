"""Excitation design: search a declared trajectory class for the flight that minimises
chosen filter 3-sigmas at chosen times (the paper's question: can these instrument
errors be calibrated in flight, and with what manoeuvre?).

A candidate ``z`` of :class:`deepnav.trajectory.ballistic_class.ExcitationClass` is
evaluated without sensors or Monte Carlo:

1. its flight by :func:`~deepnav.trajectory.ballistic_class.fast_flight` on a grid of
   ``dt`` (0.1 s), the linearization point of the covariance;
2. the satellites of the scenario's constellation (precomputed once, in ``l`` at the
   update times, transmit time taken ``tau = 75 ms`` before reception) and the
   scenario's visibility rules (:func:`deepnav.gnss.visibility.visibility_flags`) at
   the candidate's positions, every second (held in between);
3. the filter's covariance recursion (:func:`deepnav.analysis.covariance_only.covariance_flight`),
   one update per step standing for ``rate * dt`` receiver epochs.

Objective (minimax over the targets)::

    J(z) = max_i  3 sigma_i(t_i) / bound_i   + penalty(z)

A target is a state's 3-sigma at a time, or its largest value over a window
``[t_i, t_end_i]`` (:class:`Target`), of one state or of a combination (:data:`COMBINED`:
3-D position and velocity, the larger of pitch and roll); :func:`claim_targets` gives
the seven claims of :mod:`deepnav.analysis.claims` on their windows. When the class
offers receiver choices (constellations, GNSS rate; :meth:`ExcitationClass.receiver`),
each candidate's covariance uses its own satellite grid (one per constellation choice,
cached) and its rate (the update weight ``rate * dt``).

``J < 1`` means every target 3-sigma is below its bound: a consistent filter can
support the claims. A candidate outside the class's limits (peak specific force, jerk,
powered time, impact before the end) scores ``P (1 + violation)`` with ``P`` twice the
largest prior ratio ``3 sigma_i(0) / bound_i``, so that it is worse than any candidate
inside the limits (without instrument process noise no sigma ends above its prior). Search:
``scipy.optimize.differential_evolution`` (global, Latin-hypercube start, fixed seed)
then ``scipy.optimize.minimize`` (Powell, bounded) from its best point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..constants import G0
from ..earth import ecef_to_geodetic
from ..gnss.visibility import VISIBLE, VisibilityConfig, elevation_azimuth, visibility_flags
from ..trajectory.ballistic_class import ExcitationClass, coast_min_height, fast_flight
from .covariance_only import Geometry, Linearization, covariance_flight

__all__ = ["Target", "DesignProblem", "DesignResult", "SatelliteGrid", "run_design", "scenario_toml",
           "PAPER_TARGETS", "COMBINED", "claim_targets", "target_series", "target_value"]

TAU_TX = 0.075      # s, nominal signal flight time (transmit = reception - tau)


@dataclass(frozen=True)
class Target:
    """A bound on a filter 3-sigma: at ``t`` (s), or, with ``t_end``, its largest value
    over the window ``[t, t_end]`` (the claims' reading, :mod:`deepnav.analysis.claims`).
    ``label`` is a state label of the layout (``'s_x'``, ``'k2_x'``, ...) or one of
    :data:`COMBINED`: ``'pos'`` / ``'vel'`` (3-D: ``3 sqrt(sum sigma_i^2)``) and
    ``'att_pitch_roll'`` (``3 max(sigma_phi_x, sigma_phi_z)``, l frame, y up). ``bound`` in SI."""

    label: str
    t: float
    bound: float
    t_end: float | None = None

    @property
    def key(self) -> str:
        """Name of the metric in results and history (``<label>_3sigma_<t>s`` or
        ``<label>_3sigma_<t>-<t_end>s``)."""
        return f"{self.label}_3sigma_{self.t:g}s" if self.t_end is None \
            else f"{self.label}_3sigma_{self.t:g}-{self.t_end:g}s"

    @property
    def t_last(self) -> float:
        return self.t if self.t_end is None else self.t_end


PAPER_TARGETS = (Target("s_x", 100.0, 2e-5), Target("k2_x", 100.0, 1e-7))

#: combined targets: label -> (state labels, how the 1-sigmas combine)
COMBINED = {"pos": (("dr_x", "dr_y", "dr_z"), "norm"), "vel": (("dv_x", "dv_y", "dv_z"), "norm"),
            "att_pitch_roll": (("phi_x", "phi_z"), "max")}
_CLAIM_STATE = {"att_yaw": "phi_y", "accel_bias_x": "b_x", "accel_sf_x": "s_x", "accel_k2_x": "k2_x"}


def claim_targets(duration: float) -> tuple:
    """The seven claims of :data:`deepnav.analysis.claims.CLAIMS` as window targets on a
    flight of ``duration`` s (each claim's window, its bound in SI)."""
    from .claims import CLAIMS
    return tuple(Target(_CLAIM_STATE.get(c.key, c.key), c.t_start, c.bound_si,
                        c.t_end if c.t_end is not None else duration) for c in CLAIMS)


def target_series(cr, tg: Target) -> np.ndarray:
    """The target's 3-sigma history ``(J+1,)`` on a :class:`CovarianceResult`."""
    L = cr.layout.labels
    names, how = COMBINED.get(tg.label, ((tg.label,), "max"))
    sig = cr.sigma[:, [L.index(n) for n in names]]
    return 3.0 * (np.sqrt((sig ** 2).sum(1)) if how == "norm" else sig.max(1))


def target_value(cr, tg: Target) -> float:
    """3-sigma at the last step end <= ``t``, or its largest value over the window."""
    ser = target_series(cr, tg)
    j0 = max(int(np.searchsorted(cr.t, tg.t + 1e-9, side="right")) - 1, 0)
    if tg.t_end is None:
        return float(ser[j0])
    j1 = max(int(np.searchsorted(cr.t, tg.t_end + 1e-9, side="right")) - 1, j0)
    return float(ser[j0:j1 + 1].max())


class SatelliteGrid:
    """Satellite states in ``l`` at update times ``t_k = k dt`` (k = 1..K) for every
    satellite of the scenario's constellation (ECEF kept for visibility)."""

    def __init__(self, sc, t_end: float, dt: float, vis_dt: float = 1.0):
        from ..gnss.observables import SatelliteCache
        from ..pipeline import make_nav
        from ..time import GpsTime
        self.dt = float(dt)
        self.vis_dt = float(vis_dt)
        K = int(round(t_end / dt))
        self.t = np.arange(1, K + 1) * dt
        t0 = GpsTime.from_datetime(sc.gnss.start, "gpst")
        nav = make_nav(sc, t0)
        sats = [s for s in nav.satellites() if s[0] in sc.gnss.systems]
        cache = SatelliteCache(nav, sats, t0, 0.0, t_end + 1.0)
        frame = sc.ballistic.frame
        S = len(sats)
        self.pos_e = np.empty((K, S, 3))
        self.pos_l = np.empty((K, S, 3))
        self.vel_l = np.empty((K, S, 3))
        self.valid = np.empty((K, S), bool)
        ttx = self.t - TAU_TX
        for j in range(S):
            st = cache.states(ttx, np.full(K, j))
            self.pos_e[:, j] = st.pos_e
            rl, vl = frame.from_ecef(ttx, st.pos_e, st.vel_e)
            self.pos_l[:, j], self.vel_l[:, j] = rl, vl
            self.valid[:, j] = st.valid
        self.sats = tuple(sats)
        self.frame = frame
        g = sc.gnss
        self.vis = VisibilityConfig(el_mask=g.el_mask, atmosphere_margin_m=g.atmosphere_margin_m,
                                    boresight_b=g.boresight_b, fov_half_angle=g.fov_half_angle)
        self.pr_sigma = float(g.errors.pr_sigma_m)
        self.prr_sigma = float(g.errors.prr_sigma_m_s)
        self.rate = float(g.rate)

    def geometry(self, r_l_steps, step_of_update, prr_scale: float = 1.0, rate: float | None = None,
                 sat_keep=None) -> Geometry:
        """Geometry for a candidate's positions ``r_l_steps (K,3)`` at the update times."""
        K = r_l_steps.shape[0]
        # visibility evaluated every vis_dt seconds and held in between (a satellite
        # rises or sets up to vis_dt late: negligible for the covariance, tested)
        st = max(1, int(round(self.vis_dt / self.dt)))
        sel = np.arange(0, K, st)
        r_e = self.frame.to_ecef(self.t[sel], r_l_steps[sel])
        _, _, h = ecef_to_geodetic(r_e)
        with np.errstate(invalid="ignore"):
            el, _ = elevation_azimuth(r_e[:, None, :], self.pos_e[sel])
        flags = visibility_flags(self.vis, r_e[:, None, :], self.pos_e[sel], h[:, None], el, None,
                                 self.valid[sel])
        ok = np.repeat((flags & VISIBLE).astype(bool), st, axis=0)[:K] & self.valid[:K]
        if sat_keep is not None:
            ok &= sat_keep[None, :]
        M = ok.shape[1]
        rate = self.rate if rate is None else rate
        w = np.full(K, rate * self.dt)
        return Geometry(step_of_update, self.pos_l[:K], self.vel_l[:K], ok,
                        np.full((K, M), self.pr_sigma), np.full((K, M), self.prr_sigma * prr_scale), w)


@dataclass
class DesignProblem:
    """A scenario (IMU, GNSS, filter), a trajectory class and targets."""

    scenario: object
    cls: ExcitationClass = field(default_factory=ExcitationClass)
    targets: tuple = PAPER_TARGETS
    dt: float = 0.1
    history: list = field(default_factory=list)

    def __post_init__(self):
        from ..gnss.constellation import embedded_systems_ok
        bad = [sy for sy in self.cls.systems if not embedded_systems_ok(sy)]
        if bad:
            raise ValueError(f"design systems {bad}: each choice is distinct letters of GEC (embedded constellations)")
        self.t_eval = max(t.t_last for t in self.targets)
        self._grids = {}
        self.grid = self.grid_for(None)
        L = self.scenario.filter.layout
        for tg in self.targets:
            for lab in COMBINED.get(tg.label, ((tg.label,),))[0]:
                if lab not in L.labels:
                    raise ValueError(f"design target {tg.label!r}: {lab!r} is not a state of layout {L.blocks}")
        # any candidate outside the limits must score worse than every candidate inside:
        # twice the prior's ratio (no flight ends above its prior sigma without process noise)
        from ..estimation.engine import initial_covariance
        s0 = 3.0 * np.sqrt(np.diag(initial_covariance(self.scenario.filter, self.scenario.imu)))
        self.penalty = 2.0 * max(max(s0[L.labels.index(n)] for n in COMBINED.get(tg.label, ((tg.label,),))[0])
                                 / tg.bound for tg in self.targets)

    def grid_for(self, systems: str | None) -> SatelliteGrid:
        """The satellite grid of the scenario's constellation, or of ``systems`` (cached)."""
        key = systems or self.scenario.gnss.systems
        if key not in self._grids:
            import dataclasses
            sc = self.scenario if systems is None else dataclasses.replace(
                self.scenario, gnss=dataclasses.replace(self.scenario.gnss, systems=systems))
            self._grids[key] = SatelliteGrid(sc, self.t_eval, self.dt)
        return self._grids[key]

    # ------------------------------------------------------------------ one candidate
    def covariance(self, params, cfg=None, spec=None, prr_scale=1.0, rate=None, sat_keep=None, systems=None):
        """(FastFlight, CovarianceResult) of a BallisticParams over [0, t_eval]; ``systems``
        and ``rate`` replace the scenario's receiver (constellations, GNSS rate in Hz)."""
        sc = self.scenario
        ff = fast_flight(params, self.t_eval, self.dt)
        lin = Linearization(ff.t, ff.C_lb, ff.r_l, ff.v_l, ff.f_b, ff.w_b)
        K = ff.t.size - 1
        geo = self.grid_for(systems).geometry(ff.r_l[1:], np.arange(1, K + 1), prr_scale, rate, sat_keep)
        cr = covariance_flight(lin, geo, cfg or sc.filter, sc.imu if spec is None else spec, sc.ballistic.frame)
        return ff, cr

    def evaluate_params(self, params, **kw) -> dict:
        c = self.cls
        ff, cr = self.covariance(params, **kw)
        out = {tg.key: target_value(cr, tg) for tg in self.targets}
        ratio = max(out[tg.key] / tg.bound for tg in self.targets)
        viol = 0.0
        viol += max(0.0, ff.f_peak / (c.g_max * G0) - 1.0)
        viol += max(0.0, ff.jerk_peak / c.jerk_max - 1.0)
        t_pow = c.powered_end(params)
        viol += max(0.0, t_pow / c.t_powered_max - 1.0)
        hmin = coast_min_height(ff, c.duration) if viol == 0.0 else float("nan")
        if hmin == hmin and hmin < 0.0:
            viol += 1.0 + min(1.0, -hmin / 1e5)
        out.update(peak_g=ff.f_peak / G0, jerk_peak=ff.jerk_peak, t_powered=t_pow, h_min=hmin,
                   ratio=ratio, violation=viol,
                   objective=ratio if viol == 0.0 else self.penalty * (1.0 + viol),
                   mean_sats=float(np.mean(cr.nsat)))
        return out

    def evaluate(self, z) -> dict:
        """Metrics of the candidate ``z`` (flight and receiver choice)."""
        systems, rate = self.cls.receiver(z)
        r = self.evaluate_params(self.cls.params(z), systems=systems, rate=rate)
        if self.cls.systems:
            r["systems"] = systems or self.scenario.gnss.systems
        if self.cls.rates:
            r["gnss_rate"] = rate if rate is not None else self.scenario.gnss.rate
        return r

    def objective(self, z) -> float:
        try:
            r = self.evaluate(z)
        except (ValueError, FloatingPointError) as e:        # an impossible candidate
            r = {"objective": 3.0 * self.penalty, "error": str(e)}
        self.history.append({"z": np.array(z, dtype=float), **r})
        return float(r["objective"])


@dataclass(frozen=True)
class DesignResult:
    z: np.ndarray
    params: object
    metrics: dict
    history: list
    n_global: int
    n_local: int


def run_design(prob: DesignProblem, popsize: int = 6, maxiter: int = 12, local_maxfev: int = 150,
               seed: int = 1, progress=None, x0=None) -> DesignResult:
    """Global (differential evolution) then local (Powell) search (module doc).
    ``progress(n_done)`` is called after every evaluation."""
    from scipy.optimize import differential_evolution, minimize
    d = prob.cls.dim

    def f(z):
        v = prob.objective(z)
        if progress is not None:
            progress(len(prob.history))
        return v
    init = "latinhypercube"
    if x0 is not None:
        rng = np.random.default_rng(seed)
        init = rng.uniform(0, 1, (popsize * d, d))
        init[0] = np.clip(x0, 0, 1)
    de = differential_evolution(f, [(0.0, 1.0)] * d, popsize=popsize, maxiter=maxiter, seed=seed,
                                polish=False, init=init, tol=1e-3, mutation=(0.5, 1.0), recombination=0.7)
    n_global = len(prob.history)
    minimize(f, de.x, method="Powell", bounds=[(0.0, 1.0)] * d,
             options={"maxfev": local_maxfev, "xtol": 1e-3, "ftol": 1e-4})   # evaluations land in prob.history
    # the best evaluated candidate (Powell stopped by maxfev may return a worse point)
    z = min(prob.history, key=lambda h: h["objective"])["z"]
    params = prob.cls.params(z)
    return DesignResult(np.asarray(z), params, prob.evaluate(z), prob.history, n_global,
                        len(prob.history) - n_global)


def pareto_front(history, key_x="peak_g", key_y="s_x_3sigma_100s"):
    """Non-dominated (lower x, lower y) feasible candidates of a history, sorted by x."""
    pts = [(h[key_x], h[key_y]) for h in history if h.get("violation", 1.0) == 0.0 and key_y in h]
    pts.sort()
    front, best = [], math.inf
    for x, y in pts:
        if y < best:
            front.append((x, y))
            best = y
    return np.array(front).reshape(-1, 2)


def scenario_toml(params, name: str, description: str, extends: str = "paper", yaw: bool = False,
                  systems: str | None = None, rate: float | None = None) -> str:
    """A scenario file (``extends`` the preset) carrying the thrust and pitch programme of
    ``params`` (stages and pitch steps, in human units), its yaw steps with ``yaw``, and
    the receiver's ``systems`` and GNSS ``rate`` (Hz) when given."""
    from ..constants import DEG
    lines = [f'extends = "{extends}"', "", "[scenario]", f'name = "{name}"',
             f'description = "{description}"', ""]
    if systems is not None or rate is not None:
        lines.append("[gnss]")
        if systems is not None:
            lines.append(f'systems = "{systems}"')
        if rate is not None:
            lines.append(f'rate = "{rate:g} Hz"')
        lines.append("")
    lines.append("[trajectory.ballistic]")
    for key, steps in (("pitch_steps", params.pitch_steps), ("yaw_steps", params.yaw_steps if yaw else None)):
        if steps is None:
            continue
        lines.append(f"{key} = [")
        for s in steps:
            lines.append(f'  {{ t0 = "{s.t0:.6g} s", duration = "{s.duration:.6g} s", '
                         f'delta = "{s.delta / DEG:.6g} deg" }},')
        lines.append("]")
    for st in params.stages:
        lines += ["", "[[trajectory.ballistic.stages]]", f'burn_time = "{st.burn_time:.6g} s"',
                  f'accel0 = "{st.accel0:.8g} m/s^2"   # {st.accel0 / G0:.3f} g0 at ignition',
                  f"mass_ratio = {st.mass_ratio:.6g}   # {st.accel0 / st.mass_ratio / G0:.3f} g0 at burnout",
                  f'ramp_up = "{st.ramp_up:.6g} s"', f'ramp_down = "{st.ramp_down:.6g} s"',
                  f'coast_after = "{st.coast_after:.6g} s"']
        if st.throttle_next:
            lines.append("throttle_next = true   # throttled ramp to the next stage's level")
    return "\n".join(lines) + "\n"
