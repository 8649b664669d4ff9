"""deepnav.io.parquet_lite: the files read back by pyarrow (the external authority: its
C++ Parquet reader checks page headers, sizes and the footer) as the same table, with
the same schema, that pyarrow's own writer gives."""
from __future__ import annotations

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from deepnav.io.parquet_lite import table_bytes, write_table  # noqa: E402


def _cols(n, rng):
    cols = {
        "week": np.full(n, 1590, np.int64),
        "sow_s": 345600.0 + 30.0 * np.arange(n) + 1e-4,
        "i32": rng.integers(-2 ** 31, 2 ** 31, n).astype(np.int32),
        "i64": rng.integers(-2 ** 62, 2 ** 62, n),
        "f32": rng.normal(size=n).astype(np.float32),
        "flag": rng.random(n) < 0.3,
        "excluded": [("" if k % 3 else f"G{k % 32 + 1:02d} E{k % 7:02d}") for k in range(n)],
        "uni": ["é ü 北斗"[: k % 6] for k in range(n)],
    }
    for k in range(20):             # more than 15 columns: the long form of Thrift's list header
        x = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8)
        cols[f"c{k}_m"] = x
    x = cols["c0_m"]
    if n >= 4:
        x[:4] = [np.nan, np.inf, -np.inf, -0.0]
    return cols


def _same(path, cols, tmp_path):
    ref = tmp_path / "ref.parquet"
    # a list of str is a string column even when empty (pyarrow would infer 'null')
    pq.write_table(pa.table({k: pa.array(v, pa.string()) if isinstance(v, list) and
                             all(isinstance(x, str) for x in v) else v for k, v in cols.items()}), ref)
    a, b = pq.read_table(path), pq.read_table(ref)
    assert a.schema.equals(b.schema), (a.schema, b.schema)
    assert a.num_rows == b.num_rows == len(next(iter(cols.values())))
    for name in cols:
        x, y = a[name].to_numpy(zero_copy_only=False), b[name].to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y)          # NaN == NaN here; -0.0 kept below
            assert np.array_equal(np.signbit(x), np.signbit(y))
        else:
            assert x.tolist() == y.tolist(), name
    return a


@pytest.mark.parametrize("n", [0, 1, 5, 2880, 100_003])
def test_same_table_as_pyarrow_writes(tmp_path, n):
    cols = _cols(n, np.random.default_rng(n))
    path = tmp_path / "t.parquet"
    write_table(path, cols)
    a = _same(path, cols, tmp_path)
    assert all(f.nullable for f in a.schema)                # Arrow's default fields
    md = pq.ParquetFile(path).metadata
    assert md.num_row_groups == 1 and md.num_rows == n and md.num_columns == len(cols)
    assert md.created_by.startswith("deepnav")


def test_spp_columns(tmp_path):
    """The exact kinds of ``deepnav spp``'s table: int64, float64, str."""
    cols = {"week": np.array([1590, 1590]), "x_m": np.array([-3976219.5, np.nan]),
            "n_used": np.array([9, 0], np.int64), "excluded": ["G05", ""]}
    write_table(tmp_path / "s.parquet", cols)
    t = _same(tmp_path / "s.parquet", cols, tmp_path)
    assert [str(f.type) for f in t.schema] == ["int64", "double", "int64", "string"]


def test_python_lists_of_numbers(tmp_path):
    cols = {"a": [1, 2, 3], "b": [0.5, 1.5, np.nan]}
    write_table(tmp_path / "l.parquet", cols)
    _same(tmp_path / "l.parquet", cols, tmp_path)


@pytest.mark.parametrize("cols,exc,text", [
    ({}, ValueError, "at least one column"),
    ({"s": ["a", None]}, TypeError, "'s'"),
    ({"u": np.arange(3, dtype=np.uint8)}, TypeError, "'u': dtype uint8"),
    ({"m": np.zeros((3, 2))}, ValueError, "'m' has shape (3, 2)"),
    ({"a": np.zeros(3), "b": np.zeros(4)}, ValueError, "'b' has 4 rows"),
    ({"t": np.array([0], dtype="datetime64[s]")}, TypeError, "'t'"),
])
def test_refused_tables_name_the_column(tmp_path, cols, exc, text):
    with pytest.raises(exc) as e:
        write_table(tmp_path / "x.parquet", cols)
    assert text in str(e.value)
    assert not any(tmp_path.iterdir())          # nothing written, no temporary left


def test_bytes_frame():
    b = table_bytes({"a": np.arange(3.0)})
    assert b[:4] == b"PAR1" and b[-4:] == b"PAR1"
    footer = int.from_bytes(b[-8:-4], "little")
    assert 0 < footer < len(b) - 12
