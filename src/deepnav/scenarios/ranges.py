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

__all__ = ["RANGES", "DYNAMIC_HI", "rule_text", "check_ranges", "check_parallel_memory", "run_memory_bytes", "available_memory_bytes",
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


_INF = math.inf
# (table, key) -> (lo, hi, lo_open, unit of the bounds, SI): the value ranges of the scenario
# language, read by check_ranges and by deepnav.scenarios.schema (docs/config.md, --keys).
# Tables named "x[]" are arrays of tables. hi of ("gnss", "rate") is DYNAMIC_HI's key.
RANGES: dict[tuple[str, str], tuple[float, float, bool, str]] = {
    ("scenario", "seed"): (0, _INF, False, ""),
    ("scenario", "duration"): (0.0, _INF, True, "s"),
    ("trajectory", "rate"): (0.0, _INF, True, "Hz"),
    **{("imu", k): (0.0, 1e6, False, u) for k, u in (
        ("accel_bias", "m/s^2"), ("accel_sf", ""), ("accel_misalign", "rad"), ("accel_k2", "1/(m/s^2)"),
        ("gyro_drift", "rad/s"), ("gyro_sf", ""), ("gyro_misalign", "rad"), ("arw", "rad/sqrt(s)"),
        ("vrw", "m/s/sqrt(s)"), ("gyro_bi_sigma", "rad/s"), ("accel_bi_sigma", "m/s^2"), ("gyro_quantum", "rad"),
        ("accel_quantum", "m/s"))},
    ("imu", "gyro_bi_tau"): (0.0, 1e12, True, "s"),
    ("imu", "accel_bi_tau"): (0.0, 1e12, True, "s"),
    ("gnss", "rate"): (0.0, _INF, True, "Hz"),
    ("gnss", "pr_sigma_m"): (1e-3, 1e5, False, "m"),
    ("gnss", "prr_sigma_m_s"): (1e-5, 1e3, False, "m/s"),
    ("gnss", "el_mask"): (-math.pi / 2, math.pi / 2, False, "rad"),
    ("gnss", "fov_half_angle"): (0.0, math.pi, True, "rad"),
    ("gnss", "atmosphere_margin_m"): (0.0, 1e8, False, "m"),
    **{("gnss", k): (0.0, 1e5, False, "m") for k in (
        "sat_clock_sigma_m", "orbit_sigma_rac_m", "multipath_sigma0_m", "multipath_sigma90_m")},
    ("gnss", "multipath_tau_s"): (0.0, 1e9, True, "s"),
    # carrier phase (issue 20; GnssErrorConfig): loop bandwidth and coherent integration of
    # the PLL noise, slip probabilities per satellite and epoch, epochs of the half-cycle flag
    ("gnss", "pll_bandwidth_hz"): (0.0, 100.0, True, "Hz"),
    ("gnss", "pll_integration_s"): (0.0, 1.0, True, "s"),
    **{("gnss", k): (0.0, 1.0, False, "") for k in ("slip_prob", "slip_half_fraction", "slip_flag_fraction")},
    ("gnss", "half_cycle_epochs"): (0, 1e9, False, ""),
    ("filter", "pos_sigma"): (1e-4, 1e8, False, "m"),
    ("filter", "vel_sigma"): (1e-6, 1e5, False, "m/s"),
    ("filter", "att_sigma"): (1e-9, math.pi, False, "rad"),
    ("filter", "clk_sigma"): (1e-6, 1e9, False, "m, m/s"),
    ("filter", "gate"): (0.0, 1e12, False, ""),
    ("filter", "cov_rate_hz"): (0.0, 1e5, True, "Hz"),
    ("filter", "output_rate_hz"): (0.0, _INF, True, "Hz"),
    ("filter", "instrument_rw"): (0.0, 1e6, False, ""),
    ("filter", "clk_h0"): (0.0, 1e-12, True, ""),
    ("filter", "clk_hm2"): (0.0, 1e-12, False, ""),
    ("filter", "isb_sigma"): (1e-6, 1e9, False, "m"),
    ("filter", "zupt_sigma"): (1e-9, 1e3, False, "m/s"),
    ("filter", "zaru_sigma"): (1e-12, 1.0, False, "rad/s"),
    ("filter", "nhc_sigma"): (1e-9, 1e3, False, "m/s"),
    ("filter", "isb_rw"): (0.0, 1e9, False, ""),
    ("filter", "gyro_g_sens_sigma"): (0.0, 1.0, True, "rad/s/(m/s^2)"),
    ("filter", "gyro_g_sens_rw"): (0.0, 1.0, False, ""),
    # [filter.tuning] is checked where it is read (config._tuning); the bounds are documented here
    **{("filter.tuning", k): (0.0, _INF, k in ("pr_sigma", "prr_sigma"), u) for k, u in (
        ("pr_sigma", "m"), ("prr_sigma", "m/s"), ("accel_noise_psd", "m^2/s^3"), ("gyro_noise_psd", "rad^2/s"),
        ("accel_bias_sigma", "m/s^2"), ("gyro_bias_sigma", "rad/s"), ("accel_bias_psd", "m^2/s^5"),
        ("gyro_bias_psd", "rad^2/s^3"), ("clock_phase_psd", "m^2/s"), ("clock_freq_psd", "m^2/s^3"))},
    ("events.outage[]", "start"): (0.0, _INF, False, "s"),
    ("events.outage[]", "duration"): (0.0, _INF, True, "s"),
    ("events.few_satellites[]", "start"): (0.0, _INF, False, "s"),
    ("events.few_satellites[]", "duration"): (0.0, _INF, True, "s"),
    ("events.few_satellites[]", "count"): (1, _INF, False, ""),
    ("montecarlo", "runs"): (1, _INF, False, ""),
    ("montecarlo", "workers"): (1, _INF, False, ""),
}
# an upper bound that is another key's value: (table, key) -> (table, key)
DYNAMIC_HI = {("gnss", "rate"): ("trajectory", "rate"), ("filter", "output_rate_hz"): ("trajectory", "rate")}


def rule_text(lo, hi, lo_open: bool, unit: str = "", hi_text: str | None = None) -> str:
    """Human form of a range: ``finite and in [lo, hi] unit`` or ``finite and >= lo unit``."""
    u = f" {unit}" if unit else ""
    if hi_text is not None:
        return f"finite and in {'(' if lo_open else '['}{lo:g}, {hi_text}]{u}"
    if hi == _INF:
        return f"finite and {'>' if lo_open else '>='} {lo:g}{u}"
    return f"finite and in {'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"


def check_ranges(sc, where: str, origins: dict | None = None) -> None:
    """``origins``: (table, key) -> the file that set the key when not ``where`` (extends)."""
    from .loader import ScenarioError

    def finite(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    def check(table, key, v, label=None, hi_override=None):
        lo, hi, lo_open, unit = RANGES[(table, key)]
        if hi_override is not None:
            hi = hi_override
        for x in (v if isinstance(v, tuple) else (v,)):
            if not (finite(x) and (x > lo if lo_open else x >= lo) and x <= hi):
                extra = " (use [[events.outage]] for no satellite)" if key == "count" else ""
                raise ScenarioError(f"{(origins or {}).get((table, key), where)} [{label or table}]: key '{key}' must be "
                                    f"{rule_text(lo, hi, lo_open, unit)}{extra}, got {v!r}")

    # ------------------------------------------------------------------ size and time
    check("scenario", "seed", sc.seed)
    check("scenario", "duration", sc.duration)
    check("trajectory", "rate", sc.imu_rate)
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

    # ------------------------------------------------------------------ [imu] [gnss] [filter]
    g, e = sc.gnss, sc.gnss.errors
    objs = {"imu": (sc.imu,), "gnss": (g, e), "filter": (sc.filter,)}
    for (table, key) in RANGES:
        if table not in objs:
            continue
        obj = next((o for o in objs[table] if hasattr(o, key)), None)
        if obj is None:                 # a key of an optional engine feature absent here
            continue
        if getattr(obj, key) is None:   # an optional key left unset (its default is another key's)
            continue
        check(table, key, getattr(obj, key), hi_override=sc.imu_rate if (table, key) in DYNAMIC_HI else None)

    # ------------------------------------------------------------------ events, Monte Carlo
    for name, lst in (("outage", sc.outages), ("few_satellites", sc.few_satellites)):
        for i, w in enumerate(lst):
            t = f"events.{name}][{i}"
            # an event after the end of a shortened flight is harmless (nothing happens)
            check(f"events.{name}[]", "start", w.start, t)
            check(f"events.{name}[]", "duration", w.duration, t)
            if name == "few_satellites":
                check(f"events.{name}[]", "count", w.count, t)
    check("montecarlo", "runs", sc.mc_runs)
    check("montecarlo", "workers", sc.mc_workers)


def run_memory_bytes(sc) -> float:
    """Estimated peak memory of one simulate + filter run of ``sc`` (bytes)."""
    dur = max(sc.duration, getattr(sc.ballistic, "duration", 0.0) or 0.0)
    return dur * sc.imu_rate * BYTES_PER_IMU_SAMPLE + dur * sc.gnss.rate * BYTES_PER_GNSS_EPOCH


def check_parallel_memory(sc, workers: int, label: str = "--workers") -> None:
    """``workers`` runs at once must fit the available memory (Monte Carlo)."""
    from .loader import ScenarioError
    need_b = max(int(workers), 1) * run_memory_bytes(sc)
    avail = available_memory_bytes()
    if need_b > 0.8 * avail:
        raise ScenarioError(f"{sc.source}: {label} {workers}: {workers} runs at once need about "
                            f"{_fmt_bytes(need_b)} of memory; {_fmt_bytes(avail)} available (use fewer workers)")
