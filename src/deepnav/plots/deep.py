"""Figures of ``deepnav deep`` (matplotlib, Agg): phase errors and lock during the boost,
threshold bars, navigation errors with the filter's 3-sigma. Inputs are
:class:`deepnav.deep.DeepResult` objects and the study dictionaries; units on the axes."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def phase_error_figure(hist: dict, path: Path) -> Path:
    """True carrier-phase error (deg, relative to the end of settling) of every channel and
    the number of channels in lock, for each mode of ``hist`` ({mode: DeepResult})."""
    plt = _plt()
    modes = list(hist)
    fig, ax = plt.subplots(2, len(modes), figsize=(6 * len(modes), 6.5), sharex=True, squeeze=False)
    for k, m in enumerate(modes):
        r = hist[m]
        ax[0, k].plot(r.t, r.dphi_cyc * 360.0, lw=0.4)
        ax[0, k].axhline(90, color="k", ls=":", lw=0.8)
        ax[0, k].axhline(-90, color="k", ls=":", lw=0.8)
        ax[0, k].set_title(f"{m}: PLL Bn = {r.config.bn_hz:g} Hz ({r.n_reacq} losses, {r.n_slips} slips)")
        ax[0, k].set_ylabel("phase error (deg)")
        ax[0, k].set_ylim(-120, 120)
        ax[1, k].plot(r.t, (r.lock & (r.sat >= 0)).sum(1), lw=0.8, label="lock detector on")
        ax[1, k].plot(r.t, r.used.sum(1), lw=0.8, label="used by filter")
        ax[1, k].set_ylabel("channels")
        ax[1, k].set_xlabel("t (s)")
        ax[1, k].legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def threshold_figure(thr: dict, path: Path) -> Path:
    """Grouped bars: weakest tracked C/N0 at threshold per variant, one bar per loss-of-lock
    verdict (truth, detector); the power detector's design threshold as a tick."""
    plt = _plt()
    vs = list(thr["T_s"])
    verdicts = list(thr["verdicts"])
    x = np.arange(len(vs))
    w = 0.8 / max(1, len(verdicts))
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for k, v in enumerate(verdicts):
        vals = [thr["verdicts"][v]["threshold_cn0_dbhz"][m] for m in vs]
        ax.bar(x + (k - 0.5 * (len(verdicts) - 1)) * w, vals, w, label=f"loss of lock from {v}")
        for i, val in enumerate(vals):
            if np.isfinite(val):
                lo = thr["verdicts"][v]["at_search_bound"][vs[i]]
                ax.text(x[i] + (k - 0.5 * (len(verdicts) - 1)) * w, val + 0.3, ("<=" if lo else "") + f"{val:.1f}",
                        ha="center", fontsize=7)
    ax.plot(x, [thr["detector_threshold_dbhz"][m] for m in vs], "k_", ms=18,
            label=f"power-detector threshold (p_fa {thr['p_fa_per_second']:g}/s)")
    ax.set_xticks(x, vs)
    ax.set_ylabel("weakest tracked C/N0 at threshold (dB-Hz)")
    ax.set_title(f"tracking threshold, 0-{thr['t_end_s']:.0f} s, {thr['n_seeds']} seeds")
    ax.legend(fontsize=7, loc="lower left", framealpha=0.9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def navigation_figure(runs: dict, path: Path) -> Path:
    """Position / velocity error norms and the x-accelerometer bias error with 3-sigma for
    every navigation run ({mode: [DeepResult]})."""
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for m, rs in runs.items():
        for i, r in enumerate(rs):
            e = r.errors
            L = r.filter_result.layout
            sig = r.filter_result.sigma
            lab = m if i == 0 else None
            ax[0].semilogy(e["t"], np.linalg.norm(e["pos"], axis=1), lw=0.6, label=lab)
            ax[1].semilogy(e["t"], np.linalg.norm(e["vel"], axis=1), lw=0.6, label=lab)
            from deepnav.imu.model import PARAM_NAMES
            kb = PARAM_NAMES.index("b_x")
            ax[2].plot(e["t"], e["params"][:, kb], lw=0.6, label=lab)
            si = L.param_index[kb]
            if si >= 0 and i == 0:
                ax[2].plot(e["t"], 3 * sig[:, si], "k:", lw=0.6)
                ax[2].plot(e["t"], -3 * sig[:, si], "k:", lw=0.6)
    ax[0].axhline(1.0, color="k", ls="--", lw=0.8)
    ax[1].axhline(0.1, color="k", ls="--", lw=0.8)
    ax[0].set_ylabel("|position error| (m)")
    ax[1].set_ylabel("|velocity error| (m/s)")
    ax[2].set_ylabel("b_x error (m/s^2), 3-sigma dotted")
    ax[2].set_ylim(-5e-4, 5e-4)
    ax[2].set_xlabel("t (s)")
    ax[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def federated_figure(fed: dict, path: Path) -> Path:
    """Federated vs centralized (``deep.federated_study``): position rms error and the
    position NEES per degree of freedom per variant."""
    plt = _plt()
    names = list(fed["variants"])
    v = fed["variants"]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    x = np.arange(len(names))
    ax[0].bar(x, [v[n]["pos_rms_m"] for n in names], color="C0")
    ax[0].set_ylabel("position rms error, t >= 100 s (m)")
    ax[1].bar(x, [v[n]["pos_nees_per_dof"] for n in names], color="C1")
    ax[1].axhline(1.0, color="k", ls="--", lw=0.8)
    ax[1].set_ylabel("position NEES / dof")
    for a in ax:
        a.set_xticks(x)
        a.set_xticklabels(names, rotation=30, ha="right", fontsize=8)
    fig.suptitle(f"federated ({fed['groups']} locals, fusion-reset) vs centralized, {fed['n_seeds']} seed(s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def gsensitivity_figure(hist: dict, path: Path) -> Path:
    """Oscillator g-sensitivity (``deep.gsensitivity_study``, seed 1): true carrier-phase
    error of the aided 3-Hz loop and true frequency error of the vector loop, per gamma."""
    plt = _plt()
    gams = list(hist)
    fig, ax = plt.subplots(2, len(gams), figsize=(4.5 * len(gams), 6), sharex=True, squeeze=False)
    for k, g in enumerate(gams):
        ra, rv = hist[g]
        ax[0, k].plot(ra.t, np.clip(ra.dphi_cyc * 360.0, -180, 180), lw=0.4)
        ax[0, k].axhline(90, color="k", ls=":", lw=0.8)
        ax[0, k].axhline(-90, color="k", ls=":", lw=0.8)
        ax[0, k].set_ylim(-180, 180)
        ax[0, k].set_title(f"{g}/g: aided 3 Hz ({ra.n_reacq} losses, {ra.n_slips} slips)", fontsize=9)
        ax[1, k].plot(rv.t, rv.df_hz, lw=0.4)
        ax[1, k].axhline(25, color="k", ls=":", lw=0.8)
        ax[1, k].axhline(-25, color="k", ls=":", lw=0.8)
        ax[1, k].set_title(f"vector FLL ({rv.n_reacq} losses, {rv.n_slips} out of range)", fontsize=9)
        ax[1, k].set_xlabel("t (s)")
    ax[0, 0].set_ylabel("aided: phase error (deg, clipped)")
    ax[1, 0].set_ylabel("vector: frequency error (Hz)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
