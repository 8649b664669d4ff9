"""Value ranges of a loaded scenario: part of the schema, checked by
:func:`deepnav.scenarios.config.load_scenario` after the types and units.

* sigmas of measurement noise and of the filter's priors: finite and inside
  ``[lo, hi]`` (``lo > 0``: a zero or tiny sigma makes every residual fail the gate, and
  the filter silently runs as pure INS; a huge one overflows ``sigma^2``);
* instrument errors, random walks, process-noise factors, the gate: finite and ``>= 0``;
* correlation times, rates: finite and ``> 0``; Allan ``h0 > 0`` (it is the white
  frequency noise of the clock model: ``h0 <= 0`` makes the clock covariance singular);
* counts (Monte Carlo runs and workers, satellites kept) ``>= 1``;
* events: ``start >= 0``, ``duration > 0`` (an event after the end of the flight is allowed:
  a preset shortened by a user file keeps its events);
* size: the samples ``duration x rate`` must fit the memory available and a run must
  end in a bounded time: refused *before anything is allocated*, with the estimate.

Each failure raises :class:`ScenarioError` ``"<file> [table]: key 'k': ..."``.
"""
from __future__ import annotations

import math
import os

__all__ = ["check_ranges", "check_parallel_memory", "run_memory_bytes", "available_memory_bytes",
           "BYTES_PER_IMU_SAMPLE", "BYTES_PER_GNSS_EPOCH", "SECONDS_PER_SAMPLE", "MAX_RUN_SECONDS"]

# measured on the paper preset (peak RSS of simulate + estimate): 60 s vs 240 s at 200 Hz with
# GNSS at 10 Hz and at 100 Hz give ~1.3 kB per IMU sample and ~7 kB per GNSS epoch; the
# full 800 s flight peaks 970 MB above the interpreter (these constants: 1.12 GB).
# Speed: 184 us per IMU sample for the full flight (simulate 19.8 s + filter 9.4 s).
BYTES_PER_IMU_SAMPLE = 2000
BYTES_PER_GNSS_EPOCH = 10000
SECONDS_PER_SAMPLE = 250e-6
MAX_RUN_SECONDS = 24 * 3600.0


def available_memory_bytes() -> float:
    """MemAvailable of /proc/meminfo, capped by a cgroup (v2 or v1) limit; inf when unknown."""
    best = math.inf
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    best = float(line.split()[1]) * 1024
                    break
    except OSError:
        try:
            best = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            pass
    for cg in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(cg) as f:
                v = f.read().strip()
            if v.isdigit() and float(v) < 1 << 60:
                best = min(best, float(v))
        except OSError:
            pass
    return best


def _fmt_bytes(b: float) -> str:
    for u, s in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= s:
            return f"{b / s:.3g} {u}"
    return f"{b / 1e3:.3g} kB"


