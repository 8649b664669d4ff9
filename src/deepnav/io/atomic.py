"""Atomic file output: a reader of our outputs never sees a half-written file.

* :func:`atomic_write` (context manager) yields a file object on a temporary
  file created *in the destination directory* (so ``os.replace`` is a rename on
  the same file system, atomic on POSIX and Windows); on normal exit the data is
  flushed, fsync'ed and renamed over the destination; on an exception the
  temporary file is removed and the destination is left untouched.
* :func:`atomic_write_bytes`, :func:`atomic_write_text`: one-call forms.
* :func:`atomic_output_dir` (context manager) yields a temporary sibling
  directory to fill; on success it is moved into place (an existing
  destination is replaced only with ``overwrite=True``: it is first renamed
  aside, then deleted once the new directory is in place); on failure the
  temporary directory is deleted and the destination is unchanged.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "atomic_output_dir"]


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", encoding: str | None = "utf-8", newline=None):
    """Write ``path`` atomically. ``mode`` is ``'w'`` (text) or ``'wb'`` (binary)."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write: mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if mode == "wb":
            f = os.fdopen(fd, "wb")
        else:
            f = os.fdopen(fd, "w", encoding=encoding, newline=newline)
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> None:
    with atomic_write(path, "wb", encoding=None) as f:
        f.write(data)


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> None:
    with atomic_write(path, "w", encoding=encoding) as f:
        f.write(text)


@contextlib.contextmanager
def atomic_output_dir(path, overwrite: bool = False):
    """Yield a temporary directory (a ``Path``) that becomes ``path`` on success.

    Raises ``FileExistsError`` up front if ``path`` exists and ``overwrite`` is
    false, so no work is wasted.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: output directory exists (pass overwrite=True to replace it)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if path.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
        os.rmdir(old)
        os.replace(path, old)
    try:
        os.replace(tmp, path)
    except BaseException:
        if old is not None:
            os.replace(old, path)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
