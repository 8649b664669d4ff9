"""The one loading layer of both configuration languages (scenario files and processing
configs): from a file (or a preset name) to one merged table of plain TOML values, and
from a TOML value to an SI value.

What it does, for both languages alike:

* reads the file as UTF-8 (a clear error naming the file otherwise), parses TOML (a
  syntax error names the file and the line);
* renames old key names and converts mixed-unit lists in every table of every file,
  before anything is merged (:func:`deepnav.scenarios.keys.normalize`, from the key table);
* resolves ``extends`` as a chain: each file may extend another file (a path relative to
  the extending file) or, in the scenario language, a preset; a cycle or a chain deeper
  than 16 is an error; relative paths inherited from another file are made absolute
  relative to *that* file; tables are merged key by key (a later file wins), arrays
  of tables are replaced as a whole; the chain is walked once, here, and handed to the
  builders (``chain`` of :func:`load_document`: the scenario keeps it, for the paper's
  claims, :func:`deepnav.analysis.claims.extends_chain`);
* checks keys against the allowed ones (:func:`check_keys`) and converts values
  (:func:`convert`: booleans, integers, numbers, strings with choices, paths, lists, and
  quantities ``"<number> <unit>"`` through :mod:`deepnav.scenarios.units`), every error
  naming the file and the key.

The two languages differ only in how a message names its place (a :class:`Dialect`):
scenario files ``"FILE [section]: key 'k': reason"`` (:class:`ScenarioError`),
processing configs ``"FILE, column 'section.k': reason"`` (the readers'
:class:`~deepnav.io.errors.InputError`). The builders of the domain objects are
:func:`deepnav.scenarios.config.load_scenario` and
:func:`deepnav.process.config.load_process_config`.
"""
from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Callable

from .keys import normalize
from .units import UNITS, UnitError, parse_quantity

__all__ = ["ScenarioError", "Dialect", "Where", "SCENARIO", "PROCESS", "load_document", "check_keys", "convert",
           "type_name", "merge", "MAX_CHAIN"]

MAX_CHAIN = 16


class ScenarioError(ValueError):
    """A scenario file is invalid; the message names the file and the key."""


class Dialect:
    """How one language names a place in its messages, and what ``extends`` may name.

    ``error(where, section, key, reason, sub="", line=None)`` returns the exception of a
    bad value (``sub`` is appended to the key: ``"[1]"`` for a list element);
    ``unknown(where, section, key, allowed)`` the one of an unknown key (``section``
    "" = the top level, whose keys are the tables). ``where`` is the file label."""

    language = ""
    extends_what = "a file path"
    path_keys: tuple = ()           # (section, key) holding paths relative to their file
    not_paths: tuple = ()           # values of those keys that are names, not paths

    def error(self, where, section, key, reason, sub="", line=None):
        raise NotImplementedError

    def unknown(self, where, section, key, allowed):
        raise NotImplementedError


class Where(str):
    """A message prefix ``"FILE [table]"`` that knows, through the loader's origins, which
    file of an ``extends`` chain set each key of its table (:meth:`of`)."""

    def __new__(cls, file, section: str, origins: dict):
        self = super().__new__(cls, f"{file} [{section}]" if section else str(file))
        self.file, self.section, self.origins = file, section, origins
        return self

    def of(self, key) -> "Where":
        f = self.origins.get((self.section, key))
        return self if f is None or f == self.file else Where(f, self.section, self.origins)


class _ScenarioDialect(Dialect):
    language = "scenario"
    extends_what = "a preset name or a scenario file path"
    path_keys = (("trajectory", "file"), ("gnss", "source"))
    not_paths = ("embedded", "groves")

    @staticmethod
    def _loc(where, section, key=None):
        if isinstance(where, Where) and key is not None:
            where = where.of(key)
        return f"{where} [{section}]" if section else str(where)

    def error(self, where, section, key, reason, sub="", line=None):
        loc = self._loc(where, section, key) + (f": line {line}" if line is not None else "")
        return ScenarioError(f"{loc}: key '{key}'{sub}: {reason}" if key else f"{loc}: {reason}")

    def unknown(self, where, section, key, allowed):
        return ScenarioError(f"{self._loc(where, section, key)}: unknown key '{key}' "
                             f"(allowed: {', '.join(sorted(allowed))})")


class _ProcessDialect(Dialect):
    language = "process"
    path_keys = (("run", "reference"), ("imu", "path"), ("imu", "tag"), ("gnss", "path"), ("gnss", "obs"),
                 ("gnss", "nav"))

    def error(self, where, section, key, reason, sub="", line=None):
        from ..io.errors import InputError
        field = ".".join(x for x in (section, key) if x) + sub if (section or key) else None
        return InputError(where, line, field, reason)

    def unknown(self, where, section, key, allowed):
        from ..io.errors import InputError
        what = "key" if section else "section"
        return InputError(where, None, f"{section}.{key}" if section else key,
                          f"unknown {what} (allowed: {', '.join(sorted(allowed))})")


