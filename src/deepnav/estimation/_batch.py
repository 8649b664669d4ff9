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


def _meas_arrays(meas, cfg, L, N_hint=None, diag_loose=False) -> MeasBatch:
    """The kernel's :class:`._bundles.MeasBatch` of a batch of epochs (None, GnssEpochs
    or LooseEpochs). ``diag_loose``: loose fixes given by per-component sigmas go to the
    kernel's diagonal mode 3 (the recording pass), otherwise they are whitened (mode 2)."""
    if meas is None:
        M = 1
        z3 = np.zeros((0, M, 3))
        z2 = np.zeros((0, M))
        return MeasBatch(mode=0, idx=np.zeros(0, np.int64), sat_pos=z3, sat_vel=z3, pr=z2, prr=z2, pr_sig=z2,
                         prr_sig=z2, ok=np.zeros((0, M), np.bool_), loose_z=np.zeros((0, 6)),
                         loose_sig=np.zeros((0, 6, 6)), M=M, sys_idx=np.zeros((0, M), np.int64))
    from .engine import GnssEpochs
    if isinstance(meas, GnssEpochs):
        if "clock" not in L:
            raise ValueError("tight coupling needs the 'clock' block in the state layout")
        Kn, M = meas.idx.size, meas.sat_pos.shape[1]
        return MeasBatch(
            mode=1, idx=np.ascontiguousarray(meas.idx, dtype=np.int64),
            sat_pos=np.ascontiguousarray(meas.sat_pos, float), sat_vel=np.ascontiguousarray(meas.sat_vel, float),
            pr=np.ascontiguousarray(meas.pr, float), prr=np.ascontiguousarray(meas.prr, float),
            pr_sig=np.ascontiguousarray(np.where(cfg.use_pr, meas.pr_sigma, 0.0), dtype=float),
            prr_sig=np.ascontiguousarray(np.where(cfg.use_prr, meas.prr_sigma, 0.0), dtype=float),
            ok=np.ascontiguousarray(meas.ok & np.isfinite(meas.pr) & np.isfinite(meas.prr), dtype=np.bool_),
            loose_z=np.zeros((Kn, 6)), loose_sig=np.zeros((Kn, 6, 6)), M=M, sys_idx=meas.system_index())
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
                     sys_idx=np.zeros((Kn, M), np.int64))
