"""``deepnav acquire RECORDING --format FMT --fs HZ --fif HZ [--nav NAV --approx X,Y,Z
--time WEEK:SOW] -o OUT``: acquisition on IF samples and, with a navigation file, a
coarse-time (snapshot) fix from the code phases.

Writes into OUT (assembled in a temporary sibling, moved into place on success):

* ``acquisition.csv`` -- one row per searched PRN: ``prn``, ``doppler_hz`` (refined,
  received minus nominal IF), ``code_phase_chips`` (chip index of the received code at the
  first sample), ``cn0_dbhz`` (from the peak), ``metric`` (peak of the normalised
  non-coherent statistic), ``detected`` (metric above the threshold for the stated
  false-alarm probability), ``threshold``, ``stage`` ('plain' or 'aided' -- aided: a
  long search around the Doppler predicted from the approximate position and time);
* ``snapshot.json`` (with ``--nav``, ``--approx`` and ``--time``) -- the coarse-time fix:
  ``x_m, y_m, z_m`` (ECEF), ``lat_deg, lon_deg, h_m``, receiver time of the first sample
  (``week``, ``sow_s``), ``dt_s`` (solved minus given time), ``clock_m``, per-satellite
  ``residuals_m``, ``rms_m``, ``checked``, ``excluded`` (satellites left out by the
  residual check); and the common receiver clock drift seen in the Dopplers
  (``clock_drift_hz``). A solution that fails the residual check (>= 6 satellites, rms
  above 50 m even after excluding up to two) is not written; a 5-satellite fix (no
  redundancy) is written with ``checked: false``.

Bad input (unknown format, impossible rates, a size that does not fit the format)
prints one ``error:`` line and exits 2 with nothing written. When no satellite is
above the threshold, or fewer than five for a fix, it says so and writes no fix.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:                  # annotations only: numpy is imported by the command
    import numpy as np

__all__ = ["app", "run_acquire", "acquire_command"]

app = typer.Typer(add_completion=False, rich_markup_mode=None, help="Acquisition and coarse-time fix on IF sample files.")


def _vec3(text: str, name: str) -> np.ndarray:
    import numpy as np
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise ValueError(f"--{name}: expected X,Y,Z numbers, got {text!r}") from None
    if v.size != 3 or not np.all(np.isfinite(v)):
        raise ValueError(f"--{name}: expected three finite numbers X,Y,Z, got {text!r}")
    return v


def _time(text: str) -> tuple[int, float]:
    try:
        w, s = text.split(":")
        week, sow = int(w), float(s)
    except ValueError:
        raise ValueError(f"--time: expected WEEK:SOW, got {text!r}") from None
    if week < 0 or not 0.0 <= sow < 604800.0:
        raise ValueError(f"--time: week >= 0 and 0 <= SOW < 604800 required, got {text!r}")
    return week, sow


def run_acquire(recording: Path, fmt: str, fs: float, fif: float, out_dir: Path, nav_path=None,
                approx: str | None = None, time_tag: str | None = None, vel: str | None = None,
                signal: str = "gps_ca", coherent_ms: int = 1, noncoherent: int = 10,
                doppler_max_hz: float = 7000.0, p_fa: float = 1e-3, long_ms: int = 100,
                aided_window_hz: float = 1000.0, inverted: bool = False, grid_radius_m: float = 0.0,
                el_mask_deg: float = 0.0, force: bool = False) -> dict:
    """Library entry of the command; returns a summary dict (see the module docstring).
    OUT follows :func:`deepnav.io.atomic.atomic_output_dir` (``force``: replace a
    directory not written by deepnav)."""
    import numpy as np

    from ..io.atomic import atomic_output_dir, check_output_dir
    check_output_dir(out_dir, force)
    from .ranges import check_acquire_options
    check_acquire_options(fs, fif, doppler_max_hz, p_fa, el_mask_deg, aided_window_hz, grid_radius_m,
                          coherent_ms, noncoherent, long_ms)
    from ..signals.acquisition import BDS_B1I, GPS_CA, AcqConfig, acquire
    from ..signals.frontend import read_samples

    sig = {"gps_ca": GPS_CA, "bds_b1i": BDS_B1I}.get(signal)
    if sig is None:
        raise ValueError(f"--signal: one of gps_ca, bds_b1i; got {signal!r}")
    aiding = [nav_path, approx, time_tag]
    if any(a is not None for a in aiding) and not all(a is not None for a in aiding):
        raise ValueError("--nav, --approx and --time go together (all three for the snapshot fix)")
    r_a = _vec3(approx, "approx") if approx else None
    v_a = _vec3(vel, "vel") if vel else np.zeros(3)
    if r_a is not None and not 6.0e6 < np.linalg.norm(r_a) < 7.0e6:
        raise ValueError(f"--approx: |r| = {np.linalg.norm(r_a):.0f} m is not near the Earth's surface")
    week, sow = _time(time_tag) if time_tag else (None, None)
    nav = None
    if nav_path is not None:
        from ..gnss.rinex_nav import read_rinex_nav
        nav = read_rinex_nav(nav_path)
    rec = read_samples(recording, fmt, fs, fif, inverted=inverted)
    period_ms = sig.period_s * 1e3
    avail = int(rec.samples.size / (fs * sig.period_s * coherent_ms))
    if avail < noncoherent:
        raise ValueError(f"{Path(recording).name}: {noncoherent} x {coherent_ms * period_ms:g} ms needs"
                         f" {noncoherent * coherent_ms * period_ms:g} ms of samples; the recording has"
                         f" {rec.duration_s * 1e3:.1f} ms")
    cfg = AcqConfig(coherent_ms=coherent_ms, noncoherent=noncoherent, doppler_max_hz=doppler_max_hz,
                    p_fa=p_fa, signal=sig)
    res = acquire(rec, cfg)
    rows = [dict(r, stage="plain") for r in res.rows()]
    summary = dict(recording=Path(recording).name, format=fmt, fs_hz=fs, fif_hz=fif,
                   duration_s=rec.duration_s, plain_detected=int(res.detected.sum()))
    pred = None
    drift = None
    if nav is not None:
        from ..signals.snapshot import predict
        sats = [sig.sat_id(p) for p in res.prn]
        pred = predict(nav, sats, week, sow, r_a, v_a, sig.carrier_hz)
        det = res.detected & pred.valid
        if det.any():
            drift = float(np.median(res.doppler_hz[det] - pred.doppler_hz[det]))
        # aided long search for predicted-visible satellites the plain search missed
        n_long = min(long_ms // coherent_ms, avail)
        vis = pred.valid & (pred.el > np.deg2rad(el_mask_deg)) & ~res.detected
        for i in np.flatnonzero(vis):
            centre = pred.doppler_hz[i] + (drift if drift is not None else 0.0)
            c2 = AcqConfig(coherent_ms=coherent_ms, noncoherent=n_long, doppler_max_hz=aided_window_hz,
                           doppler_center_hz=centre, p_fa=p_fa, prns=(int(res.prn[i]),), signal=sig)
            r2 = acquire(rec, c2)
            row = next(r2.rows())
            rows[i] = dict(row, stage="aided")
        for i, row in enumerate(rows):
            row["predicted_doppler_hz"] = float(pred.doppler_hz[i]) if pred.valid[i] else float("nan")
            row["elevation_deg"] = float(np.rad2deg(pred.el[i])) if pred.valid[i] else float("nan")
    detected = [r for r in rows if r["detected"]]
    summary["detected"] = len(detected)
    summary["detected_prns"] = [r["prn"] for r in detected]
    fix = None
    if nav is not None and len(detected) >= 5:
        from ..signals.snapshot import coarse_time_fix
        ids = [sig.sat_id(r["prn"]) for r in detected]
        fix = coarse_time_fix(nav, ids, [r["code_phase_chips"] for r in detected], week, sow, r_a,
                              sig.chip_rate, sig.code_len, grid_radius_m=grid_radius_m)
    with atomic_output_dir(out_dir, force=force) as tmp:
        cols = ["prn", "doppler_hz", "code_phase_chips", "cn0_dbhz", "metric", "detected", "threshold", "stage"]
        if pred is not None:
            cols += ["predicted_doppler_hz", "elevation_deg"]
        with open(tmp / "acquisition.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for r in rows:
                w.writerow([r[c] if not isinstance(r[c], float) else f"{r[c]:.4f}" for c in cols])
        consistent = fix is not None and np.all(np.isfinite(fix.r_e)) and (fix.checked or fix.n_used == 5)
        if fix is not None and not consistent:
            summary["fix_rejected"] = dict(rms_m=float(fix.rms_m), n_used=int(fix.n_used))
        if consistent:
            from ..earth import ecef_to_geodetic
            lat, lon, h = ecef_to_geodetic(fix.r_e)
            snap = dict(x_m=fix.r_e[0], y_m=fix.r_e[1], z_m=fix.r_e[2], lat_deg=np.rad2deg(lat),
                        lon_deg=np.rad2deg(lon), h_m=h, week=fix.week, sow_s=fix.sow, dt_s=fix.dt_s,
                        clock_m=fix.clock_m, rms_m=fix.rms_m, checked=fix.checked, n_used=fix.n_used,
                        sats=fix.sats, residuals_m=[float(x) for x in fix.residuals_m],
                        clock_drift_hz=drift, approx_offset_m=float(np.linalg.norm(fix.r_e - r_a)),
                        excluded=fix.info.get("excluded", []))
            (tmp / "snapshot.json").write_text(json.dumps(snap, indent=2, default=float) + "\n")
            summary["fix"] = snap
    summary["clock_drift_hz"] = drift
    return summary


@app.callback(invoke_without_command=True, no_args_is_help=True,
              context_settings={"allow_interspersed_args": True})
def acquire_command(
    recording: Path = typer.Argument(..., help="IF / baseband sample file"),
    fmt: str = typer.Option(..., "--format", help="sample format (sxnsr2, int8, int8iq, int16, int16iq,"
                            " int4, int4iq, int2, int2iq, sign1, sign1iq, uint8)"),
    fs: float = typer.Option(..., "--fs", help="sampling rate [Hz]"),
    fif: float = typer.Option(..., "--fif", help="intermediate frequency [Hz] (0 for baseband I/Q)"),
    out: Path = typer.Option(..., "-o", "--out", help="output directory"),
    nav: Path = typer.Option(None, "--nav", help="RINEX navigation file (for aided search and the fix)"),
    approx: str = typer.Option(None, "--approx", help="approximate ECEF position X,Y,Z [m]"),
    time_tag: str = typer.Option(None, "--time", help="approximate GPS time of the first sample WEEK:SOW"),
    vel: str = typer.Option(None, "--vel", help="approximate ECEF velocity VX,VY,VZ [m/s] (Doppler prediction)"),
    signal: str = typer.Option("gps_ca", "--signal", help="gps_ca or bds_b1i"),
    coherent_ms: int = typer.Option(1, "--coherent", help="coherent integration, code periods"),
    noncoherent: int = typer.Option(10, "--noncoherent", help="non-coherent blocks (plain search)"),
    doppler_max: float = typer.Option(7000.0, "--doppler-max", help="Doppler search half-range [Hz]"),
    p_fa: float = typer.Option(1e-3, "--pfa", help="false-alarm probability of one PRN's search"),
    long_ms: int = typer.Option(100, "--long-ms", help="non-coherent span of the aided search [code periods]"),
    inverted: bool = typer.Option(False, "--inverted", help="spectrally inverted front end"),
    grid_radius: float = typer.Option(0.0, "--grid-radius", help="snapshot: also start from a grid out to"
                                      " this radius around --approx [m] (far approximate positions)"),
    force: bool = typer.Option(False, "--force", help="replace OUT even if it holds files not written by deepnav"),
) -> None:
    """Acquire satellites in a recording; with --nav/--approx/--time also a snapshot fix."""
    from ..gnss.errors import FormatError
    from ..io.errors import InputError
    try:
        s = run_acquire(recording, fmt, fs, fif, out, nav, approx, time_tag, vel, signal, coherent_ms,
                        noncoherent, doppler_max, p_fa, long_ms, inverted=inverted,
                        grid_radius_m=grid_radius, force=force)
    except (FormatError, InputError, OSError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, OSError) and exc.filename:
            msg = f"{exc.filename}: {exc.strerror}"
        typer.echo(f"error: {msg}", err=True)
        raise typer.Exit(code=2)
    if s["detected"] == 0:
        typer.echo(f"{s['recording']}: no satellite found above threshold (format {fmt}, fs {fs:g} Hz,"
                   f" fif {fif:g} Hz); wrote {out}/acquisition.csv, no fix")
        return
    lines = [f"{s['recording']}: {s['detected']} satellites detected ({s['plain_detected']} by the plain"
             f" search): PRN {' '.join(str(p) for p in s['detected_prns'])}"]
    if s.get("clock_drift_hz") is not None:
        lines.append(f"common Doppler offset vs prediction (receiver clock drift): {s['clock_drift_hz']:+.1f} Hz")
    if "fix" in s:
        fx = s["fix"]
        lines.append(f"snapshot fix: {fx['lat_deg']:.6f} {fx['lon_deg']:.6f} {fx['h_m']:.1f} m, time"
                     f" {fx['week']}:{fx['sow_s']:.4f} (dt {fx['dt_s']:+.4f} s), residual rms {fx['rms_m']:.1f} m"
                     f"{'' if fx['checked'] else ' (NOT checked: no redundancy or large residuals)'}")
    elif "fix_rejected" in s:
        fr = s["fix_rejected"]
        lines.append(f"no snapshot fix: no consistent solution from {fr['n_used']} satellites (residual rms"
                     f" {fr['rms_m']:.0f} m; approximate position or time too far off? try --grid-radius)")
    elif nav is not None:
        lines.append("no snapshot fix (fewer than 5 satellites detected)")
    lines.append(f"wrote {out}/acquisition.csv{', snapshot.json' if 'fix' in s else ''}")
    typer.echo("\n".join(lines))
