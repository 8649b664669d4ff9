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
    ``gps_sow`` and ``quality``), ``smoothed.parquet`` (same columns, at the GNSS epochs),
    ``innovations.parquet``, ``spp_comparison.parquet`` (per epoch: ``gps_sow``, SPP
    ``n_used``, DOPs, ``d_{e,n,u}_m`` = SPP minus filter antenna position (posterior, ENU),
    expected sigmas ``sig_h_m = HDOP pr_sigma / sqrt 2``, ``sig_u_m = VDOP pr_sigma``),
    ``summary.json``, ``config.toml`` (a copy) and PNG figures; ``solution.pos`` /
    ``smoothed.pos`` (RTKLIB format, :func:`deepnav.io.pos_writer.write_pos`) at the GNSS
    epochs (withheld ones included): the *antenna* position ``r + C_eb l_b`` (comparable
    with a receiver's .pos) and velocity, the filter's position sigmas (diagonal),
    ``Q = 1`` at an epoch with a GNSS update, ``Q = 5`` when coasting (no update).

    ``quality`` (int64 bit set, :class:`deepnav.estimation.integrity.Quality`): 1 ``GNSS``
    (an accepted GNSS epoch at most 1.5 GNSS intervals before the row, since the previous
    row if that is longer), 2 ``COASTING`` (none: prediction only), 4 ``CONSTRAINED`` (a
    non-holonomic update within the same age), 8 ``REINIT`` (the navigation states were
    re-initialised from a single-point fix since the previous row; ``summary.json``
    ``init.integrity.events`` says when and why). Smoothed rows: the same bits at the
    epochs; the smoother never runs across a re-initialisation."""
    import pyarrow as pa

    from ..io.atomic import atomic_output_dir, atomic_write_text
    from ..io.results import innovations_table, solution_table, write_parquet
    rec = res.forward
    with atomic_output_dir(out, overwrite=overwrite) as tmp:
        tab = solution_table(rec)
        tab = tab.append_column("gps_sow", pa.array(res.sow0 + rec.t))
        if res.quality is not None:
            tab = tab.append_column("quality", pa.array(np.asarray(res.quality, np.int64)))
        write_parquet(tab, tmp / "solution.parquet")
        if res.smoothed is not None:
            ts = solution_table(res.smoothed)
            ts = ts.append_column("gps_sow", pa.array(res.sow0 + res.smoothed.t))
            if res.quality_smoothed is not None:
                ts = ts.append_column("quality", pa.array(np.asarray(res.quality_smoothed, np.int64)))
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
        _write_pos_files(res, tmp)
        atomic_write_text(tmp / "summary.json", json.dumps(res.stats, indent=2, default=float))
        if os.path.isfile(res.config.source):
            atomic_write_text(tmp / "config.toml", Path(res.config.source).read_text(encoding="utf-8"))
        if res.config.plots:
            from ..plots.process import plot_all
            plot_all(res, tmp)
        names = sorted(p.name for p in tmp.iterdir())
    return names



def _pos_epochs(res, t, r, v, sig, q):
    """The rows of a ``.pos`` file for ``[run] output`` (config doc): ``imu`` the filter's
    epochs at their IMU sample times ``t`` (GPS s) as they are; ``gnss`` the same epochs
    moved to the GNSS epochs' own time tags ``res.ep_tags`` (first order, ``r + v dt``;
    ``dt`` is below one IMU interval); ``"<rate> Hz"`` a regular grid of that rate over the
    run (multiples of the interval in GPS seconds), positions and velocities interpolated
    linearly between the epochs, sigma and Q from the epoch before. Returns (t, r, v, sig, q)."""
    mode = getattr(res.config, "output", "imu")
    if mode == "gnss" and getattr(res, "ep_tags", None) is not None:
        tg = np.asarray(res.ep_tags, float)
        return tg, r + v * (tg - t)[:, None], v, sig, q
    if mode.endswith("Hz"):
        step = 1.0 / float(mode.split()[0])
        tg = np.arange(np.ceil(t[0] / step - 1e-9), np.floor(t[-1] / step + 1e-9) + 1) * step
        j = np.clip(np.searchsorted(t, tg, side="right") - 1, 0, t.size - 1)
        ri = np.stack([np.interp(tg, t, r[:, i]) for i in range(3)], 1)
        vi = np.stack([np.interp(tg, t, v[:, i]) for i in range(3)], 1)
        return tg, ri, vi, sig[j], q[j]
    return t, r, v, sig, q


def _write_pos_files(res, tmp):
    """``solution.pos`` / ``smoothed.pos`` (write_outputs doc) at the epochs ``[run] output``
    asks for (:func:`_pos_epochs`)."""
    from ..io.pos_writer import write_pos
    rec = res.forward
    L = rec.layout
    lever = np.asarray(res.config.filter.lever_arm, float)
    sow = res.sow0 + rec.t_meas           # actual sample times (irregular logs: not k T)
    q = np.where(np.any(rec.accepted & np.isfinite(rec.innov), axis=(1, 2)), 1, 5)   # GNSS rows, not NHC
    mode = getattr(res.config, "output", "imu")
    where = {"imu": "at the IMU sample time of each GNSS epoch", "gnss": "at the GNSS epochs' own time tags"}.get(
        mode, f"on a {mode} grid (interpolated between the GNSS epochs)")
    hdr = [f" deepnav process '{res.config.name}': antenna position (IMU + C_eb lever arm), "
           f"Q=1 GNSS update, Q=5 coasting; {where}"]

    def cov(sig):
        c = np.zeros((sig.shape[0], 3, 3))
        for i in range(3):
            c[:, i, i] = sig[:, L.start("pos") + i] ** 2
        return c
    ra = rec.ep_r + np.einsum("kij,j->ki", rec.ep_C, lever)
    t_, r_, v_, s_, q_ = _pos_epochs(res, sow, ra, rec.ep_v, rec.ep_sigma, q)
    write_pos(tmp / "solution.pos", res.week0, t_, r_, q=q_, ns=0, cov_e=cov(s_), v_e=v_, header_lines=hdr)
    if res.smoothed is not None:
        sm = res.smoothed
        rs = sm.r + np.einsum("kij,j->ki", sm.C_nb, lever)
        t_, r_, v_, s_, q_ = _pos_epochs(res, res.sow0 + sm.t, rs, sm.v, sm.sigma, q)
        write_pos(tmp / "smoothed.pos", res.week0, t_, r_, q=q_, ns=0, cov_e=cov(s_), v_e=v_,
                  header_lines=hdr + [" RTS smoothed"])
