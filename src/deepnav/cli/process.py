"""``deepnav process CONFIG.toml -o OUTDIR``: real-data INS/GNSS post-processing.

Reads the IMU log and the GNSS data named in CONFIG (see
``examples/process_psins_vehicle.toml`` and ``docs/processing.md``), runs the tight (or
loose) ECEF filter, the RTS smoother, the comparisons, and writes into OUTDIR
atomically (a temporary sibling directory moved into place at the end; nothing is
left behind on failure): ``solution.parquet``, ``smoothed.parquet``,
``innovations.parquet``, ``spp_comparison.parquet``, ``solution.pos`` / ``smoothed.pos``
(RTKLIB), ``summary.json``, ``config.toml`` and PNG figures (with ``[outage]`` windows
and a reference: one figure per window). A short summary goes to stdout. Inputs: raw
GNSS (RINEX, PSINS) for tight or loose coupling, or an RTKLIB ``.pos`` for loose
coupling (``examples/process_drive_0708.toml``).

Exit codes: 0 success; 2 bad input (one line on stderr naming file, line and field:
missing or truncated file, wrong column count, text in a numeric field, unknown key,
wrong unit, a navigation file of another day, data that cannot be processed...); 3
completed with a loud warning (outputs written, ``summary.json`` ``warnings``): the
filter accepted none of the GNSS measurements (an inertial-only solution), or the
solution holds NaN/inf; 130 interrupted; 1 an internal failure.
"""
from __future__ import annotations

import os
from pathlib import Path

import typer

__all__ = ["app", "process_command"]

app = typer.Typer(add_completion=False, rich_markup_mode=None, help="Real-data INS/GNSS processing (tight, or loose from raw GNSS or a .pos).")


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


def process_warnings(res) -> list[str]:
    """The loud warnings of a completed run (exit code 3): no GNSS measurement accepted by
    the filter (every one rejected by the gate, or none reached it), a non-finite
    forward or smoothed solution, the never-worse-than-SPP check violated, or a filter
    still inconsistent after the noise adaptation. Each names the config file."""
    from .common import nonfinite_note
    s, name = res.stats, Path(str(res.config.source)).name
    w = []
    kinds = [k for k in ("pr", "prr") if isinstance(s.get(f"innov_{k}"), dict)]
    acc = sum(int(s[f"innov_{k}"].get("n") or 0) for k in kinds)
    rej = sum(int(s[f"innov_{k}"].get("rejected") or 0) for k in kinds)
    if kinds and acc == 0:
        why = (f"all {rej} rejected by the innovation gate ([filter] gate = {res.config.filter.gate:g})"
               if rej else "none reached the filter")
        n_re = int(((s.get("init") or {}).get("integrity") or {}).get("n_reinit") or 0)
        what = (f"inertial only between {n_re} re-initialisation(s) from single-point fixes" if n_re
                else "inertial only, not GNSS-aided")
        w.append(f"{name}: the filter accepted no GNSS measurement ({why}): the solution is {what}")
    inv = s.get("spp_invariant") or {}
    if inv.get("ok") is False:
        v = inv.get("filter_rms_m") if inv.get("mode") == "reference" else inv.get("filter_minus_spp_rms_m")
        w.append(f"{name}: never-worse-than-SPP VIOLATED: "
                 + (f"filter {v:.2f} m vs SPP {inv['spp_rms_m']:.2f} m 3-D rms against the reference"
                    if inv.get("mode") == "reference" else
                    f"filter - SPP {v:.2f} m 3-D rms vs bound {inv.get('bound', float('nan')):.2f} m")
                 + "; the integrated solution is worse than GNSS alone (see summary.txt)")
    na = (s.get("init") or {}).get("noise_adaptation") or {}
    if na.get("overridden") and na.get("consistent") is not False:
        w.append(f"{name}: the noise adaptation scaled the GNSS sigmas the config wrote itself (x1-5 per system "
                 f"and kind): check them (they were too tight for these data), or set [filter] adapt_noise = false")
    if na.get("consistent") is False:
        w.append(f"{name}: the filter is still inconsistent with the noise at its bounds (measurement sigmas x5, "
                 f"bias instability x{na.get('bi_factor', 1):g}, IMU white noise x{na.get('white_factor', 1):g}): the "
                 f"result is not trustworthy; check the IMU units, axes, mounting, grade, time offset, the time-tag "
                 f"file and the lever arm")
    for key, val in (s.get("init") or {}).items():
        if key.startswith("loud_"):               # a user setting overridden (process.init)
            w.append(f"{name}: {val}")
    rec = res.forward
    bad = nonfinite_note(rec.t, rec.r, rec.v, rec.C_nb)
    if bad:
        w.append(f"{name}: forward solution (solution.parquet): {bad}")
    if res.smoothed is not None:
        sm = res.smoothed
        bad = nonfinite_note(sm.t, sm.r, sm.v)
        if bad:
            w.append(f"{name}: smoothed solution (smoothed.parquet): {bad}")
    return w


