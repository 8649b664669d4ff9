"""Compressed inputs (issue 21 item 2): a decompression bomb (a 2 MB ``.gz`` observation file
inflating to 2 GiB: before, a ``MemoryError`` traceback after 105 s) is refused while it
inflates, with one ``error:`` line naming the file, the layer and the limit, exit 2, nothing
written. The limit (1 GiB) is set lower here through ``DEEPNAV_MAX_DECOMPRESSED_MB`` to keep
the case cheap; ``DEEPNAV_REL_LARGE=1`` runs it at the default limit too (about 10 s)."""
from __future__ import annotations

import gzip
import os

import pytest

HEADER = b"     2.11           OBSERVATION DATA    G (GPS)             RINEX VERSION / TYPE\n"


def _bomb(tmp_path, name="bomb.05o.gz", gib=2):
    member = gzip.compress(b"\0" * (16 << 20), 9)          # 16 MiB of zeros -> 16 kB
    p = tmp_path / name
    p.write_bytes(gzip.compress(HEADER) + member * (64 * gib))     # gzip members concatenated
    return p


def test_bomb_refused_through_spp(tmp_path, rel, monkeypatch):
    monkeypatch.setenv("DEEPNAV_MAX_DECOMPRESSED_MB", "16")
    nav = rel.need(rel.STATION / "07590920.05n")
    bomb = _bomb(tmp_path)
    assert bomb.stat().st_size < 3e6
    code, err, _ = rel.spp_cli(bomb, nav, tmp_path / "out")
    rel.assert_refused(code, err, tmp_path / "out", "bomb.05o.gz", "gzip", "16 MiB",
                       "DEEPNAV_MAX_DECOMPRESSED_MB")
    assert "MemoryError" not in err[0]


@pytest.mark.parametrize("kind", ["bz2", "Z", "zip"])
def test_bomb_refused_in_every_layer(tmp_path, kind):
    import bz2
    import io
    import zipfile

    import ncompress

    from deepnav.io.compressed import read_bytes
    from deepnav.io.errors import InputError
    raw = HEADER + b" " * (8 << 20)
    if kind == "bz2":
        data = bz2.compress(raw)
    elif kind == "Z":
        data = ncompress.compress(raw)
    else:
        b = io.BytesIO()
        with zipfile.ZipFile(b, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("obs.05o", raw)
        data = b.getvalue()
    p = tmp_path / f"obs.{kind}"
    p.write_bytes(data)
    assert len(read_bytes(p)) == len(raw)                   # under the default limit: read whole
    with pytest.raises(InputError) as ei:
        read_bytes(p, max_bytes=1 << 20)
    assert ei.value.file == p.name and "inflate to more than 1 MiB" in str(ei.value)


@pytest.mark.parametrize("val", ["0", "-5", "nan", "abc", "inf"])
def test_bad_limit_variable_named(tmp_path, monkeypatch, val):
    from deepnav.io.compressed import read_bytes
    from deepnav.io.errors import InputError
    monkeypatch.setenv("DEEPNAV_MAX_DECOMPRESSED_MB", val)
    p = tmp_path / "x.gz"
    p.write_bytes(gzip.compress(HEADER))
    with pytest.raises(InputError) as ei:
        read_bytes(p)
    assert "DEEPNAV_MAX_DECOMPRESSED_MB" in str(ei.value) and "positive number" in str(ei.value)


@pytest.mark.skipif(not os.environ.get("DEEPNAV_REL_LARGE"), reason="set DEEPNAV_REL_LARGE=1 (about 10 s, 1 GiB)")
def test_bomb_refused_at_the_default_limit(tmp_path, rel, monkeypatch):
    monkeypatch.delenv("DEEPNAV_MAX_DECOMPRESSED_MB", raising=False)
    nav = rel.need(rel.STATION / "07590920.05n")
    code, err, _ = rel.spp_cli(_bomb(tmp_path), nav, tmp_path / "out")
    rel.assert_refused(code, err, tmp_path / "out", "bomb.05o.gz", "1024 MiB")
