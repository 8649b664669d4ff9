"""The body of ``deepnav spp`` without the command-line framework (issue 22): reading,
solving and writing (:func:`run_spp`), and :func:`spp_main`, the command's whole run from
parsed options to the exit code (0 ok, 2 bad input with one ``error:`` line, 3 finished
with ``WARNING:`` lines). :mod:`deepnav.cli.spp` (typer) and the start-up path of
:mod:`deepnav.cli.entry` (argparse, no typer import) both call :func:`spp_main`, so the
outputs, messages and exit codes are the same on both. The command's documentation:
:mod:`deepnav.cli.spp`."""
from __future__ import annotations

import csv
import os
import sys
import time
from pathlib import Path

from ._plain import EXIT_INPUT, print_warnings_plain, reuse_freed_memory

__all__ = ["run_spp", "load_inputs", "spp_main"]


def _is_ubx(path: Path) -> bool:
    if str(path).lower().endswith(".ubx"):
        return True
    try:
        with open(path, "rb") as f:
            return f.read(2) == b"\xb5\x62"
    except OSError:
        return False


def _warn_damaged_ubx(path: Path, st: dict) -> None:
    """One warning when the reader skipped damaged UBX frames (bad checksum, malformed, a
    truncated last frame): the epochs in those frames are lost, which the epoch count
    alone ("30/30 epochs solved") does not show."""
    import warnings
    bad, mal, tail = (int(st.get(k) or 0) for k in ("bad_checksum", "malformed", "truncated_tail_bytes"))
    if not (bad or mal or tail):
        return
    parts = []
    if bad:
        first = st.get("first_bad_offset")
        parts.append(f"{bad} frame(s) with a bad checksum skipped"
                     + (f" (first at byte {first})" if first is not None else ""))
    if mal:
        parts.append(f"{mal} malformed message(s) skipped")
    if tail:
        parts.append(f"the file ends inside a frame ({tail} bytes)")
    n_rawx = (st.get("messages") or {}).get("RXM-RAWX")
    kept = f"; {n_rawx} RXM-RAWX epoch(s) kept" if n_rawx is not None else ""
    warnings.warn(f"{os.path.basename(str(path))}: damaged UBX log: {', '.join(parts)}{kept}",
                  stacklevel=2)


def load_inputs(obs_path: Path, nav_path: Path | None):
    """(ObsData, NavigationData, std dict or None, NAV-PVT dict or None)."""
    from ..gnss.rinex_nav import read_rinex_nav
    from ..gnss.rinex_obs import read_rinex_obs
    if _is_ubx(obs_path):
        try:
            from ..gnss.ubx import read_ubx
        except ImportError:
            raise ValueError(f"{os.path.basename(str(obs_path))}: u-blox input needs "
                             f"deepnav.gnss.ubx, which is not available") from None
        log = read_ubx(obs_path)
        _warn_damaged_ubx(obs_path, getattr(log, "stats", None) or {})
        nav = read_rinex_nav(nav_path) if nav_path is not None else log.nav
        return log.obs, nav, getattr(log, "std", None), getattr(log, "pvt", None)
    obs = read_rinex_obs(obs_path)   # first: a navigation file given alone is named as such
    if nav_path is None:
        raise ValueError(f"{os.path.basename(str(obs_path))}: a RINEX observation file needs "
                         f"a navigation file (NAV argument)")
    return obs, read_rinex_nav(nav_path), None, None


