"""A small Parquet writer for flat tables of numbers and strings, without pyarrow.

``deepnav spp`` writes its per-epoch table as Parquet; importing ``pyarrow.parquet``
(0.15-0.5 s, more than the whole SPP solution of a station day) only for that made
the command slower than RTKLIB's ``postpos`` (issue 22). This module writes the same
table -- same column names, types and nullability as ``pyarrow.parquet.write_table(
pyarrow.table(cols))`` gives on read-back -- with NumPy and the standard library.

What is written (Apache Parquet format, ``parquet.thrift``): one row group; per column
one column chunk of one data page (v1), PLAIN encoding, no compression, no dictionary,
no statistics; every column OPTIONAL (Arrow's default nullable field) with all
values present, so the definition levels are one RLE run; the footer (FileMetaData)
in Thrift's compact protocol. Column types:

=====================  ======================  =========================================
NumPy / Python         Parquet physical type   logical type (read back by pyarrow as)
=====================  ======================  =========================================
float64                DOUBLE                  -- (double)
float32                FLOAT                   -- (float)
int64                  INT64                   -- (int64)
int32                  INT32                   -- (int32)
bool                   BOOLEAN                 -- (bool)
str (sequence of)      BYTE_ARRAY              STRING / UTF8 (string)
=====================  ======================  =========================================

Other dtypes, nulls (``None``), ragged columns and pages of 2 GiB or more raise
``TypeError`` / ``ValueError`` naming the column: use pyarrow for those tables. The
file is written atomically (:func:`deepnav.io.atomic.atomic_write`).
``tests/io/test_parquet_lite.py`` reads the files back with pyarrow and pandas and
compares them with pyarrow's own writer.
"""
from __future__ import annotations

import struct

import numpy as np

from .atomic import atomic_write

__all__ = ["write_table", "table_bytes"]

MAGIC = b"PAR1"
CREATED_BY = "deepnav parquet_lite 1"

# parquet.thrift enums
_BOOLEAN, _INT32, _INT64, _FLOAT, _DOUBLE, _BYTE_ARRAY = 0, 1, 2, 4, 5, 6
_OPTIONAL = 1
_UTF8 = 0                       # ConvertedType
_PLAIN, _RLE = 0, 3             # Encoding
_UNCOMPRESSED = 0               # CompressionCodec
_DATA_PAGE = 0                  # PageType

# Thrift compact protocol element types
_T_I32, _T_I64, _T_BINARY, _T_LIST, _T_STRUCT = 5, 6, 8, 9, 12


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _zigzag(n: int) -> bytes:
    return _varint((n << 1) ^ (n >> 63))


class _Struct:
    """A Thrift compact-protocol struct, fields added in increasing id order."""

    def __init__(self):
        self.buf = bytearray()
        self.last = 0

    def _head(self, fid: int, ctype: int) -> None:
        d = fid - self.last
        if 0 < d <= 15:
            self.buf.append((d << 4) | ctype)
        else:
            self.buf.append(ctype)
            self.buf += _zigzag(fid)
        self.last = fid

    def i32(self, fid: int, v: int) -> _Struct:
        self._head(fid, _T_I32)
        self.buf += _zigzag(int(v))
        return self

    def i64(self, fid: int, v: int) -> _Struct:
        self._head(fid, _T_I64)
        self.buf += _zigzag(int(v))
        return self

    def string(self, fid: int, s: str) -> _Struct:
        b = s.encode("utf-8")
        self._head(fid, _T_BINARY)
        self.buf += _varint(len(b)) + b
        return self

    def struct(self, fid: int, st: _Struct) -> _Struct:
        self._head(fid, _T_STRUCT)
        self.buf += st.end()
        return self

    def _list_head(self, n: int, etype: int) -> None:
        self.buf.append((n << 4) | etype if n < 15 else 0xF0 | etype)
        if n >= 15:
            self.buf += _varint(n)

    def list_i32(self, fid: int, vals) -> _Struct:
        self._head(fid, _T_LIST)
        self._list_head(len(vals), _T_I32)
        for v in vals:
            self.buf += _zigzag(int(v))
        return self

    def list_string(self, fid: int, vals) -> _Struct:
        self._head(fid, _T_LIST)
        self._list_head(len(vals), _T_BINARY)
        for s in vals:
            b = s.encode("utf-8")
            self.buf += _varint(len(b)) + b
        return self

    def list_struct(self, fid: int, items) -> _Struct:
        self._head(fid, _T_LIST)
        self._list_head(len(items), _T_STRUCT)
        for st in items:
            self.buf += st.end()
        return self

    def end(self) -> bytes:
        return bytes(self.buf) + b"\x00"


