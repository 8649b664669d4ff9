"""Atomic file output and the one output-directory policy of every command.

* :func:`atomic_write` (context manager) yields a file object on a temporary
  file created *in the destination directory* (so ``os.replace`` is a rename on
  the same file system, atomic on POSIX and Windows); on normal exit the data is
  flushed, fsync'ed and renamed over the destination; on an exception the
  temporary file is removed and the destination is left untouched.
* :func:`atomic_write_bytes`, :func:`atomic_write_text`: one-call forms.
* :func:`atomic_output_dir` (context manager) yields a temporary sibling
  directory ``.NAME.XXXXXXXX.tmp`` to fill; on success it is moved into place; on
  failure (or Ctrl-C) it is deleted and the destination is unchanged.
* :func:`check_output_dir`: the policy alone (call it before long work so a refusal
  costs nothing).

Output policy (the same for every ``deepnav`` command):

* every OUT carries the marker file :data:`MARKER` (``.deepnav-output``);
* an existing OUT is replaced only if it is empty or carries the marker; a
  directory holding anything else is refused, naming it (``force=True``, the CLI's
  ``--force``, overrides this one check);
* a regular file, the current directory, an ancestor of it and ``/`` are always
  refused;
* stale ``.NAME.*.tmp`` / ``.NAME.*.old`` siblings left by a killed run (exact
  ``mkdtemp`` pattern, a directory, carrying the marker of a process that no longer
  runs, or without marker and older than this run's start) are removed;
* files and directories get the usual permissions of the umask (``0666 & ~umask``,
  ``0777 & ~umask``), not the ``0600``/``0700`` of temporary files;
* an unwritable parent, a full disk, a read-only file system or a too-long name
  raise :class:`OutputError` (an :class:`~deepnav.io.errors.InputError`) naming the
  path, never a bare ``OSError``.
"""
from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import stat
import tempfile
import time
from pathlib import Path

from .errors import InputError

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "atomic_output_dir",
           "check_output_dir", "OutputError", "MARKER"]

MARKER = ".deepnav-output"

# OSError numbers that are the output location's fault (reported as OutputError)
_OUT_ERRNOS = {errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EROFS, errno.ENAMETOOLONG,
               errno.EDQUOT, errno.EFBIG, errno.ENOTDIR, errno.EBUSY, errno.EEXIST, errno.ELOOP}


class OutputError(InputError):
    """The output path cannot be used; ``str(err)`` is ``"<path>: <reason>"`` with the
    path as given (not only its base name)."""

    def __init__(self, path, reason: str):
        super().__init__(path, None, None, reason)
        self.path = str(path)
        self.file = self.path
        self.args = (self._format(),)

    def __reduce__(self):
        return (self.__class__, (self.path, self.reason))


def _os_reason(e: OSError) -> str:
    return {errno.EACCES: "permission denied", errno.EPERM: "operation not permitted",
            errno.ENOSPC: "no space left on the device", errno.EDQUOT: "disk quota exceeded",
            errno.EROFS: "read-only file system", errno.ENAMETOOLONG: "file name too long",
            errno.EFBIG: "file too large", errno.ENOTDIR: "a component of the path is not a directory",
            errno.EBUSY: "device or resource busy (a mount point?)", errno.ELOOP: "too many symbolic links",
            }.get(e.errno, e.strerror or type(e).__name__)


