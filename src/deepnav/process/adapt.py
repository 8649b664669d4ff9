"""Noise adaptation of a processing run that keeps coasting honest (``[filter] adapt_noise``).

A forward pass is *broadly inconsistent* when more than 10 % of its GNSS rows are gated
out, the robust standard deviation (1.4826 MAD) of all its normalized innovations
``z = nu / sqrt(S)`` exceeds 3, or its coasts end beyond their covariance (the median
over the coasts of the first update's NIS above its 1e-3 chi-square bound, :func:`coast_nis`)
(:func:`consistency`). A transient fault (a few diverged
seconds handled by the re-initialisation) moves neither. A consistent first pass is
returned untouched (bit-identical).

What is adapted, each stage run only if the previous ones left the pass inconsistent or
diverging (more than two re-starts); the order follows the first pass's excess
(:func:`adapt_noise`): white (epoch to epoch) goes to the measurements first, correlated
to the process model first:

1. **Measurement noise** (outliers and multipath belong to the measurements): per system
   (G, E, C, ...) and kind (pseudorange / rate; loose: position / velocity) and per
   ``window_s`` window of the first pass, the robust std of the normalized innovations
   ``s_w`` gives a sigma scale ``clip(s_w, 1, r_max)`` (``r_max`` = 5: variance x25 at
   most) applied to that window's measurement sigmas. Robust per-row weighting inside
   the update (Huber, ``[filter] huber_k``) is always on besides.
2. **Process noise, bias instability**: the Gauss-Markov sigmas of the gyro and
   accelerometer biases x ``bi_max_factor`` of the sensor grade (:mod:`deepnav.process.presets`),
   the only growth allowed without a warning besides step 3's first factor.
3. **Process noise, white**: ARW and VRW x2, then x4 — the bound. Still inconsistent at
   x4: the least inconsistent pass is kept and the run ends with ``WARNING`` (exit 3)
   (:func:`trustworthy`: rows inconsistent, more than two re-starts, or coasts more than
   ``COAST_LOUD`` = 3 times beyond their bound; coasts 1-3 times beyond it are a
   lower-case remark, the outage figures then less certain than their sigmas say),
   not a silent fix: the cause is elsewhere (units, axes, mounting, time offset, a
   timing fault of the log).

The white noise never grows past x4 and never before the measurements have been given
their share: a coast (no GNSS) is propagated with the white noise, so inflating it to
buy consistency is what turned 15-s coasts into 50-120 m.
"""
from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["adapt_noise", "consistency", "inconsistent"]

R_MAX = 5.0          # sigma scale bound of the measurement stage
WHITE_STEPS = (2.0, 4.0)


COAST_MIN_S = 3.0        # a coast: this long without an accepted GNSS scalar
COAST_P = 1e-3           # false-alarm probability of the per-coast NIS test


def coast_nis(rec, min_s: float = COAST_MIN_S, restarts=()) -> float:
    """Consistency of the coasts: for each span of at least ``min_s`` without an accepted
    GNSS scalar (an outage window, a receiver gap), the epoch NIS of the first update after
    it (``rec.nis``: ``nu^T S^-1 nu`` over its ``m`` accepted scalars with the full
    innovation covariance, which carries the covariance grown over the coast; per-row
    ``z^2`` would not do: the clock's grown variance masks a position error in every single
    row) against its chi-square(m) bound at ``COAST_P``: ``r = NIS / chi2.ppf(1 - p, m)``.
    Returns the median of ``r`` over the coasts (NaN if none): below 1 when the covariance
    covers what the coasts did; a filter whose IMU model is too tight coasts metres beyond
    its sigma (the walk with a 5 deg/h gyro prior: 29 m growth, ``r`` = 6). A coast that
    ends at a re-start (``restarts``: engine sample indices; an IMU hole, a divergence)
    is not judged: the re-start reset the covariance."""
    from ..gnss.chi2 import chi2_ppf
    nu = np.asarray(rec.innov, float)
    S = np.asarray(rec.innov_var, float)
    fin = np.isfinite(nu) & np.isfinite(S) & (S > 0)
    upd = np.any(np.asarray(rec.accepted, bool) & fin, axis=(1, 2))
    t = np.asarray(rec.t_meas, float)
    nis, nm = np.asarray(rec.nis, float), np.asarray(rec.nmeas)
    mi = np.asarray(rec.meas_idx)
    rs = np.asarray(sorted(restarts), np.int64)
    vals = []
    last = None
    for k in np.flatnonzero(upd):
        if last is not None and t[k] - t[last] >= min_s and nm[k] > 0 \
                and not np.any((rs > mi[last]) & (rs <= mi[k])):
            vals.append(float(nis[k] / chi2_ppf(1.0 - COAST_P, int(nm[k]))))
        last = k
    return float(np.median(vals)) if vals else float("nan")


