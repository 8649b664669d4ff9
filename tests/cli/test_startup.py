"""Start-up: ``deepnav --help`` and usage errors load the command line only; ``deepnav
spp`` loads numpy and nothing heavier.

Each case runs in a fresh interpreter (a subprocess, as a user runs it) and lists the
heavy packages present in ``sys.modules`` afterwards: none of numba, matplotlib, pandas,
scipy, dask, pyarrow, numpy, rich or pydantic (typer 0.29 would import pydantic for the
first parsed option; :func:`deepnav.cli.common._install_light_coercion` avoids it). The
time is measured by ``benchmarks/bench_startup.py``, not here."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import List, Optional

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
HEAVY = ("numba", "matplotlib", "pandas", "scipy", "dask", "pyarrow", "numpy", "rich", "pydantic")

_PROBE = r"""
import json, sys
from deepnav.cli.main import app
try:
    app(sys.argv[1:], prog_name="deepnav")
except SystemExit as e:
    code = e.code
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(HEAVY))
print(json.dumps({"code": code, "heavy": heavy}))
"""


def _probe(*args):
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code = f"HEAVY = {HEAVY!r}\n" + _PROBE
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env,
                       timeout=60)
    return json.loads(r.stdout.strip().splitlines()[-1]), r


@pytest.mark.parametrize("args,code", [
    (["--help"], 0),
    (["spp", "--help"], 0),
    (["process", "--help"], 0),
    (["spp", "--bogus"], 2),                                   # unknown option
    (["montecarlo", "--runs", "abc", "-o", "OUT"], 2),         # a value of the wrong type
    (["spp", "obs.o", "-o", "OUT", "--el-mask", "x"], 2),
    (["design", "-o", "OUT", "--pulses", "x"], 2),
    (["nosuchcommand"], 2),
])
def test_help_and_usage_errors_import_no_heavy_module(args, code):
    out, r = _probe(*args)
    assert out["code"] == code, r.stderr
    assert out["heavy"] == [], f"deepnav {' '.join(args)} imported {out['heavy']}"
    if code == 2:
        assert r.stderr.startswith("error: deepnav"), r.stderr


def test_the_probe_sees_a_command_that_does_import():
    """The probe can fail: a command that runs (here a usage error found only by the
    command body, after its imports) does show numpy."""
    out, r = _probe("spp", "missing.o", "-o", "OUT", "--systems", "Q")
    assert out["code"] == 2, r.stderr
    assert "numpy" in out["heavy"]


STATION = Path(os.environ.get("DEEPNAV_SHARED_DATA", SRC.parents[1] / "shared" / "data")) \
    / "station-0759-2005-04-02"


def test_spp_run_imports_numpy_only(tmp_path):
    """A whole ``deepnav spp`` run (figures and the Parquet table included) loads numpy and
    none of the other heavy packages: its table is written by deepnav.io.parquet_lite, its
    figures by deepnav.plots.svg (issue 22: pyarrow's import alone was 0.15-0.5 s)."""
    obs, nav = STATION / "07590920.05o", STATION / "07590920.05n"
    if not obs.exists():
        pytest.skip(f"{obs} absent")
    out, r = _probe("spp", str(obs), str(nav), "-o", str(tmp_path / "out"))
    assert out["code"] == 0, r.stderr
    assert out["heavy"] == ["numpy"], out["heavy"]
    assert {p.name for p in (tmp_path / "out").iterdir()} >= {"spp.parquet", "spp.pos", "dop.svg"}


_ROUTE = r"""
import sys
from deepnav.cli.main import app
if sys.argv[1] == "whole":                       # the group of every command
    from typer.main import get_command
    get_command(app)(sys.argv[2:], prog_name="deepnav")
else:                                            # app(): spp through its own small group
    app(sys.argv[2:], prog_name="deepnav")
"""


@pytest.mark.parametrize("args", [
    ["spp", "--help"], ["spp"], ["spp", "--bogus"], ["spp", "a.o", "-o", "OUT", "--el-mask", "x"],
    ["spp", "missing.o", "b.n", "-o", "OUT"], ["spp", "x.o", "-o", "OUT", "--systems", "Q"],
    ["spp", "STATION", "-o", "OUT"], ["spp", "STATION", "NAV", "-o", "OUT", "--no-plots"],
])
def test_spp_route_is_the_whole_group(tmp_path, args):
    """``deepnav spp ...`` (dispatched to a group holding spp alone) prints, writes and
    exits as the group of all commands does."""
    obs = STATION / "07590920.05o"
    if "STATION" in args and not obs.exists():
        pytest.skip(f"{obs} absent")
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    seen = []
    for route in ("whole", "app"):
        a = [str(obs) if x == "STATION" else str(STATION / "07590920.05n") if x == "NAV"
             else str(tmp_path / route) if x == "OUT" else x for x in args]
        r = subprocess.run([sys.executable, "-c", _ROUTE, route, *a], capture_output=True, text=True,
                           env=env, timeout=120)
        out = r.stdout.replace(str(tmp_path / route), "OUT")
        out = "\n".join(x.rsplit(" (", 1)[0] if x.startswith("wrote ") else x for x in out.splitlines())
        files = sorted(p.name for p in (tmp_path / route).iterdir()) if (tmp_path / route).exists() else None
        seen.append((r.returncode, out, r.stderr.replace(str(tmp_path / route), "OUT"), files))
    assert seen[0] == seen[1]


def test_light_coercion_converts_like_typer():
    """The fast conversion gives the annotated types (float option from '12', int, Path,
    an Optional left None, a list of str) and typer's message for a bad value."""
    import typer
    from typer.testing import CliRunner

    from deepnav.cli.common import OneLineErrors
    app = typer.Typer(cls=OneLineErrors)
    seen = {}

    @app.command()
    def c(p: Path = typer.Argument(...), x: float = typer.Option(1.0), n: int = typer.Option(2),
          s: Optional[str] = typer.Option(None), t: List[str] = typer.Option([]), f: bool = typer.Option(False)):
        seen.update(p=p, x=x, n=n, s=s, t=t, f=f)

    @app.command()
    def d():
        pass
    r = CliRunner().invoke(app, ["c", "a/b", "--x", "12", "--n", "3", "--t", "u", "--t", "v", "--f"])
    assert r.exit_code == 0, r.output
    assert seen == {"p": Path("a/b"), "x": 12.0, "n": 3, "s": None, "t": ["u", "v"], "f": True}
    assert type(seen["x"]) is float and type(seen["n"]) is int
    r = CliRunner().invoke(app, ["c", "a", "--n", "1.5"])
    assert r.exit_code == 2 and "'1.5' is not a valid integer" in r.output


def test_warmup_job_runs_the_loose_pipeline(tmp_path):
    """`deepnav warmup`'s synthetic job is a valid loose run (exit 0 or 3; a failure raises),
    and its inputs are what the docstring says: 40 s at 100 Hz, .pos at 4 Hz."""
    from deepnav.cli.warmup import _write_case, warmup
    cfg = _write_case(tmp_path)
    assert len((tmp_path / "imu.csv").read_text().splitlines()) == 4001
    assert "coupling = \"loose\"" in cfg.read_text()
    assert warmup() > 0