def _umask() -> int:
    """The process umask: read from /proc (no change of state), else set-and-restore."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    m = os.umask(0o022)
    os.umask(m)
    return m


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", encoding: str | None = "utf-8", newline=None):
    """Write ``path`` atomically. ``mode`` is ``'w'`` (text) or ``'wb'`` (binary). The
    file gets ``0666 & ~umask`` permissions (not the 0600 of a temporary file)."""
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
        os.chmod(tmp, 0o666 & ~_umask())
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


# ----------------------------------------------------------------------------- policy
def _existing_ancestor(p: Path) -> Path:
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_dir(path, force: bool = False) -> Path:
    """Apply the output policy (module doc) to ``path`` without writing anything;
    returns ``Path(path)``. Raises :class:`OutputError` naming ``path``."""
    if path is None or str(path).strip() == "":
        raise OutputError("<empty>", "an output directory name is required")
    p = Path(path)
    try:
        res = p.resolve()
        cwd = Path.cwd().resolve()
    except OSError as e:
        raise OutputError(p, _os_reason(e)) from None
    if res == cwd or res in cwd.parents or res == res.parent:
        raise OutputError(p, "is the current directory (or one of its parents / the root): "
                             "give a new directory name for the outputs")
    if len(p.name.encode()) > 241:     # NAME_MAX 255 minus the 14 characters the temporary sibling adds
        raise OutputError(p, "file name too long")
    if p.is_symlink() and not p.exists():
        raise OutputError(p, "is a dangling symbolic link")
    if p.exists():
        if not p.is_dir():
            raise OutputError(p, "exists and is not a directory (a file is never replaced: "
                                 "remove it or choose another name)")
        try:
            entries = os.listdir(p)
        except OSError as e:
            raise OutputError(p, f"cannot list the existing directory ({_os_reason(e)})") from None
        if entries and MARKER not in entries and not force:
            ex = ", ".join(repr(x) for x in sorted(entries)[:3]) + (", ..." if len(entries) > 3 else "")
            raise OutputError(p, f"exists and holds {len(entries)} entr{'y' if len(entries) == 1 else 'ies'} "
                                 f"not written by deepnav ({ex}); choose another directory, empty it, "
                                 f"or pass --force to replace it")
    anc = _existing_ancestor(res.parent)
    if not anc.is_dir():
        raise OutputError(p, f"{anc} is not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise OutputError(p, f"cannot write in {anc} (permission denied)")
    return p


_PID_RE = re.compile(r"pid=(\d+)")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _clean_stale(parent: Path, name: str, t_start: float) -> list[str]:
    """Remove ``.NAME.XXXXXXXX.tmp|.old`` directories left by killed runs (see module doc)."""
    pat = re.compile(r"^\." + re.escape(name) + r"\.[A-Za-z0-9_]{8}\.(tmp|old)$")
    removed = []
    try:
        it = list(os.scandir(parent))
    except OSError:
        return removed
    for e in it:
        if not pat.match(e.name):
            continue
        try:
            if not e.is_dir(follow_symlinks=False):
                continue
            mk = Path(e.path) / MARKER
            if mk.is_file():
                m = _PID_RE.search(mk.read_text(errors="replace"))
                if m and int(m.group(1)) != os.getpid() and _pid_alive(int(m.group(1))):
                    continue            # another deepnav process is writing it now
            elif e.stat(follow_symlinks=False).st_mtime >= t_start:
                continue
        except OSError:
            continue
        shutil.rmtree(e.path, ignore_errors=True)
        removed.append(e.name)
    return removed


def _fix_modes(root: Path) -> None:
    m = _umask()
    os.chmod(root, 0o777 & ~m)
    for dp, dns, fns in os.walk(root):
        for d in dns:
            q = os.path.join(dp, d)
            if not os.path.islink(q):
                os.chmod(q, 0o777 & ~m)
        for f in fns:
            q = os.path.join(dp, f)
            if os.path.islink(q):
                continue
            mode = os.stat(q).st_mode
            os.chmod(q, (0o777 if mode & stat.S_IXUSR else 0o666) & ~m)


@contextlib.contextmanager
def atomic_output_dir(path, force: bool = False, overwrite=None):
    """Yield a temporary directory (a ``Path``) that becomes ``path`` on success.

    The output policy (module doc) is applied up front, so no work is wasted on a
    refused OUT. ``overwrite`` is accepted for old callers and ignored: a deepnav
    output is always replaced, anything else only with ``force``."""
    t_start = time.time()
    path = check_output_dir(path, force)
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        _clean_stale(parent, path.name, t_start)
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent))
    except OSError as e:
        raise OutputError(path, f"cannot create the output ({_os_reason(e)})") from None
    try:
        (tmp / MARKER).write_text(f"written by deepnav; pid={os.getpid()}\n")
        yield tmp
        _fix_modes(tmp)
        (tmp / MARKER).write_text("written by deepnav (this directory is replaced by the next run "
                                  "into it)\n")
        os.chmod(tmp / MARKER, 0o666 & ~_umask())
    except BaseException as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(e, OSError) and not isinstance(e, InputError) and e.errno in _OUT_ERRNOS and (
                e.filename is None or str(e.filename).startswith(str(tmp))):
            raise OutputError(path, f"writing the outputs failed ({_os_reason(e)})") from None
        raise
    old = None
    try:
        if path.exists() or path.is_symlink():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=parent))
            os.rmdir(old)
            os.replace(path, old)
        os.replace(tmp, path)
    except OSError as e:
        if old is not None and old.exists() and not path.exists():
            os.replace(old, path)
        shutil.rmtree(tmp, ignore_errors=True)
        raise OutputError(path, f"cannot move the outputs into place ({_os_reason(e)})") from None
    except BaseException:
        if old is not None and old.exists() and not path.exists():
            os.replace(old, path)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