def consistency(rec, ev) -> dict:
    """Innovation consistency of a forward pass: divergence events, the fraction of GNSS
    rows the gate rejected, the std / robust std of all normalized innovations, and the
    coasts' :func:`coast_nis`."""
    nu = np.asarray(rec.innov, dtype=float)
    S = np.asarray(rec.innov_var, dtype=float)
    have = np.isfinite(nu) & np.isfinite(S) & (S > 0)
    acc = np.asarray(rec.accepted, dtype=bool) & have
    z = nu[have] / np.sqrt(S[have])
    n = int(have.sum())
    return {"divergences": int(sum(e.get("kind") == "divergence" for e in ev)),
            "rejected_frac": float((n - acc.sum()) / n) if n else 0.0,
            "norm_std": float(np.std(z)) if n else 0.0,
            "norm_robust_std": float(1.4826 * np.median(np.abs(z - np.median(z)))) if n else 0.0,
            "coast_nis": coast_nis(rec, restarts=[e["k"] for e in ev if e.get("kind") == "reinit"])}


def inconsistent(c) -> bool:
    """Broadly inconsistent (module doc), or coasting beyond its covariance (the median
    over the coasts of NIS / chi2 bound above 1)."""
    cz = c.get("coast_nis", float("nan"))
    return c["rejected_frac"] > 0.10 or c["norm_robust_std"] > 3.0 or (np.isfinite(cz) and cz > 1.0)


def _good(c) -> bool:
    return not inconsistent(c) and c["divergences"] == 0


def measurement_scales(rec, meas, window_s: float = 30.0, min_rows: int = 10):
    """(K, M, 2) sigma scales per epoch, satellite column and kind from the first pass
    (module doc, stage 1), and a summary {"<sys>/<kind>": [min, max]}."""
    from ..estimation.layout import SYSTEMS
    # the record may hold constraint-only epochs too (NHC/ZUPT): keep the measurement epochs
    sel = np.isin(np.asarray(rec.meas_idx), np.asarray(meas.idx))
    nu = np.asarray(rec.innov, float)[sel]
    S = np.asarray(rec.innov_var, float)[sel]
    K, M, _ = nu.shape
    z = np.where(np.isfinite(nu) & np.isfinite(S) & (S > 0), nu / np.sqrt(np.where(S > 0, S, 1.0)), np.nan)
    sysi = meas.system_index() if hasattr(meas, "system_index") else np.zeros((K, M), np.int64)
    t = np.asarray(rec.t_meas, float)[sel]
    blk = np.floor((t - t[0]) / window_s).astype(int) if K else np.zeros(0, int)
    scale = np.ones((K, M, 2))
    summ = {}
    for b in np.unique(blk):
        rows = blk == b
        for s in np.unique(sysi[rows]):
            cols = sysi[rows] == s
            for kind in (0, 1):
                zz = z[rows][..., kind][cols]
                zz = zz[np.isfinite(zz)]
                if zz.size < min_rows:
                    continue
                f = float(np.clip(1.4826 * np.median(np.abs(zz - np.median(zz))), 1.0, R_MAX))
                sub = scale[rows]
                sub[..., kind][cols] = f
                scale[rows] = sub
                key = f"{SYSTEMS[s] if 0 <= s < len(SYSTEMS) else s}/{('pr', 'prr')[kind]}"
                lo, hi = summ.get(key, (f, f))
                summ[key] = (min(lo, f), max(hi, f))
    return scale, {k: [round(a, 2), round(b, 2)] for k, (a, b) in summ.items()}


