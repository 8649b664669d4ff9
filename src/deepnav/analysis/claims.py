"""The paper's claims ("Results the paper claims", its Figs. 4 to 10) as metrics.

Each claim is evaluated on one run as the **largest absolute error over its time
window** (a strict reading of "after 100 s the error is below ..."), beside the
filter's own 3-sigma over the same window (its largest value there):

=========================  ==========================  ==============  =============
key                        error                       window          bound
=========================  ==========================  ==============  =============
pos                        |r_hat - r| (3-D)           [100 s, end]    1 m
vel                        |v_hat - v| (3-D)           [100 s, end]    0.1 m/s
att_pitch_roll             max(|phi_x|, |phi_z|)       [100 s, end]    1 arcmin
att_yaw                    |phi_y| (azimuth, y up)     [100 s, end]    2 arcmin
accel_bias_x               |b_x_hat - b_x|             [300 s, 600 s]  1e-4 m/s^2
accel_sf_x                 |s_x_hat - s_x|             [100 s, end]    2e-5
accel_k2_x                 |k2_x_hat - k2_x|           [100 s, end]    1e-7 1/(m/s^2)
=========================  ==========================  ==============  =============

The second-order coefficient is taken in 1/(m/s^2) (the paper quotes "1e-7" with no
unit; per g0 it would be 9.8 times looser). Over Monte Carlo runs a claim PASSES when
the 95th percentile of the per-run metric is below the bound.

The claims are statements about the paper's flight: they are evaluated only for the
``paper`` preset and scenarios that extend it (directly or through a chain of files,
:func:`extends_chain`) and that last at least :data:`CLAIMS_MIN_DURATION` (every window
covered); :func:`claims_apply` says which, and why not. Other scenarios get the windows
of their own duration and events (:mod:`deepnav.analysis.montecarlo`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import ARCMIN
from ..imu.model import PARAM_NAMES

__all__ = ["Claim", "CLAIMS", "CLAIMS_MIN_DURATION", "claim_metrics", "claims_apply", "extends_chain"]


@dataclass(frozen=True)
class Claim:
    key: str
    text: str
    short: str
    bound: float
    unit: str          # display unit
    scale: float       # SI -> display
    t_start: float
    t_end: float | None = None

    @property
    def bound_si(self) -> float:
        """The bound in SI (``bound`` is in the display unit)."""
        return self.bound / self.scale


CLAIMS = (
    Claim("pos", "position error after compensation", "position, t>=100 s", 1.0, "m", 1.0, 100.0),
    Claim("vel", "velocity error after compensation", "velocity, t>=100 s", 0.1, "m/s", 1.0, 100.0),
    Claim("att_pitch_roll", "pitch/roll misalignment estimate error after 100 s", "pitch/roll, t>=100 s", 1.0, "arcmin", 1 / ARCMIN, 100.0),
    Claim("att_yaw", "yaw (azimuth) misalignment estimate error after 100 s", "yaw, t>=100 s", 2.0, "arcmin", 1 / ARCMIN, 100.0),
    Claim("accel_bias_x", "x-accelerometer bias estimate error, 300-600 s", "b_x, 300-600 s", 1e-4, "m/s^2", 1.0, 300.0, 600.0),
    Claim("accel_sf_x", "x-accelerometer scale-factor estimate error after 100 s", "s_x, t>=100 s", 2e-5, "-", 1.0, 100.0),
    Claim("accel_k2_x", "x-accelerometer 2nd-order coefficient error after 100 s", "k2_x, t>=100 s", 1e-7, "1/(m/s^2)", 1.0, 100.0),
)


#: s, the end of the latest claim window (b_x, 300-600 s)
CLAIMS_MIN_DURATION = max(c.t_end if c.t_end is not None else c.t_start for c in CLAIMS)


def extends_chain(sc) -> list[str]:
    """The scenario's source followed by every file or preset it ``extends``, in order
    (presets as ``"preset:NAME"``, files as resolved paths): the chain the loader walked
    when it read the scenario (:attr:`deepnav.scenarios.config.Scenario.extends_chain`,
    :func:`deepnav.scenarios.loader.load_document`); ``[]`` for a scenario not loaded from a
    file or preset (built in code)."""
    return list(getattr(sc, "extends_chain", ()) or ())


def claims_apply(sc) -> tuple[bool, str]:
    """(True, "") when the paper's claims are evaluated for scenario ``sc``: the
    ``paper`` preset or a scenario extending it, ballistic, lasting at least
    :data:`CLAIMS_MIN_DURATION`; else (False, the reason)."""
    chain = extends_chain(sc)
    if "preset:paper" not in chain:
        return False, (f"scenario {sc.name!r} is not the paper preset nor extends it: the paper's claims "
                       f"do not apply")
    if sc.trajectory_kind != "ballistic":
        return False, f"scenario {sc.name!r} extends the paper but is not a ballistic flight"
    if sc.duration < CLAIMS_MIN_DURATION:
        return False, (f"scenario {sc.name!r} lasts {sc.duration:g} s: the paper's claim windows need "
                       f">= {CLAIMS_MIN_DURATION:g} s")
    return True, ""


def _window(t, c: Claim):
    m = t >= c.t_start
    if c.t_end is not None:
        m &= t <= c.t_end
    if not m.any():
        raise ValueError(f"claim {c.key}: the run ({t[0]:.0f}-{t[-1]:.0f} s) does not cover its window")
    return m


def claim_metrics(errors: dict, res) -> dict[str, tuple[float, float]]:
    """{key: (value, filter 3-sigma)} in SI for one run (frame l: y is the azimuth axis)."""
    t = errors["t"]
    L = res.layout
    sig = res.sigma
    out = {}
    for c in CLAIMS:
        m = _window(t, c)
        if c.key == "pos":
            v = np.linalg.norm(errors["pos"][m], axis=1).max()
            s = 3 * np.sqrt((sig[m][:, L.pos] ** 2).sum(1)).max()
        elif c.key == "vel":
            v = np.linalg.norm(errors["vel"][m], axis=1).max()
            s = 3 * np.sqrt((sig[m][:, L.vel] ** 2).sum(1)).max()
        elif c.key == "att_pitch_roll":
            a = L.start("att")
            v = np.abs(errors["att"][m][:, [0, 2]]).max()
            s = 3 * sig[m][:, [a, a + 2]].max()
        elif c.key == "att_yaw":
            a = L.start("att")
            v = np.abs(errors["att"][m][:, 1]).max()
            s = 3 * sig[m][:, a + 1].max()
        else:
            name = {"accel_bias_x": "b_x", "accel_sf_x": "s_x", "accel_k2_x": "k2_x"}[c.key]
            k = PARAM_NAMES.index(name)
            si = L.param_index[k]
            if si < 0:
                out[c.key] = (np.nan, np.nan)
                continue
            v = np.abs(errors["params"][m][:, k]).max()
            s = 3 * sig[m][:, si].max()
        out[c.key] = (float(v), float(s))
    return out