SCENARIO, PROCESS = _ScenarioDialect(), _ProcessDialect()


def type_name(v) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
            dict: "a table"}.get(type(v), type(v).__name__)


# ----------------------------------------------------------------------------- files
def merge(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``: tables merged key by key, anything else replaced."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def _parse(text: str, where: str, d: Dialect) -> dict:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+)", str(e))
        raise d.error(where, "", None, f"not valid TOML ({e})", line=int(m.group(1)) if m else None) from None
    # old names and mixed-unit lists, per file (before extends merges): every table and sub-table
    for sec, tab in list(doc.items()):
        if not isinstance(tab, dict):
            continue
        for sub, t2 in list(tab.items()):
            if isinstance(t2, dict):
                tab[sub] = normalize(d.language, f"{sec}.{sub}", t2,
                                     lambda k, m, s=f"{sec}.{sub}": d.error(where, s, k, m))
        doc[sec] = normalize(d.language, sec, tab, lambda k, m, s=sec: d.error(where, s, k, m))
    return doc


def _read_one(ref, base_dir: Path | None, where_from: str | None, d: Dialect, presets):
    """(doc, where, path or None) of a file (relative to ``base_dir``) or a preset name."""
    ref = str(ref)
    p = Path(ref).expanduser()
    if base_dir is not None and not p.is_absolute():
        p = base_dir / p
    is_file = presets is None or ref.endswith(".toml") or p.is_file() or "/" in ref or "\\" in ref
    if is_file:
        where = str(p) if d is SCENARIO else p.name
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError as e:
            raise d.error(where, "", None, f"not a UTF-8 text file (byte {e.start}: {e.reason})") from None
        except OSError as e:
            why = "file not found" if isinstance(e, FileNotFoundError) else f"cannot read the file ({e.strerror})"
            if where_from:
                raise d.error(where_from, "", "extends", f"{p}: {why}") from None
            raise d.error(where, "", None, why) from None
        return _parse(text, where, d), where, p
    where = f"preset '{ref}'"
    try:
        text = presets(ref)
    except KeyError as e:
        msg = e.args[0]
        if where_from:
            raise d.error(where_from, "", "extends", msg) from None
        raise d.error(f"scenario {ref!r}", "", None, f"no such file, and {msg}") from None
    return _parse(text, where, d), where, None


def _leaves(d: dict, prefix: str = ""):
    """(table, key) of every value that is not a table (arrays of tables are values)."""
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}.{k}" if prefix else k)
        else:
            yield prefix, k


def _resolve(doc: dict, where: str, base_dir: Path, chain: list, d: Dialect, presets):
    """(``doc`` merged over the chain of files/presets it ``extends``, origins, chain):
    origins maps (table, key) to the label of the file that set it, for keys set by another
    file; chain is ``chain`` followed by the identity of every file or preset extended."""
    ext = doc.pop("extends", None)
    if ext is None:
        return doc, {}, chain
    if not isinstance(ext, str):
        raise d.error(where, "", "extends", f"expected {d.extends_what}, got {type_name(ext)}")
    base, bwhere, bpath = _read_one(ext, base_dir, where, d, presets)
    ident = str(bpath.resolve()) if bpath is not None else f"preset:{ext}"
    if ident in chain:
        raise d.error(where, "", "extends", f"cycle ({' -> '.join(chain + [ident])})")
    if len(chain) > MAX_CHAIN:
        raise d.error(where, "", "extends", f"chain deeper than {MAX_CHAIN} files")
    if bpath is not None:               # paths inherited from another file stay relative to that file
        for tab, key in d.path_keys:
            t = base.get(tab)
            v = t.get(key) if isinstance(t, dict) else None
            if isinstance(v, str) and v and v not in d.not_paths and not Path(v).expanduser().is_absolute():
                t[key] = str((bpath.parent / Path(v).expanduser()).resolve())
    base, borig, full = _resolve(base, bwhere, bpath.parent if bpath is not None else base_dir, chain + [ident], d,
                                 presets)
    origins = {leaf: borig.get(leaf, bwhere) for leaf in _leaves(base)}
    for leaf in _leaves(doc):
        origins.pop(leaf, None)
    for tab in doc:                     # a value replacing a table (an error later) is this file's
        if not isinstance(doc[tab], dict):
            for leaf in [lf for lf in origins if lf[0] == tab or lf[0].startswith(tab + ".")]:
                origins.pop(leaf)
    return merge(base, doc), origins, full