def scaled_measurements(meas, scale):
    """``meas`` with its sigmas multiplied by ``scale`` (K, M, 2) (tight: pseudorange
    columns by kind 0, rate by kind 1; loose: position components by kind 0 of column 0..2,
    velocity by kind 1; a whitened loose fix has its weight matrix divided instead)."""
    if hasattr(meas, "pr_sigma"):
        return dataclasses.replace(meas, pr_sigma=np.asarray(meas.pr_sigma) * scale[..., 0],
                                   prr_sigma=np.asarray(meas.prr_sigma) * scale[..., 1])
    f = np.concatenate([np.repeat(scale[:, :1, 0], 3, 1), np.repeat(scale[:, :1, 1], 3, 1)], 1)   # (K, 6)
    if getattr(meas, "sigma", None) is not None:
        return dataclasses.replace(meas, sigma=np.asarray(meas.sigma) * f)
    if getattr(meas, "cov", None) is not None:
        return dataclasses.replace(meas, cov=np.asarray(meas.cov) * f[:, :, None] * f[:, None, :])
    return meas


def _white_excess(rec, lag_max: float = 0.5) -> bool:
    """The first pass's excess is *white* (a measurement-noise deficit) when the median
    lag-1 autocorrelation of the normalized innovations, per satellite column and kind over
    consecutive epochs, is below ``lag_max``; a correlated excess (a slowly drifting
    residual) is what a process-noise deficit leaves."""
    nu = np.asarray(rec.innov, float)
    S = np.asarray(rec.innov_var, float)
    z = np.where(np.isfinite(nu) & (S > 0), nu / np.sqrt(np.where(S > 0, S, 1.0)), np.nan)
    rho = []
    for j in range(z.shape[1]):
        for kind in (0, 1):
            a, b = z[:-1, j, kind], z[1:, j, kind]
            m = np.isfinite(a) & np.isfinite(b)
            if m.sum() >= 20 and np.std(a[m]) > 0 and np.std(b[m]) > 0:
                rho.append(float(np.corrcoef(a[m], b[m])[0, 1]))
    return bool(rho) and float(np.median(rho)) < lag_max


MAX_DIVERGENCES = 2      # more re-starts than this in one pass: a broad problem, not a transient fault


COAST_LOUD = 3.0         # coasts this far beyond their bound (median NIS / bound) after the adaptation: WARNING


def trustworthy(c) -> bool:
    """What the final verdict asks of the kept pass: the rows consistent (at most 10 %
    gated, robust std <= 3), at most two re-starts, and coasts not grossly beyond their
    covariance (median NIS / bound <= ``COAST_LOUD``; between 1 and that: a remark)."""
    cz = c.get("coast_nis", float("nan"))
    rows_ok = c["rejected_frac"] <= 0.10 and c["norm_robust_std"] <= 3.0 and c["divergences"] <= MAX_DIVERGENCES
    return rows_ok and not (np.isfinite(cz) and cz > COAST_LOUD)


def needs_adaptation(c) -> bool:
    """Broadly inconsistent, or repeatedly diverging (a transient fault handled by one or
    two re-starts does not call for other noise)."""
    return inconsistent(c) or c["divergences"] > MAX_DIVERGENCES


