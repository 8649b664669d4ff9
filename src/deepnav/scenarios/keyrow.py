"""One row of the key table (:mod:`deepnav.scenarios.keys`): the :class:`Key` type, the row
constructor :func:`k`, ranges in interval notation, and what a row says about itself (its
type, unit, default and range as text, its default in SI, how the loader converts it).

A leaf module beside :mod:`deepnav.scenarios.units`: the loader, both builders and the
schema read rows through it, and it imports nothing else of the project.

A row's *kind* (the second argument of :func:`k`) is one of:

* a dimension of :data:`~deepnav.scenarios.units.UNITS` and the default unit of a bare
  number: ``"angle deg"``, ``"length m"``, ``"ratio"`` (unit ``""``); the value may also be a
  ``"<number> <unit>"`` string of any unit of the dimension;
* elements of different dimensions, comma-separated: ``"length m, speed m/s"`` (a list,
  each element read in its own unit);
* ``"float <SI unit>"``: a plain number, read in SI (``"float m/s"``; ``"float 1"``:
  dimensionless); ``"number <SI unit>"``: the same, also written as a numeric string;
* ``"int"``, ``"bool"``, ``"str"`` (one of the row's choices), ``"text"`` (free text),
  ``"path"`` (relative to the file that wrote it), ``"col"`` (column name or index),
  ``"pairs"`` (``[start, end]`` pairs), ``"strlist"``, ``"any"`` (a list checked by its
  model), ``"table"``, ``"tables"`` (an array of tables), ``"datetime"``.

A row's *shape* (keyword): None (one value), ``n`` (a list of n), ``"axes"`` (one value or
one per axis), ``"3x3"`` (a matrix: 3 lists of 3).

A row's *field* (keyword): the attribute of the model the key sets, when it is not the
key's name (``k("pr_sigma", ..., field="pr_sigma_m")``: the scenario ``[gnss] pr_sigma`` is
``GnssErrorConfig.pr_sigma_m``); ``Key.attr`` is the field or the name.

A row's *range* (the fourth argument) is an interval in SI for a numeric kind --
``"[1e-3, 1e5]"``, ``"(0, inf)"``, ``"[-pi/2, pi/2]"``, ``"(0, trajectory.rate]"`` (the upper
bound is another key's value) -- or the tuple of choices of a ``"str"`` key, or None.
"""
from __future__ import annotations

import ast
import math
import operator
import re
from dataclasses import dataclass, replace

from .units import UNITS, parse_quantity

__all__ = ["SCENARIO", "PROCESS", "DIMS", "Doc", "REQUIRED", "GRADE", "Range", "Key", "k", "table", "rule_text", "value_text"]

SCENARIO, PROCESS = "scenario", "process"

#: the dimensions a kind may name ("number" is a kind of its own: a plain SI number)
DIMS = tuple(d for d in UNITS if d != "number")

#: kinds that are not dimensions (module doc)
PLAIN_KINDS = ("float", "number", "int", "bool", "str", "text", "path", "col", "pairs", "strlist", "any", "table",
               "tables", "datetime")
_TYPE_TEXT = {"str": "string", "text": "string", "path": "path", "col": "column name or index", "bool": "boolean",
              "int": "integer", "float": "number", "number": "number", "pairs": "list of [start, end] pairs",
              "strlist": "list of strings", "any": "list", "table": "table", "tables": "array of tables",
              "datetime": "date-time (GPST)"}


class Doc(str):
    """A default that is documentation only (shown as written; not a value of the models)."""


REQUIRED = Doc("required")
GRADE = Doc("the grade's")          # [imu]: the value of the chosen IMU grade


# ----------------------------------------------------------------------------- ranges
def rule_text(lo, hi, lo_open: bool, unit: str = "", hi_text: str | None = None) -> str:
    """Human form of a range: ``finite and in [lo, hi] unit`` or ``finite and >= lo unit``."""
    u = f" {unit}" if unit else ""
    if hi_text is not None:
        return f"finite and in {'(' if lo_open else '['}{lo:g}, {hi_text}]{u}"
    if lo == -math.inf and hi == math.inf:
        return "finite"
    if hi == math.inf:
        return f"finite and {'>' if lo_open else '>='} {lo:g}{u}"
    return f"finite and in {'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"


