"""Output directory of a processing run (Parquet tables, summary, config copy, figures)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .result import ProcessResult
from .stats import spp_comparison_table

__all__ = ["write_outputs"]


def write_outputs(res: ProcessResult, out, overwrite: bool = False) -> list[str]:
    """Write everything into ``out`` atomically (nothing there on failure). Files:
    ``solution.parquet`` (forward, :func:`deepnav.io.results.solution_table` columns plus
    ``gps_sow``), ``smoothed.parquet`` (same columns, at the GNSS epochs),
    ``innovations.parquet``, ``spp_comparison.parquet`` (per epoch: ``gps_sow``, SPP
    ``n_used``, DOPs, ``d_{e,n,u}_m`` = SPP minus filter antenna position (posterior, ENU),
    expected sigmas ``sig_h_m = HDOP pr_sigma / sqrt 2``, ``sig_u_m = VDOP pr_sigma``),
    ``summary.json``, ``config.toml`` (a copy) and PNG figures."""
    import pyarrow as pa
    from ..io.atomic import atomic_output_dir, atomic_write_text
    from ..io.results import innovations_table, solution_table, write_parquet
    rec = res.forward
    with atomic_output_dir(out, overwrite=overwrite) as tmp:
        tab = solution_table(rec)
        tab = tab.append_column("gps_sow", pa.array(res.sow0 + rec.t))
        write_parquet(tab, tmp / "solution.parquet")
        if res.smoothed is not None:
            ts = solution_table(res.smoothed)
            ts = ts.append_column("gps_sow", pa.array(res.sow0 + res.smoothed.t))
            write_parquet(ts, tmp / "smoothed.parquet")
        it = innovations_table(rec, res.T, () if res.config.filter.coupling == "loose" else res.sats)
        if res.config.filter.coupling == "loose":      # rows are ECEF x/y/z of position, velocity
            kind = np.where(np.asarray(it["kind"]) == "pr", "pos", "vel")
            it = it.set_column(it.column_names.index("kind"), "kind", pa.array(kind))
            axis = np.array(["x", "y", "z"])[[int(c[2:]) for c in np.asarray(it["sat"])]]
            it = it.set_column(it.column_names.index("sat"), "sat", pa.array(axis))
        it = it.append_column("gps_sow", pa.array(res.sow0 + np.asarray(it["t_s"])))
        write_parquet(it, tmp / "innovations.parquet")
        write_parquet(spp_comparison_table(res), tmp / "spp_comparison.parquet")
        atomic_write_text(tmp / "summary.json", json.dumps(res.stats, indent=2, default=float))
        if os.path.isfile(res.config.source):
            atomic_write_text(tmp / "config.toml", Path(res.config.source).read_text(encoding="utf-8"))
        if res.config.plots:
            from ..plots.process import plot_all
            plot_all(res, tmp)
        names = sorted(p.name for p in tmp.iterdir())
    return names

