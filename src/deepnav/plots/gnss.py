"""GNSS plots: sky plot, DOP time series and cycle slips per satellite (PNG, Agg backend,
atomic write).

Figures are built with :class:`matplotlib.figure.Figure` and the Agg canvas
directly (no pyplot state, safe in threads and headless), written to a temporary
file in the target directory and moved into place with ``os.replace``.
"""
from __future__ import annotations

import os

import numpy as np

from .common import save_png

__all__ = ["skyplot", "dop_plot", "slip_plot", "SLIP_TEST_STYLE", "save_figure_atomic"]

#: test name (deepnav.gnss.cycle_slips.TEST_NAMES) -> (colour, vertical offset in its row)
SLIP_TEST_STYLE = {"lli": ("tab:red", -0.27), "half-cycle": ("tab:purple", -0.09),
                   "doppler": ("tab:blue", 0.09), "gf": ("tab:green", 0.27)}
_BAND_MARKERS = "osD^v<>p"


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


def slip_plot(path, result, obs=None, title: str = "Cycle slips per satellite") -> None:
    """Cycle slips over time, one row per satellite: a marker per slip and test that
    found it, coloured by the test (:data:`SLIP_TEST_STYLE`; a slip found by several
    tests has one marker per test, stacked in its row), shaped by the signal (one shape
    per band). ``result`` a :class:`~deepnav.gnss.cycle_slips.SlipResult`; ``obs`` (the
    ObsData it came from, optional) draws in grey where each satellite had phase and
    sets time zero at the first epoch (else the GPST seconds of week). Writes a PNG."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    slips = list(result.slips)
    spans = _phase_spans(obs) if obs is not None else {}
    sats = sorted({s.sat for s in slips} | set(spans), key=lambda x: ("GRECJIS".find(x[0]), x))
    row = {s: i for i, s in enumerate(sats)}
    t_ref = float(obs.sow[0]) if obs is not None and obs.n_epochs else 0.0

    def rel(sow):
        return np.mod(np.asarray(sow, dtype=float) - t_ref, 604800.0) if obs is not None else np.asarray(sow)
    fig = Figure(figsize=(9, 1.6 + 0.28 * max(len(sats), 1)), layout="constrained")
    ax = fig.add_subplot(111)
    for sat, segs in spans.items():
        for a, b in segs:
            ax.plot(rel([a, b]), [row[sat]] * 2, color="0.85", lw=3, solid_capstyle="butt", zorder=1)
    bands = sorted({s.signal.rsplit(" ", 1)[0] for s in slips})
    marker = {b: _BAND_MARKERS[i % len(_BAND_MARKERS)] for i, b in enumerate(bands)}
    counts: dict = {}
    for test, (colour, dy) in SLIP_TEST_STYLE.items():
        for band in bands:
            sel = [s for s in slips if test in s.tests and s.signal.rsplit(" ", 1)[0] == band]
            if sel:
                ax.scatter(rel([s.sow for s in sel]), [row[s.sat] + dy for s in sel], s=22, c=colour,
                           marker=marker[band], edgecolors="k", linewidths=0.3, zorder=3)
                counts[test] = counts.get(test, 0) + len(sel)
    handles = [Line2D([], [], ls="", marker="o", color=SLIP_TEST_STYLE[t][0], label=f"{t} ({n})")
               for t, n in counts.items()]
    handles += [Line2D([], [], ls="", marker=marker[b], color="0.3", label=b) for b in bands if len(bands) > 1]
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    else:
        ax.text(0.5, 0.5, "no cycle slip", transform=ax.transAxes, ha="center", va="center")
    ax.set_yticks(range(len(sats)))
    ax.set_yticklabels(sats, fontsize=7)
    ax.set_ylim(-0.6, max(len(sats), 1) - 0.4)
    ax.invert_yaxis()
    ax.set_xlabel("time since the first epoch [s]" if obs is not None else "GPST seconds of week [s]")
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_title(f"{title}: {len(slips)} slips")
    save_figure_atomic(fig, path)


def _phase_spans(obs) -> dict:
    """sat -> [(sow_start, sow_end)] runs of consecutive epochs with a phase on any signal."""
    from ..gnss.cycle_slips import phase_signals
    sig = phase_signals(obs)
    if not sig:
        return {}
    have = np.zeros((obs.n_epochs, len(obs.sats)), bool)
    for s in sig.values():
        have |= np.isfinite(s.L)
    out = {}
    for j, sat in enumerate(obs.sats):
        h = have[:, j].astype(np.int8)
        if not h.any():
            continue
        d = np.diff(np.concatenate(([0], h, [0])))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
        out[sat] = [(float(obs.sow[a]), float(obs.sow[b])) for a, b in zip(starts, ends)]
    return out
