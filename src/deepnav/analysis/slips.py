"""Scoring of cycle-slip detection on a simulation (issue 20): the simulator's truth
slips against what the receiver side and the filter found, on one (epoch, satellite)
grid. Analysis side: reads the truth column ``slip_cycles``, which the filter never sees.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SlipGrid", "slip_grid"]


@dataclass(frozen=True, kw_only=True)
class SlipGrid:
    """(E, S) arrays over the simulation's epochs (``t`` (E,) s) and satellites ``sats``:
    ``slip`` cycles injected at the epoch (truth, 0 none), ``cont`` the receiver-side
    continuity the filter used, ``rejected`` the TDCP row rejected by the filter (gate or
    slip screen), ``row`` a TDCP row was stored there (used and rejected rows),
    ``used`` the filter had a pseudorange row there, ``phase`` the satellite had phase,
    ``first`` the index of the filter's first epoch."""

    t: np.ndarray
    sats: tuple
    slip: np.ndarray
    cont: np.ndarray
    rejected: np.ndarray
    row: np.ndarray
    used: np.ndarray
    phase: np.ndarray
    first: int


def slip_grid(sim, res, meas) -> SlipGrid:
    """The grid of a simulation ``sim`` (pipeline.Simulation with carrier phase), the
    filter result ``res`` and its measurements ``meas`` (GnssEpochs with TDCP)."""
    from ..gnss.preprocess import dense_epochs
    from ..pipeline import receiver_phase
    _, _, sats, _, _, _ = dense_epochs(sim.obs)
    _, _, cont = receiver_phase(sim, sats)
    kk = np.asarray(sim.obs["k"])
    ks, inv = np.unique(kk, return_inverse=True)
    col = {s: i for i, s in enumerate(sats)}
    j = np.array([col[s] for s in np.asarray(sim.obs["sat"]).tolist()], dtype=np.int64)
    shape = cont.shape
    slip = np.zeros(shape)
    slip[inv, j] = sim.obs["slip_cycles"]
    phase = np.zeros(shape, bool)
    phase[inv, j] = True
    ie = np.searchsorted(ks, res.meas_idx)
    okr = (ie < ks.size) & (ks[np.clip(ie, 0, ks.size - 1)] == res.meas_idx)
    iv = res.innov[okr, :, 2]
    rej = np.zeros(shape, bool)
    row = np.zeros(shape, bool)
    rej[ie[okr]] = np.isfinite(iv) & ~res.accepted[okr, :, 2]
    row[ie[okr]] = np.isfinite(iv)
    used = np.zeros(shape, bool)
    used[np.searchsorted(ks, meas.idx)] = meas.ok
    return SlipGrid(t=ks * sim.truth.dt, sats=tuple(sats), slip=slip, cont=cont, rejected=rej, row=row, used=used,
                    phase=phase, first=int(np.searchsorted(ks, res.meas_idx[0])))
