"""Integrity and recovery: divergence detection from the innovations, re-initialisation of the
navigation states from the GNSS solution (instrument estimates kept), per-output quality
flags, and the never-worse-than-single-point-positioning invariant.

Divergence test (per GNSS epoch, over the epochs of the last ``window_s`` seconds)
----------------------------------------------------------------------------------
With ``a`` accepted and ``r`` rejected (gated) scalars in the window and ``s`` the sum of
the normalized squared innovations ``nu^2 / S`` of the accepted ones:

* rejection rate ``r / (a + r) > max_reject_rate`` (with ``a + r >= min_scalars``): the
  predicted measurements no longer match the data (a consistent filter rejects a fraction
  ``P(chi2_1 > gate)``, 1.5e-6 for a 25 = 5-sigma gate);
* NIS ``s > chi2.isf(p_nis, a)`` (the accepted scalars' NIS of a consistent filter is
  chi-square with ``a`` dof; gating makes it slightly smaller, so the test is conservative).

A ``divergence`` event is declared when either test has fired at every epoch for
``persist_s`` seconds (a momentary excess, expected now and then from overlapping windows
tested at every epoch, is not a divergence); one event per episode (the persistence clock
restarts after it). After a re-initialisation the monitor is cleared and ignores
``cooldown_s`` seconds (the re-started filter's transients).

Re-initialisation (:func:`reinit_covariance`)
---------------------------------------------
The nominal position and velocity are set to the GNSS single-point fix (the caller does
that on its nominal state); in the error-state covariance the position, velocity (and,
optionally, attitude and clock) blocks are replaced by the new prior sigmas, every
cross-covariance of those blocks is zeroed, and the instrument blocks with their mutual
covariances are kept: the calibration survives the reset.

Quality flags (:class:`Quality`, a bit set per output row)
----------------------------------------------------------
``GNSS`` a GNSS epoch with accepted scalars at most ``max_age`` samples before the row
(the caller sets it from the GNSS interval, e.g. 1.5 intervals); ``COASTING`` none
(prediction only); ``CONSTRAINED`` a zero-velocity / zero-rate / non-holonomic
pseudo-measurement within the same age; ``REINIT`` a re-initialisation since the previous
row.

Never worse than SPP (:func:`spp_invariant`)
--------------------------------------------
With a reference: ``rms3d(r_filter - r_ref) <= rms3d(r_spp - r_ref)`` over the common
epochs. Without one: if the filter and SPP errors are uncorrelated, ``rms3d(r_filter -
r_spp)^2 = e_f^2 + e_s^2``, so ``e_f <= e_s`` iff ``rms3d(r_filter - r_spp) <= sqrt(2) e_s``
with ``e_s`` SPP's own scatter, ``sqrt(mean trace cov_spp)`` (its predicted 3-D error). (The
filter uses the same measurements, so the errors are positively correlated and the test
is then lenient; the reference form is the real check.) Single-point outliers: a fix
farther from the filter than ``3 sqrt 2`` times its own predicted scatter is left out of
the scatter form, at most 5 % of the epochs (counted in ``spp_outliers_left_out``); the
reference form compares the filter and SPP after removing their common offset from the
reference (the broadcast datum against an RTK base's, a sea-level height:
:mod:`deepnav.process.stats`).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import IntFlag
from functools import lru_cache

import numpy as np
from scipy.stats import chi2

__all__ = ["Quality", "IntegrityConfig", "IntegrityEvent", "DivergenceMonitor", "monitor_epochs", "epoch_stats",
           "integrity_summary", "RecoveryResult", "run_with_recovery",
           "quality_flags", "reinit_covariance", "spp_invariant", "rms3d"]


class Quality(IntFlag):
    """Per-output quality bits (module doc)."""

    NONE = 0
    GNSS = 1
    COASTING = 2
    CONSTRAINED = 4
    REINIT = 8


@dataclass(frozen=True)
class IntegrityConfig:
    """``window_s`` s; ``max_reject_rate``; ``p_nis`` false-alarm probability of the windowed
    NIS test; ``min_scalars`` in a window before testing; ``persist_s`` s a test must keep
    firing before a divergence is declared (0: at once); ``cooldown_s`` s after a re-start;
    reset sigmas ``pos_sigma`` m, ``vel_sigma`` m/s (for :func:`reinit_covariance`)."""

    window_s: float = 10.0
    max_reject_rate: float = 0.3
    p_nis: float = 1e-4
    min_scalars: int = 10
    persist_s: float = 5.0
    cooldown_s: float = 10.0
    pos_sigma: float = 10.0
    vel_sigma: float = 1.0


@dataclass(frozen=True)
class IntegrityEvent:
    """``t`` s, ``kind`` ('divergence' | 'reinit'), ``reason`` ('reject_rate' | 'nis' | ...),
    ``k`` epoch index, and the window statistics in ``stats``."""

    t: float
    kind: str
    reason: str
    k: int = -1
    stats: dict = field(default_factory=dict)

    def as_dict(self):
        return {"t": self.t, "kind": self.kind, "reason": self.reason, "k": self.k, **self.stats}


@lru_cache(maxsize=4096)
def _nis_bound(p: float, dof: int) -> float:
    return float(chi2.isf(p, dof))


class DivergenceMonitor:
    """Streaming windowed test (module doc). ``update(t, nis, n_acc, n_rej, k)`` per GNSS
    epoch returns an :class:`IntegrityEvent` when the filter is declared divergent, else
    None; ``restarted(t)`` after the caller re-initialised. ``events`` keeps everything."""

    def __init__(self, config: IntegrityConfig = IntegrityConfig()):
        self.cfg = config
        self.win: deque = deque()
        self.quiet_until = -math.inf
        self.fire_since = None
        self.events: list[IntegrityEvent] = []

    def update(self, t: float, nis: float, n_acc: int, n_rej: int, k: int = -1):
        c = self.cfg
        if not (math.isfinite(t) and math.isfinite(nis)) or n_acc < 0 or n_rej < 0:
            raise ValueError(f"DivergenceMonitor.update: bad epoch (t={t}, nis={nis}, "
                             f"accepted={n_acc}, rejected={n_rej})")
        if t < self.quiet_until:
            return None
        self.win.append((t, float(nis), int(n_acc), int(n_rej)))
        while self.win and self.win[0][0] <= t - c.window_s:
            self.win.popleft()
        s = sum(w[1] for w in self.win)
        a = sum(w[2] for w in self.win)
        r = sum(w[3] for w in self.win)
        if a + r < c.min_scalars:
            self.fire_since = None
            return None
        stats = {"accepted": a, "rejected": r, "nis": s,
                 "nis_bound": _nis_bound(c.p_nis, a) if a else 0.0}
        reason = None
        if r / (a + r) > c.max_reject_rate:
            reason = "reject_rate"
        elif a > 0 and s > stats["nis_bound"]:
            reason = "nis"
        if reason is None:
            self.fire_since = None
            return None
        if self.fire_since is None:
            self.fire_since = t
        if t - self.fire_since < c.persist_s:
            return None
        stats["firing_since"] = float(self.fire_since)
        self.fire_since = None
        ev = IntegrityEvent(float(t), "divergence", reason, int(k), stats)
        self.events.append(ev)
        return ev

    def restarted(self, t: float, k: int = -1, reason: str = "divergence"):
        """Record a re-initialisation at ``t``; clear the window; quiet for ``cooldown_s``."""
        self.win.clear()
        self.fire_since = None
        self.quiet_until = t + self.cfg.cooldown_s
        ev = IntegrityEvent(float(t), "reinit", reason, int(k))
        self.events.append(ev)
        return ev


def monitor_epochs(t, nis, n_acc, n_rej, config: IntegrityConfig = IntegrityConfig()):
    """Offline pass of :class:`DivergenceMonitor` over per-epoch arrays (K,) without
    re-initialising: the list of divergence events (each epoch where the test fires)."""
    m = DivergenceMonitor(config)
    out = []
    for k in range(len(t)):
        ev = m.update(float(t[k]), float(nis[k]), int(n_acc[k]), int(n_rej[k]), k)
        if ev is not None:
            out.append(ev)
    return out


def epoch_stats(innov, innov_var, accepted):
    """Per epoch (K,) ``(nis, n_accepted, n_rejected)`` of the measurement rows that exist
    (finite residual, positive variance) in the engine's (K, M, 2) arrays; pseudo-measurement
    rows stored elsewhere (constraints) do not count."""
    nu = np.asarray(innov, dtype=float)
    S = np.asarray(innov_var, dtype=float)
    acc = np.asarray(accepted, dtype=bool)
    have = np.isfinite(nu) & np.isfinite(S) & (S > 0)
    a = have & acc
    nis = np.sum(np.where(a, nu * nu / np.where(have, S, 1.0), 0.0), axis=(1, 2))
    return nis, a.sum(axis=(1, 2)), (have & ~acc).sum(axis=(1, 2))


def integrity_summary(t, meas_idx, innov, innov_var, accepted, out_idx, constrained_idx=(), reinit_idx=(),
                      config: IntegrityConfig = IntegrityConfig(), max_age: int = 0):
    """What a run reports: ``(summary dict, flags (J,))`` with the divergence events of the
    GNSS rows (:func:`monitor_epochs` over :func:`epoch_stats`), the number of output rows
    per quality bit and the bits per output row (:func:`quality_flags`); ``t`` (K,) s."""
    nis, na, nr = epoch_stats(innov, innov_var, accepted)
    ev = monitor_epochs(t, nis, na, nr, config)
    flags = quality_flags(out_idx, meas_idx, na, constrained_idx, reinit_idx, max_age)
    counts = {q.name: int(np.sum((flags & int(q)) != 0)) for q in (Quality.GNSS, Quality.COASTING,
                                                                    Quality.CONSTRAINED, Quality.REINIT)}
    return {"events": [e.as_dict() for e in ev], "n_divergence": len(ev), "quality_rows": counts,
            "rejected_rows": int(nr.sum()), "accepted_rows": int(na.sum())}, flags


def quality_flags(out_idx, meas_idx, n_accepted, constrained_idx=(), reinit_idx=(), max_age: int = 0
                  ) -> np.ndarray:
    """(J,) int flags (:class:`Quality`) of output rows at IMU sample indices ``out_idx`` (J,).

    ``GNSS``: a GNSS epoch with accepted scalars (``meas_idx`` (K,), ``n_accepted`` (K,)) at
    most ``max_age`` samples before the row (0: since the previous row); otherwise
    ``COASTING``; ``CONSTRAINED``: a constraint update (``constrained_idx``) within the same
    age; ``REINIT``: a re-initialisation since the previous row."""
    out_idx = np.asarray(out_idx, dtype=np.int64)
    J = len(out_idx)
    flags = np.zeros(J, dtype=np.int64)
    prev = np.concatenate([[np.iinfo(np.int64).min // 2], out_idx[:-1]])
    lo = np.minimum(prev + 1, out_idx - int(max_age)) if max_age > 0 else prev + 1

    def recent(idx):
        idx = np.sort(np.asarray(idx, dtype=np.int64))
        if idx.size == 0:
            return np.zeros(J, bool)
        j = np.searchsorted(idx, out_idx, side="right") - 1          # last event <= row
        ok = j >= 0
        last = np.where(ok, idx[np.maximum(j, 0)], 0)
        return ok & (last >= lo)

    acc = np.asarray(n_accepted) > 0
    g = recent(np.asarray(meas_idx, dtype=np.int64)[acc])
    flags[g] |= int(Quality.GNSS)
    flags[~g] |= int(Quality.COASTING)
    flags[recent(constrained_idx)] |= int(Quality.CONSTRAINED)
    r = np.asarray(reinit_idx, dtype=np.int64)
    if r.size:
        flags[np.unique(np.searchsorted(out_idx, r, side="left").clip(0, J - 1))] |= int(Quality.REINIT)
    return flags


def reinit_covariance(P, reset) -> np.ndarray:
    """Covariance after a re-initialisation (module doc). ``reset``: pairs ``(block, sigma)``
    with ``block`` a slice of the state (e.g. ``layout.pos``) and its new sigma(s) (scalar or
    per element); those rows and columns are zeroed and their diagonals set; every other
    block (instrument errors) is kept with its mutual covariances."""
    Pn = np.array(P, dtype=float, copy=True)
    for sl, sig in reset:
        idx = np.arange(Pn.shape[0])[sl]
        Pn[idx, :] = 0.0
        Pn[:, idx] = 0.0
        Pn[idx, idx] = np.broadcast_to(np.asarray(sig, dtype=float), (len(idx),)) ** 2
    return Pn


def rms3d(d) -> float:
    """sqrt(mean over epochs of |d|^2), NaN rows ignored; d (K,3)."""
    d = np.asarray(d, dtype=float)
    ok = np.all(np.isfinite(d), axis=1)
    return float(np.sqrt(np.mean(np.sum(d[ok] ** 2, axis=1)))) if ok.any() else math.nan


def spp_invariant(r_filter, r_spp, r_ref=None, cov_spp=None) -> dict:
    """Never-worse-than-SPP check (module doc) on common epochs; inputs (K,3) m (same frame,
    same antenna point), ``cov_spp`` (K,3,3) when there is no reference. Returns a dict
    with ``mode`` ('reference' | 'scatter'), the rms numbers, ``bound`` and ``ok``."""
    rf = np.asarray(r_filter, float)
    rs = np.asarray(r_spp, float)
    if rf.shape != rs.shape or rf.ndim != 2 or rf.shape[1] != 3:
        raise ValueError(f"spp_invariant: shapes {rf.shape} and {rs.shape}; expected (K,3) both")
    if r_ref is not None:
        rr = np.asarray(r_ref, float)
        ef, es = rms3d(rf - rr), rms3d(rs - rr)
        return {"mode": "reference", "filter_rms_m": ef, "spp_rms_m": es, "bound": es, "ok": bool(ef <= es)}
    if cov_spp is None:
        raise ValueError("spp_invariant: without a reference give the SPP covariances")
    C = np.asarray(cov_spp, float)
    tr = np.trace(C, axis1=1, axis2=2)
    ok = np.isfinite(tr) & np.all(np.isfinite(rs), axis=1)
    # single-point outliers: a fix farther from the filter than 3 x sqrt 2 its own predicted
    # scatter is a bad fix the filter rightly ignored (station 0759's first fix: 19 m); at
    # most the worst 5 % of the epochs are left out this way, so a filter that has left the
    # fixes everywhere is still judged on all of them
    dist = np.linalg.norm(rf - rs, axis=1)
    far = ok & (dist > 3.0 * math.sqrt(2.0) * np.sqrt(np.where(np.isfinite(tr), tr, 0.0)))
    n_drop = 0
    if far.any() and far.sum() <= max(1, int(0.05 * ok.sum())) and ok.sum() >= 10:
        n_drop = int(far.sum())
        ok = ok & ~far
    es = float(math.sqrt(np.mean(tr[ok])))
    d = rms3d((rf - rs)[ok])
    return {"mode": "scatter", "filter_minus_spp_rms_m": d, "spp_scatter_m": es,
            "bound": math.sqrt(2.0) * es, "ok": bool(d <= math.sqrt(2.0) * es), "spp_outliers_left_out": n_drop}


# ----------------------------------------------------------------------------- recovery
@dataclass(frozen=True, eq=False)
class RecoveryResult:
    """``segments``: list of ``(k0, FilterResult)``, each run started at absolute IMU sample
    index ``k0`` (its indices are relative to ``k0``); ``events``: divergence and re-init
    events in time order; ``reinit_idx`` absolute sample indices of the re-starts."""

    segments: list
    events: list
    reinit_idx: np.ndarray

    def stitched(self) -> dict:
        """Output rows of all segments on absolute sample indices (each segment up to the
        next start): ``idx`` (J,), ``r``, ``v`` (J,3), ``C_nb`` (J,3,3), ``params`` (J,27),
        ``sigma`` (J,n), ``quality`` (J,) with REINIT on the first row of each re-start."""
        parts = {k: [] for k in ("idx", "r", "v", "C_nb", "params", "sigma")}
        for s, (k0, res) in enumerate(self.segments):
            end = self.segments[s + 1][0] if s + 1 < len(self.segments) else np.iinfo(np.int64).max
            a = k0 + res.out_idx
            m = a < end
            parts["idx"].append(a[m])
            for k in ("r", "v", "C_nb", "params", "sigma"):
                parts[k].append(getattr(res, k)[m])
        out = {k: np.concatenate(v) for k, v in parts.items()}
        q = np.zeros(out["idx"].size, np.int64)
        if len(self.reinit_idx):
            q[np.searchsorted(out["idx"], self.reinit_idx).clip(0, q.size - 1)] |= int(Quality.REINIT)
        out["quality"] = q
        return out


def _take_epochs(meas, sel, shift: int = 0):
    """The measurement epochs ``sel`` (K,) bool of ``meas`` with ``idx - shift``."""
    import dataclasses
    K = meas.idx.size
    ch = {}
    for f in dataclasses.fields(meas):
        v = getattr(meas, f.name)
        if f.name == "sys_idx" and isinstance(v, np.ndarray) and v.ndim == 1:
            continue                        # per satellite (M,), not per epoch (even when M == K)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == K:
            ch[f.name] = v[sel]
    ch["idx"] = meas.idx[sel] - int(shift)
    return dataclasses.replace(meas, **ch)


def run_with_recovery(frame, dtheta_m, dv_m, T: float, init, cfg, spec, meas, fixes, *,
                      config: IntegrityConfig = IntegrityConfig(), chunk_s: float = 1.0, max_reinit: int = 5,
                      P0=None) -> RecoveryResult:
    """The engine (:class:`~deepnav.estimation.engine.FilterSession`) driven in ``chunk_s``
    chunks under a :class:`DivergenceMonitor`; at a divergence the run re-starts at the next
    GNSS fix: position and velocity from the fix, attitude, clock and the instrument
    compensation from the diverged filter at that sample, covariance by
    :func:`reinit_covariance` (position / velocity reset to ``config.pos_sigma`` /
    ``vel_sigma``, the instrument blocks kept). ``meas``: tight ``GnssEpochs`` or loose
    epochs (anything with ``idx`` and per-epoch arrays); ``fixes``: ``(idx (F,), r (F,3),
    v (F,3))`` single-point fixes in the filter's navigation frame at IMU sample indices."""
    from .engine import FilterSession, NavInit
    fidx, fr, fv = (np.asarray(a) for a in fixes)
    okf = np.all(np.isfinite(fr), axis=1) & np.all(np.isfinite(fv), axis=1)
    fidx, fr, fv = fidx[okf], fr[okf], fv[okf]
    dth = np.asarray(dtheta_m, float)
    dvv = np.asarray(dv_m, float)
    N = len(dth)
    L = cfg.layout
    step = max(1, int(round(chunk_s / T)))
    segments, events, reinit = [], [], []
    k0, init_k, P_k = 0, init, P0
    t_restart = None
    while True:
        ses = FilterSession(frame, dth[k0:], dvv[k0:], T, init_k, cfg, spec, P_k)
        mon = DivergenceMonitor(config)
        if t_restart is not None:
            events.append(mon.restarted(t_restart, k0))
        m_loc = _take_epochs(meas, meas.idx > k0, k0)
        n, k, seen, div = N - k0, 0, 0, None
        while k < n and div is None:
            k_end = min(k + step, n)
            s = (m_loc.idx > k) & (m_loc.idx <= k_end)
            ses.advance(k_end, _take_epochs(m_loc, s) if s.any() else None)
            res = ses.result()
            new = slice(seen, res.meas_idx.size)
            seen = res.meas_idx.size
            nis, na, nr = epoch_stats(res.innov[new], res.innov_var[new], res.accepted[new])
            for j, mi in enumerate(res.meas_idx[new]):
                ev = mon.update(float((mi + k0) * T), float(nis[j]), int(na[j]), int(nr[j]), int(mi + k0))
                if ev is not None:
                    div = ev
                    break
            k = k_end
        if div is None or len(reinit) >= max_reinit:
            segments.append((k0, ses.result()))
            break
        events.append(div)
        nxt = np.flatnonzero(fidx >= k0 + k)
        if nxt.size == 0:
            segments.append((k0, ses.result()))
            break
        f = int(nxt[0])
        kf = int(fidx[f])
        if kf > k0 + k:
            ses.advance(kf - k0, None)            # coast to the fix
        segments.append((k0, ses.result()))
        cdt, cddt = ses.clock
        init_k = NavInit(ses.C_nb, fv[f].copy(), fr[f].copy(), float(cdt), float(cddt), ses.compensation)
        P_k = reinit_covariance(ses.P, [(L.pos, config.pos_sigma), (L.vel, config.vel_sigma)])
        k0, t_restart = kf, kf * T
        reinit.append(kf)
    return RecoveryResult(segments, events, np.asarray(reinit, dtype=np.int64))