@dataclass(frozen=True)
class Range:
    """``lo <= x <= hi`` (``lo < x`` when ``lo_open``), SI, and finite; ``hi_key``
    ``"section.key"``: the upper bound is that key's value (``hi`` is then inf)."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_key: str = ""


_OPS = {ast.Mult: operator.mul, ast.Div: operator.truediv, ast.Add: operator.add, ast.Sub: operator.sub}


def _bound(text: str) -> float:
    """``1e5``, ``-pi/2``, ``2*pi``, ``inf``: a number of a range (no names but pi, inf)."""
    def ev(n):
        if isinstance(n, ast.Constant) and isinstance(n.value, (int, float)):
            return n.value
        if isinstance(n, ast.Name) and n.id in ("pi", "inf"):
            return math.pi if n.id == "pi" else math.inf
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub):
            return -ev(n.operand)
        if isinstance(n, ast.BinOp) and type(n.op) in _OPS:
            return _OPS[type(n.op)](ev(n.left), ev(n.right))
        raise ValueError(f"range bound {text!r}: numbers, pi, inf, + - * / only")
    return ev(ast.parse(text.strip(), mode="eval").body)


_INTERVAL = re.compile(r"^\s*([\[(])\s*([^,]+?)\s*,\s*([^\])]+?)\s*([\])])\s*$")


def parse_range(text: str) -> Range:
    m = _INTERVAL.match(text)
    if not m:
        raise ValueError(f"range {text!r}: expected an interval such as '[0, 1e5]' or '(0, inf)'")
    lo_b, lo, hi, _ = m.groups()
    if re.fullmatch(r"[a-z_][a-z_.\[\]]*\.[a-z_0-9]+", hi) and hi != "inf":
        return Range(_bound(lo), math.inf, lo_b == "(", hi)
    return Range(_bound(lo), _bound(hi), lo_b == "(")


# ----------------------------------------------------------------------------- rows
@dataclass(frozen=True)
class Key:
    """One key of one language (module doc). ``default`` is written in the key's unit (or
    as a ``"<number> <unit>"`` string); None: omitted; a :class:`Doc`: text only."""

    language: str
    section: str             # TOML table; "x[]" an array of tables; "" the top level
    name: str
    kind: str                # a dimension, "mixed" or one of PLAIN_KINDS
    unit: str | None = None  # dimension: default unit; float/number: SI unit ("1": none)
    dims: tuple = ()         # mixed: ((dimension, unit), ...) of the elements
    default: object = None
    range: Range | None = None
    choices: tuple = ()
    meaning: str = ""
    shape: object = None     # None: one value; n: a list of n; "axes": one value or per axis; "3x3"
    type_text: str = ""      # the type shown, when the kind's own text says too little
    field: str = ""          # the model's attribute, when it is not the name (module doc)

    @property
    def attr(self) -> str:
        """The attribute of the model the key sets: its field, or its name."""
        return self.field or self.name

    @property
    def path(self) -> str:
        return f"{self.section}.{self.name}" if self.section else self.name

    @property
    def dimension(self) -> str:
        if self.kind in DIMS:
            return self.kind
        return ", ".join(d for d, _ in self.dims)

    @property
    def numeric(self) -> bool:
        return self.kind in DIMS or self.kind in ("mixed", "float", "number", "int")

    @property
    def si_unit(self) -> str:
        """The unit of the range's bounds (SI; "" for a pure number)."""
        if self.kind in DIMS:
            return next(iter(UNITS[self.kind]))
        if self.kind == "mixed":
            return ", ".join(next(iter(UNITS[d])) for d, _ in self.dims)
        return "" if self.unit in (None, "1") else self.unit

    @property
    def convert_kind(self) -> tuple:
        """(kind, unit, shape) of :func:`deepnav.scenarios.loader.convert` (after
        :func:`~deepnav.scenarios.keys.normalize`, a mixed list holds SI numbers)."""
        if self.kind in DIMS:
            return self.kind, self.unit or "", {"axes": "either"}.get(self.shape, self.shape)
        if self.kind == "mixed":
            return "float", "", len(self.dims)
        return {"text": "str", "number": "float"}.get(self.kind, self.kind), "", self.shape

    @property
    def type(self) -> str:
        if self.type_text:
            return self.type_text
        omitted = " or omitted" if self.default is None and self.numeric else ""
        if self.shape == "3x3":
            return "3x3 matrix (3 lists of 3)" + omitted
        if self.kind in DIMS or self.kind == "mixed":
            n = len(self.dims) if self.kind == "mixed" else self.shape
            t = {None: "quantity", "axes": "quantity or list (per axis)"}.get(n, f"list of {n} quantities")
            return t + omitted
        t = _TYPE_TEXT[self.kind]
        if isinstance(self.shape, int):
            t = f"list of {self.shape} {t}s"
        return t + omitted

    def to_si(self, v):
        """``v`` (a default as written in the table) in SI; Doc and None unchanged."""
        if v is None or isinstance(v, Doc):
            return v
        if self.kind in DIMS:
            if isinstance(v, (tuple, list)):
                return tuple(parse_quantity(x, self.kind, self.unit or "", None) for x in v)
            return parse_quantity(v, self.kind, self.unit or "", None)
        if self.kind == "mixed":
            return tuple(parse_quantity(x, d, u, None) for x, (d, u) in zip(v, self.dims))
        return tuple(v) if isinstance(v, list) else v

    @property
    def default_si(self):
        return self.to_si(self.default)

    def default_text(self) -> str:
        """The default in the key's unit, as the docs show it."""
        return value_text(self.default_si, self)

    def range_text(self) -> str:
        """The range in SI, then the bounds in the key's unit when it differs
        (``finite and in [-1.5708, 1.5708] rad (= in [-90, 90] deg)``)."""
        r = self.range
        if r is None:
            return ""
        si = self.si_unit
        sec, _, name = r.hi_key.rpartition(".")
        dyn = f"[{sec}] {name}" if r.hi_key else None
        text = rule_text(r.lo, r.hi, r.lo_open, si, dyn)
        if self.kind in DIMS and self.unit and self.unit != si and text != "finite":
            f = UNITS[self.kind][self.unit]
            other = rule_text(r.lo / f, r.hi / f, r.lo_open, self.unit, "trajectory rate" if dyn else None)
            text += f" (= {other[len('finite and '):]})"
        return text


