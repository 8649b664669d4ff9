"""Which factor limits the filter's 3-sigma of chosen states at a chosen time on a given
trajectory: each row changes one factor of the scenario and reruns the covariance-only
recursion of :class:`deepnav.analysis.design.DesignProblem` on the same flight.

Factors (each alone, against the baseline scenario):

* GNSS rate 10 Hz instead of the scenario's (each update carries 10x less information);
* pseudorange-rate noise x0.3 and x3; pseudorange-rate only / pseudorange only;
* constellation geometry: every second satellite removed; GPS + BeiDou (``systems = GC``,
  one common receiver clock: no inter-system bias state, so slightly optimistic);
* gyro errors known (gyro drift, scale-factor and misalignment blocks removed);
* accelerometer cross-axis terms known (``accel_mis`` removed);
* filter layout: the 20 states pos, vel, att, accel_bias, accel_sf, accel_k2, clock;
* no ARW/VRW (sensor white noise off); an OCXO receiver clock in the filter's model.

"Known" means removed from the filter and absent from the truth (the covariance of a
state left out is zero): the row bounds what perfect prior knowledge of that factor
would buy.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..estimation.layout import StateLayout

__all__ = ["FACTORS", "sensitivity_table"]

FACTORS = ("baseline", "gnss 10 Hz", "prr noise x0.3", "prr noise x3", "prr only", "pr only",
           "half the satellites", "GPS + BeiDou", "gyro errors known", "accel cross-axis known",
           "layout 20 states", "no ARW/VRW", "OCXO clock")


def _without(layout, *blocks):
    return StateLayout(tuple(b for b in layout.blocks if b not in blocks))


def sensitivity_table(prob, params, labels=("s_x", "k2_x"), t: float | None = None,
                      factors=FACTORS, systems: str | None = None, rate: float | None = None) -> list[dict]:
    """Rows ``{factor, <label>_3sigma, <label>_vs_baseline}`` at time ``t`` (default the
    problem's evaluation time) on the flight ``params`` (a BallisticParams) with the
    receiver ``systems`` / ``rate`` (default the scenario's; a factor naming a rate or
    constellations replaces it)."""
    from ..gnss.rxclock import OCXO
    sc = prob.scenario
    t = prob.t_eval if t is None else t
    cfg, spec = sc.filter, sc.imu
    rows = []
    base = None
    for f in factors:
        kw = {"systems": systems, "rate": rate}
        if f == "gnss 10 Hz":
            kw["rate"] = 10.0
        elif f == "prr noise x0.3":
            kw["prr_scale"] = 0.3
        elif f == "prr noise x3":
            kw["prr_scale"] = 3.0
        elif f == "prr only":
            kw["cfg"] = dataclasses.replace(cfg, use_pr=False)
        elif f == "pr only":
            kw["cfg"] = dataclasses.replace(cfg, use_prr=False)
        elif f == "half the satellites":
            S = len(prob.grid_for(systems).sats)       # the receiver's own constellation
            kw["sat_keep"] = (np.arange(S) % 2) == 0
        elif f == "GPS + BeiDou":
            kw["systems"] = "GC"
        elif f == "gyro errors known":
            kw["cfg"] = dataclasses.replace(cfg, layout=_without(cfg.layout, "gyro_drift", "gyro_sf", "gyro_mis"))
        elif f == "accel cross-axis known":
            kw["cfg"] = dataclasses.replace(cfg, layout=_without(cfg.layout, "accel_mis"))
        elif f == "layout 20 states":
            kw["cfg"] = dataclasses.replace(cfg, layout=StateLayout(
                ("pos", "vel", "att", "accel_bias", "accel_sf", "accel_k2", "clock")))
        elif f == "no ARW/VRW":
            kw["spec"] = dataclasses.replace(spec, arw=0.0, vrw=0.0)
        elif f == "OCXO clock":
            kw["cfg"] = dataclasses.replace(cfg, clk_h0=OCXO.h0, clk_hm2=OCXO.h_m2)
        elif f != "baseline":
            raise ValueError(f"unknown sensitivity factor {f!r}; known: {', '.join(FACTORS)}")
        _, cr = prob.covariance(params, **kw)
        row = {"factor": f}
        for lab in labels:
            row[f"{lab}_3sigma"] = cr.sigma3_at(lab, t)
        if base is None:
            base = row
        for lab in labels:
            row[f"{lab}_vs_baseline"] = row[f"{lab}_3sigma"] / base[f"{lab}_3sigma"]
        rows.append(row)
    return rows
