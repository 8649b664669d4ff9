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
wrong unit, data that cannot be processed...); 1 an internal failure.
"""
from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["app", "process_command"]

app = typer.Typer(add_completion=False, help="Real-data INS/GNSS processing (tight, or loose from raw GNSS or a .pos).")


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


def process_command(config: Path, out: Path, overwrite: bool = False) -> int:
    """Run a processing config and write OUTDIR; returns the exit code (messages on
    stderr / stdout through typer.echo)."""
    from ..gnss.errors import FormatError
    from ..io.errors import InputError
    from ..process import load_process_config, process, summary_text, write_outputs
    out = Path(out)
    try:
        if out.exists() and not overwrite:
            raise FileExistsError(f"{out}: output directory exists (use --overwrite)")
        cfg = load_process_config(config)
        res = process(cfg)
        files = write_outputs(res, out, overwrite=overwrite)
    except (InputError, FormatError, FileExistsError) as exc:
        typer.echo(f"error: {_one_line(exc)}", err=True)
        return 2
    except FileNotFoundError as exc:
        typer.echo(f"error: {exc.filename or ''}: file not found", err=True)
        return 2
    except (OSError, ValueError, KeyError, IndexError) as exc:
        # scipy / numpy errors on a malformed file land here: still an input problem
        typer.echo(f"error: {Path(str(config)).name}: {type(exc).__name__}: {_one_line(exc)}", err=True)
        return 2
    except Exception as exc:   # noqa: BLE001 - anything else is our failure, not the input's
        typer.echo(f"error: internal failure: {type(exc).__name__}: {_one_line(exc)}", err=True)
        return 1
    typer.echo(summary_text(res))
    typer.echo(f"wrote {out}: {', '.join(files)}")
    return 0


@app.command("process")
def process_cli(config: Path = typer.Argument(..., help="processing config (TOML)"),
                out: Path = typer.Option(..., "-o", "--out", help="output directory (must not exist)"),
                overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing OUTDIR")):
    """Process a recorded IMU log with raw GNSS (tight/loose) or an RTKLIB .pos (loose), RTS smoother."""
    code = process_command(config, out, overwrite)
    if code:
        raise typer.Exit(code=code)
