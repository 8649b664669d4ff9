"""GNSS plots: sky plot and DOP time series (PNG, Agg backend, atomic write).

Figures are built with :class:`matplotlib.figure.Figure` and the Agg canvas
directly (no pyplot state, safe in threads and headless), written to a temporary
file in the target directory and moved into place with ``os.replace``.
"""
from __future__ import annotations

import os

import numpy as np

from .common import save_png

__all__ = ["skyplot", "dop_plot", "save_figure_atomic"]


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


def save_figure_atomic(fig, path, dpi: int = 110) -> None:
    """Render ``fig`` to PNG at ``path`` atomically (plots.common.save_png)."""
    save_png(fig, path, dpi=dpi)


def skyplot(path, az, el, sats, title: str = "Sky plot", el_mask_rad: float | None = None) -> None:
    """Sky plot of satellite tracks: az, el (E,S) rad (NaN = not seen), sats (S,) ids.

    Polar axes with north up, azimuth clockwise, radius ``90 deg - el``."""
    from matplotlib.figure import Figure
    az = np.asarray(az, dtype=float)
    el = np.asarray(el, dtype=float)
    fig = Figure(figsize=(6, 6))
    ax = fig.add_subplot(111, projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.set_rlim(0, 90)
    ax.set_rticks([0, 30, 60, 90])
    ax.set_yticklabels(["90", "60", "30", "0"])
    for j, s in enumerate(sats):
        m = np.isfinite(el[:, j]) & np.isfinite(az[:, j]) & (el[:, j] >= 0)
        if not m.any():
            continue
        r = 90.0 - np.rad2deg(el[m, j])
        ax.plot(az[m, j], r, ".", ms=2)
        ax.annotate(s, (az[m, j][-1], r[-1]), fontsize=7)
    if el_mask_rad is not None:
        th = np.linspace(0, 2 * np.pi, 181)
        ax.plot(th, np.full_like(th, 90.0 - np.rad2deg(el_mask_rad)), "k--", lw=0.8)
    ax.set_title(title)
    save_figure_atomic(fig, path)


def dop_plot(path, t, dops: dict, n_sats=None, t_label: str = "time [s]",
             title: str = "Dilution of precision") -> None:
    """DOP time series: t (E,), dops {'GDOP': (E,), 'PDOP': ..., ...}; optional
    number of satellites used (E,) on a second axis."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(8, 4))
    ax = fig.add_subplot(111)
    for name, v in dops.items():
        ax.plot(t, v, label=name, lw=1)
    ax.set_xlabel(t_label)
    ax.set_ylabel("DOP")
    ax.grid(True, alpha=0.3)
    if n_sats is not None:
        ax2 = ax.twinx()
        ax2.step(t, n_sats, "k:", where="post", lw=0.8, label="satellites used")
        ax2.set_ylabel("satellites used")
        ax2.set_ylim(0, max(12, np.nanmax(n_sats) + 1 if len(n_sats) else 12))
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    save_figure_atomic(fig, path)
