"""Typed, validated configuration fields.

Every field of every configuration section is declared with :func:`param`, which records its
unit, its documentation and the check its value must pass. :func:`build_section` turns a parsed
TOML table into a frozen dataclass, refusing unknown keys, wrong types and out-of-range values
with one :class:`~vsctl.errors.ConfigError` line naming the key, the value and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
import typing
import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from vsctl.errors import ConfigError


def did_you_mean(word: str, choices: typing.Iterable[str]) -> str:
    """``; did you mean 'X'?`` for the closest of ``choices`` to a mistyped name, or ''."""
    import difflib

    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""

T = TypeVar("T")


@dataclass(frozen=True)
class Constraint:
    """A physical range for a (scalar or element) value: ``lo`` ≤ v ≤ ``hi`` (``lo`` itself
    excluded when ``open_lo``), and the words that describe it. Every numeric configuration
    key has one, so no value escapes as 1e300, 1e-300 or 2^62."""

    lo: float
    hi: float
    open_lo: bool = False
    bounded_below_only: bool = False  # positive / non-negative: say so when v is too small

    def test(self, v: float) -> bool:
        return (self.lo < v if self.open_lo else self.lo <= v) and v <= self.hi

    def expected_for(self, v: float) -> str:
        """What was expected, worded for the side ``v`` is on (finite ``v``)."""
        if self.bounded_below_only:
            low = "a positive number" if self.open_lo else "a number ≥ 0"
            return low if v <= self.hi else f"{low} ≤ {_g(self.hi)}"
        return f"a number in {'(' if self.open_lo else '['}{_g(self.lo)}, {_g(self.hi)}]"


def _g(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e16 else f"{x:g}"


def positive(hi: float) -> Constraint:
    """0 < v ≤ ``hi``."""
    return Constraint(0.0, hi, open_lo=True, bounded_below_only=True)


def non_negative(hi: float) -> Constraint:
    """0 ≤ v ≤ ``hi``."""
    return Constraint(0.0, hi, bounded_below_only=True)


def in_range(lo: float, hi: float) -> Constraint:
    """``lo`` ≤ v ≤ ``hi``."""
    return Constraint(lo, hi)


MAX_TEXT = 200  # characters of a free-text value (rig.id)
MAX_LIST = 64  # elements of a variable-length list (controller.gamma, ...)


def param(doc: str, unit: str = "", check: Constraint | None = None,
          choices: tuple[str, ...] = ()) -> Any:
    """Declare a configuration field (no default: defaults live in the shipped TOML file)."""
    return field(metadata={"doc": doc, "unit": unit, "check": check, "choices": choices})


def _fail(key: str, value: object, expected: str) -> ConfigError:
    return ConfigError(f"config key {key}: got {value!r}, expected {expected}")


def _scalar(key: str, value: object, kind: type, meta: Mapping[str, Any]) -> Any:
    unit = f" ({meta['unit']})" if meta.get("unit") else ""
    check: Constraint | None = meta.get("check")
    if kind is bool:
        if not isinstance(value, bool):
            raise _fail(key, value, "true or false")
        return value
    if kind is str:
        choices: tuple[str, ...] = meta.get("choices", ())
        if not isinstance(value, str):
            raise _fail(key, value, "a string" + (f": one of {', '.join(choices)}" if choices
                                                  else ""))
        if choices and value not in choices:
            raise _fail(key, value, "one of " + ", ".join(choices))
        if len(value) > MAX_TEXT:
            raise _fail(key, value[:40] + "…", f"at most {MAX_TEXT} characters")
        if any(unicodedata.category(c)[0] == "C" for c in value):
            raise _fail(key, value, "printable text (no control characters)")
        return value
    if check is None:
        raise TypeError(f"config field {key} has no physical range")
    if kind is int:
        if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
            value = int(value)  # 8192.0 is the integer 8192, as JSON Schema counts it
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(key, value, "an integer" + unit)
        if not check.test(value):
            expected = check.expected_for(value).replace("a number", "an integer")
            raise _fail(key, value, expected.replace("number", "integer") + unit)
        return value
    if kind is float:
        expected = check.expected_for(check.lo)  # worded for a value too small
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(key, value, expected + unit)
        number = float(value) if abs(value) < 1e308 else math.inf
        if not math.isfinite(number):
            raise _fail(key, value, expected.replace("a number", "a finite number")
                        .replace("a positive", "a finite positive") + unit)
        if not check.test(number):
            raise _fail(key, value, check.expected_for(number) + unit)
        return number
    raise TypeError(f"unsupported config field type {kind!r} for {key}")


def _convert(key: str, value: object, annotation: Any, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(annotation)
    if origin is tuple:
        args = typing.get_args(annotation)  # (T, ...) any length, (T, T) that many
        inner, length = args[0], None if args[1:] == (Ellipsis,) else len(args)
        if isinstance(value, int | float) and not isinstance(value, bool) and length is None:
            value = [value]
        if not isinstance(value, list):
            what = f"a list of {length}" if length else "a list"
            raise _fail(key, value, f"{what} ({inner.__name__} each)")
        if length is not None and len(value) != length:
            raise _fail(key, value, f"a list of {length} values, one per "
                        f"{'joint' if length == 2 else 'element'}")
        if length is None and not value:
            raise _fail(key, value, "a non-empty list")
        if length is None and len(value) > MAX_LIST:
            raise ConfigError(f"config key {key}: got a list of {len(value)} values, expected "
                              f"at most {MAX_LIST}")
        return tuple(_scalar(f"{key}[{i}]", v, inner, meta) for i, v in enumerate(value))
    return _scalar(key, value, annotation, meta)


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def build_section(cls: type[T], table: object, prefix: str) -> T:
    """Build the frozen dataclass ``cls`` from a TOML table, strictly."""
    if not isinstance(table, Mapping):
        raise _fail(prefix or "configuration", table, "a table")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for name in table:
        if name not in known:
            where = f"[{prefix}]" if prefix else "the top level"
            raise ConfigError(
                f"config key {_join(prefix, name)}: unknown key{did_you_mean(name, known)} "
                f"(known keys in {where}: {', '.join(sorted(known))})")
    values: dict[str, Any] = {}
    for name, fld in known.items():
        key = _join(prefix, name)
        if name not in table:
            raise ConfigError(f"config key {key}: missing (expected {fld.metadata['doc']})")
        annotation = hints[name]
        if dataclasses.is_dataclass(annotation):
            values[name] = build_section(annotation, table[name], key)  # type: ignore[arg-type]
        else:
            values[name] = _convert(key, table[name], annotation, fld.metadata)
    return cls(**values)


def section_to_dict(obj: object) -> dict[str, Any]:
    """The TOML/JSON-able table of a frozen dataclass — a configuration section, or a result
    whose ``as_dict`` is its fields — in field order (tuples become lists)."""
    out: dict[str, Any] = {}
    for fld in dataclasses.fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, fld.name)
        if dataclasses.is_dataclass(value):
            out[fld.name] = section_to_dict(value)
        elif isinstance(value, tuple):
            out[fld.name] = list(value)
        else:
            out[fld.name] = value
    return out


def iter_field_docs(cls: type, prefix: str) -> typing.Iterator[tuple[str, str, str]]:
    """Yield (dotted key, unit, doc) for every field of a section, recursively."""
    hints = typing.get_type_hints(cls)
    for fld in dataclasses.fields(cls):
        key = _join(prefix, fld.name)
        if dataclasses.is_dataclass(hints[fld.name]):
            yield from iter_field_docs(hints[fld.name], key)
        else:
            yield key, fld.metadata.get("unit", ""), fld.metadata.get("doc", "")
