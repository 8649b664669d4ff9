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
            if f == "idx" or not isinstance(a, np.ndarray):
                continue
            b = np.zeros((u.size,) + a.shape[1:], dtype=a.dtype)
            b[pm] = a
            per_epoch[f] = b
        out = arrs._replace(idx=u, **per_epoch)
    ck = np.zeros(u.size, np.int64)
    ck[np.searchsorted(u, cidx)] = np.asarray(cons.kind, dtype=np.int64)
    return out, ck


def _meas_arrays(meas, cfg, L, N_hint=None, diag_loose=False, phase_prev=None, t_epoch=None) -> MeasBatch:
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
        td = _tdcp_arrays(meas, L, cfg, phase_prev, t_epoch) if meas.adr is not None else _no_tdcp(Kn, M)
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
                clone_at=np.zeros(Kn, np.bool_))


def _tdcp_arrays(meas, L, cfg, prev=None, t_epoch=None) -> dict:
    """TDCP arrays of a tight batch with carrier phase (``GnssEpochs.adr``): the change of
    the corrected phase between consecutive epochs of the batch, ``dadr[k] = adr[k] -
    adr[k-1]`` (m) where both are finite and ``adr_cont[k]`` (no slip, no gap, same
    ephemeris record), sigma ``sqrt(s_k^2 + s_{k-1}^2 + (tdcp_rate_sigma dt_k)^2)`` (``dt_k``
    s the interval, from ``t_epoch (K,)``; the unmodelled change grows with it: over 30 s
    of a station file 6 cm, and the line of sight turns by 5e-3 rad, so a difference
    weighted at mm would claim metres of absolute position); the satellite position of epoch
    k-1 for the same channel; the clone taken at every epoch with a finite phase
    (``FilterConfig.tdcp_pairs = 'all'``) or at every other one, the rows only at the
    epochs after a clone (``'disjoint'``: no phase epoch in two differences). The batch's
    first epoch differences against ``prev`` = (adr (M,), adr_sigma (M,), sat_pos (M,3),
    cloned, time) of the last epoch of the session's previous batch (chunked sessions), or has
    no row without it (:func:`phase_last` makes it)."""
    if "clone" not in L:
        raise ValueError("GnssEpochs.adr (carrier phase) needs the 'clone' block in the state layout "
                         "(TDCP: the previous epoch's position is carried as a stochastic clone)")
    if not cfg.closed_loop:
        raise ValueError("TDCP (GnssEpochs.adr): closed loop only (FilterConfig.closed_loop=True)")
    adr = np.asarray(meas.adr, float)
    Kn, M = adr.shape
    sg = np.asarray(meas.adr_sigma, float)
    cont = np.asarray(meas.adr_cont, bool) if meas.adr_cont is not None else np.ones((Kn, M), bool)
    if sg.shape != (Kn, M) or cont.shape != (Kn, M) or Kn != meas.idx.size:
        raise ValueError(f"GnssEpochs.adr / adr_sigma / adr_cont: expected shape {(meas.idx.size, M)}")
    sp = np.asarray(meas.sat_pos, float)
    have = np.isfinite(adr) & np.isfinite(sg) & (sg > 0) & np.asarray(meas.ok, bool)
    # the previous epoch of each row: the batch's own, the session's last one for row 0
    a0 = np.full((1, M), np.nan)
    s0 = np.zeros((1, M))
    p0 = np.zeros((1, M, 3))
    c0 = False
    t0 = np.nan
    if prev is not None and prev[0].shape == (M,):
        a0, s0, p0, c0, t0 = prev[0][None], prev[1][None], prev[2][None], bool(prev[3]), prev[4]
    a_prev = np.concatenate([a0, np.where(have, adr, np.nan)[:-1]])
    s_prev = np.concatenate([s0, sg[:-1]])
    prev_pos = np.concatenate([p0, sp[:-1]])
    use = np.isfinite(a_prev) & have & cont
    dadr = np.where(use, adr - np.where(use, a_prev, 0.0), 0.0)
    q = np.zeros(Kn)
    if t_epoch is not None:
        dt = np.diff(np.concatenate([[t0], np.asarray(t_epoch, float)]))
        q = (cfg.tdcp_rate_sigma * np.nan_to_num(dt, nan=0.0)) ** 2
    dsig = np.where(use, np.sqrt(np.where(use, sg ** 2 + s_prev ** 2 + q[:, None], 1.0)), 0.0)
    clone_at = have.any(axis=1)
    if cfg.tdcp_pairs not in ("all", "disjoint"):
        raise ValueError(f"FilterConfig.tdcp_pairs: expected 'all' or 'disjoint', got {cfg.tdcp_pairs!r}")
    if cfg.tdcp_pairs == "disjoint":
        # disjoint pairs: a clone, then rows at the next phase epoch (and no clone there), ...
        cloned_prev = c0
        for k in range(Kn):
            if not clone_at[k]:
                continue
            if cloned_prev:
                clone_at[k] = False
                cloned_prev = False
            else:
                dsig[k] = 0.0
                cloned_prev = True
        # rows only right after a clone epoch
        after = np.concatenate([[c0], clone_at[:-1]])
        dsig[~after] = 0.0
    return dict(dadr=np.nan_to_num(dadr), dadr_sig=dsig, sat_prev=prev_pos, clone_at=clone_at)


def phase_last(meas, mb, prev, t_epoch=None):
    """What the next batch of a chunked session differences against (``_tdcp_arrays``'s
    ``prev``): the phase, its sigma and the satellite positions of this batch's last epoch,
    whether the clone was taken there and its time (``t_epoch[-1]``, s); ``prev`` unchanged for
    a batch without phase."""
    if getattr(meas, "adr", None) is None or meas.idx.size == 0:
        return prev
    a = np.asarray(meas.adr[-1], float)
    sg = np.asarray(meas.adr_sigma[-1], float)
    have = np.isfinite(a) & np.isfinite(sg) & (sg > 0) & np.asarray(meas.ok[-1], bool)
    te = float(t_epoch[-1]) if t_epoch is not None else np.nan
    return (np.where(have, a, np.nan), sg.copy(), np.asarray(meas.sat_pos[-1], float).copy(), bool(mb.clone_at[-1]),
            te)
