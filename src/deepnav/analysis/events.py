"""Reduced-GNSS events: fewer than four satellites, and complete outages.

``event_comparison`` simulates a scenario once and runs, on the same data:

* ``tight``: the scenario's filter with its events (e.g. 3 satellites kept);
* ``loose``: loose coupling (SPP fixes) with the same events — it cannot update
  while fewer than 4 satellites are tracked;
* ``ins``:   the tight filter with *every* measurement removed over the event window
  (pure INS coasting on its calibrated instruments).

For each, over each event window: the position error at the window start, its
largest value inside the window (growth), the filter's 3-sigma there (is the error
inside it?), and the error 30 s after the window (re-convergence).
"""
from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["event_comparison"]


def _window_stats(err, res, t0, t1):
    t = err["t"]
    e = np.linalg.norm(err["pos"], axis=1)
    s3 = 3 * np.sqrt((res.sigma[:, res.layout.pos] ** 2).sum(1))
    j0 = min(np.searchsorted(t, t0), len(t) - 1)
    m = (t >= t0) & (t < t1)
    j2 = min(np.searchsorted(t, t1 + 30.0), len(t) - 1)
    ratio = (e[m] / s3[m]).max() if m.any() else np.nan
    return {"pos_err_start_m": float(e[j0]), "pos_err_max_in_window_m": float(e[m].max()),
            "growth_m": float(e[m].max() - e[j0]), "sigma3_max_in_window_m": float(s3[m].max()),
            "max_err_over_3sigma": float(ratio), "pos_err_30s_after_m": float(e[j2])}


def event_comparison(sc, seed=None) -> dict:
    from .. import pipeline as P
    from ..scenarios.config import EventWindow
    windows = [(w.start, w.start + w.duration, "few" if w.count else "outage") for w in sc.few_satellites] + \
              [(w.start, w.start + w.duration, "outage") for w in sc.outages]
    if not windows:
        raise ValueError(f"scenario {sc.name!r} has no [[events.*]] window to analyse")
    sim = P.simulate(sc, seed)
    out = {}
    variants = {
        "tight": (sc, "tight"),
        "loose": (sc, "loose"),
        "ins": (dataclasses.replace(sc, few_satellites=(), outages=tuple(
            EventWindow(a, b - a) for a, b, _ in windows)), "tight"),
    }
    dt = sim.truth.dt
    for name, (s2, mode) in variants.items():
        sim2 = dataclasses.replace(sim, scenario=s2)
        res, _ = P.estimate(sim2, seed, mode)
        err = P.compute_errors(sim2, res)
        rows = []
        for a, b, kind in windows:
            st = _window_stats(err, res, a, b)
            tm = res.meas_idx * dt
            st["updates_in_window"] = int(np.sum((tm >= a) & (tm < b) & (res.nmeas > 0)))
            st.update(window_s=[a, b], kind=kind)
            rows.append(st)
        out[name] = rows
    return out
