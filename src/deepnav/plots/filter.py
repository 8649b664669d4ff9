"""Figures of a filter run (the paper's Figs. 4-10 and the same for every instrument error)
and of a Monte Carlo campaign. Errors are estimate minus truth; envelopes are +-3 sigma
of the filter's own covariance."""
from __future__ import annotations

import numpy as np

from ..constants import ARCMIN
from ..imu.model import PARAM_NAMES
from .common import new_figure, save_png

__all__ = ["plot_nav_errors", "plot_attitude_errors", "plot_param", "plot_all_params",
           "plot_mc_rms", "plot_mc_nees", "plot_mc_nis", "PARAM_DISPLAY"]

# name -> (display scale from SI, unit)
_DISP = {"b": (1.0, "m/s$^2$"), "s": (1.0, "-"), "m": (1 / (ARCMIN / 60), "arcsec"),
         "k2": (1.0, "1/(m/s$^2$)"), "d": (180 / np.pi * 3600, "deg/h"), "e": (1.0, "-"),
         "n": (1 / (ARCMIN / 60), "arcsec")}
PARAM_DISPLAY = {n: _DISP[n.split("_")[0]] for n in PARAM_NAMES}


def _env(ax, t, err, sig, scale, label):
    ax.plot(t, err * scale, lw=0.8, label=label)
    ax.plot(t, 3 * sig * scale, "k--", lw=0.6)
    ax.plot(t, -3 * sig * scale, "k--", lw=0.6)


def plot_nav_errors(path, errors, res):
    """Position and velocity errors (nav-frame axes) with the filter's 3-sigma."""
    L = res.layout
    t = errors["t"]
    fig, ax = new_figure(2, 3, figsize=(12, 6))
    for i, a in enumerate("xyz"):
        _env(ax[0, i], t, errors["pos"][:, i], res.sigma[:, L.pos][:, i], 1.0, f"dr_{a}")
        ax[0, i].set_title(f"position error {a} (m)")
        _env(ax[1, i], t, errors["vel"][:, i], res.sigma[:, L.vel][:, i], 1.0, f"dv_{a}")
        ax[1, i].set_title(f"velocity error {a} (m/s)")
        ax[1, i].set_xlabel("t (s)")
        for r in (0, 1):
            s = res.sigma[:, L.pos if r == 0 else L.vel][:, i]
            j = np.searchsorted(t, 50.0)
            lim = 5 * np.nanmax(s[j:]) if j < len(t) else None
            if lim:
                ax[r, i].set_ylim(-lim, lim)
    fig.suptitle("Navigation errors after compensation (--: filter 3-sigma)")
    return save_png(fig, path)


def plot_attitude_errors(path, errors, res):
    L = res.layout
    t = errors["t"]
    fig, ax = new_figure(3, 1, figsize=(9, 7))
    names = ("x (roll/pitch axis)", "y (azimuth)", "z (pitch axis)")
    for i in range(3):
        _env(ax[i, 0], t, errors["att"][:, i], res.sigma[:, L.att][:, i], 1 / ARCMIN, "phi")
        ax[i, 0].set_ylabel(f"phi_{'xyz'[i]} (arcmin)")
        ax[i, 0].set_title(f"misalignment estimation error about {names[i]}")
        ax[i, 0].set_ylim(-6 * res.sigma[:, L.att][-1, i] / ARCMIN - 1, 6 * res.sigma[:, L.att][-1, i] / ARCMIN + 1)
    ax[2, 0].set_xlabel("t (s)")
    return save_png(fig, path)


def plot_param(path, name, errors, res, truth_value):
    """Estimate of one instrument error with its 3-sigma envelope against the truth."""
    k = PARAM_NAMES.index(name)
    s = res.layout.param_index[k]
    scale, unit = PARAM_DISPLAY[name]
    t = errors["t"]
    est = res.params[:, k]
    fig, ax = new_figure(2, 1, figsize=(9, 6))
    ax[0, 0].plot(t, est * scale, lw=0.9, label="estimate")
    ax[0, 0].axhline(truth_value * scale, color="r", lw=0.8, label="truth")
    ax[0, 0].fill_between(t, (est - 3 * res.sigma[:, s]) * scale, (est + 3 * res.sigma[:, s]) * scale,
                          color="C0", alpha=0.2, label="estimate +- 3 sigma")
    ax[0, 0].set_ylabel(f"{name} ({unit})")
    ax[0, 0].legend(loc="upper right", fontsize=8)
    _env(ax[1, 0], t, errors["params"][:, k], res.sigma[:, s], scale, "error")
    ax[1, 0].set_ylabel(f"error ({unit})")
    ax[1, 0].set_xlabel("t (s)")
    fig.suptitle(f"{name}: online estimate")
    return save_png(fig, path)


