"""Benchmark: deepnav as a user runs it -- whole processes, start-up included.

Run: .venv/bin/python benchmarks/bench_whole_process.py [--rounds 7] [--cold] [--baseline DIR]

1. ``deepnav spp`` on the 24-h, 30-s station day of ``bench_spp.py`` (simulated there:
   2880 epochs, GPS, RINEX 2.11; there is no such file in the shared data) with its
   default options and figures, and with ``--no-plots``, against RTKLIB 2.4.3's
   ``postpos`` (``pyrtklib``, single point, GPS, broadcast ionosphere, Saastamoinen,
   10 deg) run the same way: a fresh ``python`` that imports pyrtklib, reads both files
   and writes the .pos. Each command a subprocess, interleaved over ``--rounds``
   rounds (load from other jobs hits every command alike); reported: the median and the
   best of each, and the ratio of the medians RTKLIB / deepnav (target >= 1); also each
   command's CPU time (user + system of the child, ``getrusage``), less sensitive to the
   load than the wall time.
2. Start-up: ``deepnav --help`` and a usage error (``deepnav spp --bogus``), same rounds
   (target <= 0.15 s).
3. ``--cold``: ``deepnav process examples/process_drive_0708.toml`` with numba's cache
   removed (every ``*.nbi``/``*.nbc`` under ``src/``), then ``deepnav warmup`` (what
   ``make`` runs after installing) and the first ``process`` after it (with the numba
   specializations it had to compile: new ``.nbc`` files), then warm runs.
   Needs the shared drive-0708 data; removes and rebuilds this tree's numba cache.
4. ``--baseline DIR``: the two ``deepnav spp`` commands once more with ``PYTHONPATH=DIR/src``
   (another revision, e.g. ``git archive REV src | tar -x -C DIR``), interleaved with the
   rest, so before and after are measured in the same run under the same load.

Byte code: every command runs as an installed program does, from cached ``.pyc`` files
(``pip install`` compiles them; an editable install writes them on the first run). The
children do not inherit ``PYTHONDONTWRITEBYTECODE`` (set in some shells and CI jobs:
without ``.pyc`` every deepnav module is compiled again on every run), and the untimed
first round writes them. ``--no-pyc`` measures that case: both deepnav trees are copied
without their ``__pycache__`` and run with ``PYTHONDONTWRITEBYTECODE=1`` (site-packages
keep their installed ``.pyc``, RTKLIB's side is unchanged).
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

RTK = r"""
import math, sys
import pyrtklib as p
obs, nav, out = sys.argv[1:4]
popt = p.prcopt_default
popt.mode = p.PMODE_SINGLE
popt.navsys = p.SYS_GPS
popt.ionoopt = p.IONOOPT_BRDC
popt.tropopt = 1
popt.elmin = 10.0 * math.pi / 180.0
sopt = p.solopt_default
sopt.posf = 0
ret = p.postpos(p.gtime_t(), p.gtime_t(), 0.0, 0.0, popt, sopt, p.filopt_t(), [obs, nav], 2,
                p.Arr1Dchar(out), "", "")
sys.exit(ret)
"""


def _deepnav() -> list[str]:
    exe = Path(sys.executable).with_name("deepnav")
    return [str(exe)] if exe.exists() else [sys.executable, "-c", "from deepnav.cli.main import app; app()"]


PYC = True           # children write and use .pyc (see the module doc); --no-pyc: none


def _env(src: Path = ROOT / "src"):
    env = dict(os.environ, PYTHONPATH=str(src) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if PYC:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _bare_copy(src: Path, dst: Path) -> Path:
    """A copy of the package tree ``src`` without its ``__pycache__`` (for --no-pyc)."""
    import shutil
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


CPU: dict = {}       # command key -> CPU seconds (user + system) of each timed run


def _cpu() -> float:
    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    return u.ru_utime + u.ru_stime


def timed(cmd, ok=(0,), src: Path = ROOT / "src", key=None) -> float:
    """Wall time of one run (and, with ``key``, its CPU time into ``CPU[key]``)."""
    c0 = _cpu()
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=_env(src), cwd=ROOT)
    dt = time.perf_counter() - t
    if key is not None:
        CPU.setdefault(key, []).append(_cpu() - c0)
    if r.returncode not in ok:
        raise RuntimeError(f"{' '.join(map(str, cmd))}: exit {r.returncode}: {r.stderr[-400:]}")
    return dt


def spp_and_startup(rounds: int, baseline: Path | None = None) -> dict:
    import bench_spp
    dn = _deepnav()
    dn_base = dn                     # the same launcher; PYTHONPATH picks the tree
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        obs, nav, n_ep, _ = bench_spp.make_day(tmp)
        jobs = {
            "rtklib postpos": [sys.executable, "-c", RTK, str(obs), str(nav), str(tmp / "rtk.pos")],
            "deepnav spp (defaults, figures)": dn + ["spp", str(obs), str(nav), "-o", str(tmp / "a")],
            "deepnav spp --no-plots": dn + ["spp", str(obs), str(nav), "-o", str(tmp / "b"), "--no-plots"],
            "deepnav --help": dn + ["--help"],
            "deepnav spp --bogus (usage error)": dn + ["spp", "--bogus"],
        }
        here = ROOT / "src" if PYC else _bare_copy(ROOT / "src", tmp / "src_now")
        src = {k: here for k in jobs}
        if baseline is not None:
            bsrc = Path(baseline).resolve() / "src"
            if not PYC:
                bsrc = _bare_copy(bsrc, tmp / "src_base")
            jobs["baseline spp (defaults, figures)"] = dn_base + ["spp", str(obs), str(nav), "-o",
                                                                  str(tmp / "c")]
            jobs["baseline spp --no-plots"] = dn_base + ["spp", str(obs), str(nav), "-o", str(tmp / "d"),
                                                         "--no-plots"]
            src.update({k: bsrc for k in jobs if k.startswith("baseline")})
        ok = {"deepnav spp --bogus (usage error)": (2,)}
        runs = {k: [] for k in jobs}
        for k, c in jobs.items():                    # once untimed: file cache, .pyc
            timed(c, ok.get(k, (0,)), src[k])
        for _ in range(rounds):
            for k, c in jobs.items():
                runs[k].append(timed(c, ok.get(k, (0,)), src[k], key=k))
    res = {"epochs": n_ep, "runs": runs, "median": {k: statistics.median(v) for k, v in runs.items()},
           "cpu_median": {k: statistics.median(CPU[k]) for k in runs},
           "best": {k: min(v) for k, v in runs.items()}}
    m = res["median"]
    res["ratio_figures"] = m["rtklib postpos"] / m["deepnav spp (defaults, figures)"]
    res["ratio_no_plots"] = m["rtklib postpos"] / m["deepnav spp --no-plots"]
    if baseline is not None:
        res["ratio_baseline_figures"] = m["rtklib postpos"] / m["baseline spp (defaults, figures)"]
        res["ratio_baseline_no_plots"] = m["rtklib postpos"] / m["baseline spp --no-plots"]
    return res


def _clear_cache() -> int:
    n = 0
    for p in (ROOT / "src").rglob("*"):
        if p.suffix in (".nbi", ".nbc"):
            p.unlink()
            n += 1
    return n


def _cached() -> set:
    """numba's cached machine code under src/ (one ``.nbc`` per compiled specialization)."""
    return {p for p in (ROOT / "src").rglob("*.nbc")}


