"""What the ``deepnav`` commands share that needs no command-line framework (the start-up
path of :mod:`deepnav.cli.entry` imports neither typer nor rich): the exit codes, the
``WARNING:`` lines of a run that must not be trusted, glibc's allocator setting."""
from __future__ import annotations

import sys

__all__ = ["EXIT_OK", "EXIT_INPUT", "EXIT_WARNING", "EXIT_INTERRUPTED", "print_warnings_plain",
           "reuse_freed_memory", "nonfinite_note"]

EXIT_OK, EXIT_INPUT, EXIT_WARNING, EXIT_INTERRUPTED = 0, 2, 3, 130


def print_warnings_plain(lines) -> int:
    """Each loud warning as one ``WARNING: ...`` line on stderr; returns the exit code,
    :data:`EXIT_WARNING` (3) if there is any, else 0 (see
    :func:`deepnav.cli.common.print_warnings`)."""
    lines = [" ".join(str(m).split()) for m in lines if m]
    for m in lines:
        print(f"WARNING: {m}", file=sys.stderr, flush=True)
    return EXIT_WARNING if lines else EXIT_OK


def reuse_freed_memory() -> bool:
    """Let glibc keep freed NumPy arrays for reuse in this (short, command-line) process.

    glibc serves a block above its mmap threshold (128 KiB at start) by ``mmap`` and
    returns it to the kernel when freed, so every fresh ``(epochs, satellites)`` temporary
    of a batch solver is page-faulted in again: on a station day (2880 x 32 cells, 737 KB
    per array) ``deepnav spp`` spent ~25 % of its solution in 37 000 page faults. With
    the threshold at 32 MiB (glibc's own dynamic maximum) and the heap trimmed only above
    64 MiB the freed blocks are reused: half the page faults, the same peak memory (issue
    22). Only the process's allocator is tuned, the results are the same; a no-op
    (``False``) where the C library has no ``mallopt`` (not glibc). Called by commands,
    never by library code (a process-wide setting)."""
    import sys
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
    return bool(mallopt(M_MMAP_THRESHOLD, 32 << 20)) and bool(mallopt(M_TRIM_THRESHOLD, 64 << 20))


def nonfinite_note(t, *arrays) -> str | None:
    """``None`` if every row of ``arrays`` (each (N, ...)) is finite, else ``"N of M rows
    non-finite, the first at t = T s"`` (``t`` (N,) the row times in s)."""
    import numpy as np
    bad = np.zeros(len(t), bool)
    for a in arrays:
        a = np.asarray(a, float).reshape(len(t), -1)
        bad |= ~np.all(np.isfinite(a), axis=1)
    if not bad.any():
        return None
    return f"{int(bad.sum())} of {len(t)} rows non-finite (NaN/inf), the first at t = {float(np.asarray(t)[bad][0]):.3f} s"