def plot_all_params(path, errors, res):
    """Estimation error of every estimated instrument error, with 3-sigma (grid)."""
    est = [(k, n) for k, n in enumerate(PARAM_NAMES) if res.layout.param_index[k] >= 0]
    if not est:
        return None
    ncol = 6 if len(est) > 12 else 3
    nrow = int(np.ceil(len(est) / ncol))
    fig, ax = new_figure(nrow, ncol, figsize=(3.2 * ncol, 2.2 * nrow))
    t = errors["t"]
    for a in ax.flat:
        a.set_visible(False)
    for (k, n), a in zip(est, ax.flat):
        a.set_visible(True)
        sc, unit = PARAM_DISPLAY[n]
        _env(a, t, errors["params"][:, k], res.sigma[:, res.layout.param_index[k]], sc, n)
        a.set_title(f"{n} ({unit})", fontsize=8)
        a.tick_params(labelsize=7)
    fig.suptitle("Instrument error estimation errors (--: 3-sigma)")
    return save_png(fig, path)


def plot_mc_rms(path, t, rms, sig, labels, idx, title):
    n = len(idx)
    ncol = 3
    nrow = int(np.ceil(n / ncol))
    fig, ax = new_figure(nrow, ncol, figsize=(11, 2.3 * nrow))
    for a in ax.flat:
        a.set_visible(False)
    for i, a in zip(idx, ax.flat):
        a.set_visible(True)
        a.semilogy(t, rms[:, i], lw=0.9, label="RMS error")
        a.semilogy(t, sig[:, i], "k--", lw=0.8, label="mean filter sigma")
        a.set_title(labels[i], fontsize=9)
    ax.flat[0].legend(fontsize=7)
    fig.suptitle(title)
    return save_png(fig, path)


def plot_mc_nees(path, t, nav, ins, bn, bi, n_instr, n_runs):
    fig, ax = new_figure(2, 1, figsize=(9, 6))
    ax[0, 0].semilogy(t, nav, lw=0.8)
    for b in bn:
        ax[0, 0].axhline(b, color="r", ls="--", lw=0.8)
    ax[0, 0].set_title(f"average NEES, navigation states (9 dof, {n_runs} runs, 95 % bounds)")
    ax[1, 0].semilogy(t, ins, lw=0.8)
    for b in bi:
        ax[1, 0].axhline(b, color="r", ls="--", lw=0.8)
    ax[1, 0].set_title(f"average NEES, instrument states ({n_instr} dof)")
    ax[1, 0].set_xlabel("t (s)")
    return save_png(fig, path)


def plot_mc_nis(path, t, r, lo, hi):
    fig, ax = new_figure(1, 1, figsize=(9, 3.5))
    ax[0, 0].plot(t, r, lw=0.7, label="NIS / dof")
    ax[0, 0].plot(t, lo, "r--", lw=0.7, label="95 % bounds")
    ax[0, 0].plot(t, hi, "r--", lw=0.7)
    ax[0, 0].set_xlabel("t (s)")
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].set_title("normalized innovation squared per degree of freedom (1 s windows)")
    return save_png(fig, path)


def plot_observability(path, res):
    """sigma(t) / sigma(0) of every estimated instrument error and of the attitude."""
    L = res.layout
    t = res.t
    fig, ax = new_figure(2, 1, figsize=(10, 7))
    s0 = res.sigma[0]
    for i, lab in enumerate(L.labels):
        if s0[i] <= 0:
            continue
        if lab.startswith(("b_", "s_", "m_", "k2_")):
            tgt = ax[0, 0]
        elif lab.startswith(("d_", "e_", "n_", "phi")):
            tgt = ax[1, 0]
        else:
            continue
        tgt.semilogy(t, res.sigma[:, i] / s0[i], lw=0.8, label=lab)
    ax[0, 0].set_title("accelerometer errors: sigma / prior sigma")
    ax[1, 0].set_title("gyro errors and attitude: sigma / prior sigma")
    for a in (ax[0, 0], ax[1, 0]):
        a.legend(fontsize=6, ncol=6)
        a.set_ylim(1e-3, 2)
    ax[1, 0].set_xlabel("t (s)")
    return save_png(fig, path)