def run_spp(obs_path: Path, nav_path: Path | None, out_dir: Path, el_mask_deg: float = 10.0,
            raim: bool = True, p_fa: float = 1e-3, systems: str = "GEC", freq: str = "auto",
            plots: bool = True, force: bool = False, dcb_path: Path | None = None,
            smooth_epochs: int = 0) -> dict:
    """Library entry of the command: compute and write the outputs; returns a summary
    dict. ``dcb_path``: a CODE P1-C1 DCB file applied to GPS C/A code
    (:mod:`deepnav.gnss.dcb`). ``smooth_epochs`` > 0: Hatch carrier smoothing of the
    ionosphere-free code over that many epochs (:mod:`deepnav.gnss.smoothing`). Raises FormatError / InputError / OSError / ValueError on bad input (nothing
    written). OUTDIR follows :func:`deepnav.io.atomic.atomic_output_dir` (replaced only
    if empty or written by deepnav, unless ``force``)."""
    import numpy as np

    from ..constants import DEG
    from ..earth import dcm_en_enu, ecef_to_geodetic
    from ..gnss.spp import SppConfig, solve_spp_obs
    from ..io.atomic import atomic_output_dir, check_output_dir
    from ..io.parquet_lite import write_table
    from ..io.pos_writer import Q_SINGLE, write_pos
    t_start = time.perf_counter()
    check_output_dir(out_dir, force)
    from .ranges import check_spp_options
    check_spp_options(el_mask_deg, p_fa)
    from ..gnss.freq_policy import FREQ_CHOICES, resolve_freq
    if freq not in FREQ_CHOICES:
        raise ValueError(f"--freq must be 'auto', 'single' or 'dual', got {freq!r}")
    bad = set(systems) - set("GEC")
    if not systems or bad:
        raise ValueError(f"--systems: letters of G, E, C expected, got {systems!r}")
    if not 0 <= int(smooth_epochs) <= 10000:
        raise ValueError(f"--smooth: expected 0 (off) to 10000 epochs, got {smooth_epochs}")
    if smooth_epochs and freq == "single":
        raise ValueError("--smooth smooths the ionosphere-free code: it needs --freq auto or dual")
    dcb = None
    if dcb_path is not None:
        from ..gnss.dcb import read_code_dcb
        dcb = read_code_dcb(dcb_path)
    obs, nav, std, pvt = load_inputs(obs_path, nav_path)
    if obs.n_epochs == 0:
        raise ValueError(f"{os.path.basename(str(obs_path))}: no observation epochs")
    from ..gnss.nav_plausibility import check_coverage
    check_coverage(nav, obs.week, obs.sow, nav_path or obs_path, obs_path)
    fc = resolve_freq(freq, obs, nav, systems, dcb=dcb is not None, smoothing=bool(smooth_epochs), std=std)
    cfg = SppConfig(el_mask=el_mask_deg * DEG, raim=raim, p_fa=p_fa, systems=systems,
                    iono_free=fc.dual, smooth_epochs=int(smooth_epochs))
    sol = solve_spp_obs(obs, nav, cfg, std=std, dcb=dcb)
    if not sol.valid.any():
        raise ValueError(f"{os.path.basename(str(obs_path))}: no epoch solved (0 of {obs.n_epochs}: "
                         f"no measurement accepted)")

    lat, lon, h = ecef_to_geodetic(sol.r_e)
    cols = {
        "week": sol.week, "sow_s": sol.sow,
        "x_m": sol.r_e[:, 0], "y_m": sol.r_e[:, 1], "z_m": sol.r_e[:, 2],
        "lat_deg": np.rad2deg(lat), "lon_deg": np.rad2deg(lon), "h_m": h, "clk_m": sol.clk_m,
        "vx_m_s": sol.v_e[:, 0], "vy_m_s": sol.v_e[:, 1], "vz_m_s": sol.v_e[:, 2],
        "clk_drift_m_s": sol.clk_drift_m_s, "n_used": sol.n_used,
        "gdop": sol.gdop, "pdop": sol.pdop, "hdop": sol.hdop, "vdop": sol.vdop, "tdop": sol.tdop,
        "sse": sol.sse, "threshold": sol.threshold, "raim": sol.raim,
        "excluded": _excluded_ids(sol.sats, sol.excluded),
    }
    for k, v in sol.clk_sys_m.items():
        cols[f"clk_{k}_m"] = v
    ref = np.asarray(obs.approx_pos_e, dtype=float)
    has_ref = bool(np.all(np.isfinite(ref)) and np.linalg.norm(ref) > 1e6)
    summary = {"epochs": obs.n_epochs, "solutions": int(sol.valid.sum()),
               "raim_counts": {k: int(np.sum(sol.raim == v)) for k, v in
                               (("ok", 0), ("excluded", 1), ("fail", 2), ("untested", 3),
                                ("none", 4))}}
    if has_ref:
        la, lo, _ = ecef_to_geodetic(ref)
        enu = (sol.r_e - ref) @ dcm_en_enu(la, lo)
        cols.update(de_m=enu[:, 0], dn_m=enu[:, 1], du_m=enu[:, 2])
        ok = sol.valid
        summary["rms3d_vs_header_m"] = float(np.sqrt(np.mean(np.sum(enu[ok] ** 2, axis=1)))) if ok.any() else float("nan")
        summary["mean_enu_m"] = [float(v) for v in np.nanmean(enu[ok], axis=0)] if ok.any() else []
    summary["mean_pdop"] = float(np.nanmean(sol.pdop)) if sol.valid.any() else float("nan")
    from ._plain import nonfinite_note
    v = sol.valid
    bad = nonfinite_note(sol.sow[v], sol.r_e[v], sol.clk_m[v])
    # a solved epoch with NaN/inf coordinates: written, but exit 3 with a loud WARNING
    summary["warnings"] = [f"{os.path.basename(str(obs_path))}: solved epochs (spp.parquet): {bad} "
                           f"(GPS seconds of week)"] if bad else []
    summary["freq"] = {"used": fc.name, "requested": freq, "reason": fc.reason}
    summary["iono"] = sol.meta.get("iono", {})
    summary["signals"] = sol.meta.get("signals", {})
    if dcb is not None:
        t0 = obs.times()[0].to_datetime()
        if dcb.year is not None and (t0.year, t0.month) != (dcb.year, dcb.month):
            import warnings
            warnings.warn(f"{os.path.basename(str(dcb_path))}: DCB solution of "
                          f"{dcb.year}-{dcb.month:02d}, observations of {t0:%Y-%m}", stacklevel=2)
        summary["dcb"] = dict(sol.meta["dcb"], file=os.path.basename(str(dcb_path)),
                              month=(dcb.year, dcb.month))
    if "smoothing" in sol.meta:
        summary["smoothing"] = dict(sol.meta["smoothing"])
    if pvt is not None and len(pvt.get("sow", ())):
        summary["vs_pvt"] = _vs_pvt(sol, pvt)
        if "enu" in summary["vs_pvt"]:
            enu = summary["vs_pvt"].pop("enu")
            cols.update(pvt_de_m=enu[:, 0], pvt_dn_m=enu[:, 1], pvt_du_m=enu[:, 2])

    out_dir = Path(out_dir)
    with atomic_output_dir(out_dir, force=force) as tmp:
        # the table written without pyarrow (its import alone took longer than the solution)
        write_table(tmp / "spp.parquet", cols)
        has_v = bool(np.isfinite(sol.v_e).any())
        write_pos(tmp / "spp.pos", sol.week, sol.sow, sol.r_e, q=Q_SINGLE, ns=sol.n_used,
                  cov_e=sol.cov_x[:, :3, :3], v_e=sol.v_e if has_v else None,
                  cov_v=sol.cov_v[:, :3, :3] if has_v else None,
                  header_lines=[f"inp file  : {obs_path}", f"inp file  : {nav_path or obs_path}",
                                "pos mode  : single (deepnav spp, WLS + RAIM)",
                                f"elev mask : {el_mask_deg:.1f} deg",
                                f"navi sys  : {sol.meta.get('systems', systems)}",
                                "ionos opt : " + "; ".join(f"{k}: {v}" for k, v in
                                                           summary["iono"].items())])
        with open(tmp / "residuals.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["sat", "n_used", "mean_m", "std_m", "rms_m", "max_abs_m", "n_excluded"])
            for j, s in enumerate(sol.sats):
                r = sol.residual_m[:, j]
                r = r[np.isfinite(r)]
                nex = int(sol.excluded[:, j].sum())
                if r.size == 0 and nex == 0:
                    continue
                stats = (np.mean(r), np.std(r), np.sqrt(np.mean(r * r)), np.max(np.abs(r))) if r.size \
                    else (np.nan,) * 4
                w.writerow([s, r.size] + [f"{v:.4f}" for v in stats] + [nex])
        t_rel = sol.sow - sol.sow[0]
        if plots:
            from ..plots.svg import dop_svg, skyplot_svg  # SVG without matplotlib: ~20 ms
            skyplot_svg(tmp / "skyplot.svg", sol.az, sol.el, sol.sats,
                        title=f"Sky plot {obs.marker or os.path.basename(str(obs_path))}",
                        el_mask_rad=cfg.el_mask)
            dop_svg(tmp / "dop.svg", t_rel, {"GDOP": sol.gdop, "PDOP": sol.pdop,
                                             "HDOP": sol.hdop, "VDOP": sol.vdop,
                                             "TDOP": sol.tdop}, n_sats=sol.n_used,
                    t_label=f"time since first epoch [s] (GPS week {sol.week[0]})")
    summary["seconds"] = time.perf_counter() - t_start
    return summary


def _excluded_ids(sats, excluded) -> list[str]:
    """Per epoch the ids RAIM excluded, space separated ('' for none)."""
    import numpy as np
    out = [""] * len(excluded)
    for e in np.flatnonzero(excluded.any(axis=1)).tolist():
        out[e] = " ".join(s for s, x in zip(sats, excluded[e].tolist()) if x)
    return out


def _vs_pvt(sol, pvt: dict) -> dict:
    """Solution minus the receiver's NAV-PVT fix at the same time tags (local ENU of
    the PVT position): 3-D, horizontal and vertical rms over epochs with both."""
    import numpy as np

    from ..constants import SECONDS_PER_WEEK
    from ..earth import dcm_en_enu, ecef_to_geodetic
    t_p = (np.asarray(pvt["week"]) - sol.week[0]) * float(SECONDS_PER_WEEK) + np.asarray(pvt["sow"], float)
    r_p = np.asarray(pvt["r_e"], float)
    good = np.all(np.isfinite(r_p), 1)
    if "fix_type" in pvt:
        good &= np.asarray(pvt["fix_type"]) >= 3
    i = np.searchsorted(t_p, sol.sow)
    i = np.clip(i, 0, len(t_p) - 1)
    j = np.clip(i - 1, 0, len(t_p) - 1)
    k = np.where(np.abs(t_p[j] - sol.sow) < np.abs(t_p[i] - sol.sow), j, i)
    match = (np.abs(t_p[k] - sol.sow) < 0.02) & good[k] & sol.valid
    enu = np.full((len(sol.sow), 3), np.nan)
    if not match.any():
        return {"epochs": 0}
    lat, lon, _ = ecef_to_geodetic(r_p[k[match]])
    enu[match] = np.einsum("nji,nj->ni", dcm_en_enu(lat, lon), sol.r_e[match] - r_p[k[match]])
    e = enu[match]
    c = e - e.mean(0)
    return {"epochs": int(match.sum()), "rms3d_m": float(np.sqrt(np.mean(np.sum(e * e, 1)))),
            "rms_h_m": float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2))),
            "rms_v_m": float(np.sqrt(np.mean(e[:, 2] ** 2))),
            "mean_enu_m": [float(v) for v in e.mean(0)],
            "std_h_m": float(np.sqrt(np.mean(c[:, 0] ** 2 + c[:, 1] ** 2))),
            "std_v_m": float(np.sqrt(np.mean(c[:, 2] ** 2))), "enu": enu}


