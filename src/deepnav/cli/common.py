"""Helpers shared by the CLI modules (:mod:`deepnav.cli.main` and the sub-apps): a rich
progress bar on stderr, an atomic JSON writer, the literal consoles and the typer group
class that turns click usage errors into one ``error:`` line. Imports nothing from the CLI
modules, so sub-apps use it without importing :mod:`deepnav.cli.main` (no import circle)."""
from __future__ import annotations

import json
import sys

import typer
from typer.core import TyperGroup

__all__ = ["err_console", "out_console", "literal_console", "progress", "write_json", "OneLineErrors", "usage_error_line"]


def literal_console(**kw):
    """A rich Console that prints text literally: no markup (``[gnss]``, ``run[1].toml``
    stay as written) and no highlighting (no colour codes inserted into numbers/paths)."""
    from rich.console import Console
    return Console(markup=False, highlight=False, **kw)


class _LazyConsole:
    """A :func:`literal_console` made on first use: importing rich (~0.1 s) is left to the
    commands that print with it, so ``deepnav --help`` and usage errors do not pay it."""

    def __init__(self, make):
        self._make, self._console = make, None

    def real(self):
        if self._console is None:
            self._console = self._make()
        return self._console

    def __getattr__(self, name):
        return getattr(self.real(), name)


def _out():
    from rich.console import Console
    return literal_console(width=max(Console().width, 110))


err_console = _LazyConsole(lambda: literal_console(stderr=True))
out_console = _LazyConsole(_out)


