"""Truth-trajectory figures (PNG): specific force (the paper's Fig. 2), jerk (Fig. 3),
altitude, ground track.

Every function takes a :class:`deepnav.trajectory.Truth` and an output path and
writes the PNG atomically (a temporary file in the same directory, then
``os.replace``), so a reader never sees a half-written figure. Matplotlib is
used through its object API with the Agg canvas (no pyplot state, no display).

"Acceleration" here is what the accelerometers feel, the specific force
``|f_b|`` in units of G0; "jerk" is ``|d(C_lb f_b)/dt|`` (m/s^3), the rate of
change of the specific force in the inertial launch frame (it includes the
turning of the thrust with the body), by central differences on the grid.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..constants import DEG, G0
from .common import save_png

__all__ = ["specific_force_jerk", "plot_acceleration", "plot_jerk", "plot_altitude",
           "plot_ground_track", "plot_trajectory_overview"]


def specific_force_jerk(truth):
    """``|d(C_lb f_b)/dt|`` (N+1,) m/s^3 by central differences on the truth grid."""
    f_l = np.einsum("nij,nj->ni", truth.C_lb, truth.f_b)
    return np.linalg.norm(np.gradient(f_l, truth.dt, axis=0), axis=1)


def _save(fig, path):
    """Atomic PNG (see plots.common.save_png), dpi 120."""
    return save_png(fig, path, dpi=120)


def _title(truth, what):
    return f"{truth.name or 'truth'}: {what}"


def _events(ax, truth):
    for key in ("ignition", "burnout"):
        for t in truth.meta.get(key, ()):
            ax.axvline(t, color="0.6", lw=0.6, ls="--")


def plot_acceleration(truth, path):
    """Specific-force magnitude (g) vs time."""
    fig = Figure(figsize=(8, 4))
    ax = fig.add_subplot()
    ax.plot(truth.t, np.linalg.norm(truth.f_b, axis=1) / G0, lw=1.0)
    _events(ax, truth)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("specific force |f| (g)")
    ax.set_title(_title(truth, "acceleration"))
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_jerk(truth, path, log_y=False):
    """Jerk magnitude (m/s^3) vs time (``log_y``: logarithmic axis, shows the small
    pitch-over jerk beside the staging peaks)."""
    fig = Figure(figsize=(8, 4))
    ax = fig.add_subplot()
    j = specific_force_jerk(truth)
    if log_y:
        ax.semilogy(truth.t, np.maximum(j, 1e-6), lw=1.0, color="C3")
    else:
        ax.plot(truth.t, j, lw=1.0, color="C3")
    _events(ax, truth)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("jerk |d f / dt| (m/s$^3$)")
    ax.set_title(_title(truth, "jerk"))
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_altitude(truth, path):
    """Geodetic height (km) vs time."""
    _, _, h = truth.geodetic()
    fig = Figure(figsize=(8, 4))
    ax = fig.add_subplot()
    ax.plot(truth.t, h / 1e3, lw=1.0, color="C2")
    _events(ax, truth)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("height (km)")
    ax.set_title(_title(truth, "altitude"))
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_ground_track(truth, path):
    """Latitude vs longitude (deg) of the sub-vehicle point (Earth-fixed)."""
    lat, lon, _ = truth.geodetic()
    lon = np.unwrap(lon)
    fig = Figure(figsize=(6, 5))
    ax = fig.add_subplot()
    ax.plot(lon / DEG, lat / DEG, lw=1.2)
    ax.plot(lon[0] / DEG, lat[0] / DEG, "go", label="start")
    ax.plot(lon[-1] / DEG, lat[-1] / DEG, "rs", label="end")
    ax.set_xlabel("longitude (deg)")
    ax.set_ylabel("latitude (deg)")
    ax.set_title(_title(truth, "ground track"))
    ax.set_aspect(1.0 / max(np.cos(np.mean(lat)), 0.05), adjustable="datalim")
    ax.legend(loc="best")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_trajectory_overview(truth, out_dir, prefix=None):
    """All four figures into ``out_dir`` as ``<prefix>_{accel,jerk,altitude,ground_track}.png``;
    returns the paths."""
    out_dir = Path(out_dir)
    p = prefix or (truth.name or "truth")
    return [plot_acceleration(truth, out_dir / f"{p}_accel.png"),
            plot_jerk(truth, out_dir / f"{p}_jerk.png"),
            plot_altitude(truth, out_dir / f"{p}_altitude.png"),
            plot_ground_track(truth, out_dir / f"{p}_ground_track.png")]
