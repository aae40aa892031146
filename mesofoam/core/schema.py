"""One parameter type for every scene table and every effect: typed, with unit, default and doc.

A configuration is a frozen dataclass whose fields are declared with :func:`param`::

    @dataclass(frozen=True)
    class Ramp:
        strain: float = param(1.0, Num(0, 5, lo_open=True), "1", "strain of the ramp")
        steps: int = param(50, Int(1), "", "number of steps")

:func:`parse` turns a TOML table into such a dataclass: an unknown key, a wrong type or a value out of
range is a :class:`~mesofoam.core.errors.SceneError` of one line that names the key and says what is
allowed. A field whose type is itself such a dataclass is a sub-table (``[lattice.material]``).
:func:`replace` sets one dotted key of a parsed configuration (sweeps), checked the same way;
:func:`rows` lists every key with its unit, default, allowed values and meaning (``docs/scenes.md``).
"""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any

from .errors import SceneError

REQUIRED = dataclasses.MISSING


# ----------------------------------------------------------------------------------------- kinds
class Kind:
    """What values a parameter takes: ``check`` (bool), ``convert`` (to the stored type), ``allowed``."""

    allowed = "anything"

    def check(self, v) -> bool:
        return True

    def convert(self, v):
        return v


def _is_int(v):
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _range(lo, hi, both: str, above: str, below: str) -> str:
    """The words of a range: " from a to b", " >= a", " <= b" or nothing."""
    if lo is not None and hi is not None:
        return f" {both}"
    return f" {above}" if lo is not None else (f" {below}" if hi is not None else "")


class Int(Kind):
    """A whole number in [lo, hi] (either bound may be None)."""

    def __init__(self, lo: int | None = None, hi: int | None = None, extra: str = ""):
        self.lo, self.hi = lo, hi
        self.allowed = "a whole number" + _range(lo, hi, f"from {lo} to {hi}", f">= {lo}", f"<= {hi}") + extra

    def check(self, v):
        return _is_int(v) and (self.lo is None or v >= self.lo) and (self.hi is None or v <= self.hi)


class Num(Kind):
    """A real number in a range; ``inf=True`` also allows +inf (e.g. "none given", "incompressible")."""

    def __init__(self, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
                 hi_open: bool = False, inf: bool = False, extra: str = ""):
        self.lo, self.hi, self.lo_open, self.hi_open, self.inf = lo, hi, lo_open, hi_open, inf
        both = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}" if None not in (lo, hi) else ""
        above = f"{'>' if lo_open else '>='} {lo:g}" if lo is not None else ""
        below = f"{'<' if hi_open else '<='} {hi:g}" if hi is not None else ""
        self.allowed = ("a number" + _range(lo, hi, both, above, below) if (lo, hi) != (None, None)
                        else "a finite number") + (" (or inf)" if inf else "") + extra

    def check(self, v):
        if not _is_num(v) or math.isnan(v):
            return False
        if math.isinf(v):
            return self.inf and v > 0
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        if self.hi is not None and (v >= self.hi if self.hi_open else v > self.hi):
            return False
        return True

    def convert(self, v):
        return float(v)


class Choice(Kind):
    """One of a few strings."""

    def __init__(self, *values: str):
        self.values = tuple(values)
        self.allowed = " | ".join(values)

    def check(self, v):
        return isinstance(v, str) and v in self.values


class Bool(Kind):
    allowed = "true or false"

    def check(self, v):
        return isinstance(v, bool)


class Text(Kind):
    """A string; with ``pattern`` it must match it (``allowed`` then says what is meant)."""

    def __init__(self, pattern: str | None = None, allowed: str = "a string", nonempty: bool = False):
        self.pattern = re.compile(pattern) if pattern else None
        self.nonempty, self.allowed = nonempty, allowed

    def check(self, v):
        return (isinstance(v, str) and (not self.nonempty or v.strip() != "")
                and (self.pattern is None or bool(self.pattern.match(v))))


class Seq(Kind):
    """A list of values of one kind (stored as a tuple); ``distinct``: at least ``min_len`` different ones."""

    def __init__(self, of: Kind, min_len: int = 0, distinct: bool = False, allowed: str | None = None):
        self.of, self.min_len, self.distinct = of, min_len, distinct
        self.allowed = allowed or (f"a list of {min_len} or more {'different ' if distinct else ''}values, each "
                                   f"{of.allowed}")

    def check(self, v):
        if not isinstance(v, (list, tuple)) or not all(self.of.check(x) for x in v):
            return False
        return len(set(v) if self.distinct else v) >= self.min_len

    def convert(self, v):
        return tuple(self.of.convert(x) for x in v)


# ----------------------------------------------------------------------------------------- params
@dataclass(frozen=True)
class Param:
    """A typed scene parameter: default (``REQUIRED`` if it must be given), kind, unit and meaning."""

    default: Any
    kind: Kind
    unit: str = ""
    doc: str = ""
    shown_default: str | None = None  # how the docs show the default, when not the value itself

    def validate(self, value, key: str, where: str):
        if not self.kind.check(value):
            raise SceneError(f"{_at(where)}{key} = {_show(value)} is not allowed; expected {self.kind.allowed}")
        return self.kind.convert(value)


