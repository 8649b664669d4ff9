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
is then lenient; the reference form is the real check.)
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
           "integrity_summary", "RecoveryResult", "run_with_recovery", "record_with_recovery", "smooth_segments",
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
    es = float(math.sqrt(np.mean(tr[ok])))
    d = rms3d((rf - rs)[ok])
    return {"mode": "scatter", "filter_minus_spp_rms_m": d, "spp_scatter_m": es,
            "bound": math.sqrt(2.0) * es, "ok": bool(d <= math.sqrt(2.0) * es)}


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


# ----------------------------------------------------- recovery on the recording filter
def _shift_rec(rec, k0: int, t0: float, keep_ep, keep_out):
    """A :class:`~deepnav.estimation.smoother.RecordedPass` of a segment started at absolute
    sample ``k0`` (time ``t0`` s) on absolute indices, restricted to the epochs ``keep_ep``
    and output rows ``keep_out`` (bool masks)."""
    import dataclasses
    K, J = rec.meas_idx.size, rec.out_idx.size
    ch = {}
    for f in dataclasses.fields(rec):
        v = getattr(rec, f.name)
        if not isinstance(v, np.ndarray) or v.ndim == 0 or f.name in ("lever_b", "P_final", "t_samples"):
            continue
        if v.shape[0] == K and f.name not in ("out_idx", "t", "C_nb", "v", "r", "clk", "params", "sigma", "isb"):
            ch[f.name] = v[keep_ep]
        elif v.shape[0] == J:
            ch[f.name] = v[keep_out]
    ch["meas_idx"] = rec.meas_idx[keep_ep] + k0
    ch["out_idx"] = rec.out_idx[keep_out] + k0
    ch["t"] = rec.t[keep_out] + t0
    return dataclasses.replace(rec, **ch)