def process_command(config: Path, out: Path, overwrite: bool = False, force: bool = False) -> int:
    """Run a processing config and write OUTDIR; returns the exit code (messages on
    stderr / stdout through typer.echo). OUTDIR follows
    :func:`deepnav.io.atomic.atomic_output_dir`: replaced only if empty or written by
    deepnav, unless ``force`` (``overwrite`` is the old name of ``force``)."""
    from ..gnss.errors import FormatError
    from ..io.atomic import MARKER, atomic_output_dir, check_output_dir
    from ..io.errors import InputError
    from ..process import load_process_config, process, summary_text, write_outputs
    out = Path(out)
    force = bool(force or overwrite)
    try:
        check_output_dir(out, force)
        cfg = load_process_config(config)
        res = process(cfg)
        warns = process_warnings(res)
        if warns:
            res.stats["warnings"] = warns          # summary.json is marked too
        with atomic_output_dir(out, force=force) as tmp:     # the policy (and --force) applies here
            files = [f for f in write_outputs(res, tmp / "out") if f != MARKER]
            for f in os.listdir(tmp / "out"):
                os.replace(tmp / "out" / f, tmp / f)
            os.rmdir(tmp / "out")
    except KeyboardInterrupt:
        typer.echo("error: interrupted (nothing written)", err=True)
        return 130
    except MemoryError:
        typer.echo(f"error: {Path(str(config)).name}: out of memory: the data are too large for this machine",
                   err=True)
        return 2
    except (InputError, FormatError, FileExistsError) as exc:
        typer.echo(f"error: {_one_line(exc)}", err=True)
        return 2
    except FileNotFoundError as exc:
        typer.echo(f"error: {exc.filename or ''}: file not found", err=True)
        return 2
    except (OSError, ValueError, KeyError, IndexError) as exc:
        # scipy / numpy errors on a malformed file land here: still an input problem
        # (the message, never the exception type: the file at fault names itself in it)
        typer.echo(f"error: {Path(str(config)).name}: {_one_line(exc)}", err=True)
        return 2
    except Exception as exc:   # noqa: BLE001 - anything else is our failure, not the input's
        typer.echo(f"error: internal failure: {type(exc).__name__}: {_one_line(exc)}", err=True)
        return 1
    typer.echo(summary_text(res))
    typer.echo(f"wrote {out}: {', '.join(files)}")
    from .common import print_warnings
    return print_warnings(warns)            # 3 after a loud warning, else 0


@app.command("process")
def process_cli(config: Path = typer.Argument(..., help="processing config (TOML)"),
                out: Path = typer.Option(..., "-o", "--out", help="output directory (created, or replaced if "
                                         "empty or written by deepnav)"),
                force: bool = typer.Option(False, "--force", "--overwrite",
                                           help="replace OUTDIR even if it holds files not written by deepnav")):
    """Process a recorded IMU log with raw GNSS (tight/loose) or an RTKLIB .pos (loose), RTS smoother."""
    import warnings

    def _one_line(message, category, filename, lineno, file=None, line=None):
        # a data warning (an ephemeris record screened out, an IMU sample bridged) is one
        # stderr line, as in `deepnav spp`, not Python's two-line form
        typer.echo(f"warning: {' '.join(str(message).split())}", err=True)

    with warnings.catch_warnings():
        warnings.showwarning = _one_line
        code = process_command(config, out, force=force)
    if code:
        raise typer.Exit(code=code)
