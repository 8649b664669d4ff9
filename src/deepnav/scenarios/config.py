"""Scenario files: TOML with human units, validated on load into frozen dataclasses.

A scenario file has these tables (every key optional unless noted; defaults are the
preset it extends, ``extends = "paper"`` at the top, or the library defaults)::

    [scenario]    name, description, seed, duration
    [trajectory]  kind = "ballistic" | "segments" | "file", rate, file,
                  format = "columns" (named header) | "groves" (Groves' headerless profile)
    [trajectory.ballistic]   fields of deepnav.trajectory.ballistic.BallisticParams
                             ([[trajectory.ballistic.stages]], pitch_steps, ...)
    [imu]         grade = "paper" | "tactical" | "mems" | "consumer", then fields of ImuSpec: each
                  3-sigma one number or per axis (3; misalignments 6), fixed truth
                  values fixed_accel_bias / fixed_gyro_bias (3), fixed_accel_matrix /
                  fixed_gyro_matrix (3x3, S + M, e.g. ppm), gyro_g_sens (3x3, deg/h/g)
    [gnss]        start (GPST, ISO 8601), rate, source ("embedded" or a RINEX nav path),
                  systems, clock ("tcxo" | "ocxo" | "rubidium" | "off"), el_mask, ...
                  and the fields of deepnav.gnss.observables.GnssErrorConfig;
                  source = "groves": Groves' 30-satellite demo constellation;
                  clock = "ideal" (deterministic) with clock_bias0 (m), clock_drift0 (m/s);
                  sat_bias_sis / sat_bias_iono_zenith / sat_bias_tropo_zenith: per-
                  satellite constant biases with Groves' obliquity factors (pipeline)
    [filter]      coupling = "tight" | "loose" | "none", layout (preset) or blocks (list),
                  then fields of deepnav.estimation.engine.FilterConfig
    [filter.tuning]          the filter's own noise model, separate from the truth's
                             (TUNING_KEYS; unset = the truth's values)
    [filter.initial_errors]  fixed initial navigation errors att_ned (NED Euler roll,
                             pitch, yaw error), pos_ned, vel_ned (unset = random draws;
                             "spp" = the receiver's first single-point fix)
    [[events.outage]]       start, duration                 (all satellites lost)
    [[events.few_satellites]] start, duration, count        (only `count` kept)
    [montecarlo]  runs, workers

Quantities are numbers in the key's default unit or strings such as ``"40 arcmin"``,
``"2e-4 g0"``, ``"0.1 deg/h"`` (see :mod:`deepnav.scenarios.units`; ``deepnav
scenarios --keys`` lists every key with its unit). An unknown key, a wrong type, a
unit of the wrong dimension or a missing value raises :class:`ScenarioError` naming
the file and the key.

Layers: :mod:`deepnav.scenarios.loader` reads the file (UTF-8, TOML, ``extends`` chain,
old names; shared with the processing configs), :mod:`deepnav.scenarios.keys` is the key
table (every key, its unit, default, range, meaning), :mod:`deepnav.scenarios.model` holds
the builder's views of it and the dataclasses, this module builds the domain objects, and
:mod:`deepnav.scenarios.ranges` checks the values.
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
from importlib import resources
from pathlib import Path

from .keys import default, keys, section_keys
from .loader import SCENARIO, ScenarioError, Where, check_keys, convert, load_document
from .model import (
    CHOICES,
    G_SENS_UNITS,
    KEY_UNITS,
    MATRIX_KEYS,
    TUNING_KEYS,
    EventWindow,
    FilterTuning,
    GnssSetup,
    Scenario,
)

__all__ = ["ScenarioError", "Scenario", "FilterTuning", "EventWindow", "GnssSetup", "load_scenario", "preset_names",
           "KEY_UNITS", "TUNING_KEYS", "MATRIX_KEYS", "G_SENS_UNITS", "CHOICES"]

def _d(section: str, name: str):
    """The default of a key the builder reads by hand (SI), from the key table."""
    return default(SCENARIO.language, section, name)


def preset_names() -> list[str]:
    d = resources.files("deepnav.scenarios") / "presets"
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".toml"))


def _preset_text(name: str) -> str:
    d = resources.files("deepnav.scenarios") / "presets" / f"{name}.toml"
    if not d.is_file():
        raise KeyError(f"unknown preset {name!r}; presets: {', '.join(preset_names())}")
    return d.read_text()


# ----------------------------------------------------------------------------- values
def _coerce(value, default, units, key, where, choices=()):
    """A TOML value converted like ``default`` (with units if the key has one), by the
    shared loader (:func:`deepnav.scenarios.loader.convert`); ``where`` = "FILE [table]"."""
    def fail(reason, sub=""):
        return SCENARIO.error(where, "", key, reason, sub)
    if units is not None:
        return convert(value, units[0], units[1], shape="list" if isinstance(default, tuple) else "either", fail=fail)
    if isinstance(default, bool):
        kind = "bool"
    elif isinstance(default, int):
        kind = "int"
    elif isinstance(default, float):
        kind = "float"
    elif isinstance(default, str):
        kind = "str"
    elif isinstance(default, tuple) or default is None:
        kind = "any"
    else:
        raise fail("cannot set this key from a scenario file")
    return convert(value, kind, choices=choices, fail=fail)


def _key_names(obj, section: str) -> dict[str, str]:
    """key -> field of the dataclass ``obj``: each field under the name of the row of
    ``section`` that sets it (:attr:`~deepnav.scenarios.keyrow.Key.attr`: the key's name
    unless the row gives ``field=``, e.g. ``[gnss] pr_sigma`` -> ``pr_sigma_m``)."""
    to_key = {r.attr: r.name for r in section_keys(SCENARIO.language, section).values()}
    return {to_key.get(f.name, f.name): f.name for f in dataclasses.fields(obj)}


def _override(obj, table: dict, units: dict, where: str, section: str, nested: dict | None = None, skip=(),
              choices=None):
    """dataclasses.replace(obj, **converted table) with validation; ``table`` is keyed by the
    keys of ``section`` (:func:`_key_names`); ``choices`` key -> the allowed strings
    (checked here, so the message names the file and the key)."""
    names = _key_names(obj, section)
    kw = {}
    for key, value in table.items():
        if key in skip:
            continue
        if key not in names:
            raise ScenarioError(f"{where}: unknown key '{key}' (allowed: {', '.join(sorted(set(names) - set(skip)))})")
        if nested and key in nested:
            cls, sub_units = nested[key]
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                raise ScenarioError(f"{where}: key '{key}': expected an array of tables")
            items = []
            for i, v in enumerate(value):
                fields = {f.name: f for f in dataclasses.fields(cls)}
                for req, f in fields.items():
                    if f.default is dataclasses.MISSING and req not in v:
                        raise ScenarioError(f"{where}: {key}[{i}]: missing key '{req}'")
                kv = {}
                for k2, v2 in v.items():
                    if k2 not in fields:
                        raise ScenarioError(f"{where}: {key}[{i}]: unknown key '{k2}' "
                                            f"(allowed: {', '.join(fields)})")
                    d = fields[k2].default
                    d = 0.0 if d is dataclasses.MISSING else d
                    kv[k2] = _coerce(v2, d, sub_units.get(k2), f"{key}[{i}].{k2}", where)
                items.append(cls(**kv))
            kw[names[key]] = tuple(items)
            continue
        kw[names[key]] = _coerce(value, getattr(obj, names[key]), units.get(key), key, where,
                                 (choices or {}).get(key, ()))
    try:
        return dataclasses.replace(obj, **kw)
    except (TypeError, ValueError) as e:
        raise ScenarioError(f"{where}: {e}") from None


def _segments(tab: dict, where: str):
    """((lat0, lon0, h0, heading0, speed0, bank), legs) from [trajectory.segments]."""
    from ..trajectory.segments import Accelerate, Climb, Maneuver, Straight, Turn, Walk
    kinds = {"straight": Straight, "accelerate": Accelerate, "turn": Turn, "climb": Climb, "maneuver": Maneuver,
             "walk": Walk}
    rows = section_keys(SCENARIO.language, "trajectory.segments")
    _only(tab, set(rows), where)
    u = KEY_UNITS["segments"]
    start = []
    for k in u:                         # lat0, lon0, h0, heading0, speed0: the start of the path
        d = _d("trajectory.segments", k)
        if k not in tab and d is None:
            raise ScenarioError(f"{where}: missing key '{k}'")
        start.append(_coerce(tab.get(k, d), 0.0, u[k], k, where))
    bank = _coerce(tab.get("bank", _d("trajectory.segments", "bank")), "", None, "bank", where)
    if bank not in ("coordinated", "none"):
        raise ScenarioError(f"{where}: key 'bank': expected 'coordinated' or 'none', got {bank!r}")
    legs = tab.get("legs", [])
    if not isinstance(legs, list) or not legs:
        raise ScenarioError(f"{where}: key 'legs': expected a non-empty array of tables")
    out = []
    for i, leg in enumerate(legs):
        w = f"{where} legs[{i}]"
        if not isinstance(leg, dict) or "type" not in leg:
            raise ScenarioError(f"{w}: each leg needs a 'type' ({', '.join(kinds)})")
        leg = dict(leg)
        typ = leg.pop("type")
        if typ not in kinds:
            raise ScenarioError(f"{w}: key 'type': unknown leg type {typ!r} (expected {', '.join(kinds)})")
        cls = kinds[typ]
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kw = {}
        for k, v in leg.items():
            if k not in fields:
                raise ScenarioError(f"{w}: unknown key '{k}' for a {typ} leg (allowed: {', '.join(fields)})")
            kw[k] = _coerce(v, 0.0, KEY_UNITS["leg"].get(k), k, w)
        for k, f in fields.items():
            if f.default is dataclasses.MISSING and k not in kw:
                raise ScenarioError(f"{w}: missing key '{k}' for a {typ} leg")
        try:
            out.append(cls(**kw))
        except (TypeError, ValueError) as e:
            raise ScenarioError(f"{w}: {e}") from None
    return (tuple(start) + (bank,), tuple(out))


def _matrix(value, key, where):
    """A 3x3 matrix key (3 lists of 3) -> 9-tuple row-major (SI; units per element)."""
    if (not isinstance(value, list) or len(value) != 3
            or not all(isinstance(r, list) and len(r) == 3 for r in value)):
        raise ScenarioError(f"{where}: key '{key}': expected a 3x3 matrix (a list of 3 rows of 3 values)")
    flat = [x for r in value for x in r]
    if key != "gyro_g_sens":
        return flat                      # converted with the key's unit by _coerce
    out = []
    for i, x in enumerate(flat):
        wk = f"{where}: key '{key}'[{i // 3}][{i % 3}]"
        if isinstance(x, bool):
            raise ScenarioError(f"{wk}: expected a number, got a boolean")
        if isinstance(x, (int, float)):
            v = float(x) * G_SENS_UNITS["deg/h/g"]
        elif isinstance(x, str):
            num, _, unit = x.strip().partition(" ")
            unit = unit.strip() or "deg/h/g"
            if unit not in G_SENS_UNITS:
                raise ScenarioError(f"{wk}: unit {unit!r} is not a unit of g-dependent gyro bias "
                                    f"(expected one of: {', '.join(G_SENS_UNITS)})")
            try:
                v = float(num) * G_SENS_UNITS[unit]
            except ValueError:
                raise ScenarioError(f"{wk}: cannot read {x!r} as '<number> <unit>'") from None
        else:
            raise ScenarioError(f"{wk}: expected a number or a '<number> <unit>' string")
        if v != v or abs(v) == float("inf"):
            raise ScenarioError(f"{wk}: value is not finite")
        out.append(v)
    return tuple(out)


def _tuning(tab: dict, ie: dict, fcfg, spec, where: str, where_ie: str):
    """(FilterConfig with the clock PSDs, FilterTuning) from [filter.tuning] and
    [filter.initial_errors]. PSD -> engine parameters: ``vrw = sqrt(accel_noise_psd)``,
    ``arw = sqrt(gyro_noise_psd)``, bias random walk ``q = 2 sigma^2 / tau`` with
    ``tau = 1 s``, i.e. ``sigma = sqrt(q / 2)``; initial bias 3-sigma ``3 x`` the 1-sigma;
    clock ``q_phase = c^2 h0 / 2`` and ``q_freq = 2 pi^2 c^2 h_-2`` (engine.process_noise)."""
    import math

    from ..constants import C_LIGHT
    _only(tab, set(TUNING_KEYS), where)
    _only(ie, set(KEY_UNITS["initial_errors"]), where_ie)
    v = {}
    for k, x in tab.items():
        dim, unit, _ = TUNING_KEYS[k]
        v[k] = _coerce(x, 0.0, (dim, unit), k, where)
        if not (math.isfinite(v[k]) and v[k] >= 0.0) or (k in ("pr_sigma", "prr_sigma") and v[k] == 0):
            rule = "> 0" if k in ("pr_sigma", "prr_sigma") else ">= 0"
            raise ScenarioError(f"{where}: key '{k}' must be {rule} and finite, got {x!r}")
    sk = {}
    if "accel_noise_psd" in v:
        sk["vrw"] = math.sqrt(v["accel_noise_psd"])
    if "gyro_noise_psd" in v:
        sk["arw"] = math.sqrt(v["gyro_noise_psd"])
    if "accel_bias_sigma" in v:
        sk["accel_bias"] = 3.0 * v["accel_bias_sigma"]
    if "gyro_bias_sigma" in v:
        sk["gyro_drift"] = 3.0 * v["gyro_bias_sigma"]
    if "accel_bias_psd" in v:
        sk.update(accel_bi_sigma=math.sqrt(v["accel_bias_psd"] / 2.0), accel_bi_tau=1.0)
    if "gyro_bias_psd" in v:
        sk.update(gyro_bi_sigma=math.sqrt(v["gyro_bias_psd"] / 2.0), gyro_bi_tau=1.0)
    fspec = dataclasses.replace(spec, fixed_accel_bias=None, fixed_accel_matrix=None, fixed_gyro_bias=None,
                                fixed_gyro_matrix=None, gyro_g_sens=None, **sk) if sk else None
    ck = {}
    if "clock_phase_psd" in v:
        ck["clk_h0"] = 2.0 * v["clock_phase_psd"] / C_LIGHT ** 2
    if "clock_freq_psd" in v:
        ck["clk_hm2"] = v["clock_freq_psd"] / (2.0 * math.pi ** 2 * C_LIGHT ** 2)
    if ck:
        fcfg = dataclasses.replace(fcfg, **ck)
    init = {}
    for k in ("att_ned", "pos_ned", "vel_ned"):
        if k in ie and k != "att_ned" and ie[k] == "spp":
            init[f"init_{k}"] = "spp"           # estimate = the receiver's first single-point fix
            continue
        if k in ie:
            t = _coerce(ie[k], (), KEY_UNITS["initial_errors"][k], k, where_ie)
            if len(t) != 3:
                raise ScenarioError(f"{where_ie}: key '{k}': expected 3 values (N, E, D"
                                    f"{'; roll, pitch, yaw' if k == 'att_ned' else ''}), got {len(t)}")
            init[f"init_{k}"] = t
    return fcfg, FilterTuning(fspec, v.get("pr_sigma"), v.get("prr_sigma"), **init)


def _only(table, allowed, where):
    check_keys(table, allowed, where, "", SCENARIO)


def _table(doc, key, where):
    v = doc.get(key, {})
    if not isinstance(v, dict):
        raise ScenarioError(f"{where}: '{key}' must be a table")
    return v


# ----------------------------------------------------------------------------- loading
def load_scenario(path_or_preset: str | Path | None = None) -> Scenario:
    """Load a scenario file (or a preset name; None = the ``paper`` preset). ``extends``
    may name a preset or another scenario file, which may itself extend another (read by
    the shared loader, :func:`deepnav.scenarios.loader.load_document`)."""
    if path_or_preset is None:
        path_or_preset = "paper"
    origins: dict = {}
    chain: list = []
    doc, where, path = load_document(path_or_preset, SCENARIO, _preset_text, origins, chain)
    return _build(doc, where, path.parent if path is not None else Path.cwd(), origins, tuple(chain))


def _gnss(gn: dict, w, base_dir: Path, rate: float) -> GnssSetup:
    """The [gnss] table (``w`` its "FILE [gnss]" label) -> GnssSetup with its GnssErrorConfig
    and receiver clock; ``rate`` the trajectory (IMU) rate bounding the GNSS rate."""
    from ..constants import C_LIGHT
    from ..gnss.observables import GnssErrorConfig
    from ..gnss.rxclock import OCXO, RUBIDIUM, TCXO, Oscillator, ReceiverClockConfig
    setup_keys = {f.name for f in dataclasses.fields(GnssSetup)} - {"errors"}
    err_cfg = GnssErrorConfig()
    err_keys = set(_key_names(err_cfg, "gnss")) - {"clock"}
    _only(gn, setup_keys | err_keys, w)
    setup_kw = {}
    if "start" in gn:
        s = gn.pop("start")
        if isinstance(s, _dt.datetime):
            setup_kw["start"] = s.replace(tzinfo=None)
        else:
            try:
                setup_kw["start"] = _dt.datetime.fromisoformat(str(s))
            except ValueError:
                raise ScenarioError(f"{w.of('start')}: key 'start': expected an ISO date-time (GPST), got {s!r}") from None
    for k in list(gn):
        if k in setup_keys:
            v = gn.pop(k)
            setup_kw[k] = _coerce(v, getattr(GnssSetup(), k), KEY_UNITS["gnss"].get(k), k, w)
    clocks = {"tcxo": TCXO, "ocxo": OCXO, "rubidium": RUBIDIUM}
    clocks["ideal"] = Oscillator("ideal", 0.0, 0.0, 0.0)
    clk_name = setup_kw.get("clock", _d("gnss", "clock"))
    if clk_name not in clocks and clk_name != "off":
        raise ScenarioError(f"{w.of('clock')}: key 'clock': expected tcxo, ocxo, rubidium, ideal or off, got {clk_name!r}")
    if setup_kw.get("source", "embedded") not in ("embedded", "groves"):
        setup_kw["source"] = str((base_dir / setup_kw["source"]).resolve())
    err_cfg = _override(err_cfg, gn, KEY_UNITS["gnss"], w, "gnss",
                        choices={k: c for (t, k), c in CHOICES.items() if t == "gnss"})
    ckw = {}
    if setup_kw.get("clock_bias0") is not None:
        ckw["bias0_s"] = setup_kw["clock_bias0"] / C_LIGHT
    if setup_kw.get("clock_drift0") is not None:
        ckw["drift0"] = setup_kw["clock_drift0"] / C_LIGHT
    if clk_name == "off" and ckw:
        raise ScenarioError(f"{w}: keys 'clock_bias0'/'clock_drift0' need a clock (not clock = 'off')")
    clock = (ReceiverClockConfig(enabled=False) if clk_name == "off"
             else ReceiverClockConfig(oscillator=clocks[clk_name], **ckw))
    err_cfg = dataclasses.replace(err_cfg, clock=clock)
    gsetup = dataclasses.replace(GnssSetup(), errors=err_cfg, **setup_kw)
    if gsetup.rate <= 0 or gsetup.rate > rate:
        raise ScenarioError(f"{w.of('rate')}: key 'rate' must be in (0, trajectory rate = {rate:g} Hz]")
    return gsetup


def _build(doc: dict, where: str, base_dir: Path, origins: dict | None = None, chain: tuple = ()) -> Scenario:
    def at(sec):            # "FILE [sec]", naming the file of the chain that set each key
        return Where(where, sec, origins or {})

    from ..estimation.engine import FilterConfig
    from ..estimation.layout import LAYOUT_PRESETS, StateLayout
    from ..imu.grades import IMU_GRADES
    from ..trajectory.ballistic import AngleStep, BallisticParams, Stage

    _only(doc, {r.section.split(".")[0].rstrip("[]") for r in keys(SCENARIO.language) if r.section}, where)
    sc = _table(doc, "scenario", where)
    _only(sc, set(section_keys(SCENARIO.language, "scenario")), at("scenario"))
    name = _coerce(sc.get("name", _d("scenario", "name")), "", None, "name", at("scenario"))
    desc = _coerce(sc.get("description", _d("scenario", "description")), "", None, "description", at("scenario"))
    seed = _coerce(sc.get("seed", _d("scenario", "seed")), 0, None, "seed", at("scenario"))
    duration = _coerce(sc.get("duration", _d("scenario", "duration")), 0.0, KEY_UNITS["scenario"]["duration"], "duration",
                       at("scenario"))
    if duration <= 0:
        raise ScenarioError(f"{at('scenario').of('duration')}: key 'duration' must be positive")

    tr = _table(doc, "trajectory", where)
    _only(tr, set(section_keys(SCENARIO.language, "trajectory")), at("trajectory"))
    from ..trajectory.from_file import FORMATS
    tfmt = _coerce(tr.get("format", _d("trajectory", "format")), "", None, "format", at("trajectory"))
    if tfmt not in FORMATS:
        raise ScenarioError(f"{at('trajectory').of('format')}: key 'format': expected one of {', '.join(FORMATS)}, "
                            f"got {tfmt!r}")
    kind = _coerce(tr.get("kind", _d("trajectory", "kind")), "", None, "kind", at("trajectory"))
    if kind not in ("ballistic", "segments", "file"):
        raise ScenarioError(f"{at('trajectory').of('kind')}: key 'kind': expected 'ballistic', 'segments' or 'file', "
                            f"got {kind!r}")
    rate = _coerce(tr.get("rate", _d("trajectory", "rate")), 0.0, KEY_UNITS["trajectory"]["rate"], "rate", at("trajectory"))
    if rate <= 0:
        raise ScenarioError(f"{at('trajectory').of('rate')}: key 'rate' must be positive")
    bal = _override(BallisticParams(duration=duration), _table(tr, "ballistic", where), KEY_UNITS["ballistic"],
                    at("trajectory.ballistic"), "trajectory.ballistic",
                    nested={"stages": (Stage, KEY_UNITS["stage"]),
                            "pitch_steps": (AngleStep, KEY_UNITS["angle_step"]),
                            "yaw_steps": (AngleStep, KEY_UNITS["angle_step"]),
                            "roll_steps": (AngleStep, KEY_UNITS["angle_step"])})
    if "duration" not in _table(tr, "ballistic", where):
        bal = dataclasses.replace(bal, duration=duration)
    segs = _segments(_table(tr, "segments", where), at("trajectory.segments")) \
        if "segments" in tr else ()
    if kind == "segments" and not segs:
        raise ScenarioError(f"{where} [trajectory]: kind = 'segments' needs a [trajectory.segments] table "
                            "with [[trajectory.segments.legs]]")
    tfile = tr.get("file")
    if tfile is not None:
        tfile = str((base_dir / str(tfile)).resolve())
    if kind == "file" and tfile is None:
        raise ScenarioError(f"{where} [trajectory]: kind = 'file' needs the key 'file'")

    im = dict(_table(doc, "imu", where))
    grade = im.pop("grade", _d("imu", "grade"))
    if grade not in IMU_GRADES:
        raise ScenarioError(f"{at('imu').of('grade')}: key 'grade': unknown grade {grade!r} "
                            f"(known: {', '.join(IMU_GRADES)})")
    for mk in MATRIX_KEYS:
        if mk in im:
            im[mk] = _matrix(im[mk], mk, at("imu"))
    spec = _override(IMU_GRADES[grade], im, KEY_UNITS["imu"], at("imu"), "imu", skip=("rate_hz",))
    spec = dataclasses.replace(spec, rate_hz=rate)

    gsetup = _gnss(dict(_table(doc, "gnss", where)), at("gnss"), base_dir, rate)

    fl = dict(_table(doc, "filter", where))
    w = at("filter")
    mode = fl.pop("coupling", _d("filter", "coupling"))
    if mode not in ("tight", "loose", "none"):
        raise ScenarioError(f"{w.of('coupling')}: key 'coupling': expected 'tight', 'loose' or 'none', got {mode!r}")
    tun_tab = fl.pop("tuning", {})
    ie_tab = fl.pop("initial_errors", {})
    if not isinstance(tun_tab, dict) or not isinstance(ie_tab, dict):
        raise ScenarioError(f"{w}: 'tuning' and 'initial_errors' must be tables")
    layout_name = fl.pop("layout", None)
    blocks = fl.pop("blocks", None)
    use_tdcp = fl.pop("use_tdcp", _d("filter", "use_tdcp"))
    try:
        if blocks is not None:
            if not isinstance(blocks, list) or not all(isinstance(b, str) for b in blocks):
                raise ScenarioError(f"{w.of('blocks')}: key 'blocks': expected a list of block names")
            layout = StateLayout(tuple(blocks))
        else:
            layout_name = layout_name or _d("filter", "layout")
            if layout_name not in LAYOUT_PRESETS:
                raise ScenarioError(f"{w.of('layout')}: key 'layout': unknown preset {layout_name!r} "
                                    f"(known: {', '.join(LAYOUT_PRESETS)})")
            layout = StateLayout.preset(layout_name)
    except ValueError as e:
        if isinstance(e, ScenarioError):
            raise
        raise ScenarioError(f"{w}: {e}") from None
    if use_tdcp is not False:
        if use_tdcp is not True:
            raise ScenarioError(f"{w.of('use_tdcp')}: key 'use_tdcp': expected true or false, got {use_tdcp!r}")
        if mode != "tight":
            raise ScenarioError(f"{w.of('use_tdcp')}: key 'use_tdcp': TDCP rows need coupling = \"tight\"")
        if "clone" not in layout:          # the stochastic clone of the TDCP rows
            from ..estimation.layout import BLOCKS
            layout = StateLayout(tuple(b for b in BLOCKS if b in set(layout.blocks) | {"clone"}))
    fcfg = _override(FilterConfig(layout=layout), fl, KEY_UNITS["filter"], w, "filter", skip=("layout",),
                     choices={k: c for (t, k), c in CHOICES.items() if t == "filter"})
    if mode == "tight" and "clock" not in layout:
        raise ScenarioError(f"{w}: tight coupling needs the 'clock' block in the state layout")
    fcfg, tuning = _tuning(tun_tab, ie_tab, fcfg, spec, at("filter.tuning"),
                           at("filter.initial_errors"))

    ev = _table(doc, "events", where)
    _only(ev, {r.section[len("events."):-2] for r in keys(SCENARIO.language) if r.section.startswith("events.")},
          at("events"))
    outages, few = [], []
    for key, lst, needs_count in (("outage", outages, False), ("few_satellites", few, True)):
        items = ev.get(key, [])
        if not isinstance(items, list):
            raise ScenarioError(f"{where} [events]: key '{key}': expected an array of tables")
        for i, it in enumerate(items):
            ww = f"{where} [events.{key}][{i}]"
            if not isinstance(it, dict):
                raise ScenarioError(f"{ww}: expected a table")
            _only(it, set(section_keys(SCENARIO.language, f"events.{key}[]")), ww)
            for req in ("start", "duration") + (("count",) if needs_count else ()):
                if req not in it:
                    raise ScenarioError(f"{ww}: missing key '{req}'")
            st = _coerce(it["start"], 0.0, KEY_UNITS["event"]["start"], "start", ww)
            du = _coerce(it["duration"], 0.0, KEY_UNITS["event"]["duration"], "duration", ww)
            cnt = _coerce(it.get("count", 0), 0, None, "count", ww)
            lst.append(EventWindow(st, du, cnt))

    mc = _table(doc, "montecarlo", where)
    _only(mc, set(section_keys(SCENARIO.language, "montecarlo")), at("montecarlo"))
    runs = _coerce(mc.get("runs", _d("montecarlo", "runs")), 0, None, "runs", at("montecarlo"))
    workers = _coerce(mc.get("workers", _d("montecarlo", "workers")), 0, None, "workers", at("montecarlo"))
    if "clone" in fcfg.layout and not gsetup.errors.carrier_phase:
        raise ScenarioError(f"{at('filter')}: TDCP rows ([filter] use_tdcp, block 'clone') need the simulated "
                            f"carrier phase: [gnss] carrier_phase = true")
    out = Scenario(name=name, description=desc, seed=seed, duration=duration, trajectory_kind=kind, imu_rate=rate,
                   ballistic=bal, segments=tuple(segs), trajectory_file=tfile, imu_grade=grade, imu=spec,
                   gnss=gsetup, filter_mode=mode, filter=fcfg, outages=tuple(outages), few_satellites=tuple(few),
                   mc_runs=runs, mc_workers=workers, source=where, trajectory_format=tfmt, tuning=tuning,
                   extends_chain=chain)
    from .ranges import check_ranges
    check_ranges(out, where, origins)
    return out
