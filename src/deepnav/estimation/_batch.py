"""Measurement batches of the engine (private): the kernel's
:class:`._bundles.MeasBatch` of a batch of epochs (tight ``GnssEpochs``, loose
``LooseEpochs`` or none) and its merge with constraint epochs. A new measurement kind
adds its arrays to ``MeasBatch``, its ``mode`` here and its rows in :mod:`._epoch`
(docs/engine.md)."""
from __future__ import annotations

import numpy as np

from ._bundles import MeasBatch


def _with_constraints(arrs, cons, lo: int, hi: int, cfg):
    """Merge constraint epochs into the kernel arrays of a batch: the epoch list becomes
    the union of both index sets; rows added for constraint-only epochs carry no
    measurement (ok False, sigmas 0, whitening 0). Returns (MeasBatch, c_kind (K,))."""
    midx = arrs.idx
    if cons is None or np.asarray(cons.idx).size == 0:
        return arrs, np.zeros(midx.size, np.int64)
    if cfg.frame != "e":
        raise ValueError("constraint updates (ZUPT, ZARU, NHC) need the ECEF frame ('e')")
    cidx = np.asarray(cons.idx, dtype=np.int64)
    if cidx[0] < lo or cidx[-1] > hi:
        raise ValueError(f"constraint epochs: IMU sample indices must be in [{lo}, {hi}]")
    u = np.union1d(midx, cidx)
    if u.size == midx.size:
        out = arrs
    else:
        pm = np.searchsorted(u, midx)
        per_epoch = {}
        # every per-epoch array of the batch (all but idx), by name: a new kind's arrays too
        for f in arrs._fields:
            a = getattr(arrs, f)
            if f in ("idx", "tdcp_broken") or not isinstance(a, np.ndarray):
                continue                   # tdcp_broken: per channel, the session's (not per epoch)
            b = np.zeros((u.size,) + a.shape[1:], dtype=a.dtype)
            b[pm] = a
            per_epoch[f] = b
        out = arrs._replace(idx=u, **per_epoch)
    ck = np.zeros(u.size, np.int64)
    ck[np.searchsorted(u, cidx)] = np.asarray(cons.kind, dtype=np.int64)
    return out, ck


def _meas_arrays(meas, cfg, L, N_hint=None, diag_loose=False, phase_carry=None, t_epoch=None) -> MeasBatch:
    """The kernel's :class:`._bundles.MeasBatch` of a batch of epochs (None, GnssEpochs
    or LooseEpochs). ``diag_loose``: loose fixes given by per-component sigmas go to the
    kernel's diagonal mode 3 (the recording pass), otherwise they are whitened (mode 2)."""
    if meas is None:
        M = 1
        z3 = np.zeros((0, M, 3))
        z2 = np.zeros((0, M))
        return MeasBatch(mode=0, idx=np.zeros(0, np.int64), sat_pos=z3, sat_vel=z3, pr=z2, prr=z2, pr_sig=z2,
                         prr_sig=z2, ok=np.zeros((0, M), np.bool_), loose_z=np.zeros((0, 6)),
                         loose_sig=np.zeros((0, 6, 6)), M=M, sys_idx=np.zeros((0, M), np.int64),
                         **_no_tdcp(0, M))
    from .engine import GnssEpochs
    if isinstance(meas, GnssEpochs):
        if "clock" not in L:
            raise ValueError("tight coupling needs the 'clock' block in the state layout")
        Kn, M = meas.idx.size, meas.sat_pos.shape[1]
        td = _tdcp_arrays(meas, L, cfg, phase_carry, t_epoch) if meas.adr is not None else _no_tdcp(Kn, M)
        return MeasBatch(
            mode=1, idx=np.ascontiguousarray(meas.idx, dtype=np.int64),
            sat_pos=np.ascontiguousarray(meas.sat_pos, float), sat_vel=np.ascontiguousarray(meas.sat_vel, float),
            pr=np.ascontiguousarray(meas.pr, float), prr=np.ascontiguousarray(meas.prr, float),
            pr_sig=np.ascontiguousarray(np.where(cfg.use_pr, meas.pr_sigma, 0.0), dtype=float),
            prr_sig=np.ascontiguousarray(np.where(cfg.use_prr, meas.prr_sigma, 0.0), dtype=float),
            ok=np.ascontiguousarray(meas.ok & np.isfinite(meas.pr) & np.isfinite(meas.prr), dtype=np.bool_),
            loose_z=np.zeros((Kn, 6)), loose_sig=np.zeros((Kn, 6, 6)), M=M, sys_idx=meas.system_index(), **td)
    Kn, M = meas.idx.size, 3
    z3 = np.zeros((Kn, M, 3))
    z2 = np.zeros((Kn, M))
    if diag_loose and meas.cov is None:
        mode = 3
        ls = np.zeros((Kn, 6, 6))
        sg = np.asarray(meas.sigma, dtype=float)
        for i in range(6):
            ls[:, i, i] = sg[:, i]
    else:
        mode = 2
        ls = np.ascontiguousarray(meas.whitening(), float)
    return MeasBatch(mode=mode, idx=np.ascontiguousarray(meas.idx, dtype=np.int64), sat_pos=z3, sat_vel=z3, pr=z2,
                     prr=z2, pr_sig=z2, prr_sig=z2, ok=np.zeros((Kn, M), np.bool_),
                     loose_z=np.ascontiguousarray(meas.z, float), loose_sig=ls, M=M,
                     sys_idx=np.zeros((Kn, M), np.int64), **_no_tdcp(Kn, M))


