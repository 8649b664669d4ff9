"""Shared figure helpers: Agg figures (no display needed) saved atomically as PNG."""
from __future__ import annotations

from pathlib import Path

from ..io.atomic import atomic_write

__all__ = ["new_figure", "save_png"]


def new_figure(nrows=1, ncols=1, figsize=(9, 6), sharex=True):
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def save_png(fig, path, dpi: int = 110) -> Path:
    """Render to ``path`` through a temporary file in the same directory (atomic)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    FigureCanvasAgg(fig)
    path = Path(path)
    with atomic_write(path, "wb") as f:
        fig.savefig(f, dpi=dpi, format="png")
    return path