def check_ranges(sc, where: str) -> None:
    from .config import ScenarioError

    def need(ok: bool, table: str, key: str, value, rule: str):
        if not ok:
            raise ScenarioError(f"{where} [{table}]: key '{key}' must be {rule}, got {value!r}")

    def finite(v):
        return isinstance(v, (int, float)) and math.isfinite(v)

    def in_range(table, key, v, lo, hi, lo_open=False, unit=""):
        vals = v if isinstance(v, tuple) else (v,)
        for x in vals:
            ok = finite(x) and (x > lo if lo_open else x >= lo) and x <= hi
            need(ok, table, key, v, f"finite and in {'(' if lo_open else '['}{lo:g}, {hi:g}]{unit}")

    # ------------------------------------------------------------------ size and time
    need(sc.seed >= 0, "scenario", "seed", sc.seed, "a non-negative integer")
    need(finite(sc.duration) and sc.duration > 0, "scenario", "duration", sc.duration, "finite and > 0")
    need(finite(sc.imu_rate) and sc.imu_rate > 0, "trajectory", "rate", sc.imu_rate, "finite and > 0")
    dur = max(sc.duration, getattr(sc.ballistic, "duration", 0.0) or 0.0)
    n_imu = dur * sc.imu_rate
    need_b = run_memory_bytes(sc)
    avail = available_memory_bytes()
    if need_b > 0.8 * avail:
        raise ScenarioError(
            f"{where} [scenario]: key 'duration' x [trajectory] 'rate': {dur:g} s at {sc.imu_rate:g} Hz is "
            f"{n_imu:.3g} IMU samples, about {_fmt_bytes(need_b)} of memory; {_fmt_bytes(avail)} available "
            f"(shorten the duration or lower the rate)")
    t_est = n_imu * SECONDS_PER_SAMPLE
    if t_est > MAX_RUN_SECONDS:
        raise ScenarioError(
            f"{where} [scenario]: key 'duration' x [trajectory] 'rate': {n_imu:.3g} IMU samples would take "
            f"about {t_est / 3600:.3g} h to simulate and filter (limit {MAX_RUN_SECONDS / 3600:g} h)")

    # ------------------------------------------------------------------ [imu]
    im = sc.imu
    for k in ("accel_bias", "accel_sf", "accel_misalign", "accel_k2", "gyro_drift", "gyro_sf", "gyro_misalign",
              "arw", "vrw", "gyro_bi_sigma", "accel_bi_sigma", "gyro_quantum", "accel_quantum"):
        in_range("imu", k, getattr(im, k), 0.0, 1e6)
    for k in ("gyro_bi_tau", "accel_bi_tau"):
        in_range("imu", k, getattr(im, k), 0.0, 1e12, lo_open=True, unit=" s")

    # ------------------------------------------------------------------ [gnss]
    g, e = sc.gnss, sc.gnss.errors
    in_range("gnss", "rate", g.rate, 0.0, sc.imu_rate, lo_open=True, unit=" Hz")
    in_range("gnss", "pr_sigma_m", e.pr_sigma_m, 1e-3, 1e5, unit=" m")
    in_range("gnss", "prr_sigma_m_s", e.prr_sigma_m_s, 1e-5, 1e3, unit=" m/s")
    in_range("gnss", "el_mask", g.el_mask, -math.pi / 2, math.pi / 2, unit=" rad")
    in_range("gnss", "fov_half_angle", g.fov_half_angle, 0.0, math.pi, lo_open=True, unit=" rad")
    in_range("gnss", "atmosphere_margin_m", g.atmosphere_margin_m, 0.0, 1e8, unit=" m")
    for k in ("sat_clock_sigma_m", "orbit_sigma_rac_m", "multipath_sigma0_m", "multipath_sigma90_m"):
        in_range("gnss", k, getattr(e, k), 0.0, 1e5, unit=" m")
    in_range("gnss", "multipath_tau_s", e.multipath_tau_s, 0.0, 1e9, lo_open=True, unit=" s")

    # ------------------------------------------------------------------ [filter]
    f = sc.filter
    in_range("filter", "pos_sigma", f.pos_sigma, 1e-4, 1e8, unit=" m")
    in_range("filter", "vel_sigma", f.vel_sigma, 1e-6, 1e5, unit=" m/s")
    in_range("filter", "att_sigma", f.att_sigma, 1e-9, math.pi, unit=" rad")
    in_range("filter", "clk_sigma", f.clk_sigma, 1e-6, 1e9)
    in_range("filter", "gate", f.gate, 0.0, 1e12)
    in_range("filter", "cov_rate_hz", f.cov_rate_hz, 0.0, 1e5, lo_open=True, unit=" Hz")
    in_range("filter", "instrument_rw", f.instrument_rw, 0.0, 1e6)
    in_range("filter", "clk_h0", f.clk_h0, 0.0, 1e-12, lo_open=True)
    in_range("filter", "clk_hm2", f.clk_hm2, 0.0, 1e-12)
    for k, lo, hi in (("isb_sigma", 1e-6, 1e9), ("zupt_sigma", 1e-9, 1e3), ("zaru_sigma", 1e-12, 1.0),
                      ("nhc_sigma", 1e-9, 1e3)):
        if hasattr(f, k):
            in_range("filter", k, getattr(f, k), lo, hi)
    if hasattr(f, "isb_rw"):
        in_range("filter", "isb_rw", f.isb_rw, 0.0, 1e9)

    # ------------------------------------------------------------------ events, Monte Carlo
    for name, lst in (("outage", sc.outages), ("few_satellites", sc.few_satellites)):
        for i, w in enumerate(lst):
            t = f"events.{name}][{i}"
            # an event after the end of a shortened flight is harmless (nothing happens)
            need(finite(w.start) and w.start >= 0, t, "start", w.start, "finite and >= 0 s")
            need(finite(w.duration) and w.duration > 0, t, "duration", w.duration, "finite and > 0 s")
            if name == "few_satellites":
                need(w.count >= 1, t, "count", w.count, ">= 1 (use [[events.outage]] for no satellite)")
    need(sc.mc_runs >= 1, "montecarlo", "runs", sc.mc_runs, ">= 1")
    need(sc.mc_workers >= 1, "montecarlo", "workers", sc.mc_workers, ">= 1")


def run_memory_bytes(sc) -> float:
    """Estimated peak memory of one simulate + filter run of ``sc`` (bytes)."""
    dur = max(sc.duration, getattr(sc.ballistic, "duration", 0.0) or 0.0)
    return dur * sc.imu_rate * BYTES_PER_IMU_SAMPLE + dur * sc.gnss.rate * BYTES_PER_GNSS_EPOCH


def check_parallel_memory(sc, workers: int, label: str = "--workers") -> None:
    """``workers`` runs at once must fit the available memory (Monte Carlo)."""
    from .config import ScenarioError
    need_b = max(int(workers), 1) * run_memory_bytes(sc)
    avail = available_memory_bytes()
    if need_b > 0.8 * avail:
        raise ScenarioError(f"{sc.source}: {label} {workers}: {workers} runs at once need about "
                            f"{_fmt_bytes(need_b)} of memory; {_fmt_bytes(avail)} available (use fewer workers)")
