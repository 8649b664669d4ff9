"""Transparent reading of compressed text inputs (RINEX obs/nav, SP3, clock files).

:func:`open_text` returns a text stream of the *decompressed* content, whatever the
file holds: plain text, gzip (``.gz``), Unix compress (``.Z``, LZW), bzip2, zip (one
member), and Hatanaka compact RINEX (``.crx`` / ``.YYd``, itself possibly gzip- or
compress-wrapped, e.g. ``.crx.gz``, ``.YYd.Z``). The format is recognised by the
content (magic bytes; the ``COMPACT RINEX FORMAT`` / ``CRINEX VERS`` first line),
not by the file name, so a misnamed file is still read right.

Decoders: Python's :mod:`gzip`, :mod:`bz2`, :mod:`zipfile`; ``ncompress`` for LZW and
the ``hatanaka`` package (its C ``crx2rnx``) for compact RINEX -- both installed
with ``hatanaka``.

A truncated or corrupt compressed file raises one
:class:`~deepnav.io.errors.InputError` (a ``ValueError``) naming the file and the
layer that failed (``"obs.crx.gz: truncated or corrupt gzip data (...)"``); a
missing or unreadable file raises the usual ``OSError`` with its file name.
Text is decoded as ASCII with undecodable bytes replaced (as the readers did).

Size limit (issue 21: a 2 MB ``.gz`` inflating to 2 GiB ended in a ``MemoryError``
traceback after 105 s): every layer is inflated in chunks of :data:`CHUNK` bytes and
stops as soon as the output exceeds the limit, which is then refused with one
:class:`InputError` naming the file, the layer and the limit. The limit is
:data:`DEFAULT_MAX_BYTES` (1 GiB: a day of 1 Hz multi-GNSS RINEX 3 observations is a
few hundred MB), or the environment variable ``DEEPNAV_MAX_DECOMPRESSED_MB`` (MiB,
a positive number), or the ``max_bytes`` argument. The decoded text (one copy) is
held in memory, as the readers parse it from a string stream.
"""
from __future__ import annotations

import io
import os

from .errors import InputError

# the decompressors (gzip, bz2, lzma, zipfile, zlib) are imported when a compressed file
# is met: a plain RINEX file, the usual case, does not pay their ~1 ms

__all__ = ["open_text", "read_text", "read_bytes", "compression_of", "max_decompressed_bytes", "DEFAULT_MAX_BYTES"]

DEFAULT_MAX_BYTES = 1 << 30          # 1 GiB of decompressed content
CHUNK = 1 << 22                      # 4 MiB per inflate step
_ENV = "DEEPNAV_MAX_DECOMPRESSED_MB"

_GZIP = b"\x1f\x8b"
_LZW = b"\x1f\x9d"
_BZ2 = b"BZh"
_ZIP = b"PK\x03\x04"


def compression_of(data: bytes) -> str:
    """'gzip', 'Z', 'bz2', 'zip', 'hatanaka' or 'none' from the leading bytes."""
    if data.startswith(_GZIP):
        return "gzip"
    if data.startswith(_LZW):
        return "Z"
    if data.startswith(_BZ2):
        return "bz2"
    if data.startswith(_ZIP):
        return "zip"
    head = data[:80]
    if b"COMPACT RINEX FORMAT" in head or b"CRINEX VERS" in head:
        return "hatanaka"
    return "none"


def _fail(path, layer: str, exc: BaseException) -> InputError:
    msg = " ".join(str(exc).split()) or type(exc).__name__
    return InputError(path, None, None, f"truncated or corrupt {layer} data ({msg})")


def max_decompressed_bytes(max_bytes=None) -> int:
    """The size limit in bytes: ``max_bytes`` if given, else ``DEEPNAV_MAX_DECOMPRESSED_MB``
    (MiB) if set, else :data:`DEFAULT_MAX_BYTES`. A bad environment value is an
    :class:`InputError` naming the variable."""
    if max_bytes is not None:
        return int(max_bytes)
    v = os.environ.get(_ENV)
    if v is None or not v.strip():
        return DEFAULT_MAX_BYTES
    try:
        mb = float(v)
    except ValueError:
        mb = float("nan")
    if not (mb > 0 and mb < 1e9):
        raise InputError(_ENV, None, None, f"expected a positive number of MiB, got {v!r}")
    return int(mb * (1 << 20))


class _TooLarge(Exception):
    pass


