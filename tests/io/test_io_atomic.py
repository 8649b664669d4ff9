"""Atomic file and directory output."""
import os

import pytest

from deepnav.io.atomic import atomic_output_dir, atomic_write, atomic_write_bytes, atomic_write_text


def test_atomic_write_success_and_failure(tmp_path):
    p = tmp_path / "out.txt"
    atomic_write_text(p, "one")
    assert p.read_text() == "one"
    with pytest.raises(RuntimeError):
        with atomic_write(p) as f:
            f.write("two, half written")
            raise RuntimeError("boom")
    assert p.read_text() == "one"                     # untouched
    assert os.listdir(tmp_path) == ["out.txt"]        # no temporary left behind
    atomic_write_bytes(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    with pytest.raises(ValueError):
        with atomic_write(p, "a"):
            pass


def test_atomic_write_temp_in_same_dir(tmp_path):
    p = tmp_path / "sub" / "x.bin"
    with atomic_write(p, "wb") as f:
        names = os.listdir(p.parent)
        assert len(names) == 1 and names[0].startswith(".x.bin.") and names[0].endswith(".tmp")
        assert not p.exists()
        f.write(b"abc")
    assert p.read_bytes() == b"abc"


def test_atomic_output_dir(tmp_path):
    d = tmp_path / "run1"
    with atomic_output_dir(d) as tmp:
        (tmp / "a.txt").write_text("a")
        assert not d.exists()
    assert (d / "a.txt").read_text() == "a"
    with pytest.raises(FileExistsError):
        with atomic_output_dir(d):
            pass
    with pytest.raises(KeyError):
        with atomic_output_dir(d, overwrite=True) as tmp:
            (tmp / "b.txt").write_text("b")
            raise KeyError("fail")
    assert sorted(os.listdir(d)) == ["a.txt"]          # old content kept on failure
    with atomic_output_dir(d, overwrite=True) as tmp:
        (tmp / "b.txt").write_text("b")
    assert sorted(os.listdir(d)) == ["b.txt"]
    assert sorted(os.listdir(tmp_path)) == ["run1"]    # no leftovers