def _column(name: str, values):
    """(physical type, logical-type struct or None, PLAIN bytes, length) of one column."""
    if isinstance(values, np.ndarray) and values.dtype.kind in "fiub":
        a = values
    else:
        vals = list(values)
        if any(not isinstance(v, str) for v in vals):
            if all(isinstance(v, (bool, int, float, np.generic)) for v in vals) and vals:
                a = np.asarray(vals)
            else:
                bad = next(v for v in vals if not isinstance(v, str))
                raise TypeError(f"parquet_lite: column {name!r}: value {bad!r} is neither a "
                                f"string nor a number (nulls are not written)")
        else:
            pack = struct.Struct("<i").pack
            enc = [v.encode("utf-8") for v in vals]
            data = b"".join(pack(len(b)) + b for b in enc)
            return _BYTE_ARRAY, _utf8(), data, len(enc)
    if a.ndim != 1:
        raise ValueError(f"parquet_lite: column {name!r} has shape {a.shape}, expected (n,)")
    k = a.dtype
    if k == np.float64:
        ptype, data = _DOUBLE, a.astype("<f8", copy=False).tobytes()
    elif k == np.float32:
        ptype, data = _FLOAT, a.astype("<f4", copy=False).tobytes()
    elif k == np.int64:
        ptype, data = _INT64, a.astype("<i8", copy=False).tobytes()
    elif k == np.int32:
        ptype, data = _INT32, a.astype("<i4", copy=False).tobytes()
    elif k == np.bool_:
        ptype, data = _BOOLEAN, np.packbits(a, bitorder="little").tobytes()
    else:
        raise TypeError(f"parquet_lite: column {name!r}: dtype {k} is not written (float64, "
                        f"float32, int64, int32, bool or str)")
    return ptype, None, data, len(a)


def _utf8():
    return _Struct().struct(1, _Struct())          # LogicalType{STRING: StringType{}}


def _def_levels(n: int) -> bytes:
    """All n values defined (max definition level 1): one RLE run, 4-byte length first."""
    run = _varint(n << 1) + b"\x01"
    return struct.pack("<i", len(run)) + run


def table_bytes(cols: dict) -> bytes:
    """The Parquet file of ``cols`` ({name: 1-D array or sequence of str}, all of one
    length) as bytes (see the module doc)."""
    if not cols:
        raise ValueError("parquet_lite: a table needs at least one column")
    out = bytearray(MAGIC)
    schema = [_Struct().string(4, "schema").i32(5, len(cols))]
    chunks = []
    n_rows = None
    total = 0
    for name, values in cols.items():
        ptype, logical, data, n = _column(str(name), values)
        if n_rows is None:
            n_rows = n
        elif n != n_rows:
            raise ValueError(f"parquet_lite: column {name!r} has {n} rows, the first column {n_rows}")
        body = _def_levels(n) + data
        if len(body) >= 2 ** 31:
            raise ValueError(f"parquet_lite: column {name!r}: page of {len(body)} bytes (>= 2 GiB)")
        dph = _Struct().i32(1, n).i32(2, _PLAIN).i32(3, _RLE).i32(4, _RLE)
        ph = _Struct().i32(1, _DATA_PAGE).i32(2, len(body)).i32(3, len(body)).struct(5, dph).end()
        offset = len(out)
        out += ph
        out += body
        size = len(ph) + len(body)
        total += size
        md = (_Struct().i32(1, ptype).list_i32(2, [_PLAIN, _RLE]).list_string(3, [str(name)])
              .i32(4, _UNCOMPRESSED).i64(5, n).i64(6, size).i64(7, size).i64(9, offset))
        chunks.append(_Struct().i64(2, offset).struct(3, md))
        el = _Struct().i32(1, ptype).i32(3, _OPTIONAL).string(4, str(name))
        if logical is not None:
            el.i32(6, _UTF8).struct(10, logical)
        schema.append(el)
    rg = _Struct().list_struct(1, chunks).i64(2, total).i64(3, n_rows)
    meta = (_Struct().i32(1, 1).list_struct(2, schema).i64(3, n_rows).list_struct(4, [rg])
            .string(6, CREATED_BY).end())
    out += meta
    out += struct.pack("<i", len(meta))
    out += MAGIC
    return bytes(out)


def write_table(path, cols: dict) -> None:
    """Write ``cols`` as a Parquet file at ``path``, atomically (see :func:`table_bytes`)."""
    data = table_bytes(cols)
    with atomic_write(path, "wb", encoding=None) as f:
        f.write(data)
