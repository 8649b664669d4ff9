"""Helpers shared by the CLI modules (:mod:`deepnav.cli.main` and the sub-apps): a rich
progress bar on stderr and an atomic JSON writer. Imports nothing from the CLI modules, so
sub-apps use it without importing :mod:`deepnav.cli.main` (no import circle)."""
from __future__ import annotations

import json

from rich.console import Console

__all__ = ["err_console", "progress", "write_json"]

err_console = Console(stderr=True)


def progress():
    """A rich Progress on stderr: description, bar, done/total, elapsed, remaining."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    return Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeElapsedColumn(), TimeRemainingColumn(), console=err_console, transient=False)


def write_json(path, obj):
    """``obj`` as indented JSON at ``path``, atomically (numpy scalars as floats)."""
    from ..io.atomic import atomic_write_text
    atomic_write_text(path, json.dumps(obj, indent=2, default=float) + "\n")