class _BoundedSink(io.RawIOBase):
    """A write-only sink that raises :class:`_TooLarge` past ``limit`` bytes."""

    def __init__(self, limit):
        self.buf, self.n, self.limit = [], 0, limit

    def writable(self):
        return True

    def write(self, b):
        self.n += len(b)
        if self.n > self.limit:
            raise _TooLarge()
        self.buf.append(bytes(b))
        return len(b)


def _read_bounded(f, limit: int) -> bytes:
    """Read file object ``f`` in :data:`CHUNK` steps; :class:`_TooLarge` past ``limit``."""
    out, n = [], 0
    while True:
        b = f.read(min(CHUNK, limit + 1 - n))
        if not b:
            return b"".join(out)
        n += len(b)
        if n > limit:
            raise _TooLarge()
        out.append(b)


def _inflate(kind: str, data: bytes, path, limit: int) -> bytes:
    import bz2
    import gzip
    import zipfile
    if kind == "gzip":
        with gzip.GzipFile(fileobj=io.BytesIO(data)) as g:
            return _read_bounded(g, limit)
    if kind == "Z":
        import ncompress
        sink = _BoundedSink(limit)
        ncompress.decompress(io.BytesIO(data), sink)
        return b"".join(sink.buf)
    if kind == "bz2":
        with bz2.BZ2File(io.BytesIO(data)) as g:
            return _read_bounded(g, limit)
    with zipfile.ZipFile(io.BytesIO(data)) as z:           # zip
        names = [n for n in z.namelist() if not n.endswith("/")]
        if len(names) != 1:
            raise InputError(path, None, None, f"zip archive holds {len(names)} files, expected one")
        with z.open(names[0]) as g:
            return _read_bounded(g, limit)


_LAYER = {"gzip": "gzip", "Z": "compress (.Z)", "bz2": "bzip2", "zip": "zip"}


def _too_large(path, layer: str, limit: int) -> InputError:
    return InputError(path, None, None, f"{layer} data inflate to more than {limit / (1 << 20):.4g} MiB "
                      f"(the decompression limit; a decompression bomb or a damaged file? raise "
                      f"{_ENV} to read a larger file)")


def _unwrap(data: bytes, path, limit: int = DEFAULT_MAX_BYTES) -> bytes:
    """One layer of general-purpose compression removed (or data unchanged), inflated
    to at most ``limit`` bytes (else an :class:`InputError`)."""
    kind = compression_of(data)
    if kind not in _LAYER:
        return data
    import lzma
    import zipfile
    import zlib
    try:
        return _inflate(kind, data, path, limit)
    except _TooLarge:
        raise _too_large(path, _LAYER[kind], limit) from None
    except InputError:
        raise
    except (EOFError, OSError, ValueError, zlib.error, lzma.LZMAError, zipfile.BadZipFile,
            RuntimeError) as exc:
        raise _fail(path, _LAYER[kind], exc) from None


def _crx2rnx(data: bytes, path) -> bytes:
    import warnings

    import hatanaka
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")       # a damaged body warns in hatanaka: refuse it
            out = hatanaka.crx2rnx(data)
    except Exception as exc:                     # HatanakaException, ValueError, warnings
        raise _fail(path, "Hatanaka compact RINEX", exc) from None
    if not out.strip():
        raise InputError(path, None, None, "Hatanaka compact RINEX decoded to nothing")
    return out


def read_bytes(path, max_bytes=None) -> bytes:
    """The decompressed content of ``path`` (see module doc), at most
    :func:`max_decompressed_bytes` bytes per layer."""
    limit = max_decompressed_bytes(max_bytes)
    with open(path, "rb") as f:
        data = f.read()
    for _ in range(3):                           # e.g. .crx.gz: gzip then Hatanaka
        kind = compression_of(data)
        if kind == "none":
            break
        if kind == "hatanaka":
            data = _crx2rnx(data, path)
            if len(data) > limit:
                raise _too_large(path, "Hatanaka compact RINEX", limit)
        else:
            data = _unwrap(data, path, limit)
    return data


def read_text(path, max_bytes=None) -> str:
    """The decompressed content of ``path`` as text (ASCII, undecodable bytes replaced):
    what ``open_text(path).read()`` returns, without the stream's two copies (~5 ms on
    a 1.4 MB observation file)."""
    return read_bytes(path, max_bytes).decode("ascii", errors="replace")


def open_text(path, max_bytes=None) -> io.StringIO:
    """A text stream (usable in ``with``) over the decompressed content of ``path``
    (size limit: :func:`max_decompressed_bytes`)."""
    data = read_bytes(path, max_bytes)
    s = io.StringIO(data.decode("ascii", errors="replace"))
    s.name = os.fspath(path)
    return s