def load_document(ref, d: Dialect, presets: Callable[[str], str] | None = None, origins: dict | None = None,
                  chain: list | None = None):
    """(merged table, where, path or None) of a configuration file or preset ``ref``.

    ``presets(name)`` returns a preset's text or raises ``KeyError(message)``; None: the
    language has no presets (``ref`` and ``extends`` are file paths). ``where`` is the
    label every message of the builders starts with; ``origins`` (a dict, filled if
    given): (table, key) -> label of the file that set the key, for the keys inherited
    through ``extends`` (a message about such a key names that file); ``chain`` (a list,
    filled if given): ``ref`` and every file or preset it extends, in order, files as
    resolved paths and presets as ``"preset:NAME"``."""
    doc, where, path = _read_one(ref, None, None, d, presets)
    ident = str(path.resolve()) if path is not None else f"preset:{ref}"
    base_dir = path.parent if path is not None else Path.cwd()
    doc, orig, full = _resolve(doc, where, base_dir, [ident], d, presets)
    if origins is not None:
        origins.update(orig)
    if chain is not None:
        chain.extend(full)
    return doc, where, path


# ----------------------------------------------------------------------------- keys and values
def check_keys(table: dict, allowed, where: str, section: str, d: Dialect) -> None:
    """Every key of ``table`` is in ``allowed``; otherwise the dialect's unknown-key error."""
    allowed = set(allowed)
    for k in table:
        if k not in allowed:
            raise d.unknown(where, section, k, allowed)


def convert(value, kind: str, unit: str = "", *, shape=None, choices=(), base: Path | None = None,
            fail: Callable[..., Exception]):
    """SI value of a TOML ``value``; ``fail(reason, sub="")`` returns the error to raise.

    ``kind``: 'bool', 'int', 'float', 'str' (one of ``choices`` if given), 'path'
    (relative to ``base``; "" stays ""), 'col' (column name or index), 'pairs' (list of
    [start, end] numbers, end > start), 'strlist', 'any' (a list becomes a tuple), or a
    dimension of :data:`deepnav.scenarios.units.UNITS` (a number in ``unit`` or a
    ``"<number> <unit>"`` string). ``shape``: None (one value), an int n (a list of
    exactly n), 'list' (a list of any length) or 'either' (one value or a list)."""
    if shape is not None and shape != "either" or (shape == "either" and isinstance(value, list)):
        if not isinstance(value, list):
            what = f"{shape} values" if isinstance(shape, int) else \
                ("quantities" if kind in UNITS else "values")
            raise fail(f"expected a list of {what}, got {type_name(value)}")
        if isinstance(shape, int) and len(value) != shape:
            raise fail(f"expected a list of {shape} values, got a list of length {len(value)}")
        return tuple(convert(v, kind, unit, choices=choices, base=base,
                             fail=lambda r, sub="", i=i: fail(r, f"[{i}]{sub}")) for i, v in enumerate(value))
    if kind in UNITS:
        try:
            return parse_quantity(value, kind, unit, None)
        except UnitError as e:
            raise fail(str(e)) from None
    if kind == "bool":
        if not isinstance(value, bool):
            raise fail(f"expected a boolean (true or false), got {type_name(value)}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(f"expected an integer, got {type_name(value)}")
        return int(value)
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail(f"expected a number, got {type_name(value)}")
        return float(value)
    if kind == "str":
        if not isinstance(value, str):
            raise fail(f"expected a string, got {type_name(value)}")
        if choices and value not in choices:
            raise fail(f"expected one of {', '.join(choices)}, got {value!r}")
        return value
    if kind == "path":
        if not isinstance(value, str):
            raise fail(f"expected a path string, got {type_name(value)}")
        if not value:
            return ""
        p = Path(value).expanduser()
        return str(p if p.is_absolute() or base is None else base / p)
    if kind == "col":
        if isinstance(value, bool) or not isinstance(value, (str, int)):
            raise fail(f"expected a column name or index, got {type_name(value)}")
        return value
    if kind == "pairs":
        if not isinstance(value, list) or not all(
                isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            for x in v) for v in value):
            raise fail("expected a list of [start, end] pairs of numbers (GPS seconds of week)")
        for i, (a, b) in enumerate(value):
            if not b > a:
                raise fail(f"window {i}: end {b} not after start {a}")
        return tuple((float(a), float(b)) for a, b in value)
    if kind == "strlist":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise fail(f"expected a list of strings, got {type_name(value)}")
        return tuple(value)
    if kind == "any":
        return tuple(value) if isinstance(value, list) else value
    raise ValueError(f"convert: unknown kind {kind!r}")
