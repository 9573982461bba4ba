"""The ``configure`` contract of vsctl-rig/2, written once: the JSON Schema of a trial.

The schema is generated from the configuration's field table (:mod:`vsctl.config.fields`: every
key's type, list length, physical range and choices) plus the trial's own keys below, and both
daemons enforce this one document: the Python daemon with :func:`check`, the C daemon
(``rigd/``) with its own evaluator of the same keywords over the same text, compiled in from
``rigd/src/trial_schema.h``. ``python -m vsctl.riglink.contract`` rewrites that header and
``docs/rig-trial.schema.json`` from the field table; a test keeps both up to date.

The rules that involve more than one key (the joint limits around the start poses, a circle
inside the arm's reach, ...) are not JSON Schema; both daemons check them after the schema
(docs/rig-protocol.md lists them, the conformance suite tries each against both).

Only these keywords are used, and :func:`check` (like the C evaluator) knows only them:
``type`` (a name or a list of names), ``properties``, ``required``, ``additionalProperties``
(false), ``items``, ``minItems``, ``maxItems``, ``enum``, ``minimum``, ``maximum``,
``exclusiveMinimum``, ``exclusiveMaximum``, ``maxLength``. A keyword applies only to values of
its type ("minimum" to numbers, "items" to arrays), as in JSON Schema.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import sys
import typing
from pathlib import Path
from typing import Any

import orjson

from vsctl.config.fields import MAX_LIST, MAX_TEXT, Constraint
from vsctl.config.schema import RigConfig
from vsctl.control.trial import EXPERIMENTS
from vsctl.riglink.protocol import WATCHDOG_RANGE_S

SCHEMA_ID = "vsctl-rig/2 configure trial"
MAX_DURATION_S = 86400.0  # a trial's duration_s is under a day

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_JSON = ROOT / "docs" / "rig-trial.schema.json"
C_HEADER = ROOT / "rigd" / "src" / "trial_schema.h"


class ContractError(ValueError):
    """A trial the contract refuses; the message names the key, the value and what was
    expected."""


# --- the schema --------------------------------------------------------------------------

def _number(check: Constraint | None, integer: bool, unit: str) -> dict[str, Any]:
    if check is None:
        raise TypeError("a numeric configuration field without a physical range")
    out: dict[str, Any] = {"type": "integer" if integer else "number"}
    out["exclusiveMinimum" if check.open_lo else "minimum"] = _num(check.lo)
    out["maximum"] = _num(check.hi)
    if unit:
        out["description"] = unit
    return out


def _num(x: float) -> int | float:
    return int(x) if float(x).is_integer() and abs(x) < 2**53 else float(x)


def _field(annotation: Any, meta: typing.Mapping[str, Any]) -> dict[str, Any]:
    origin = typing.get_origin(annotation)
    if origin is tuple:
        args = typing.get_args(annotation)
        variable = len(args) == 2 and args[1] is Ellipsis
        inner = _field(args[0], meta)
        if variable:  # one value, or a list of 1..MAX_LIST (fields.py takes a bare number)
            return {**inner, "type": [inner["type"], "array"], "items": dict(inner),
                    "minItems": 1, "maxItems": MAX_LIST}
        return {"type": "array", "items": inner, "minItems": len(args), "maxItems": len(args)}
    if annotation is bool:
        return {"type": "boolean"}
    if annotation is str:
        choices = meta.get("choices", ())
        return {"type": "string", "enum": list(choices)} if choices else \
            {"type": "string", "maxLength": MAX_TEXT}
    if annotation in (int, float):
        return _number(meta.get("check"), annotation is int, meta.get("unit", ""))
    raise TypeError(f"no schema for a configuration field of type {annotation!r}")


def _section(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    props: dict[str, Any] = {}
    for fld in dataclasses.fields(cls):
        annotation = hints[fld.name]
        if dataclasses.is_dataclass(annotation):
            props[fld.name] = _section(annotation)  # type: ignore[arg-type]
        else:
            props[fld.name] = _field(annotation, fld.metadata)
    return {"type": "object", "properties": props, "required": list(props),
            "additionalProperties": False}


def trial_schema() -> dict[str, Any]:
    """The JSON Schema of a ``configure`` request's ``trial`` object."""
    low, high = WATCHDOG_RANGE_S
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_ID,
        "description": "Generated from vsctl/config/fields.py by python -m "
                       "vsctl.riglink.contract; do not edit.",
        "type": "object",
        "properties": {
            "experiment": {"type": "string", "enum": list(EXPERIMENTS)},
            "duration_s": {"type": "number", "exclusiveMinimum": 0,
                           "exclusiveMaximum": _num(MAX_DURATION_S), "description": "s"},
            "watchdog_s": {"type": "number", "minimum": low, "maximum": high,
                           "description": "s"},
            "rig_config": _section(RigConfig),
        },
        "required": ["rig_config"],
        "additionalProperties": False,
    }


