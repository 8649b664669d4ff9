"""Outage evaluation: GNSS withheld in windows, errors against a reference trajectory.

For each window ``[a, b]`` (GPS seconds of week; the GNSS epochs inside were recorded
without update, :func:`deepnav.process.run.process`) the *antenna* position of the
solution, ``r_a = r + C_eb l_b``, is compared with the reference (RTKLIB ``.pos``,
antenna, linearly interpolated in ECEF at the evaluation time) at the window end
``b`` (the last instant without GNSS):

* forward (causal) solution: the recorded output rows (``cov_rate``), interpolated
  linearly to ``b`` (position and velocity; attitude of the nearest row for the arm);
* RTS-smoothed solution: its states at the (withheld) epochs, interpolated to ``b``
  (pinned by the first fix after the window: also reported, the largest smoothed error
  over the whole window, ``smoothed_max_in_window_h_m``).

Errors are ``solution - reference`` in the local ENU frame of the reference point:
horizontal ``hypot(dE, dN)``, vertical ``dU``, 3-D velocity error norm (IMU-point
velocity against the reference velocity; the arm's rotational velocity
``C (w x l)`` is below 3 cm/s for the 5 cm arm here and is neglected). Outside the
windows: forward posterior at every used GNSS epoch against the reference at the
same time (rms horizontal and vertical), after ``skip_s`` from the start.
"""
from __future__ import annotations

import numpy as np

from .geometry import _enu_of

__all__ = ["outage_stats", "solution_at"]


def _interp_rows(t, tq, X):
    """Linear interpolation of the rows of ``X (n, ...)`` at ``tq`` (outside: NaN)."""
    X = np.asarray(X, float)
    flat = X.reshape(X.shape[0], -1)
    out = np.stack([np.interp(tq, t, flat[:, c], left=np.nan, right=np.nan) for c in range(flat.shape[1])], -1)
    return out.reshape(np.shape(tq) + X.shape[1:])


def solution_at(res, sow, which: str = "forward"):
    """Antenna position (…,3) ECEF and IMU velocity (…,3) of the forward or smoothed
    solution at GPS seconds of week ``sow`` (linear interpolation; NaN outside)."""
    lever = np.asarray(res.config.filter.lever_arm, float)
    src = res.forward if which == "forward" else res.smoothed
    t = res.sow0 + np.asarray(src.t, float)
    sow = np.asarray(sow, float)
    r = _interp_rows(t, sow, src.r)
    v = _interp_rows(t, sow, src.v)
    j = np.clip(np.searchsorted(t, sow), 0, t.size - 1)
    C = np.asarray(src.C_nb)[j]
    return r + np.einsum("...ij,j->...i", C, lever), v


def _ref_at(ref, sow, week0):
    t = ref.t + ((ref.week0 - week0) * 604800.0 if ref.week0 is not None else 0.0)
    r = _interp_rows(t, sow, ref.r_e)
    C = _enu_of(np.where(np.isfinite(r), r, ref.r_e[0]))
    v_n = _interp_rows(t, sow, ref.v_n)                  # NED
    v_enu = np.stack([v_n[..., 1], v_n[..., 0], -v_n[..., 2]], -1)
    return r, np.einsum("...ij,...j->...i", C, v_enu), C


def _err(res, which, sow, ref):
    ra, va = solution_at(res, sow, which)
    rr, vr, C = _ref_at(ref, sow, res.week0)
    d = np.einsum("...ji,...j->...i", C, ra - rr)
    dv = np.linalg.norm(va - vr, axis=-1)
    return d, dv


def outage_stats(res, skip_s: float = 0.0) -> dict:
    """Per-window errors at the window end and the error outside the windows (module doc)."""
    ref = res.reference
    windows = res.config.outage.all_windows()
    if ref is None or not windows:
        return {}
    out = {"windows": [], "note": "errors = solution - reference, antenna, ENU; h = horizontal"}
    have_s = res.smoothed is not None
    for a, b in windows:
        e = {"start_sow": a, "end_sow": b}
        for which in ("forward",) + (("smoothed",) if have_s else ()):
            d, dv = _err(res, which, np.array([b]), ref)
            e[f"{which}_h_m"] = float(np.hypot(d[0, 0], d[0, 1]))
            e[f"{which}_u_m"] = float(d[0, 2])
            e[f"{which}_vel_m_s"] = float(dv[0])
        out["windows"].append(e)
    # the whole window (the smoother bridges it; its error at the end is pinned by the next fix)
    for e, (a, b) in zip(out["windows"], windows):
        tt = np.linspace(a, b, 31)
        for which in ("forward",) + (("smoothed",) if have_s else ()):
            d, _ = _err(res, which, tt, ref)
            e[f"{which}_max_in_window_h_m"] = float(np.nanmax(np.hypot(d[:, 0], d[:, 1])))
    W = out["windows"]
    if have_s:
        out["smoothed_max_mid_h_m"] = float(np.nanmax([w["smoothed_max_in_window_h_m"] for w in W]))
    for which in ("forward",) + (("smoothed",) if have_s else ()):
        h = np.array([w[f"{which}_h_m"] for w in W])
        vv = np.array([w[f"{which}_vel_m_s"] for w in W])
        ok = np.isfinite(h)
        out[f"{which}_mean_h_m"] = float(np.mean(h[ok])) if ok.any() else float("nan")
        out[f"{which}_max_h_m"] = float(np.max(h[ok])) if ok.any() else float("nan")
        out[f"{which}_rms_h_m"] = float(np.sqrt(np.mean(h[ok] ** 2))) if ok.any() else float("nan")
        out[f"{which}_mean_vel_m_s"] = float(np.mean(vv[ok])) if ok.any() else float("nan")
        out[f"{which}_n_windows"] = int(ok.sum())
    # outside the windows: forward posterior at the used epochs
    rec = res.forward
    lever = np.asarray(res.config.filter.lever_arm, float)
    sow_ep = res.sow0 + rec.t_meas        # actual sample times (irregular logs: not k T)
    wh = res.withheld if res.withheld is not None else np.zeros(sow_ep.size, bool)
    gnss_upd = np.any(rec.accepted & np.isfinite(rec.innov), axis=(1, 2))   # a GNSS row accepted (not NHC)
    m = (~wh) & gnss_upd & (sow_ep >= sow_ep[0] + skip_s)
    for a, b in windows:
        m &= ~((sow_ep >= a) & (sow_ep <= b))
    if m.any():
        ra = rec.ep_r[m] + np.einsum("kij,j->ki", rec.ep_C[m], lever)
        rr, vr, C = _ref_at(ref, sow_ep[m], res.week0)
        ok = np.all(np.isfinite(rr), 1)
        d = np.einsum("kji,kj->ki", C[ok], ra[ok] - rr[ok])
        out["outside"] = {"n": int(ok.sum()), "rms_h_m": float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2))),
                          "rms_u_m": float(np.sqrt(np.mean(d[:, 2] ** 2))),
                          "vel_rms_m_s": float(np.sqrt(np.mean(np.sum((rec.ep_v[m][ok] - vr[ok]) ** 2, 1))))}
    return out
