"""Figures of a real-data processing run (PNG, written atomically, Agg canvas, no pyplot).

* ``track.png``: horizontal track (east/north from the first fix, m): forward filter,
  smoother, SPP fixes.
* ``spp_difference.png``: SPP minus filter antenna position (E, N, U, m) with the
  expected +-3 sigma of the SPP scatter (``HDOP pr_sigma / sqrt 2``, ``VDOP pr_sigma``).
* ``innovations.png``: normalized innovations (pseudorange, rate) against time and
  their histograms against N(0, 1).
* ``instrument.png``: gyro drifts (deg/h) and accelerometer biases (mg) with the
  forward +-1 sigma band (and the smoothed estimate).
* ``attitude.png``: roll, pitch, heading (deg) and the GNSS course.
* ``tdcp.png`` (``[gnss] use_tdcp``): TDCP residuals and the cycle slips per satellite.
* ``outage_NN.png`` (with ``[outage]`` windows and a reference): per window, the
  horizontal and vertical antenna error (m) against the reference over the window and
  5 s after, forward (causal) and RTS-smoothed; ``outages.png``: the forward and
  smoothed horizontal error at each window end.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..constants import DEG, DEG_PER_H, MG
from .common import save_png

__all__ = ["plot_all", "plot_track", "plot_spp_difference", "plot_innovations", "plot_tdcp", "plot_instrument",
           "plot_attitude"]


def _save(fig, path):
    save_png(fig, path, dpi=110)


def _enu(res, r):
    from ..earth import dcm_en_enu, ecef_to_geodetic
    rec = res.forward
    lat, lon, _ = ecef_to_geodetic(rec.ep_r[0])
    C = dcm_en_enu(lat, lon)
    return (np.asarray(r) - rec.ep_r[0]) @ C


def plot_track(res, path):
    fig = Figure(figsize=(6.5, 6))
    ax = fig.add_subplot()
    rec = res.forward
    e = _enu(res, rec.r)
    ax.plot(e[:, 0], e[:, 1], lw=1.2, label="forward filter (IMU)")
    if res.smoothed is not None:
        s = _enu(res, res.smoothed.r)
        ax.plot(s[:, 0], s[:, 1], lw=1.0, ls="--", label="smoother")
    sel = res.spp_k >= 1
    rs = res.spp.r_e[sel]
    ok = np.all(np.isfinite(rs), 1)
    if ok.any():
        p = _enu(res, rs[ok])
        ax.plot(p[:, 0], p[:, 1], ".", ms=3, label="SPP fixes (antenna)")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", "datalim")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(f"{res.config.name}: horizontal track")
    _save(fig, path)


def plot_spp_difference(res, path):
    from ..process.stats import spp_comparison_table
    t = spp_comparison_table(res)
    fig = Figure(figsize=(8, 7))
    tt = np.asarray(t["t_s"])
    for i, (c, sg) in enumerate((("d_e_m", "sig_h_m"), ("d_n_m", "sig_h_m"), ("d_u_m", "sig_u_m"))):
        ax = fig.add_subplot(3, 1, i + 1)
        s = np.asarray(t[sg])
        ax.plot(tt, np.asarray(t[c]), lw=1)
        ax.fill_between(tt, -3 * s, 3 * s, alpha=0.2, label="expected SPP +-3 sigma")
        ax.set_ylabel(c.replace("d_", "d").replace("_m", " [m]"))
        ax.grid(True, alpha=0.3)
        if i == 0:
            ax.legend(loc="upper right")
            ax.set_title("SPP minus filter antenna position (ENU)")
    ax.set_xlabel("time since start [s]")
    _save(fig, path)


def plot_innovations(res, path):
    rec = res.forward
    fig = Figure(figsize=(10, 6))
    tt = rec.meas_idx * res.T
    for kind, name in ((0, "pseudorange"), (1, "pseudorange rate")):
        r = rec.innov[..., kind]
        v = rec.innov_var[..., kind]
        a = rec.accepted[..., kind] & np.isfinite(r)
        z = np.where(a, r / np.sqrt(np.where(a, v, 1.0)), np.nan)
        ax = fig.add_subplot(2, 2, 2 * kind + 1)
        for m in range(z.shape[1]):
            if np.isfinite(z[:, m]).any():
                ax.plot(tt, z[:, m], ".", ms=2, label=res.sats[m] if m < len(res.sats) else str(m))
        ax.set_ylabel(f"{name}\nnormalized")
        ax.grid(True, alpha=0.3)
        ax2 = fig.add_subplot(2, 2, 2 * kind + 2)
        zz = z[np.isfinite(z)]
        if zz.size:
            ax2.hist(zz, bins=40, density=True, alpha=0.6)
            x = np.linspace(-4, 4, 200)
            ax2.plot(x, np.exp(-x ** 2 / 2) / np.sqrt(2 * np.pi), "k-", lw=1, label="N(0,1)")
            ax2.set_title(f"mean {zz.mean():+.2f}, std {zz.std():.2f}", fontsize=9)
            ax2.legend(fontsize=8)
    ax.set_xlabel("time since start [s]")
    _save(fig, path)


def plot_tdcp(res, path):
    """``tdcp.png`` (``[gnss] use_tdcp``): top, the TDCP rows' normalized residuals per
    satellite over time (accepted rows); bottom, the cycle slips per satellite: the
    receiver-side tests' (LLI, half-cycle, geometry-free, Doppler) and the rows the filter
    rejected (gate or slip screen), time since the start."""
    rec = res.forward
    fig = Figure(figsize=(10, 7))
    tt = rec.meas_idx * res.T
    r, v, acc = rec.innov[..., 2], rec.innov_var[..., 2], rec.accepted[..., 2]
    a = acc & np.isfinite(r)
    z = np.where(a, r / np.sqrt(np.where(a, v, 1.0)), np.nan)
    ax = fig.add_subplot(2, 1, 1)
    for m in range(z.shape[1]):
        if np.isfinite(z[:, m]).any():
            ax.plot(tt, z[:, m], ".", ms=2)
    ax.set_ylabel("TDCP residual\nnormalized")
    ax.set_title(f"TDCP rows: {int(a.sum())} used, {int((np.isfinite(r) & ~acc).sum())} rejected", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax)
    gi = (res.init_info or {}).get("gnss_input") or {}
    lst = (gi.get("slips") or {}).get("list", [])
    sats = list(res.sats)
    style = {"lli": ("tab:blue", "o"), "half-cycle": ("tab:purple", "s"), "gf": ("tab:green", "^"),
             "doppler": ("tab:orange", "v"), "filter": ("tab:red", "x")}
    seen = set()
    for sow, sat, tests in lst:
        if sat not in sats:
            continue
        for t_ in str(tests).split("+"):
            c, mk = style.get(t_, ("k", "."))
            ax2.plot(sow - res.sow0, sats.index(sat), mk, color=c, ms=4, label=None if t_ in seen else t_)
            seen.add(t_)
    kk, mm = np.nonzero(np.isfinite(r) & ~acc)
    if kk.size:
        c, mk = style["filter"]
        ax2.plot(tt[kk], mm, mk, color=c, ms=5, label="filter")
    ax2.set_yticks(range(len(sats)))
    ax2.set_yticklabels(sats, fontsize=6)
    ax2.set_xlabel("time since start [s]")
    ax2.set_ylabel("satellite")
    ax2.grid(True, alpha=0.3)
    if seen or kk.size:
        ax2.legend(fontsize=7, loc="upper right", ncol=5)
    _save(fig, path)


def plot_instrument(res, path):
    rec = res.forward
    L = rec.layout
    fig = Figure(figsize=(10, 6))
    tt = rec.meas_idx * res.T
    pidx = list(L.param_index)
    for row, (blk, unit, sc) in enumerate((("gyro_drift", "deg/h", 1 / DEG_PER_H), ("accel_bias", "mg", 1 / MG))):
        if blk not in L:
            continue
        sl = L.slices[blk]
        for c, ii in enumerate(range(sl.start, sl.stop)):
            ax = fig.add_subplot(2, 3, 3 * row + c + 1)
            p = pidx.index(ii)
            est = rec.ep_params[:, p] * sc
            sg = rec.ep_sigma[:, ii] * sc
            ax.plot(tt, est, lw=1, label="forward")
            ax.fill_between(tt, est - sg, est + sg, alpha=0.25)
            if res.smoothed is not None:
                ax.plot(res.smoothed.t, res.smoothed.params[:, p] * sc, "--", lw=1, label="smoothed")
            ax.set_title(f"{L.labels[ii]} [{unit}]", fontsize=9)
            ax.grid(True, alpha=0.3)
            if row == 0 and c == 0:
                ax.legend(fontsize=8)
    _save(fig, path)


def plot_attitude(res, path):
    from ..attitude import euler_from_dcm_nb
    from ..earth import dcm_en_ned, ecef_to_geodetic
    from ..process.geometry import _course
    rec = res.forward
    lat, lon, _ = ecef_to_geodetic(rec.r)
    C = np.swapaxes(dcm_en_ned(lat, lon), 1, 2) @ rec.C_nb
    r, p, y = euler_from_dcm_nb(C)
    crs, spd = _course(rec.v, rec.r)
    fig = Figure(figsize=(8, 6))
    for i, (a, name) in enumerate(((r, "roll"), (p, "pitch"), (y, "heading"))):
        ax = fig.add_subplot(3, 1, i + 1)
        ax.plot(rec.t, a / DEG, lw=1, label=name)
        if name == "heading":
            m = spd > 1.0
            ax.plot(rec.t[m], crs[m] / DEG, ".", ms=1.5, label="course (speed > 1 m/s)")
            ax.legend(fontsize=8)
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(True, alpha=0.3)
    ax.set_xlabel("time since start [s]")
    _save(fig, path)


def plot_outage_window(res, k, path):
    from ..process.outage import _err
    a, b = res.config.outage.all_windows()[k]
    tt = np.linspace(a - 2.0, b + 5.0, 300)
    fig = Figure(figsize=(7, 5))
    ax1, ax2 = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    for which, st in (("forward", "-"), ("smoothed", "--")):
        if which == "smoothed" and res.smoothed is None:
            continue
        d, _ = _err(res, which, tt, res.reference)
        ax1.plot(tt - a, np.hypot(d[:, 0], d[:, 1]), st, lw=1.2, label=which)
        ax2.plot(tt - a, d[:, 2], st, lw=1.2, label=which)
    for ax, lab in ((ax1, "horizontal error [m]"), (ax2, "vertical error [m]")):
        ax.axvspan(0.0, b - a, color="0.85", label="GNSS withheld")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    ax1.legend(fontsize=8)
    ax1.set_title(f"{res.config.name}: outage {k} [{a:.3f}, {b:.3f}] s of week")
    ax2.set_xlabel("time from the window start [s]")
    _save(fig, path)


def plot_outages(res, path):
    o = res.stats.get("outage", {})
    W = o.get("windows", [])
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    k = np.arange(len(W))
    ax.bar(k - 0.2, [w["forward_h_m"] for w in W], 0.4, label=f"forward (mean {o.get('forward_mean_h_m', 0):.2f} m)")
    if res.smoothed is not None:
        ax.bar(k + 0.2, [w["smoothed_h_m"] for w in W], 0.4,
               label=f"smoothed (mean {o.get('smoothed_mean_h_m', 0):.3f} m)")
    ax.set_xlabel("window")
    ax.set_ylabel("horizontal error at the window end [m]")
    ax.grid(True, alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    _save(fig, path)


def plot_all(res, out_dir) -> list[Path]:
    out = Path(out_dir)
    paths = []
    for name, fn in (("track.png", plot_track), ("spp_difference.png", plot_spp_difference),
                     ("innovations.png", plot_innovations), ("instrument.png", plot_instrument),
                     ("attitude.png", plot_attitude)):
        fn(res, out / name)
        paths.append(out / name)
    if res.forward.innov.shape[-1] == 3:     # TDCP rows: residuals and slips
        plot_tdcp(res, out / "tdcp.png")
        paths.append(out / "tdcp.png")
    if res.reference is not None and res.stats.get("outage", {}).get("windows"):
        for k in range(len(res.stats["outage"]["windows"])):
            plot_outage_window(res, k, out / f"outage_{k:02d}.png")
            paths.append(out / f"outage_{k:02d}.png")
        plot_outages(res, out / "outages.png")
        paths.append(out / "outages.png")
    return paths
