"""``deepnav warmup``: compile the numba kernels of ``deepnav process`` into numba's
on-disk cache (``__pycache__`` beside the sources), so that the first real run does not
wait for the compiler.

numba compiles a kernel for the argument types of its first call and, with
``cache=True``, stores the machine code; a later process with the same types loads it
(~1 s for all of them) instead of compiling (~40 s on this machine for what a loose
``process`` run uses). This command makes those first calls on a tiny synthetic data set
written to a temporary directory: 40 s of a static, level IMU at 100 Hz (the CSV layout
of ``examples/process_drive_0708.toml``) with an RTK-like ``.pos`` at 4 Hz, processed
loosely with the 17-state layout, the non-holonomic, zero-velocity and
zero-angular-rate constraints, one outage window and the RTS smoother -- the kernels,
and the argument types, of a real loose run -- and then the yaw-free strapdown of the
heading search, which a tight hand-held run uses. The kernels of a tight run (raw
pseudoranges, the same engine kernel) need nothing more: measured after ``deepnav
warmup`` from an empty cache (docs/benchmarks.md), the first drive-0708 (loose), u-blox
walk (tight, heading search) and PSINS vehicle (tight, smoother) runs compile nothing.
``make`` runs it after installing
(the ``$(BIN)/deepnav`` target of the Makefile). Nothing is written outside the
temporary directory but the cache.
"""
from __future__ import annotations

import contextlib
import io
import tempfile
import time
from pathlib import Path

__all__ = ["warmup", "warmup_cli"]

_SOW0 = 243000.0
_WEEK = 2369

_CONFIG = """
[run]
plots = false
[imu]
format = "csv"
path = "imu.csv"
gyro_bias = "0.1 deg/s"
accel_bias = "10 mg"
gyro_sf = 1e-3
accel_sf = 1e-3
arw = "3.44 deg/sqrt(h)"
vrw = "1.2 m/s/sqrt(h)"
gyro_bi = "3.0 deg/h"
accel_bi = "0.16 mg"
bi_tau = "1000 s"
[imu.layout]
time_scale = "gps_sow"
rate_hz = "100 Hz"
[gnss]
format = "pos"
path = "rtk.pos"
q_scale = [1.0, 2.0, 5.0]
use_vel = false
[init]
mode = "static"
heading = "gyrocompass"
min_static = "10 s"
[filter]
coupling = "loose"
layout = "bias17"
gate = 400
cov_rate = "100 Hz"
lever_arm = ["0 m", "-0.05 m", "0 m"]
nhc = true
nhc_rate = "10 Hz"
zupt = true
zaru = true
[outage]
windows = [[243020.0, 243025.0]]
"""


def _write_case(d: Path) -> Path:
    import numpy as np

    from ..constants import DEG, OMEGA_E
    from ..earth import dcm_en_ned, geodetic_to_ecef, normal_gravity
    from ..io.pos_writer import write_pos
    lat, lon, h = 40.0966 * DEG, -105.1474 * DEG, 1601.0
    r0 = geodetic_to_ecef(lat, lon, h)
    r_ant = r0 + dcm_en_ned(lat, lon) @ np.array([0.0, -0.05, 0.0])
    g = normal_gravity(lat, h)
    w = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    t = _SOW0 + np.arange(1, 40 * 100 + 1) * 0.01
    rng = np.random.default_rng(1)
    gyro = w + rng.normal(0.0, 1e-4, (t.size, 3))
    acc = np.array([0.0, 0.0, -g]) + rng.normal(0.0, 1e-3, (t.size, 3))
    rows = "\n".join(f"{ti:.6f}," + ",".join(f"{x:.9e}" for x in (*gi, *ai)) for ti, gi, ai in zip(t, gyro, acc))
    (d / "imu.csv").write_text("time,gx,gy,gz,ax,ay,az\n" + rows + "\n")
    sow = _SOW0 + 1.0 + 0.25 * np.arange(4 * 38)
    cov = np.zeros((sow.size, 3, 3))
    cov[:, [0, 1, 2], [0, 1, 2]] = 0.01 ** 2
    write_pos(d / "rtk.pos", _WEEK, sow, r_ant + rng.normal(0, 0.005, (sow.size, 3)),
              q=np.where(np.arange(sow.size) % 7 == 3, 2, 1), ns=12, cov_e=cov)
    (d / "warmup.toml").write_text(_CONFIG)
    return d / "warmup.toml"


def warmup(verbose: bool = False) -> float:
    """Run the synthetic loose job once (outputs discarded); returns the seconds taken.
    Raises RuntimeError if the job fails (a broken install, not a data problem)."""
    from .process import process_command
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="deepnav-warmup-") as td:
        cfg = _write_case(Path(td))
        buf_o, buf_e = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(buf_o), contextlib.redirect_stderr(buf_e):
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                code = process_command(cfg, Path(td) / "out")
        if code not in (0, 3):
            raise RuntimeError(f"warm-up job failed (exit {code}): {buf_e.getvalue().strip()[:300]}")
        if verbose:
            print(buf_o.getvalue())
    _warm_heading_search()
    return time.perf_counter() - t0


def _warm_heading_search() -> None:
    """The yaw-free strapdown of ``[init] heading = "search"`` (a hand-held or tight run
    without a usable GNSS heading, e.g. ``examples/process_ubx_walk.toml``): not reached by
    the static loose job, so called once here with its argument types."""
    import numpy as np

    from ..ins.heading_align import yaw_free_sums
    yaw_free_sums(np.eye(3), np.zeros((2, 3)), np.zeros((2, 3)), np.full(2, 0.01))


def warmup_cli():
    """Compile the numba kernels of `deepnav process` into numba's disk cache (run by `make`)."""
    import typer
    s = warmup()
    typer.echo(f"deepnav warmup: the process kernels are compiled and cached ({s:.1f} s)")