def schema_text() -> str:
    return orjson.dumps(trial_schema(), option=orjson.OPT_INDENT_2).decode() + "\n"


def c_header_text() -> str:
    """``rigd/src/trial_schema.h``: the schema's text as a C string."""
    compact = orjson.dumps(trial_schema()).decode()
    lines = [compact[i:i + 90] for i in range(0, len(compact), 90)]
    body = "\n".join('    "' + line.replace("\\", "\\\\").replace('"', '\\"') + '"'
                     for line in lines)
    return ("/* Generated by `python -m vsctl.riglink.contract` from vsctl/config/fields.py: "
            "the JSON Schema\n * of a configure request's trial (docs/rig-trial.schema.json). "
            "Do not edit. */\n#ifndef VSRIG_TRIAL_SCHEMA_H\n#define VSRIG_TRIAL_SCHEMA_H\n"
            f"static const char VSRIG_TRIAL_SCHEMA[] =\n{body};\n#endif\n")


# --- the evaluator ---------------------------------------------------------------------

_TYPES: dict[str, typing.Callable[[object], bool]] = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    "boolean": lambda v: isinstance(v, bool),
    "integer": lambda v: (isinstance(v, int) and not isinstance(v, bool))
    or (isinstance(v, float) and v.is_integer()),  # JSON Schema: 5.0 is an integer
    "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool)
    and math.isfinite(v),
}


def _describe(value: object) -> str:
    text = orjson.dumps(value).decode() if not isinstance(value, float) or math.isfinite(
        value) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _expected(schema: dict[str, Any]) -> str:
    types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
    return " or ".join({"integer": "an integer", "array": "a list", "object": "an object",
                        "string": "a string", "boolean": "true or false",
                        "number": "a number"}[t] for t in types)


def check(value: object, schema: dict[str, Any] | None = None, path: str = "trial") -> None:
    """Raise :class:`ContractError` unless ``value`` satisfies ``schema`` (default: the
    trial schema). Walks only as deep as the schema does: a value nested deeper than any key
    allows is refused where its type stops matching."""
    if schema is None:
        schema = _TRIAL
    types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
    if not any(_TYPES[t](value) for t in types):
        raise ContractError(f"{path}: got {_describe(value)}, expected {_expected(schema)}")
    if isinstance(value, dict):
        props: dict[str, Any] = schema.get("properties", {})
        for key in schema.get("required", ()):
            if key not in value:
                raise ContractError(f"{path}.{key}: missing")
        if schema.get("additionalProperties") is False:
            for key in value:
                if key not in props:
                    raise ContractError(f"{path}.{key}: unknown key (known: "
                                        f"{', '.join(sorted(props))})")
        for key, sub in props.items():
            if key in value:
                check(value[key], sub, f"{path}.{key}")
    elif isinstance(value, list):
        n = len(value)
        if n < schema.get("minItems", 0) or n > schema.get("maxItems", n):
            lo, hi = schema.get("minItems", 0), schema.get("maxItems")
            want = f"{lo}" if lo == hi else f"{lo} to {hi}"
            raise ContractError(f"{path}: got a list of {n}, expected {want} values")
        for i, item in enumerate(value):
            check(item, schema["items"], f"{path}[{i}]")
    elif isinstance(value, str):
        if "enum" in schema and value not in schema["enum"]:
            raise ContractError(f"{path}: got {_describe(value)}, expected one of "
                                f"{', '.join(schema['enum'])}")
        if len(value) > schema.get("maxLength", len(value)):
            raise ContractError(f"{path}: longer than {schema['maxLength']} characters")
    elif not isinstance(value, bool) and isinstance(value, int | float):
        _check_range(value, schema, path)


def _check_range(v: float, schema: dict[str, Any], path: str) -> None:
    unit = f" {schema['description']}" if "description" in schema else ""
    for key, words, holds in (("minimum", "≥", operator.ge),
                              ("exclusiveMinimum", ">", operator.gt),
                              ("maximum", "≤", operator.le),
                              ("exclusiveMaximum", "<", operator.lt)):
        b = schema.get(key)
        if b is not None and not holds(v, b):
            raise ContractError(f"{path}: got {_describe(v)}, expected a number {words} "
                                f"{b}{unit}")


_TRIAL = trial_schema()


def main(argv: list[str]) -> int:
    """``python -m vsctl.riglink.contract [--check]``: write (or check) the generated files."""
    stale = []
    for path, text in ((SCHEMA_JSON, schema_text()), (C_HEADER, c_header_text())):
        current = path.read_text("utf-8") if path.exists() else None
        if current != text:
            stale.append(path)
            if "--check" not in argv:
                path.write_text(text, "utf-8")
    for path in stale:
        print(f"{'stale' if '--check' in argv else 'wrote'}: {path}")
    return 1 if stale and "--check" in argv else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