def spp_main(obs: Path, nav: Path | None, out: Path, el_mask_deg: float = 10.0, raim: bool = True,
             p_fa: float = 1e-3, systems: str = "GEC", freq: str = "auto", plots: bool = True,
             force: bool = False, dcb: Path | None = None, smooth: int = 0) -> int:
    """``deepnav spp`` from parsed options (see :mod:`deepnav.cli.spp`): run, print the
    summary on stdout, the warnings and errors on stderr; returns the exit code."""
    import warnings

    from ..gnss.errors import FormatError
    from ..io.errors import InputError

    def _one_line(message, category, filename, lineno, file=None, line=None):
        # a data warning (e.g. an ephemeris record screened out) is one stderr line, not
        # Python's two-line form with the source path and code
        print(f"warning: {' '.join(str(message).split())}", file=sys.stderr, flush=True)

    reuse_freed_memory()             # glibc: freed arrays reused, not page-faulted again
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line
            s = run_spp(obs, nav, out, el_mask_deg, raim, p_fa, systems.upper(), freq, plots, force,
                        dcb_path=dcb, smooth_epochs=smooth)
    except (FormatError, InputError, OSError, ValueError) as exc:
        msg = str(exc)
        if isinstance(exc, OSError) and exc.filename:
            msg = f"{os.path.basename(str(exc.filename))}: {exc.strerror}"
        print(f"error: {' '.join(msg.split())}", file=sys.stderr, flush=True)
        return EXIT_INPUT
    rc = s["raim_counts"]
    lines = [f"SPP {obs.name}: {s['solutions']}/{s['epochs']} epochs solved, mean PDOP {s['mean_pdop']:.2f}",
             f"RAIM: {rc['ok']} ok, {rc['excluded']} with exclusion, {rc['fail']} failed, "
             f"{rc['untested']} untested, {rc['none']} without solution",
             f"frequency: {s['freq']['used']} ({s['freq']['requested']}: {s['freq']['reason']})"]
    for k, v in s["iono"].items():
        n = s["signals"].get(k, {})
        lines.append(f"ionosphere {k}: {v} ({n.get('dual', 0)} dual-, {n.get('single', 0)} "
                     f"single-frequency measurements)")
    if "dcb" in s:
        d = s["dcb"]
        lines.append(f"P1-C1 DCB {d['file']}: {len(d['applied'])} GPS satellites corrected"
                     + (f"; not in the table (left as C1): {' '.join(d['missing'])}"
                        if d["missing"] else ""))
    if "smoothing" in s:
        m = s["smoothing"]
        lines.append(f"carrier smoothing: {m['epochs']} epochs, {m['dual_cells']} ionosphere-free "
                     f"measurements, mean smoothing length {m['mean_length']:.1f} epochs")
    if "rms3d_vs_header_m" in s:
        e, n, u = s["mean_enu_m"] or (float("nan"),) * 3
        lines.append(f"vs header position: 3-D rms {s['rms3d_vs_header_m']:.3f} m, "
                     f"mean E/N/U {e:+.3f} {n:+.3f} {u:+.3f} m")
    if s.get("vs_pvt", {}).get("epochs"):
        p = s["vs_pvt"]
        e, n, u = p["mean_enu_m"]
        lines.append(f"vs receiver NAV-PVT ({p['epochs']} epochs): 3-D rms {p['rms3d_m']:.3f} m, "
                     f"horizontal {p['rms_h_m']:.3f} m, vertical {p['rms_v_m']:.3f} m; mean "
                     f"E/N/U {e:+.2f} {n:+.2f} {u:+.2f} m, scatter about it horizontal "
                     f"{p['std_h_m']:.2f} m, vertical {p['std_v_m']:.2f} m")
    names = "spp.parquet, spp.pos, residuals.csv" + (", skyplot.svg, dop.svg" if plots else "")
    lines.append(f"wrote {out}/{names} ({s['seconds']:.2f} s)")
    print("\n".join(lines), flush=True)
    return print_warnings_plain(s.get("warnings", ()))

