"""The ``deepnav`` console script (``deepnav.cli.entry``): ``deepnav spp`` runs without
importing typer/click/rich and gives what the typer command gives -- the same files byte
for byte, the same stdout (but the elapsed seconds), stderr and exit code -- and every
other call (help, usage errors, other commands) is the typer app's. Station day of
``benchmarks/bench_spp.py`` (simulated; no shared data needed)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENTRY = [sys.executable, "-c", "import sys; from deepnav.cli.entry import main; sys.argv[0] = 'deepnav'; main()"]
TYPER = [sys.executable, "-c", "import sys; from deepnav.cli.main import app; sys.argv[0] = 'deepnav'; app()"]


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _run(cmd, *args, cwd=None):
    r = subprocess.run(cmd + list(map(str, args)), capture_output=True, text=True, env=_env(), cwd=cwd)
    return r.returncode, re.sub(r"\(\d+\.\d+ s\)", "(T s)", r.stdout), r.stderr


@pytest.fixture(scope="module")
def day(tmp_path_factory):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_spp
    d = tmp_path_factory.mktemp("day")
    out = bench_spp.make_day(d)
    return out[0], out[1]


def test_spp_quick_path_equals_typer(day, tmp_path):
    obs, nav = day
    a = _run(ENTRY, "spp", obs, nav, "-o", tmp_path / "a", "--systems", "g", cwd=tmp_path)
    b = _run(TYPER, "spp", obs, nav, "-o", tmp_path / "b", "--systems", "g", cwd=tmp_path)
    assert a[0] == b[0] == 0
    assert a[1].replace(str(tmp_path / "a"), "OUT") == b[1].replace(str(tmp_path / "b"), "OUT")
    assert a[2] == b[2]
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir()) and "spp.pos" in names
    for n in names:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes(), n


def test_spp_quick_path_imports_no_cli_framework(day, tmp_path):
    obs, nav = day
    code = ("import sys; from deepnav.cli.entry import main; sys.argv = ['deepnav', 'spp', sys.argv[1], sys.argv[2], "
            "'-o', sys.argv[3], '--no-plots']\ntry:\n    main()\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('typer', 'click', 'rich')))")
    r = subprocess.run([sys.executable, "-c", code, str(obs), str(nav), str(tmp_path / "o")], capture_output=True,
                       text=True, env=_env())
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize("args", [
    ["spp", "--bogus"],                               # unknown option: typer's one error line
    ["spp"],                                          # no argument: the command's help
    ["spp", "--help"],
    ["spp", "x.o", "-o"],                             # a missing value
    ["spp", "x.o", "-o", "out", "--el-mask", "abc"],  # a bad number
    ["spp", "/nonexistent.o", "-o", "OUT"],           # parsed quickly: the body's error line
    ["--help"],
])
def test_other_calls_same_as_typer(args, tmp_path):
    args = [str(tmp_path / "OUT") if a == "OUT" else a for a in args]
    a = _run(ENTRY, *args, cwd=tmp_path)
    b = _run(TYPER, *args, cwd=tmp_path)
    assert a == b
    assert not (tmp_path / "OUT").exists()