def param(default, kind: Kind, unit: str = "", doc: str = "", shown_default: str | None = None):
    """A dataclass field declared as a scene parameter (see the module docstring)."""
    p = Param(default, kind, unit, doc, shown_default)
    if default is REQUIRED:
        return dataclasses.field(metadata={"param": p})
    if isinstance(default, (list, dict, set)):
        raise TypeError("mutable default: use a tuple")
    return dataclasses.field(default=default, metadata={"param": p})


def table(cls, doc: str = "", default_factory=None):
    """A dataclass field that is a sub-table: a nested configuration dataclass ``cls``."""
    return dataclasses.field(default_factory=default_factory or cls, metadata={"table": cls, "doc": doc})


def params(cls) -> dict[str, Param]:
    """The scene parameters of a configuration class, in declaration order."""
    return {f.name: f.metadata["param"] for f in dataclasses.fields(cls) if "param" in f.metadata}


def tables(cls) -> dict[str, type]:
    """The sub-tables of a configuration class."""
    return {f.name: f.metadata["table"] for f in dataclasses.fields(cls) if "table" in f.metadata}


def keys(cls) -> list[str]:
    return list(params(cls)) + list(tables(cls))


def _at(where: str) -> str:
    return f"{where} " if where else ""


def _show(v) -> str:
    return repr(v) if not isinstance(v, float) or math.isfinite(v) else ("inf" if v > 0 else repr(v))


def check_keys(table_: dict, allowed, where: str) -> None:
    """Refuse a key that is not in ``allowed``, naming what is."""
    if not isinstance(table_, dict):
        raise SceneError(f"{where} must be a table")
    for key in table_:
        if key not in allowed:
            raise SceneError(f"{_at(where)}unknown key {key!r}; allowed: {', '.join(allowed) or 'no keys'}")


def pick(names, registry: dict, where: str, what: str) -> list[str]:
    """``names`` checked as a list of keys of ``registry``, none twice (SceneError naming what is allowed);
    ``what`` names the kind of entry in messages ("lattice effect")."""
    allowed = ", ".join(registry)
    if not (isinstance(names, (list, tuple)) and all(isinstance(n, str) for n in names)):
        raise SceneError(f"{where} must be a list of {what} names; allowed: {allowed}")
    for i, n in enumerate(names):
        if n not in registry:
            raise SceneError(f"{where}: unknown {what} {n!r}; allowed: {allowed}")
        if n in names[:i]:
            raise SceneError(f"{where}: {what} {n!r} named twice")
    return list(names)


def parse(cls, table_: dict | None, where: str = "", **given):
    """The configuration ``cls`` from a TOML table (a dict): every key checked; ``given`` are values the
    caller sets (already valid, e.g. a default seed), used where the table has none."""
    table_ = {} if table_ is None else table_
    ps, ts = params(cls), tables(cls)
    check_keys(table_, list(ps) + list(ts), where)
    values = {}
    for key, p in ps.items():
        if key in table_:
            values[key] = p.validate(table_[key], key, where)
        elif key in given:
            values[key] = given[key]
        elif p.default is REQUIRED:
            raise SceneError(f"{_at(where)}needs {key} ({p.kind.allowed})")
    for key, sub in ts.items():
        if key in table_:
            values[key] = parse(sub, table_[key], f"{where.rstrip(']')}.{key}]" if where.endswith("]")
                                else f"{where}.{key}")
    return build(cls, values, where)


def build(cls, values: dict, where: str = ""):
    """``cls(**values)``, with the cross-field checks of its ``__post_init__`` named at ``where``."""
    try:
        return cls(**values)
    except SceneError as exc:
        msg = str(exc)
        raise SceneError(msg if not where or msg.startswith(where) else f"{where} {msg}") from None


def replace(cfg, dotted: str, value, where: str = ""):
    """A copy of ``cfg`` with the dotted key (``material.chi``) set to ``value``, checked as in :func:`parse`."""
    head, _, rest = dotted.partition(".")
    ps, ts = params(type(cfg)), tables(type(cfg))
    if rest:
        if head not in ts:
            raise SceneError(f"{_at(where)}{dotted}: {head!r} is not a table; tables: {', '.join(ts) or 'none'}")
        return build(type(cfg), {**_values(cfg), head: replace(getattr(cfg, head), rest, value, where)}, where)
    if head not in ps:
        raise SceneError(f"{_at(where)}unknown key {head!r}; allowed: {', '.join(ps)}")
    return build(type(cfg), {**_values(cfg), head: ps[head].validate(value, head, where)}, where)


def _values(cfg) -> dict:
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg) if f.init}


def to_table(cfg) -> dict:
    """The configuration as a plain TOML-like table (tuples as lists), sub-tables nested."""
    out = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if "table" in f.metadata:
            out[f.name] = to_table(v)
        elif "param" in f.metadata:
            out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


def fmt_default(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, tuple):
        return "[" + ", ".join(fmt_default(x) for x in v) + "]"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return repr(v)


def rows(cls, prefix: str) -> list[tuple[str, str, str, str, str]]:
    """(key, unit, default, allowed, meaning) of every parameter of ``cls`` and its sub-tables."""
    out = []
    for key, p in params(cls).items():
        d = p.shown_default if p.shown_default is not None else (
            "(required)" if p.default is REQUIRED else fmt_default(p.default))
        out.append((f"{prefix}{key}", p.unit, d, p.kind.allowed, p.doc))
    for key, sub in tables(cls).items():
        out.extend(rows(sub, f"{prefix}{key}."))
    return out