def progress():
    """A rich Progress on stderr: description, bar, done/total, elapsed, remaining."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    return Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeElapsedColumn(), TimeRemainingColumn(), console=err_console.real(), transient=False)


def write_json(path, obj):
    """``obj`` as indented JSON at ``path``, atomically (numpy scalars as floats)."""
    from ..io.atomic import atomic_write_text
    atomic_write_text(path, json.dumps(obj, indent=2, default=float) + "\n")


# ----------------------------------------------------------------------------- start-up
_PLAIN = {}          # annotation -> converter, filled by _install_light_coercion


def _light_runtime(desc):
    """A coercion for a parameter of a plain scalar type (``str``, ``int``, ``float``,
    ``Path`` or ``Optional`` of one) with no range, parser, callback-type or path
    checks, or ``None`` (typer's own path is used)."""
    import typing
    from pathlib import Path
    ann = desc.validation_annotation
    args = [a for a in typing.get_args(ann) if a is not type(None)]
    if typing.get_origin(ann) is typing.Union and len(args) == 1:
        ann = args[0]
    many = typing.get_origin(ann) is list and len(typing.get_args(ann)) == 1
    if many:
        ann = typing.get_args(ann)[0]
    info = desc.parameter_info
    if ann not in (str, int, float, bool, Path) or info.parser is not None or info.min is not None \
            or info.max is not None or desc.file_annotation is not None:
        return None
    if ann is Path and (info.exists or not info.file_okay or not info.dir_okay or info.writable
                        or not info.readable or info.resolve_path or info.allow_dash or info.path_type):
        return None
    return _PLAIN[(ann, many)](parameter_info=info, annotation=desc.annotation)


def _install_light_coercion() -> None:
    """typer 0.29 coerces every non-flag value through a pydantic ``TypeAdapter``, and
    importing pydantic costs ~0.1 s on the first parsed option: more than the rest of a
    usage error. For the plain scalar types of deepnav's options (``--runs 20``, ``-o
    DIR``) the value is converted here, with the same ``'abc' is not a valid integer``
    kind of message; any other annotation, and any typer without these internals, keeps
    typer's own coercion."""
    try:
        from pathlib import Path

        from typer import _coercion as co
        from typer import core as tc
        get = tc._TyperParameter.get_runtime_param
        base, bad = co.RuntimeParam, co.BadParameter      # typer's vendored click error
    except (ImportError, AttributeError):
        return
    if getattr(get, "_deepnav_light", False):
        return

    def conv(fn, label, many):
        class _Plain(base):
            def _coerce_value(self, value, param, ctx):
                try:
                    if many:
                        return [fn(v) for v in ((value,) if isinstance(value, str) else value)]
                    return fn(value)
                except (TypeError, ValueError):
                    raise bad(f"{value!r} is not a valid {label}.", ctx=ctx, param=param) from None
        return _Plain

    def _bool(v):
        if isinstance(v, bool):
            return v
        t = str(v).strip().lower()
        if t in ("1", "true", "t", "yes", "y", "on"):
            return True
        if t in ("0", "false", "f", "no", "n", "off"):
            return False
        raise ValueError(v)

    def _float(v):
        if isinstance(v, bool):
            raise TypeError
        return float(v)

    def _int(v):
        if isinstance(v, bool) or (isinstance(v, float) and not v.is_integer()):
            raise TypeError
        return int(v)
    for many in (False, True):
        _PLAIN.update({(str, many): conv(str, "string", many), (int, many): conv(_int, "integer", many),
                       (float, many): conv(_float, "float", many), (bool, many): conv(_bool, "boolean", many),
                       (Path, many): conv(Path, "path", many)})

    def get_runtime_param(self):
        if self._runtime_param is None:
            self._runtime_param = _light_runtime(self.type_descriptor)
        return self._runtime_param if self._runtime_param is not None else get(self)
    get_runtime_param._deepnav_light = True
    tc._TyperParameter.get_runtime_param = get_runtime_param


_install_light_coercion()


def _click_errors() -> tuple:
    """typer >= 0.2x vendors click (typer._click): its usage errors derive from
    typer.TyperException, not click.ClickException; catch both families. The click
    package itself is not imported for that (~5 ms of every start): its exceptions can
    only be raised once something has imported it."""
    click = sys.modules.get("click")
    return (typer.TyperException,) + ((click.ClickException,) if click is not None else ())


def _is(e, name: str) -> bool:
    return any(c.__name__ == name for c in type(e).__mro__)


def usage_error_line(e) -> str:
    """The one-line form of a click usage error: ``error: deepnav run: No such option:
    --runs (see 'deepnav run --help')``; the option/argument is named by click's message."""
    ctx = getattr(e, "ctx", None)
    path = ctx.command_path if ctx is not None else "deepnav"
    msg = " ".join(str(e.format_message()).split()) or type(e).__name__
    return f"error: {path}: {msg} (see '{path} --help')"


class OneLineErrors(TyperGroup):
    """Typer group whose usage errors (unknown option or subcommand, missing argument,
    bad value such as ``--runs abc``) are one ``error:`` line on stderr and exit 2, instead
    of click's usage box. Parsing happens before any command body, so nothing is written.
    ``--help`` and a bare command with ``no_args_is_help`` keep their normal output."""

    def make_context(self, info_name, args, parent=None, **extra):
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except _click_errors() as e:
            _usage_exit(e)

    def invoke(self, ctx):
        import warnings
        try:
            with warnings.catch_warnings():
                warnings.showwarning = _warning_line   # a data remark: one 'warning:' line
                return super().invoke(ctx)
        except _click_errors() as e:
            _usage_exit(e)


def _warning_line(message, category, filename, lineno, file=None, line=None):
    """A Python warning as one lower-case ``warning:`` line on stderr (no source path, no
    code line, no category name)."""
    typer.echo(f"warning: {' '.join(str(message).split())}", err=True)


def _usage_exit(e):
    if _is(e, "NoArgsIsHelpError"):      # a bare command: its help, as before
        raise e
    typer.echo(usage_error_line(e), err=True)
    raise typer.Exit(2 if _is(e, "UsageError") else (getattr(e, "exit_code", 0) or 2))


# ----------------------------------------------------------------------------- exit codes
from ._plain import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_WARNING, nonfinite_note, reuse_freed_memory  # noqa: E402,F401


def print_warnings(lines) -> int:
    """Print each loud warning as one ``WARNING: ...`` line on stderr (literally) and
    return the exit code: :data:`EXIT_WARNING` (3) if there is any, else 0. A run that
    ends here completed and kept its outputs, but they must not be taken at face value
    (``summary.json`` carries the same lines under ``warnings``)."""
    lines = [" ".join(str(m).split()) for m in lines if m]
    for m in lines:
        typer.echo(f"WARNING: {m}", err=True)
    return EXIT_WARNING if lines else EXIT_OK


def _scenario_label(sc) -> str:
    """The scenario file's name (``run[1].toml``), or ``preset 'paper'``."""
    import os
    src = str(getattr(sc, "source", "") or "")
    return os.path.basename(src) if src and not src.startswith(("preset", "<")) else (src or repr(sc.name))


def check_gnss_present(sc, sim, mode) -> None:
    """A tight/loose ``run`` whose simulated receiver has no GNSS measurement at all
    (elevation mask, field of view, systems) is an input error naming the scenario, not a
    pure-INS run reported as aided (before: ``array of sample points is empty``)."""
    m = mode or sc.filter_mode
    if m != "none" and len(sim.obs["sat"]) == 0:
        raise ValueError(f"{_scenario_label(sc)}: no GNSS measurement was simulated (check [gnss] el_mask, "
                         f"fov_half_angle, systems, start); a {m} run needs some ([filter] coupling = \"none\" "
                         f"or --mode none for pure INS)")


def run_warnings(sc, rr, mode) -> list[str]:
    """Loud warnings (exit code 3) of a completed ``run``: a coupled filter that accepted
    none of its measurements (it ran as pure INS), or NaN/inf in the solution or its
    errors."""
    import numpy as np
    res, e = rr.result, rr.errors
    m = mode or sc.filter_mode
    w = []
    have = np.isfinite(res.innov)
    if m != "none" and not (np.asarray(res.accepted, bool) & have).any():
        w.append(f"{_scenario_label(sc)}: the {m} filter accepted none of its {int(have.sum())} GNSS measurements "
                 f"(innovation gate [filter] gate, measurement sigmas): the solution is pure INS")
    bad = nonfinite_note(e["t"], e["pos"], e["vel"], e["att"], res.r, res.v)
    if bad:
        w.append(f"{_scenario_label(sc)}: solution and errors (solution.parquet, errors.parquet): {bad}")
    return w


def check_sim_gnss(sc, sim) -> None:
    """``simulate`` refuses what ``run`` refuses (issue 21 item 6): a scenario that would be
    run coupled but whose receiver got no GNSS measurement. When ``[gnss] source`` is a
    navigation file whose ephemerides cover none of the scenario's time, the error names
    that file and both spans (as ``deepnav spp`` does); otherwise the scenario."""
    import os
    if len(sim.obs["sat"]) or sc.filter_mode == "none":
        return
    src = str(getattr(sc.gnss, "source", "") or "")
    if src and src not in ("embedded", "groves") and os.path.isfile(src):
        from ..gnss.nav_plausibility import check_coverage
        t0, dur = sim.t0, float(sim.truth.t[-1])
        check_coverage(sim.nav, [t0.week, t0.week], [t0.sow, t0.sow + dur], src,
                       f"{_scenario_label(sc)} ([gnss] start)")
    check_gnss_present(sc, sim, None)
