"""Divergence recovery on the recording forward pass of ``deepnav process``: the pass
(:func:`deepnav.estimation.smoother.run_recording_filter`) under the divergence monitor of
:mod:`deepnav.estimation.integrity`, re-started per segment at a declared divergence
(:func:`record_with_recovery`), and the RTS smoother run per segment
(:func:`smooth_segments`). The monitor, the quality bits, the covariance reset and the
chunked-session recovery (:func:`~deepnav.estimation.integrity.run_with_recovery`, for
simulations) stay in :mod:`deepnav.estimation.integrity`."""
from __future__ import annotations

import math

import numpy as np

from ..estimation.integrity import (
    DivergenceMonitor,
    IntegrityConfig,
    IntegrityEvent,
    _nis_bound,
    _take_epochs,
    epoch_stats,
    reinit_covariance,
)

__all__ = ["record_with_recovery", "smooth_segments"]

ATT_FLOOR = math.radians(1.0)        # rad, attitude sigma floor at a re-start (each axis)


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


def _last_good_epoch(t, nis, na, nr, t_fire, config: IntegrityConfig):
    """Index of the last epoch (times ``t`` (K,) s) before ``t_fire`` with GNSS
    scalars whose own rejection rate is at most ``max_reject_rate`` and whose NIS is
    inside ``chi2.isf(p_nis, accepted)``; None if there is none (use the segment start)."""
    for j in range(int(np.searchsorted(t, t_fire, side="left")) - 1, -1, -1):
        a, r = int(na[j]), int(nr[j])
        if a + r == 0:
            continue
        if r / (a + r) <= config.max_reject_rate and a > 0 and nis[j] <= _nis_bound(config.p_nis, a):
            return j
    return None


def record_with_recovery(dtheta_m, dv_m, T: float, init, cfg, spec, meas, P0, fixes, *, lever_b=(0.0, 0.0, 0.0),
                         dt=None, constraints=None, config: IntegrityConfig = IntegrityConfig(),
                         clk_sigma=(30.0, 1.0), max_reinit: int = 5, max_vel_dt: float = 60.0, holes=()):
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
      interval (the actual sample times: across a bridged gap of the log, not a sample
      count times ``T``) if at most ``max_vel_dt`` s (sigma ``max(vel_sigma, sqrt 2 pos_sigma / dt)``),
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
    divergence / re-init events (dicts, time order, ``t`` s since the run start at the
    actual sample times, ``k`` the engine sample index) and the re-start samples. Without a divergence ``rec`` is the plain pass itself."""
    import dataclasses

    from ..estimation.engine import NavInit
    from ..estimation.smoother import run_recording_filter
    fk, fr, fv = (np.asarray(a) for a in fixes)
    okf = np.all(np.isfinite(fr), axis=1)
    fk, fr, fv = fk[okf].astype(np.int64), fr[okf], fv[okf]
    dth = np.asarray(dtheta_m, float)
    dvv = np.asarray(dv_m, float)
    dts = None if dt is None else np.asarray(dt, float)
    lever = np.asarray(lever_b, float)
    L = cfg.layout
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
            events.append(mon.restarted(t0, k0).as_dict())
        nis, na, nr = epoch_stats(rec.innov, rec.innov_var, rec.accepted)
        tm = rec.t_meas + t0                       # actual sample times since the run start
        div = None
        for j, mi in enumerate(rec.meas_idx):
            if na[j] + nr[j] == 0:             # constraint-only or withheld epoch: no GNSS scalar
                continue
            ev = mon.update(float(tm[j]), float(nis[j]), int(na[j]), int(nr[j]), int(mi + k0))
            if ev is not None:
                div = ev
                break
        # a hole in the IMU log (bridged with the last rate) ends before the monitor fired:
        # the motion inside it is unknown, so the pass re-starts at the first fix after it
        # as after a divergence (the last good epoch before the hole keeps the instruments)
        hole = [h for h in holes if h[1] > k0 + 1 and (div is None or h[1] <= div.k)]
        if hole:
            ka, kb = hole[0]
            t_a = float(rec.t_samples[ka - k0]) + t0 if ka - k0 < rec.t_samples.size else float(tm[-1])
            t_b = float(rec.t_samples[min(kb - k0, rec.t_samples.size - 1)]) + t0
            div = IntegrityEvent(t_b, "hole", "imu_gap", int(kb),
                                 {"firing_since": t_a, "note": f"IMU log hole of {t_b - t_a:.2f} s bridged"})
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
        g = _last_good_epoch(tm, nis, na, nr, div.stats["firing_since"], config)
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
            P_keep[ia, ia] += (float(np.max(sb)) * (t_full[kf] - t_full[k0 + kg])) ** 2
        r_new = fr[f] - C @ lever
        vel_sig = config.vel_sigma
        # s from the previous fix, at the actual sample times (a bridged gap is not (kf - k) T)
        dtf = float(t_full[kf] - t_full[fk[f - 1]]) if f > 0 else math.inf
        if np.all(np.isfinite(fv[f])):
            v_new = fv[f].copy()
        elif dtf <= max_vel_dt:
            v_new = (fr[f] - fr[f - 1]) / dtf
            vel_sig = max(vel_sig, math.sqrt(2.0) * config.pos_sigma / dtf)
        else:
            v_new = rec.ep_v[e].copy()
        clk = _restart_clock(meas, int(np.flatnonzero(meas.idx == kf)[0]), fr[f], v_new, math.nan) \
            if np.any(meas.idx == kf) else None
        if clk is not None and not math.isfinite(clk[1]):
            # no rates: the drift from the previous fix's clock (same rule as the velocity)
            prev = None
            if dtf <= max_vel_dt and np.any(meas.idx == fk[f - 1]):
                prev = _restart_clock(meas, int(np.flatnonzero(meas.idx == fk[f - 1])[0]), fr[f - 1], v_new,
                                      math.nan)
            cd = (clk[0] - prev[0]) / dtf if prev is not None else float(rec.ep_clk[e, 1])
            clk = (clk[0], cd)
        cdt, cddt = clk if clk is not None else (float(rec.ep_clk[e, 0]), float(rec.ep_clk[e, 1]))
        init_k = NavInit(C.copy(), v_new, r_new, cdt, cddt, p_keep, isb=isb_keep)
        reset = [(L.pos, config.pos_sigma), (L.vel, vel_sig)]
        if "clock" in L and clk is not None:
            reset.append((L.clock, np.asarray(clk_sigma, float)))
        P_k = reinit_covariance(P_keep, reset)
        # a re-start is a new start: the attitude carries at least the sigma of one
        # (ATT_FLOOR per axis; what diverged may have been the attitude, e.g. across a hole
        # in the IMU log, and a tactical-grade prior would never let it re-converge)
        ia = np.arange(L.n)[L.att]
        P_k[ia, ia] = np.maximum(P_k[ia, ia], ATT_FLOOR ** 2)
        events[-1]["good_epoch_t"] = None if g is None else float(tm[g])   # None: segment start
        events[-1]["good_epoch_k"] = None if g is None else int(kg + k0)
        t0 = float(t_full[kf])
        k0 = kf
        reinit.append(kf)
    out = parts[0] if len(parts) == 1 else _concat_recs(parts, t_full)
    if len(parts) == 1:
        out = dataclasses.replace(out, t_samples=t_full)
    return out, events, np.asarray(reinit, dtype=np.int64)