def _no_tdcp(Kn: int, M: int) -> dict:
    """The TDCP arrays of a batch without carrier phase (no row, no clone)."""
    return dict(dadr=np.zeros((Kn, M)), dadr_sig=np.zeros((Kn, M)), sat_prev=np.zeros((Kn, M, 3)),
                clone_at=np.zeros(Kn, np.bool_), tdcp_use=np.zeros(Kn, np.bool_), tdcp_broken=np.zeros(M, np.bool_))


def _tdcp_arrays(meas, L, cfg, carry=None, t_epoch=None) -> dict:
    """TDCP arrays of a tight batch with carrier phase (``GnssEpochs.adr``).

    The rows of epoch k difference its corrected phase against the clone epoch c (the
    last epoch the clone was taken at, the kernel's ``CLR``/``CLC`` slots):
    ``dadr = adr_k - adr_c`` (m) for each channel with phase at both and continuous over
    ``(c, k]`` (``adr_cont``: no slip, no gap, same ephemeris record), sigma
    ``sqrt(s_k^2 + s_c^2 + (tdcp_rate_sigma (t_k - t_c))^2)`` (the unmodelled change grows
    with the interval: over 30 s of a station file 6 cm, and the line of sight turns by
    5e-3 rad, so a difference weighted at mm would claim metres of absolute position),
    ``sat_prev`` the satellite position at c. Pairing (``FilterConfig.tdcp_pairs``):

    * ``'all'``: the clone is taken at every phase epoch and every row updates the state
      (each phase epoch in two differences: correlated noise, not modelled: conservative);
    * ``'disjoint'``: clone at c, rows of c+1 update the state (no clone there), rows of
      c+2 (against c) are only screened for slips, clone at c+2, ... (independent
      differences: exact).

    ``tdcp_use (K,)`` bool: the epoch's rows update the state (else: screened only, the
    kernel's :func:`._epoch.tdcp_screen`). An epoch without any phase (an outage, a
    withheld epoch, every satellite lost) drops the clone: no difference spans it.
    ``carry`` (dict, the session's, updated in place): the clone epoch's phase, sigma,
    satellite positions, time, the channels broken since, and the pairing state, so that
    a chunked session differences across its batches."""
    if "clone" not in L:
        raise ValueError("GnssEpochs.adr (carrier phase) needs the 'clone' block in the state layout "
                         "(TDCP: the previous epoch's position is carried as a stochastic clone)")
    if not cfg.closed_loop:
        raise ValueError("TDCP (GnssEpochs.adr): closed loop only (FilterConfig.closed_loop=True)")
    if cfg.tdcp_pairs not in ("all", "disjoint"):
        raise ValueError(f"FilterConfig.tdcp_pairs: expected 'all' or 'disjoint', got {cfg.tdcp_pairs!r}")
    adr = np.asarray(meas.adr, float)
    Kn, M = adr.shape
    sg = np.asarray(meas.adr_sigma, float)
    cont = np.asarray(meas.adr_cont, bool) if meas.adr_cont is not None else np.ones((Kn, M), bool)
    if sg.shape != (Kn, M) or cont.shape != (Kn, M) or Kn != meas.idx.size:
        raise ValueError(f"GnssEpochs.adr / adr_sigma / adr_cont: expected shape {(meas.idx.size, M)}")
    sp = np.asarray(meas.sat_pos, float)
    have = np.isfinite(adr) & np.isfinite(sg) & (sg > 0) & np.asarray(meas.ok, bool)
    te = np.full(Kn, np.nan) if t_epoch is None else np.asarray(t_epoch, float)
    c = carry if carry is not None else {}
    if c.get("M") != M:
        c.clear()
    dadr = np.zeros((Kn, M))
    dsig = np.zeros((Kn, M))
    prev_pos = np.zeros((Kn, M, 3))
    clone_at = np.zeros(Kn, np.bool_)
    use_at = np.zeros(Kn, np.bool_)
    disjoint = cfg.tdcp_pairs == "disjoint"
    for k in range(Kn):
        hk = have[k]
        if not hk.any():
            c.clear()                      # no difference spans an epoch without phase
            continue
        if c:
            c["broken"] |= ~cont[k]
            ok = hk & np.isfinite(c["adr"]) & ~c["broken"]
            dt = te[k] - c["t"]
            q = (cfg.tdcp_rate_sigma * dt) ** 2 if np.isfinite(dt) else 0.0
            dadr[k] = np.where(ok, adr[k] - np.where(ok, c["adr"], 0.0), 0.0)
            dsig[k] = np.where(ok, np.sqrt(np.where(ok, sg[k] ** 2 + c["sig"] ** 2 + q, 1.0)), 0.0)
            prev_pos[k] = c["pos"]
            if disjoint and not c["paired"]:
                use_at[k] = True
                c["paired"] = True
                continue                   # disjoint: no clone at the epoch whose rows update
            use_at[k] = not disjoint
        clone_at[k] = True
        c.update(M=M, adr=np.where(hk, adr[k], np.nan), sig=sg[k].copy(), pos=sp[k].copy(), t=te[k],
                 broken=np.zeros(M, bool), paired=False)
        c.setdefault("screen_broken", np.zeros(M, np.bool_))
    br = c.get("screen_broken")
    if br is None or br.shape != (M,):
        br = c["screen_broken"] = np.zeros(M, np.bool_)
    return dict(dadr=dadr, dadr_sig=dsig, sat_prev=prev_pos, clone_at=clone_at, tdcp_use=use_at, tdcp_broken=br)