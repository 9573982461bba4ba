"""Typed, validated configuration fields.

Every field of every configuration section is declared with :func:`param`, which records its
unit, its documentation and the check its value must pass. :func:`build_section` turns a parsed
TOML table into a frozen dataclass, refusing unknown keys, wrong types and out-of-range values
with one :class:`~vsctl.errors.ConfigError` line naming the key, the value and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from vsctl.errors import ConfigError

T = TypeVar("T")

Check = Callable[[float], bool]


@dataclass(frozen=True)
class Constraint:
    """A predicate on a (scalar or element) value and the words that describe it."""

    test: Check
    expected: str


def positive() -> Constraint:
    return Constraint(lambda v: v > 0, "a positive number")


def non_negative() -> Constraint:
    return Constraint(lambda v: v >= 0, "a number ≥ 0")


def finite() -> Constraint:
    return Constraint(lambda _v: True, "a finite number")


def in_range(lo: float, hi: float) -> Constraint:
    return Constraint(lambda v: lo <= v <= hi, f"a number in [{lo}, {hi}]")


def param(doc: str, unit: str = "", check: Constraint | None = None,
          choices: tuple[str, ...] = ()) -> Any:
    """Declare a configuration field (no default: defaults live in the shipped TOML file)."""
    return field(metadata={"doc": doc, "unit": unit, "check": check, "choices": choices})


def _describe(value: object) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        return repr(value)
    return repr(value) if not isinstance(value, list) else "[" + ", ".join(
        _describe(v) for v in value) + "]"


def _fail(key: str, value: object, expected: str) -> ConfigError:
    return ConfigError(f"config key {key}: got {_describe(value)}, expected {expected}")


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
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(key, value, "an integer" + unit)
        if check is not None and not check.test(value):
            raise _fail(key, value, check.expected.replace("number", "integer") + unit)
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(key, value, (check.expected if check else "a number") + unit)
        number = float(value)
        if not math.isfinite(number):
            raise _fail(key, value, (check.expected if check else "a finite number")
                        .replace("a number", "a finite number")
                        .replace("a positive", "a finite positive") + unit)
        if check is not None and not check.test(number):
            raise _fail(key, value, check.expected + unit)
        return number
    raise TypeError(f"unsupported config field type {kind!r} for {key}")


def _convert(key: str, value: object, annotation: Any, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(annotation)
    if origin is tuple:
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            inner, length = args[0], None
        else:
            inner, length = args[0], len(args)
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
        return tuple(_scalar(f"{key}[{i}]", v, inner, meta) for i, v in enumerate(value))
    if origin is types.UnionType or origin is typing.Union:
        raise TypeError("unions are not used in configuration sections")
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
                f"config key {_join(prefix, name)}: unknown key (known keys in {where}: "
                f"{', '.join(sorted(known))})")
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
    """The TOML/JSON-able table of a configuration section (tuples become lists)."""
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