def _num(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    return f"{x:.6g}"


def value_text(v, row: Key) -> str:
    """An SI value shown in the row's unit (the docs' default column)."""
    if isinstance(v, Doc):
        return str(v)
    if v is None:
        return "none"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, bool):
        return _num(v)
    scale = UNITS[row.kind][row.unit or ""] if row.kind in DIMS else 1.0
    if isinstance(v, (tuple, list)):
        if row.kind == "mixed":
            return "[" + ", ".join(_num(x / UNITS[d][u]) for x, (d, u) in zip(v, row.dims)) + "]"
        return "[" + ", ".join(_num(x / scale) if isinstance(x, (int, float)) and not isinstance(x, bool)
                               else str(x) for x in v) + "]"
    if isinstance(v, (int, float)):
        return _num(v / scale) if row.kind in DIMS else _num(v)
    return str(v)


def k(name: str, kind: str, default=None, range=None, meaning: str = "", *, shape=None, type: str = "",
      field: str = "") -> Key:
    """One row (module doc): ``k(name, kind, default, range or choices, meaning)``; the
    language and section are set by :func:`table`."""
    rng, choices = None, ()
    if isinstance(range, tuple):
        choices = range
    elif isinstance(range, str):
        rng = parse_range(range)
    dims, unit = (), None
    if "," in kind:
        dims = tuple(tuple(part.split()) for part in kind.split(","))
        kind, unit = "mixed", ", ".join(u for _, u in dims)
    else:
        parts = kind.split(None, 1)
        kind = parts[0]
        if kind in DIMS or kind in ("float", "number"):
            unit = parts[1] if len(parts) > 1 else ("" if kind in DIMS else None)
    return Key("", "", name, kind, unit, dims, default, rng, choices, meaning, shape, type, field)


def table(language: str, sections: dict[str, list[Key]]) -> tuple[Key, ...]:
    """The rows of one language: ``{section: [k(...), ...]}`` in the order of the docs."""
    return tuple(replace(r, language=language, section=sec) for sec, rows in sections.items() for r in rows)
