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

The ranges are the key table's (:mod:`deepnav.scenarios.keys`), every numeric key of the
language has one; [filter.tuning] is checked where it is read (``config._tuning``). Each
failure raises :class:`ScenarioError` ``"<file> [table]: key 'k': ..."``.
"""
from __future__ import annotations

import math
import os

from .keyrow import rule_text
from .keys import SCENARIO, dynamic_hi, ranges, section_keys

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


# (table, key) -> (lo, hi, lo_open, unit of the bounds, SI): the value ranges of the scenario
# language, from the key table (deepnav.scenarios.keys). Tables named "x[]" are arrays of
# tables; an upper bound that is another key's value: DYNAMIC_HI (table, key) -> (table, key).
RANGES: dict[tuple[str, str], tuple[float, float, bool, str]] = ranges(SCENARIO)
DYNAMIC_HI: dict[tuple[str, str], tuple[str, str]] = dynamic_hi(SCENARIO)
_FIRST = ("scenario", "trajectory")     # checked before the size of the run (the rest after it)
_SKIP = object()


def _places(sc):
    """(table, label, getter) of every place the value of a scenario key lives: ``getter(attr)``
    returns the value of the key whose row's attribute (``Key.attr``: its field, else its name)
    is ``attr``, or _SKIP for a key the object has not (an optional engine feature)."""
    def attrs(*objs):
        return lambda key: next((getattr(o, key) for o in objs if hasattr(o, key)), _SKIP)

    def values(d):
        return lambda key: d.get(key, _SKIP)
    yield "scenario", None, attrs(sc)
    yield "trajectory", None, values({"rate": sc.imu_rate})
    b = sc.ballistic
    yield "trajectory.ballistic", None, attrs(b)
    for arr in ("stages", "pitch_steps", "yaw_steps", "roll_steps"):
        for i, item in enumerate(getattr(b, arr, ()) or ()):
            yield f"trajectory.ballistic.{arr}[]", f"trajectory.ballistic.{arr}][{i}", attrs(item)
    if sc.segments:
        start, legs = sc.segments
        yield "trajectory.segments", None, values(dict(zip(("lat0", "lon0", "h0", "heading0", "speed0"), start)))
        for i, leg in enumerate(legs):
            yield (f"trajectory.segments.legs[type={type(leg).__name__.lower()}]",
                   f"trajectory.segments.legs][{i}", attrs(leg))
    yield "imu", None, attrs(sc.imu)
    yield "gnss", None, attrs(sc.gnss, sc.gnss.errors)
    yield "filter", None, attrs(sc.filter)
    t = sc.tuning
    yield "filter.initial_errors", None, values({"att_ned": t.init_att_ned, "pos_ned": t.init_pos_ned,
                                                 "vel_ned": t.init_vel_ned})
    for name, lst in (("outage", sc.outages), ("few_satellites", sc.few_satellites)):
        for i, w in enumerate(lst):
            yield f"events.{name}[]", f"events.{name}][{i}", attrs(w)
    yield "montecarlo", None, values({"runs": sc.mc_runs, "workers": sc.mc_workers})


def check_ranges(sc, where: str, origins: dict | None = None) -> None:
    """Every value of ``sc`` that a key of the table has a range for (:data:`RANGES`), the
    size of the run after [scenario] and [trajectory]. ``origins``: (table, key) -> the file
    that set the key when not ``where`` (extends)."""
    from .loader import ScenarioError

    def finite(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    def check(table, key, v, label=None):
        lo, hi, lo_open, unit = RANGES[(table, key)]
        if (table, key) in DYNAMIC_HI:
            hi = sc.imu_rate            # the only one: at most the trajectory (IMU) rate
        for x in (v if isinstance(v, tuple) else (v,)):
            if isinstance(x, str):      # "spp" of [filter.initial_errors]
                continue
            if not (finite(x) and (x > lo if lo_open else x >= lo) and x <= hi):
                extra = " (use [[events.outage]] for no satellite)" if key == "count" else ""
                raise ScenarioError(f"{(origins or {}).get((table, key), where)} [{label or table}]: key '{key}' must be "
                                    f"{rule_text(lo, hi, lo_open, unit)}{extra}, got {v!r}")

    def check_all(first: bool):
        for table, label, get in _places(sc):
            if (table in _FIRST) != first:
                continue
            for name, row in section_keys(SCENARIO, table).items():
                v = get(row.attr) if (table, name) in RANGES else None
                if v is _SKIP or v is None:     # absent here, or an optional key left unset
                    continue
                check(table, name, v, label)

    check_all(True)
    if sc.trajectory_kind == "ballistic" and sc.ballistic is not None:
        from ..trajectory.ballistic import throttle_problem
        bad = throttle_problem(sc.ballistic.stages)
        if bad is not None:
            raise ScenarioError(f"{(origins or {}).get(('trajectory.ballistic.stages[]', 'throttle_next'), where)} "
                                f"[trajectory.ballistic.stages][{bad[0]}]: key 'throttle_next' {bad[1]}")
    from ..gnss.constellation import embedded_systems_ok
    sy = sc.gnss.systems
    if sc.gnss.source == "embedded" and not embedded_systems_ok(sy):
        raise ScenarioError(f"{(origins or {}).get(('gnss', 'systems'), where)} [gnss]: key 'systems' must be distinct "
                            f"letters of GEC with source = \"embedded\" (nominal GPS, Galileo, BeiDou), got {sy!r}")
    # ------------------------------------------------------------------ size and time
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
    check_all(False)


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