def _levels(spec, grade, b: float, w: float) -> dict:
    """Process-noise levels of a stage (SI): the bias-instability sigmas and the white
    densities are ``factor x max(declared, grade's)``. A declared datasheet figure below the
    grade's describes the sensor on a bench; what the installation adds (a car's vibration,
    a hand's tremor) is the difference ``sqrt(level^2 - declared^2)``, an installation term
    on top of the declared value, not a change of it. ``grade`` None: the declared values."""
    g = grade if grade is not None else spec
    out = {}
    for f, gf, k in (("arw", "arw", w), ("vrw", "vrw", w), ("gyro_bi_sigma", "gyro_bi", b),
                     ("accel_bi_sigma", "accel_bi", b)):
        d = float(getattr(spec, f))
        gv = float(getattr(g, gf if grade is not None else f))
        out[f] = d if k == 1.0 else k * max(d, gv)
    return out


def adapt_noise(forward, spec, meas, rec, ev, reinit, bi_max_factor: float = 3.0, locked=frozenset(), grade=None):
    """The stages of the module doc. ``forward(spec, meas) -> (rec, events, reinit)`` runs
    one forward pass. The order of the stages follows the first pass: a *white* excess
    (:func:`_white_excess`) goes to the measurements first, a correlated one to the
    process model first (bias instability, then the white noise x2, x4), the other kind
    last. The first pass that is consistent without a divergence is kept; else the
    consistent one (at most two re-starts) with the fewest divergences (lowest stage on ties); else the least
    inconsistent, and ``consistent = False`` (WARNING, exit 3). ``locked``: the kinds the
    config wrote itself ("white": ``[imu] arw``/``vrw``; "bi": ``gyro_bi``/``accel_bi``;
    "meas": the GNSS sigma keys). The process-noise stages add an installation term to the
    declared noise (:func:`_levels`, bounded by ``factor x max(declared, grade``'s``)``;
    ``grade`` a :class:`~deepnav.process.presets.GradePreset`), so a written ARW stays the
    sensor's figure and is reported beside the term; scaling GNSS sigmas the config wrote
    overrides them, so that is listed in ``overridden`` and said with WARNING (exit 3).
    Returns (rec, ev, reinit, info)."""
    c0 = consistency(rec, ev)
    info = {"first_pass": c0, "tried": [], "stage": 0, "bi_factor": 1.0, "white_factor": 1.0, "r_scaled": False,
            "factor": 1.0, "consistent": True}
    if not needs_adaptation(c0):
        return rec, ev, reinit, info
    white = _white_excess(rec)
    info["excess"] = "white (measurements first)" if white else "correlated (process noise first)"
    fb = bi_max_factor
    proc = [(False, fb, 1.0), (False, fb, 2.0), (False, fb, 4.0)]
    meas_first = [(True, 1.0, 1.0), (True, fb, 1.0), (True, fb, 2.0), (True, fb, 4.0)]
    # correlated excess: the measurements' turn comes only if the process noise at its bound
    # leaves the rows themselves inconsistent, and their scales are read from that pass (a
    # first pass lost for want of process noise says nothing about the measurement noise)
    order = meas_first if white else proc + [(True, fb, 4.0)]
    info["locked"] = sorted(locked)
    cands = [(0, c0, rec, ev, reinit, False, 1.0, 1.0)]
    scale, summ = measurement_scales(rec, meas) if white else (None, {})
    m1 = scaled_measurements(meas, scale) if white else None
    for stage, (rs, b, w) in enumerate(order, start=1):
        if rs and m1 is None:
            last = cands[-1]
            if not inconsistent(last[1]):
                break
            scale, summ = measurement_scales(last[2], meas)
            m1 = scaled_measurements(meas, scale)
        sp = dataclasses.replace(spec, **_levels(spec, grade, b, w))
        r_, e_, ri_ = forward(sp, m1 if rs else meas)
        c = consistency(r_, e_)
        info["tried"].append({"stage": stage, "r_scaled": rs, "bi_factor": b, "white_factor": w, **c})
        cands.append((stage, c, r_, e_, ri_, rs, b, w))
        if _good(c):
            break
    good = [x for x in cands if _good(x[1])]
    ok = [x for x in cands if not needs_adaptation(x[1])] or [x for x in cands if trustworthy(x[1])]
    if good:
        pick = good[0]
    elif ok:
        pick = min(ok, key=lambda x: (x[1]["divergences"], x[0]))
    else:
        pick = min(cands, key=lambda x: (x[1]["rejected_frac"] + x[1]["divergences"], x[0]))
    stage, c, rec, ev, reinit, rs, b, w = pick
    if rs:
        info["measurement_scale"] = summ
    info["overridden"] = ["meas"] if rs and "meas" in locked else []    # the config's own sigmas scaled: loud
    info.update(stage=stage, bi_factor=b, white_factor=w, factor=w, r_scaled=rs, used=c,
                consistent=bool(trustworthy(c)),
                coasts_beyond=bool(np.isfinite(c.get("coast_nis", np.nan)) and c["coast_nis"] > 1.0))
    lv = _levels(spec, grade, b, w)
    info["arw_used"], info["vrw_used"] = lv["arw"], lv["vrw"]
    # the installation term added to each declared density (rad/sqrt(s), m/s/sqrt(s))
    info["arw_added"] = float(np.sqrt(max(lv["arw"] ** 2 - spec.arw ** 2, 0.0)))
    info["vrw_added"] = float(np.sqrt(max(lv["vrw"] ** 2 - spec.vrw ** 2, 0.0)))
    return rec, ev, reinit, info