def _concat_recs(parts, t_samples):
    """Concatenate segment records (already on absolute indices) into one record."""
    import dataclasses
    first = parts[0]
    ch = {}
    for f in dataclasses.fields(first):
        v = getattr(first, f.name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and f.name not in ("lever_b", "P_final", "t_samples"):
            ch[f.name] = np.concatenate([getattr(p, f.name) for p in parts])
    ch["P_final"] = parts[-1].P_final
    ch["t_samples"] = t_samples
    return dataclasses.replace(first, **ch)


def smooth_segments(rec, starts, smooth):
    """RTS smoother run per segment (never across a re-initialisation: the transition
    ``Phi`` of a segment's first epoch starts from the re-initialised state, not from the
    previous segment's last epoch) and the results concatenated. ``starts``: absolute
    sample indices of the segment starts after the first; ``smooth``: the smoother
    (:func:`~deepnav.estimation.smoother.rts_smooth`)."""
    import dataclasses
    b = [0, *[int(s) for s in starts], np.iinfo(np.int64).max]
    out = []
    for a, z in zip(b[:-1], b[1:]):
        m = (rec.meas_idx > a) & (rec.meas_idx <= z) if a else rec.meas_idx <= z
        if m.sum() < 1:
            continue
        K = rec.meas_idx.size
        ch = {f.name: getattr(rec, f.name)[m] for f in dataclasses.fields(rec)
              if isinstance(getattr(rec, f.name), np.ndarray) and getattr(rec, f.name).ndim >= 1
              and getattr(rec, f.name).shape[0] == K and f.name not in
              ("out_idx", "t", "C_nb", "v", "r", "clk", "params", "sigma", "isb", "t_samples", "lever_b")}
        out.append(smooth(dataclasses.replace(rec, **ch)))
    if len(out) == 1:
        return out[0]
    ch = {f.name: np.concatenate([getattr(o, f.name) for o in out]) for f in dataclasses.fields(out[0])
          if isinstance(getattr(out[0], f.name), np.ndarray)}
    return dataclasses.replace(out[0], **ch)


def _restart_clock(meas, e: int, r_a, v_a, cddt_old: float):
    """Receiver clock at tight epoch ``e`` from the pseudoranges of the reference system
    (the lowest system index present, as the processing start does) and the new antenna
    position: ``cdt = median(pr - |r_sat - r_a|)``; the drift from the rates, ``cddt =
    median(prr - (v_sat - v_a) . u)`` when they exist, else ``cddt_old``. None when the
    epoch has no usable pseudorange (loose epochs: no clock)."""
    if not hasattr(meas, "pr"):
        return None
    ok = np.asarray(meas.ok[e], bool)
    if not ok.any():
        return None
    si = meas.system_index()[e]
    o = ok & (si == np.min(si[ok]))
    rho = np.linalg.norm(meas.sat_pos[e, o] - r_a, axis=1)
    u = (meas.sat_pos[e, o] - r_a) / rho[:, None]
    cdt = float(np.median(meas.pr[e, o] - rho))
    orr = np.asarray(meas.prr_sigma[e, o]) > 0
    cddt = cddt_old
    if orr.any() and np.all(np.isfinite(v_a)):
        cddt = float(np.median((meas.prr[e, o] - np.einsum("ij,ij->i", meas.sat_vel[e, o] - v_a, u))[orr]))
    return cdt, cddt


def _last_good_epoch(meas_idx, nis, na, nr, k_fire, config: IntegrityConfig):
    """Index of the last epoch before sample ``k_fire`` (segment-relative) with GNSS
    scalars whose own rejection rate is at most ``max_reject_rate`` and whose NIS is
    inside ``chi2.isf(p_nis, accepted)``; None if there is none (use the segment start)."""
    for j in range(int(np.searchsorted(meas_idx, k_fire, side="left")) - 1, -1, -1):
        a, r = int(na[j]), int(nr[j])
        if a + r == 0:
            continue
        if r / (a + r) <= config.max_reject_rate and a > 0 and nis[j] <= _nis_bound(config.p_nis, a):
            return j
    return None


def record_with_recovery(dtheta_m, dv_m, T: float, init, cfg, spec, meas, P0, fixes, *, lever_b=(0.0, 0.0, 0.0),
                         dt=None, constraints=None, config: IntegrityConfig = IntegrityConfig(),
                         clk_sigma=(30.0, 1.0), max_reinit: int = 5, max_vel_dt: float = 60.0):
    """The recording forward pass (:func:`~deepnav.estimation.smoother.run_recording_filter`,
    frame ``e``) under a :class:`DivergenceMonitor`, re-started at a divergence.

    The monitor reads the pass's GNSS epochs in time order (it is causal, so running it on
    a finished segment declares what it would have declared live). At a divergence at
    sample ``kd`` (declared after that epoch's update) the segment is cut at the first
    single-point fix ``kf >= kd`` (the divergent epoch's own fix when it has one; ``fixes``:
    ``(k (F,), r_ant (F,3), v_ant (F,3))`` engine sample indices, ECEF antenna position
    and velocity, NaN velocity = none; only fixes the run may use) and a new pass starts
    at ``kf`` with

    * position ``r = r_ant - C_eb l_b`` (``C_eb`` the diverged filter's attitude at
      ``kf``), velocity ``v = v_ant`` (the rotation term ``C (w x l)`` neglected), or,
      without a fix velocity, the difference of the previous fix and this one over their
      interval if at most ``max_vel_dt`` s (sigma ``max(vel_sigma, sqrt 2 pos_sigma / dt)``),
      else the diverged filter's (sigma ``vel_sigma``);
    * the instrument compensation, the inter-system biases and the covariance of the
      attitude and instrument blocks from the *last good epoch* (:func:`_last_good_epoch`:
      the last epoch before the episode started firing whose own scalars were consistent;
      the segment start if none): the diverged updates accepted a few scalars with
      residuals of hundreds of metres and pulled the bias estimates (station test: the
      vertical accelerometer bias 0.064 -> 2.43 mg) -- those are not kept;
    * attitude: the diverged filter's at ``kf`` with the attitude corrections of the epochs
      after the good one undone, ``C = exp(-[sum dx_phi x]) C_eb(kf)`` (small-angle sum; the
      attitude drift from the corrupted gyro-bias compensation over the span is not
      undone); its prior variance that of the good epoch plus ``(max sigma_bg dt)^2``;
    * clock from the epoch's pseudoranges at the new antenna position
      (:func:`_restart_clock`); without rates the drift from the previous fix's clock
      over their interval (same ``max_vel_dt`` rule), else the filter's; sigmas
      ``clk_sigma`` (m, m/s);
    * covariance :func:`reinit_covariance` of that epoch's posterior (position ``pos_sigma``,
      velocity, clock reset; attitude and the instrument blocks kept);

    the measurements after ``kf`` (the fix epoch itself gave the position). The monitor of
    the new pass is quiet ``cooldown_s`` after ``kf``. At most ``max_reinit`` re-starts.

    Returns ``(rec, events, reinit_idx)``: the stitched record on absolute indices (epochs
    of each segment up to and including the next start, output rows before it), the
    divergence / re-init events (dicts, time order, ``t = k T`` s of the engine) and the
    re-start samples. Without a divergence ``rec`` is the plain pass itself."""
    import dataclasses
    from .engine import NavInit
    from .smoother import run_recording_filter
    fk, fr, fv = (np.asarray(a) for a in fixes)
    okf = np.all(np.isfinite(fr), axis=1)
    fk, fr, fv = fk[okf].astype(np.int64), fr[okf], fv[okf]
    dth = np.asarray(dtheta_m, float)
    dvv = np.asarray(dv_m, float)
    dts = None if dt is None else np.asarray(dt, float)
    lever = np.asarray(lever_b, float)
    L = cfg.layout
    N = dth.shape[0]
    k0, init_k, P_k, t0 = 0, init, P0, 0.0
    parts, events, reinit = [], [], []
    t_full = None
    while True:
        m_loc = _take_epochs(meas, meas.idx > k0, k0)
        c_loc = None if constraints is None else _take_epochs(constraints, constraints.idx > k0, k0)
        rec = run_recording_filter(None, dth[k0:], dvv[k0:], T, init_k, cfg, spec, m_loc, P0=P_k, lever_b=lever,
                                   dt=None if dts is None else dts[k0:], constraints=c_loc)
        if t_full is None:
            t_full = rec.t_samples
        mon = DivergenceMonitor(config)
        if k0:
            events.append(mon.restarted(k0 * T, k0).as_dict())
        nis, na, nr = epoch_stats(rec.innov, rec.innov_var, rec.accepted)
        div = None
        for j, mi in enumerate(rec.meas_idx):
            if na[j] + nr[j] == 0:             # constraint-only or withheld epoch: no GNSS scalar
                continue
            ev = mon.update(float((mi + k0) * T), float(nis[j]), int(na[j]), int(nr[j]), int(mi + k0))
            if ev is not None:
                div = ev
                break
        nxt = np.flatnonzero(fk >= div.k) if div is not None else np.zeros(0, np.int64)
        if div is not None:
            events.append(div.as_dict())
        if div is None or len(reinit) >= max_reinit or nxt.size == 0:
            if div is not None:
                events[-1]["note"] = "not re-started (" + ("re-start limit" if nxt.size else "no fix after it") + ")"
            parts.append(_shift_rec(rec, k0, t0, np.ones(rec.meas_idx.size, bool), np.ones(rec.out_idx.size, bool)))
            break
        f = int(nxt[0])
        kf = int(fk[f])
        e = np.flatnonzero(rec.meas_idx == kf - k0)
        if e.size == 0:                        # the fix is not an epoch of the pass (should not happen)
            raise ValueError(f"record_with_recovery: fix at sample {kf} is not a measurement epoch")
        e = int(e[0])
        parts.append(_shift_rec(rec, k0, t0, rec.meas_idx <= kf - k0, rec.out_idx < kf - k0))
        # the last epoch before the divergence episode whose own scalars were consistent:
        # the instrument estimates (and their covariance) are taken there, before the
        # diverged updates corrupted them; its attitude corrections after it are undone
        g = _last_good_epoch(rec.meas_idx, nis, na, nr, (div.stats["firing_since"] / T) - k0, config)
        if g is None:
            p_keep, P_keep = np.asarray(init_k.p, float).copy(), np.array(P_k if P_k is not None else rec.Pm[0])
            isb_keep, kg, g0 = np.asarray(init_k.isb, float).copy(), 0, 0
        else:
            p_keep, P_keep = rec.ep_params[g].copy(), rec.Pp[g].copy()
            isb_keep = rec.ep_isb[g].copy() if rec.ep_isb is not None else np.zeros(5)
            kg, g0 = int(rec.meas_idx[g]), g + 1
        from ..attitude import rotvec_to_dcm
        C = rotvec_to_dcm(-np.sum(rec.dx[g0:e + 1, L.att], axis=0)) @ rec.ep_C[e]
        # attitude prior: that of the good epoch, grown by its gyro-bias sigma over the span
        if "gyro_drift" in L:
            sb = np.sqrt(np.maximum(np.diagonal(P_keep)[L.slices["gyro_drift"]], 0.0))
            ia = np.arange(L.n)[L.att]
            P_keep[ia, ia] += (float(np.max(sb)) * (kf - k0 - kg) * T) ** 2
        r_new = fr[f] - C @ lever
        vel_sig = config.vel_sigma
        if np.all(np.isfinite(fv[f])):
            v_new = fv[f].copy()
        elif f > 0 and (kf - fk[f - 1]) * T <= max_vel_dt:
            dtf = (kf - fk[f - 1]) * T
            v_new = (fr[f] - fr[f - 1]) / dtf
            vel_sig = max(vel_sig, math.sqrt(2.0) * config.pos_sigma / dtf)
        else:
            v_new = rec.ep_v[e].copy()
        clk = _restart_clock(meas, int(np.flatnonzero(meas.idx == kf)[0]), fr[f], v_new, math.nan) \
            if np.any(meas.idx == kf) else None
        if clk is not None and not math.isfinite(clk[1]):
            # no rates: the drift from the previous fix's clock (same rule as the velocity)
            prev = None
            if f > 0 and (kf - fk[f - 1]) * T <= max_vel_dt and np.any(meas.idx == fk[f - 1]):
                prev = _restart_clock(meas, int(np.flatnonzero(meas.idx == fk[f - 1])[0]), fr[f - 1], v_new,
                                      math.nan)
            cd = (clk[0] - prev[0]) / ((kf - fk[f - 1]) * T) if prev is not None else float(rec.ep_clk[e, 1])
            clk = (clk[0], cd)
        cdt, cddt = clk if clk is not None else (float(rec.ep_clk[e, 0]), float(rec.ep_clk[e, 1]))
        init_k = NavInit(C.copy(), v_new, r_new, cdt, cddt, p_keep, isb=isb_keep)
        reset = [(L.pos, config.pos_sigma), (L.vel, vel_sig)]
        if "clock" in L and clk is not None:
            reset.append((L.clock, np.asarray(clk_sigma, float)))
        P_k = reinit_covariance(P_keep, reset)
        events[-1]["good_epoch_t"] = float((kg + k0) * T)
        t0 = float(t_full[kf]) if t_full is not None else kf * T
        k0 = kf
        reinit.append(kf)
    out = parts[0] if len(parts) == 1 else _concat_recs(parts, t_full)
    if len(parts) == 1:
        out = dataclasses.replace(out, t_samples=t_full)
    return out, events, np.asarray(reinit, dtype=np.int64)
