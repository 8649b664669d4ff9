"""Atomic file and directory output; the output-directory policy of every command."""
import os
import stat
import subprocess
import sys
import time

import pytest

from deepnav.io.atomic import (
    MARKER,
    OutputError,
    atomic_output_dir,
    atomic_write,
    atomic_write_bytes,
    atomic_write_text,
    check_output_dir,
)
from deepnav.io.errors import InputError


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


def test_atomic_output_dir_replaces_only_deepnav_outputs(tmp_path):
    d = tmp_path / "run1"
    with atomic_output_dir(d) as tmp:
        (tmp / "a.txt").write_text("a")
        assert not d.exists()
    assert sorted(os.listdir(d)) == [MARKER, "a.txt"]
    with pytest.raises(KeyError):
        with atomic_output_dir(d) as tmp:
            (tmp / "b.txt").write_text("b")
            raise KeyError("fail")
    assert sorted(os.listdir(d)) == [MARKER, "a.txt"]          # old content kept on failure
    with atomic_output_dir(d) as tmp:                          # a deepnav output: replaced
        (tmp / "b.txt").write_text("b")
    assert sorted(os.listdir(d)) == [MARKER, "b.txt"]
    assert sorted(os.listdir(tmp_path)) == ["run1"]            # no leftovers


def test_user_directory_refused_unless_forced(tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "thesis.tex").write_text("precious")
    with pytest.raises(OutputError) as ei:
        with atomic_output_dir(d):
            raise AssertionError("the body must not run")
    msg = str(ei.value)
    assert str(d) in msg and "thesis.tex" in msg and "--force" in msg
    assert isinstance(ei.value, InputError)
    assert (d / "thesis.tex").read_text() == "precious"
    assert sorted(os.listdir(tmp_path)) == ["mine"]
    with atomic_output_dir(d, force=True) as tmp:
        (tmp / "x").write_text("x")
    assert sorted(os.listdir(d)) == [MARKER, "x"]
    e = tmp_path / "empty"
    e.mkdir()
    with atomic_output_dir(e) as tmp:                          # an empty directory is fine
        (tmp / "y").write_text("y")
    assert (e / "y").exists()


def test_file_cwd_and_ancestors_refused(tmp_path, monkeypatch):
    f = tmp_path / "report.txt"
    f.write_text("keep")
    for force in (False, True):
        with pytest.raises(OutputError, match="not a directory"):
            check_output_dir(f, force=force)
    assert f.read_text() == "keep"
    sub = tmp_path / "w"
    sub.mkdir()
    monkeypatch.chdir(sub)
    for p in (".", "", str(sub), str(tmp_path), "..", "/"):
        with pytest.raises(OutputError, match="current directory|required"):
            check_output_dir(p, force=True)
    assert os.listdir(sub) == []


def test_unwritable_and_too_long(tmp_path):
    with pytest.raises(OutputError, match="too long"):
        check_output_dir(tmp_path / ("n" * 300))
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as root: permissions are not enforced")
        with pytest.raises(OutputError, match="permission denied") as ei:
            with atomic_output_dir(ro / "a" / "out"):
                pass
        assert str(ro / "a" / "out") in str(ei.value)
    finally:
        os.chmod(ro, 0o755)


def test_permissions_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        d = tmp_path / "o"
        with atomic_output_dir(d) as tmp:
            atomic_write_text(tmp / "s.json", "{}")          # mkstemp would give 0600
            (tmp / "sub").mkdir()
            (tmp / "sub" / "f.bin").write_bytes(b"1")
        assert stat.S_IMODE(os.stat(d).st_mode) == 0o755
        assert stat.S_IMODE(os.stat(d / "s.json").st_mode) == 0o644
        assert stat.S_IMODE(os.stat(d / "sub" / "f.bin").st_mode) == 0o644
        os.umask(0o077)
        with atomic_output_dir(d) as tmp:
            (tmp / "s.json").write_text("{}")
        assert stat.S_IMODE(os.stat(d).st_mode) == 0o700
        assert stat.S_IMODE(os.stat(d / "s.json").st_mode) == 0o600
    finally:
        os.umask(old)


def test_stale_temporaries_of_a_killed_run_are_removed(tmp_path):
    """A process killed inside atomic_output_dir leaves .OUT.*.tmp; the next run into
    OUT removes it, but not a foreign file with a similar name."""
    out = tmp_path / "o"
    code = (f"import os, signal\nfrom deepnav.io.atomic import atomic_output_dir\n"
            f"with atomic_output_dir({str(out)!r}) as d:\n"
            f"    (d / 'half').write_text('x')\n    os.kill(os.getpid(), signal.SIGKILL)\n")
    subprocess.run([sys.executable, "-c", code], check=False)
    stale = [n for n in os.listdir(tmp_path) if n.startswith(".o.")]
    assert len(stale) == 1 and stale[0].endswith(".tmp")
    (tmp_path / ".o.user-notes.tmp").write_text("not ours")    # not the mkdtemp pattern
    time.sleep(0.01)
    with atomic_output_dir(out) as d:
        (d / "a").write_text("a")
    assert sorted(os.listdir(tmp_path)) == [".o.user-notes.tmp", "o"]
