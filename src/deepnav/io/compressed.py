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
"""
from __future__ import annotations

import bz2
import gzip
import io
import lzma
import os
import zipfile
import zlib

from .errors import InputError

__all__ = ["open_text", "read_bytes", "compression_of"]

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


def _unwrap(data: bytes, path) -> bytes:
    """One layer of general-purpose compression removed (or data unchanged)."""
    kind = compression_of(data)
    try:
        if kind == "gzip":
            return gzip.decompress(data)
        if kind == "Z":
            import ncompress
            return ncompress.decompress(data)
        if kind == "bz2":
            return bz2.decompress(data)
        if kind == "zip":
            with zipfile.ZipFile(io.BytesIO(data)) as z:
                names = [n for n in z.namelist() if not n.endswith("/")]
                if len(names) != 1:
                    raise InputError(path, None, None,
                                     f"zip archive holds {len(names)} files, expected one")
                return z.read(names[0])
    except InputError:
        raise
    except (EOFError, OSError, ValueError, zlib.error, lzma.LZMAError, zipfile.BadZipFile,
            RuntimeError) as exc:
        raise _fail(path, {"gzip": "gzip", "Z": "compress (.Z)", "bz2": "bzip2",
                           "zip": "zip"}[kind], exc) from None
    return data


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


def read_bytes(path) -> bytes:
    """The decompressed content of ``path`` (see module doc)."""
    with open(path, "rb") as f:
        data = f.read()
    for _ in range(3):                           # e.g. .crx.gz: gzip then Hatanaka
        kind = compression_of(data)
        if kind == "none":
            break
        data = _crx2rnx(data, path) if kind == "hatanaka" else _unwrap(data, path)
    return data


def open_text(path) -> io.StringIO:
    """A text stream (usable in ``with``) over the decompressed content of ``path``."""
    data = read_bytes(path)
    s = io.StringIO(data.decode("ascii", errors="replace"))
    s.name = os.fspath(path)
    return s