def adaptation_lines(na: dict) -> list[str]:
    """Summary lines: a lower-case remark for an adaptation inside the bounds, WARNING
    for a pass still inconsistent at the bounds."""
    if not na or na.get("stage", 0) == 0 and na.get("consistent", True):
        return []
    c0 = na["first_pass"]
    first = (f"first pass {c0['divergences']} divergence(s), {100 * c0['rejected_frac']:.1f} % of the GNSS rows gated "
             f"out, normalized innovation robust std {c0['norm_robust_std']:.1f}, coast NIS / bound {c0.get('coast_nis', 0):.1f}")
    ms = na.get("measurement_scale") or {}
    mtxt = ", ".join(f"{k} x{a:g}-{b:g}" for k, (a, b) in ms.items()) or "none"
    u = na.get("used") or c0
    now = (f"; now {u['divergences']}, {100 * u['rejected_frac']:.1f} %, {u['norm_robust_std']:.1f}, "
           f"{u.get('coast_nis', 0):.1f}")
    what = (f"excess {na.get('excess', '?')}: measurement sigmas scaled ({mtxt}), bias instability "
            f"x{na['bi_factor']:g}, white noise (ARW, VRW) x{na['white_factor']:g} of the larger of the declared and "
            f"the grade's")
    if na.get("arw_added") or na.get("vrw_added"):
        what += (f" (installation noise added to the declared: ARW {na['arw_added'] * 60 * 180 / np.pi:.2f} "
                 f"deg/sqrt(h), VRW {na['vrw_added'] * 60:.3f} m/s/sqrt(h))")
    over = ["[gnss] sigmas" for k in na.get("overridden", []) if k == "meas"]
    if na.get("consistent", True):
        head = (f"WARNING: noise adapted over the config's own {', '.join(over)} to make the filter consistent"
                if over else "warning: noise adapted to make the filter consistent")
        out = [f"{head}: {what} ({first}{now}; [filter] adapt_noise = false keeps the declared noise)"]
        if na.get("coasts_beyond"):
            out.append(f"warning: the coasts still end beyond their covariance (median NIS / bound "
                       f"{u.get('coast_nis', 0):.1f} > 1): the IMU error model (grade, biases) may be too tight "
                       f"for this installation; outage figures are less certain than their sigmas say")
        return out
    return [f"WARNING: the filter is STILL INCONSISTENT with the noise at its bounds ({what}; {first}{now}): "
            f"consistency would need more than x{WHITE_STEPS[-1]:g} on the IMU white noise, which would degrade "
            f"every coast; the result is not trustworthy: check the IMU units, axes, mounting, grade, time offset, "
            f"the time-tag file and the lever arm"]