def cold(rounds: int) -> dict | None:
    cfg = ROOT / "examples" / "process_drive_0708.toml"
    if not (ROOT.parent / "shared" / "data" / "drive-0708").exists():
        print("skip --cold: ../shared/data/drive-0708 absent")
        return None
    dn = _deepnav()
    with tempfile.TemporaryDirectory() as td:
        out = lambda k: ["-o", str(Path(td) / f"o{k}")]          # noqa: E731
        _clear_cache()
        res = {"cold_process_s": timed(dn + ["process", str(cfg)] + out("c"), (0, 3))}
        _clear_cache()
        res["warmup_s"] = timed(dn + ["warmup"])
        before = _cached()
        res["first_after_warmup_s"] = timed(dn + ["process", str(cfg)] + out("f"), (0, 3))
        res["compiled_by_first_run"] = sorted(p.name for p in _cached() - before)
        res["warm_s"] = [timed(dn + ["process", str(cfg)] + out(f"w{i}"), (0, 3)) for i in range(rounds)]
    return res


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--cold", action="store_true")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a tree with src/deepnav of another revision, timed alongside")
    ap.add_argument("--no-pyc", action="store_true",
                    help="deepnav without .pyc (copies without __pycache__, PYTHONDONTWRITEBYTECODE=1)")
    a = ap.parse_args(argv)
    global PYC
    PYC = not a.no_pyc
    la = lambda: "/".join(f"{v:.2f}" for v in os.getloadavg())      # noqa: E731
    print(f"{os.cpu_count()} CPUs, load avg {la()}; deepnav "
          f"{'from .pyc' if PYC else 'without .pyc (every module compiled at every run)'}")
    r = spp_and_startup(a.rounds, a.baseline)
    print(f"station day: {r['epochs']} epochs; {a.rounds} interleaved rounds, whole processes")
    for k, v in r["runs"].items():
        print(f"  {k:<36s} median {r['median'][k]:6.3f} s  best {r['best'][k]:6.3f} s  "
              f"CPU {r['cpu_median'][k]:6.3f} s  ({' '.join(f'{x:.2f}' for x in v)})")
    print(f"ratio RTKLIB / deepnav (medians): {r['ratio_figures']:.2f} with the default figures, "
          f"{r['ratio_no_plots']:.2f} with --no-plots; target >= 1")
    cm = r["cpu_median"]
    print(f"CPU time (user + system, median) RTKLIB / deepnav: "
          f"{cm['rtklib postpos'] / cm['deepnav spp (defaults, figures)']:.2f} with the default figures, "
          f"{cm['rtklib postpos'] / cm['deepnav spp --no-plots']:.2f} with --no-plots")
    if a.baseline is not None:
        print(f"baseline ({a.baseline}): {r['ratio_baseline_figures']:.2f} with the default figures, "
              f"{r['ratio_baseline_no_plots']:.2f} with --no-plots")
    if a.cold:
        c = cold(3)
        if c:
            print(f"process drive-0708: cold (cache removed) {c['cold_process_s']:.1f} s; deepnav warmup "
                  f"{c['warmup_s']:.1f} s; first run after it {c['first_after_warmup_s']:.1f} s, compiling "
                  f"{len(c['compiled_by_first_run'])} specialization(s) "
                  f"{' '.join(c['compiled_by_first_run'])}; warm {' '.join(f'{x:.1f}' for x in c['warm_s'])} s")
    print(f"load avg at the end {la()}")


if __name__ == "__main__":
    main(sys.argv[1:])
