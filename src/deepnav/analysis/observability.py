"""Covariance (observability) analysis along a trajectory.

For every estimated state the filter's sigma history ``sigma(t)`` against its prior
``sigma(0)`` tells how much the trajectory and measurements reveal it, and when:
``ratio(t) = sigma(t) / sigma(0)``; the times at which it first falls below 0.5 and
0.1; and the ratio at chosen epochs (e.g. end of boost, 100 s, 300 s, end). A claim
about a state is *supportable* at time t only if the filter's own 3-sigma there is
below the claimed bound: a consistent filter cannot promise more than its covariance.
"""
from __future__ import annotations

import numpy as np

from ..imu.model import PARAM_NAMES
from .claims import CLAIMS

__all__ = ["observability_table", "claim_support"]


def observability_table(res, epochs=(50.0, 100.0, 150.0, 300.0, 600.0)) -> list[dict]:
    t = res.t
    rows = []
    s0 = res.sigma[0]
    ep = [e for e in epochs if e <= t[-1]] + [float(t[-1])]
    for i, lab in enumerate(res.layout.labels):
        if s0[i] <= 0:
            continue
        ratio = res.sigma[:, i] / s0[i]
        row = {"state": lab, "sigma0": float(s0[i]), "sigma_end": float(res.sigma[-1, i])}
        for thr in (0.5, 0.1):
            j = np.nonzero(ratio < thr)[0]
            row[f"t_below_{thr}"] = float(t[j[0]]) if j.size else float("nan")
        for e in ep:
            row[f"ratio_at_{e:g}s"] = float(ratio[min(np.searchsorted(t, e), len(t) - 1)])
        rows.append(row)
    return rows


def claim_support(res) -> list[dict]:
    """For each paper claim on a single state: the filter's 3-sigma at the start of the
    claim's window and at its end, against the bound."""
    L = res.layout
    out = []
    keymap = {"accel_bias_x": "b_x", "accel_sf_x": "s_x", "accel_k2_x": "k2_x"}
    for c in CLAIMS:
        if c.key in keymap:
            s = L.param_index[PARAM_NAMES.index(keymap[c.key])]
            if s < 0:
                continue
            sig = res.sigma[:, s]
        elif c.key == "att_yaw":
            sig = res.sigma[:, L.start("att") + 1]
        elif c.key == "att_pitch_roll":
            a = L.start("att")
            sig = np.maximum(res.sigma[:, a], res.sigma[:, a + 2])
        elif c.key == "pos":
            sig = np.sqrt((res.sigma[:, L.pos] ** 2).sum(1))
        else:
            sig = np.sqrt((res.sigma[:, L.vel] ** 2).sum(1))
        j0 = min(np.searchsorted(res.t, c.t_start), len(res.t) - 1)
        j1 = len(res.t) - 1 if c.t_end is None else min(np.searchsorted(res.t, c.t_end), len(res.t) - 1)
        below = np.nonzero(3 * sig < c.bound_si)[0]
        out.append({"claim": c.key, "bound_si": c.bound_si, "sigma3_at_start": float(3 * sig[j0]),
                    "sigma3_at_end": float(3 * sig[j1]),
                    "t_3sigma_below_bound": float(res.t[below[0]]) if below.size else float("nan"),
                    "supportable_from_window_start": bool(3 * sig[j0] < c.bound_si)})
    return out
