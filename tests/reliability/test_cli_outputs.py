"""Issue 14, items 4-5: one output policy for every command, and the error lines.

Generated cases (command x hazard): each asserts exit 2, exactly one ``error:`` line
naming the output path, no traceback, nothing written and the user's files intact.
The commands refuse before doing any work, so the inputs are dummies and the whole
file runs in a few seconds; the few runs that really write use a 4 s scenario."""
from __future__ import annotations

import errno
import os
import stat
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from deepnav.cli.main import app
from deepnav.io.atomic import MARKER

runner = CliRunner()

TINY = ('extends = "paper"\n[scenario]\nname = "tiny"\nduration = "4 s"\n'
        '[trajectory]\nrate = "50 Hz"\n[trajectory.ballistic]\nduration = "4 s"\n[gnss]\nrate = "1 Hz"\n')


@pytest.fixture
def inputs(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    (d / "tiny.toml").write_text(TINY)
    (d / "obs.05o").write_text("dummy\n")
    (d / "nav.05n").write_text("dummy\n")
    (d / "p.toml").write_text('[imu]\nformat = "psins_mat"\npath = "x.mat"\n')
    (d / "rec.bin").write_bytes(b"\0" * 64)
    return d


def _argv(cmd: str, d, out) -> list[str]:
    sc = str(d / "tiny.toml")
    return {
        "simulate": ["simulate", sc, "-o", out],
        "run": ["run", sc, "-o", out, "--no-figures"],
        "montecarlo": ["montecarlo", sc, "--runs", "1", "-o", out],
        "paper": ["paper", "--scenario", sc, "--runs", "1", "-o", out],
        "observability": ["observability", sc, "-o", out],
        "compare": ["compare", sc, "-o", out],
        "spp": ["spp", str(d / "obs.05o"), str(d / "nav.05n"), "-o", out],
        "process": ["process", str(d / "p.toml"), "-o", out],
        "acquire": ["acquire", str(d / "rec.bin"), "--format", "int8", "--fs", "4e6", "--fif", "0", "-o", out],
        "design": ["design", sc, "-o", out],
        "deep": ["deep", sc, "-o", out],
    }[cmd]


COMMANDS = ["simulate", "run", "montecarlo", "paper", "observability", "compare", "spp", "process", "acquire",
            "design", "deep"]


def _invoke(argv):
    r = runner.invoke(app, [str(a) for a in argv])
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    return r, err


def _one_error(r, err, *words):
    assert r.exit_code == 2, (r.exit_code, r.stderr, r.stdout, r.exception)
    lines = [ln for ln in err if ln.startswith("error:")]
    assert len(lines) == 1, err
    assert not any("Traceback" in ln for ln in err), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _snapshot(root):
    return sorted((str(p.relative_to(root)), p.read_bytes() if p.is_file() else b"")
                  for p in root.rglob("*"))


# ----------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("cmd", COMMANDS)
def test_user_directory_refused_and_intact(cmd, inputs, tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / "thesis.tex").write_text("three years of work")
    (out / "data").mkdir()
    (out / "data" / "raw.bin").write_bytes(b"\1\2")
    before = _snapshot(tmp_path)
    r, err = _invoke(_argv(cmd, inputs, out))
    _one_error(r, err, str(out), "not written by deepnav", "--force")
    assert _snapshot(tmp_path) == before                       # nothing deleted, nothing added


@pytest.mark.parametrize("cmd", COMMANDS)
def test_regular_file_refused_and_intact(cmd, inputs, tmp_path):
    out = tmp_path / "report.pdf"
    out.write_bytes(b"%PDF precious")
    before = _snapshot(tmp_path)
    r, err = _invoke(_argv(cmd, inputs, out) + ["--force"])   # even with --force
    _one_error(r, err, str(out), "not a directory")
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("cmd", COMMANDS)
@pytest.mark.parametrize("where", [".", "..", "CWD"])
def test_cwd_and_ancestors_refused(cmd, where, inputs, tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("mine")
    monkeypatch.chdir(work)
    before = _snapshot(tmp_path)
    r, err = _invoke(_argv(cmd, inputs, str(work) if where == "CWD" else where) + ["--force"])
    _one_error(r, err, "current directory")
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("cmd", COMMANDS)
@pytest.mark.parametrize("hazard", ["parent_is_file", "name_too_long"])
def test_bad_output_paths_clean_error(cmd, hazard, inputs, tmp_path):
    if hazard == "parent_is_file":
        (tmp_path / "afile").write_text("x")
        out, words = tmp_path / "afile" / "out", ("afile", "not a directory")
    else:
        out, words = tmp_path / ("n" * 300), ("too long",)
    before = _snapshot(tmp_path)
    r, err = _invoke(_argv(cmd, inputs, out))
    _one_error(r, err, *words)
    assert _snapshot(tmp_path) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores directory permissions")
@pytest.mark.parametrize("cmd", COMMANDS)
def test_read_only_parent_clean_error(cmd, inputs, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    try:
        r, err = _invoke(_argv(cmd, inputs, ro / "out"))
        _one_error(r, err, str(ro / "out"), "permission denied")
        assert os.listdir(ro) == []
    finally:
        os.chmod(ro, 0o755)


# ----------------------------------------------------------------------------- real writes
def test_own_output_replaced_user_dir_only_with_force_and_umask(inputs, tmp_path):
    out = tmp_path / "sim"
    old = os.umask(0o022)
    try:
        r, err = _invoke(_argv("simulate", inputs, out))
        assert r.exit_code == 0, r.stderr
        assert (out / MARKER).is_file() and (out / "truth.parquet").is_file()
        assert stat.S_IMODE(os.stat(out).st_mode) == 0o755
        assert stat.S_IMODE(os.stat(out / "summary.json").st_mode) == 0o644   # was 0600 (mkstemp)
        (out / "stale.txt").write_text("from the first run")
        r, err = _invoke(_argv("simulate", inputs, out))                     # deepnav output: replaced
        assert r.exit_code == 0 and not (out / "stale.txt").exists()
        (out / MARKER).unlink()                                               # now looks like a user dir
        r, err = _invoke(_argv("simulate", inputs, out))
        _one_error(r, err, str(out))
        assert (out / "truth.parquet").exists()
        r, err = _invoke(_argv("simulate", inputs, out) + ["--force"])
        assert r.exit_code == 0 and (out / MARKER).is_file()
        assert sorted(os.listdir(tmp_path)) == ["in", "sim"]                  # no temporaries left
    finally:
        os.umask(old)


def test_stale_temporaries_of_a_killed_run_removed(inputs, tmp_path):
    out = tmp_path / "o"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = tmp_path / ".o.k1ll3d00.tmp"
    stale.mkdir()
    (stale / MARKER).write_text(f"written by deepnav; pid={dead}\n")
    (stale / "truth.parquet").write_bytes(b"\0" * 1000)
    foreign = tmp_path / ".o.mine.tmp"              # not our pattern: kept
    foreign.write_text("user file")
    r, err = _invoke(_argv("simulate", inputs, out))
    assert r.exit_code == 0, r.stderr
    assert sorted(os.listdir(tmp_path)) == [".o.mine.tmp", "in", "o"]


def test_disk_full_while_writing_clean_error(inputs, tmp_path, monkeypatch):
    import deepnav.io.atomic as A

    def full(root):
        raise OSError(errno.ENOSPC, "No space left on device", str(root / "truth.parquet"))
    monkeypatch.setattr(A, "_fix_modes", full)
    out = tmp_path / "o"
    r, err = _invoke(_argv("simulate", inputs, out))
    _one_error(r, err, str(out), "no space left")
    assert sorted(os.listdir(tmp_path)) == ["in"]


def test_ctrl_c_one_line_exit_130_nothing_written(inputs, tmp_path, monkeypatch):
    import deepnav.pipeline as P

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(P, "simulate", interrupted)
    r, err = _invoke(_argv("simulate", inputs, tmp_path / "o"))
    assert r.exit_code == 130
    assert [ln for ln in err if ln.startswith("error:")] == ["error: interrupted (nothing written)"]
    assert sorted(os.listdir(tmp_path)) == ["in"]


# ----------------------------------------------------------------------------- messages
def test_error_text_printed_literally(tmp_path):
    """rich markup used to eat '[gnss]' ('error: probe.toml : key ...')."""
    p = tmp_path / "probe.toml"
    p.write_text('extends = "paper"\n[gnss]\npr_sigma = -3\n')
    r, err = _invoke(["run", p, "-o", tmp_path / "o"])
    line = _one_error(r, err, "probe.toml [gnss]: key 'pr_sigma'", "-3")
    assert "[gnss]" in line and not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, words", [
    (["montecarlo", "TINY", "--runs", "0"], ("--runs", "at least 1")),
    (["montecarlo", "TINY", "--runs", "1", "--workers", "0"], ("--workers", "at least 1")),
    (["paper", "--runs", "0"], ("--runs", "at least 1")),
    (["montecarlo", "TINY", "--runs", "1", "--scheduler", "tcp://127.0.0.1:9"], ("--scheduler", "cannot connect")),
    (["run", "nope"], ("'nope'", "no such file", "preset")),
    (["run", "TINY", "--seed", "-1"], ("--seed", "non-negative")),
    (["simulate", "TINY", "--seed", "-5"], ("--seed", "non-negative")),
])
def test_cli_options_refused(argv, words, inputs, tmp_path):
    import time
    argv = [str(inputs / "tiny.toml") if a == "TINY" else a for a in argv] + ["-o", str(tmp_path / "o")]
    t0 = time.perf_counter()
    r, err = _invoke(argv)
    _one_error(r, err, *words)
    assert time.perf_counter() - t0 < 10                   # a dead scheduler: 3 s, not 30 s + traceback
    assert not (tmp_path / "o").exists()


def test_undecodable_scenario_names_the_file(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes('[scenario]\nname = "caf\xe9"\n'.encode("latin-1"))
    r, err = _invoke(["simulate", p, "-o", tmp_path / "o"])
    _one_error(r, err, "latin1.toml", "UTF-8")
