"""The key table: every key of both configuration languages, one row each.

Scenario files (``deepnav simulate``, ``estimate``, ``montecarlo``) and processing configs
(``deepnav process``) draw everything they know about a key from this table: the loader
(:mod:`deepnav.scenarios.loader`: old names, mixed-unit lists), the builders
(:func:`deepnav.scenarios.config.load_scenario`, :func:`deepnav.process.config.load_process_config`:
allowed keys, kinds, units, choices, defaults of the keys they handle by hand), the range
checks (:mod:`deepnav.scenarios.ranges`, :mod:`deepnav.process.ranges`) and the docs
(``docs/config.md`` and ``deepnav scenarios --keys``, :mod:`deepnav.scenarios.schema`).

The rows live in one module per language, :data:`SCENARIO_KEYS` in
:mod:`deepnav.scenarios.keys_scenario` and :data:`PROCESS_KEYS` in
:mod:`deepnav.scenarios.keys_process` (re-exported here); this module adds the lookups,
the old names (:data:`MIGRATION`) and the loader's first step (:func:`normalize`).

**Adding a key is one row**, ``k(name, kind, default, range or choices, meaning)``, in
its language's table under its section (:mod:`deepnav.scenarios.keyrow` says what a kind
and a range may be), plus the field of the model it sets when the key is new to the
model (``deepnav.process.config.GnssSource``, ``deepnav.gnss.observables.GnssErrorConfig``,
...; a row whose field has another name says so, ``field="pr_sigma_m"``). E.g. a
processing key ``[gnss] use_tdcp`` is the field ``use_tdcp: bool = False`` of
``GnssSource`` and the row ``k("use_tdcp", "bool", False, None, "use time-differenced
carrier phase.")`` in the ``"gnss"`` list of ``PROCESS_KEYS``; a simulated carrier-phase
sigma of a scenario's ``[gnss]`` is a field of ``GnssErrorConfig`` and a row such as
``k("cp_sigma", "length m", 0.003, "[1e-5, 1]", "...")`` in the ``"gnss"`` list of
``SCENARIO_KEYS``. Then regenerate the page
(``python -m deepnav.scenarios.schema --write docs/config.md``). ``tests/scenarios/test_schema.py``
fails on a key the loaders accept without a row, a row they refuse, a numeric key without
unit or range, a key without meaning, a default that is not the model's, a range not
enforced, and a page not regenerated.

Defaults are written in the key's unit (or as ``"<number> <unit>"``), ranges in SI. A
renamed key keeps its old name in :data:`MIGRATION` (old name -> key, per language and
section): the loader renames it before anything else, and refuses a file giving both.
"""
from __future__ import annotations

from functools import lru_cache

from .keyrow import PROCESS, SCENARIO, Doc, Key
from .keys_process import PROCESS_KEYS
from .keys_scenario import SCENARIO_KEYS

__all__ = ["KEYS", "SCENARIO_KEYS", "PROCESS_KEYS", "MIGRATION", "SCENARIO", "PROCESS", "Key", "keys", "key",
           "section_keys", "default", "ranges", "dynamic_hi", "normalize"]

KEYS: tuple[Key, ...] = SCENARIO_KEYS + PROCESS_KEYS

#: old names still read: (language, section, old name) -> the key's name; renaming a key
#: adds a line here. A concept has one name in both languages, its unit carried by the
#: key's kind (``pr_sigma`` in metres, ``cov_rate`` in Hz, or ``"<number> <unit>"``); the
#: old names are the unit-suffixed scenario names and the scenario ``[filter] mode``, read
#: by both languages (the processing ``[init] mode`` is another key and stays).
MIGRATION: dict[tuple[str, str, str], str] = {
    (SCENARIO, "gnss", "pr_sigma_m"): "pr_sigma",
    (SCENARIO, "gnss", "prr_sigma_m_s"): "prr_sigma",
    (SCENARIO, "filter", "mode"): "coupling",
    (SCENARIO, "filter", "cov_rate_hz"): "cov_rate",
    (PROCESS, "gnss", "pr_sigma_m"): "pr_sigma",
    (PROCESS, "gnss", "prr_sigma_m_s"): "prr_sigma",
    (PROCESS, "filter", "mode"): "coupling",
    (PROCESS, "filter", "cov_rate_hz"): "cov_rate",
}


# ============================================================================ views
def keys(language: str | None = None) -> tuple[Key, ...]:
    """Every row, or the rows of one language, in table order."""
    return KEYS if language is None else SCENARIO_KEYS if language == SCENARIO else PROCESS_KEYS


@lru_cache(maxsize=None)
def section_keys(language: str, section: str) -> dict[str, Key]:
    """name -> row of one section (``{}`` for a section with no keys)."""
    return {r.name: r for r in keys(language) if r.section == section}


def key(language: str, section: str, name: str) -> Key:
    """The row of ``section.name`` (KeyError if the table has none)."""
    return section_keys(language, section)[name]


def default(language: str, section: str, name: str):
    """The key's default in SI (None when omitted or required)."""
    v = key(language, section, name).default_si
    return None if isinstance(v, Doc) else v


@lru_cache(maxsize=None)
def ranges(language: str) -> dict[tuple[str, str], tuple[float, float, bool, str]]:
    """(section, key) -> (lo, hi, lo_open, SI unit) of every key with a numeric range."""
    return {(r.section, r.name): (r.range.lo, r.range.hi, r.range.lo_open, r.si_unit)
            for r in keys(language) if r.range is not None}


def dynamic_hi(language: str) -> dict[tuple[str, str], tuple[str, str]]:
    """(section, key) -> (section, key) of the key whose value is its upper bound."""
    return {(r.section, r.name): tuple(r.range.hi_key.rsplit(".", 1))
            for r in keys(language) if r.range is not None and r.range.hi_key}


def normalize(language: str, section: str, tab: dict, fail) -> dict:
    """The loader's first step on a table of a file: old names (:data:`MIGRATION`) renamed,
    lists of elements of different dimensions converted element by element to SI numbers.
    ``fail(key, reason)`` returns the loader's exception (naming the file and the key)."""
    from .units import UnitError, parse_quantity
    t = dict(tab)
    for (lg, sec, old), new in MIGRATION.items():
        if lg == language and sec == section and old in t:
            if new in t:
                raise fail(old, f"alias of '{new}', which is given too")
            t[new] = t.pop(old)
    for name, r in section_keys(language, section).items():
        if r.kind == "mixed" and name in t:
            v = t[name]
            if not isinstance(v, list) or len(v) != len(r.dims):
                raise fail(name, f"expected a list of {len(r.dims)} quantities ({r.unit})")
            try:
                t[name] = [parse_quantity(x, d, u, f"[{i}]") for i, (x, (d, u)) in enumerate(zip(v, r.dims))]
            except UnitError as e:
                raise fail(name, str(e)) from None
    return t
