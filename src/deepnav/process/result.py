"""The result of a processing run (what statistics, outputs and figures read)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ProcessConfig

__all__ = ["ProcessResult"]


@dataclass(frozen=True, kw_only=True)
class ProcessResult:
    config: ProcessConfig
    T: float
    sow0: float                 # GPS sow of processing time 0 (run epoch)
    week0: int
    i0: int                     # first IMU sample used (0-based)
    forward: object             # estimation.smoother.RecordedPass
    smoothed: object | None     # estimation.smoother.SmoothedResult or None
    spp: object                 # gnss.spp.SppSolution (all satellites, every epoch)
    spp_k: np.ndarray           # (E,) engine index of each SPP epoch (< 1: before the filter start)
    sats: tuple
    init_info: dict
    stats: dict
    reference: object | None = None
    ep_rows: np.ndarray | None = None   # (K,) row of spp for each forward epoch
    withheld: np.ndarray | None = None  # (K,) bool: epoch inside an outage window (no update)
    quality: np.ndarray | None = None   # (J,) int quality bits of the forward output rows (integrity.Quality)
    quality_smoothed: np.ndarray | None = None   # (K,) the same at the smoothed epochs
    ep_tags: np.ndarray | None = None    # (K,) GPS s: the GNSS epoch's own time tag of each forward epoch
    reference_raw: object | None = None  # the reference as given (``reference`` is the declared one)

