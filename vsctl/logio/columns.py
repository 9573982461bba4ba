"""JSON payloads of one channel into numpy columns, checked against the channel's schema: the
checked path (:func:`decode`, :func:`columns`: a whole column type-checked at a time, walked only
to name the first bad message in one :class:`~vsctl.errors.LogError`) and two fast paths that
give the same columns, or None where the checked path must decide (:func:`numeric_columns`,
:func:`compiled_columns`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from operator import itemgetter
from typing import Any

import numpy as np
import orjson
from numpy.typing import NDArray

from vsctl.errors import LogError
from vsctl.logio.schemas import BOOLEAN, INTEGER, NUMBER, OBJECT, STRING, FieldKind, field_kinds

_ALLOWED: dict[str, frozenset[type]] = {
    NUMBER: frozenset({float, int}),
    INTEGER: frozenset({int}),
    BOOLEAN: frozenset({bool}),
    STRING: frozenset({str}),
    OBJECT: frozenset({dict, type(None)}),
}
_NONE = type(None)


def decode(topic: str, raw: list[bytes], sequence: NDArray[np.int64]) -> list[dict[str, Any]]:
    """Every payload as a JSON object; one LogError naming the first that is not."""
    loads = orjson.loads
    try:
        out = list(map(loads, raw))
    except orjson.JSONDecodeError:
        for i, d in enumerate(raw):
            try:
                loads(d)
            except orjson.JSONDecodeError:
                raise LogError(f"{topic}: {_where(i, sequence)} is not valid JSON") from None
        raise
    if set(map(type, out)) - {dict}:
        i = next(i for i, m in enumerate(out) if not isinstance(m, dict))
        raise LogError(f"{topic}: {_where(i, sequence)} is not a JSON object")
    return out


def _where(i: int, sequence: NDArray[np.int64]) -> str:
    return f"message {i} (sequence {int(sequence[i])})" if i < len(sequence) else f"message {i}"


def _bad(topic: str, key: str, i: int, value: object, kind: FieldKind,
         sequence: NDArray[np.int64]) -> LogError:
    shown = orjson.dumps(value, option=orjson.OPT_NON_STR_KEYS).decode()
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return LogError(f"{topic}: field {key!r} of {_where(i, sequence)} is {shown}, expected "
                    f"{kind.expected()}")


def _ok_scalar(kind: str, value: object) -> bool:
    if type(value) not in _ALLOWED[kind]:
        return False
    return kind != NUMBER or bool(np.isfinite(float(value)))  # type: ignore[arg-type]


def _ok_array(kind: FieldKind, value: object, length: int | None) -> bool:
    if type(value) is not list or (length is not None and len(value) != length):
        return False
    assert kind.items is not None
    return all((v is None and kind.nullable) or _ok_scalar(kind.items, v) for v in value)


def column(topic: str, key: str, values: Sequence[Any], kind: FieldKind,
           sequence: NDArray[np.int64]) -> NDArray[Any]:
    """One field of every message as a column: float64 / int64 / bool, ``(n, k)`` for arrays,
    object for strings and objects."""

    def first_bad(ok: Any) -> LogError:
        i = next(i for i, v in enumerate(values) if not ok(v))
        return _bad(topic, key, i, values[i], kind, sequence)

    if kind.items is None:
        allowed = _ALLOWED[kind.kind]
        if not set(map(type, values)) <= allowed:
            raise first_bad(lambda v: type(v) in allowed)
        if kind.kind == NUMBER:
            col = np.array(values, dtype=np.float64)
            if not np.all(np.isfinite(col)):
                raise first_bad(lambda v: np.isfinite(v))
            return col
        if kind.kind == INTEGER:
            return _ints(values, first_bad)
        if kind.kind == BOOLEAN:
            return np.array(values, dtype=bool)
        if kind.choices and not set(values) <= set(kind.choices):
            raise first_bad(lambda v: v in kind.choices)
        out = np.empty(len(values), dtype=object)
        out[:] = values
        return out
    # an array field: the same length in every message
    length = kind.length if kind.length is not None else (
        len(values[0]) if values and type(values[0]) is list else 0)
    if set(map(type, values)) != {list} or set(map(len, values)) != {length}:
        raise first_bad(lambda v: type(v) is list and len(v) == length)
    allowed = _ALLOWED[kind.items] | ({_NONE} if kind.nullable else set())
    if not set(map(type, itertools.chain.from_iterable(values))) <= allowed:
        raise first_bad(lambda v: _ok_array(kind, v, length))
    if kind.items == INTEGER:
        flat = list(itertools.chain.from_iterable(values))
        return _ints(flat, first_bad).reshape(len(values), length)
    if kind.nullable:
        col = np.array(list(itertools.chain.from_iterable(values)), dtype=np.float64)
    else:  # every element is an int or a float (checked above): no object list needed
        col = np.fromiter(itertools.chain.from_iterable(values), dtype=np.float64,
                          count=len(values) * length)
    col = col.reshape(len(values), length)
    finite = np.isfinite(col) | (np.isnan(col) if kind.nullable else False)
    if not np.all(finite):
        raise first_bad(lambda v: _ok_array(kind, v, length))
    return col


def _ints(values: Sequence[Any], first_bad: Any) -> NDArray[np.int64]:
    try:
        return np.array(values, dtype=np.int64)
    except OverflowError:
        raise first_bad(lambda v: -2**63 <= v < 2**63) from None


def _inferred(values: Sequence[Any]) -> NDArray[Any]:
    """A column of a channel vsctl-log/1 does not define: its type guessed from the values."""
    first = values[0]
    try:
        if isinstance(first, bool):
            return np.asarray(values, dtype=bool)
        if isinstance(first, int):
            arr = np.asarray(values)
            return arr if arr.dtype.kind in "iu" else arr.astype(np.float64)
        if isinstance(first, float) or first is None:
            return np.asarray(values, dtype=np.float64)
        if isinstance(first, list):
            arr = np.asarray(values, dtype=np.float64)
            if all(isinstance(x, int) for x in first) and np.all(np.isfinite(arr)):
                return arr.astype(np.int64)
            return arr
    except (TypeError, ValueError, OverflowError):
        pass
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


def columns(topic: str, messages: list[dict[str, Any]],
            sequence: NDArray[np.int64]) -> dict[str, NDArray[Any]]:
    """Every field of a channel's messages as columns; the fields its schema requires are
    checked (present in every message, of the right type), others are inferred."""
    if not messages:
        return {}
    kinds = field_kinds(topic) or {}
    keys = list(dict.fromkeys([*kinds, *messages[0]]))
    try:  # one pass over the messages: every field's values, transposed in C
        table = list(zip(*map(itemgetter(*keys), messages), strict=True)) if len(keys) > 1 \
            else [[m[keys[0]] for m in messages]]
    except KeyError:
        for key in keys:
            for i, m in enumerate(messages):
                if key not in m:
                    raise LogError(f"{topic}: {_where(i, sequence)} has no field {key!r}"
                                   ) from None
        raise
    cols: dict[str, NDArray[Any]] = {}
    for key, values in zip(keys, table, strict=True):
        kind = kinds.get(key)
        cols[key] = (column(topic, key, values, kind, sequence) if kind is not None
                     else _inferred(values))
    return cols


_NUMBER_BYTES = b"0123456789+-.eE"
_BRACKETS = b"{}[]"
_EXACT_INT = 2.0**53


def numeric_columns(topic: str, raw: list[bytes]) -> dict[str, NDArray[Any]] | None:
    """The columns of :func:`columns` for a channel whose values are all numbers laid out
    exactly like its first message (as vsctl writes them): one C pass checks every message's
    layout, one ``orjson.loads`` of a flat array parses every number. None when the channel is
    not like that (a string, a bool or a null anywhere, another layout)."""
    kinds = field_kinds(topic)
    if not raw or kinds is None:
        return None
    first = raw[0]
    layout = _object(first)
    if layout is None:
        return None
    widths: list[int] = []
    for key, value in layout.items():
        kind = kinds.get(key)
        if type(value) in (int, float):
            if kind is not None and (kind.items is not None or kind.kind not in (NUMBER,
                                                                                   INTEGER)):
                return None
            widths.append(0)
        elif type(value) is list and value and all(type(v) in (int, float) for v in value):
            if kind is not None and (kind.items not in (NUMBER, INTEGER) or (
                    kind.length is not None and kind.length != len(value))):
                return None
            widths.append(len(value))
        else:
            return None
    if not set(kinds) <= set(layout):
        return None
    blob = b",".join(raw)
    skeleton = first.translate(None, _NUMBER_BYTES)
    if blob.translate(None, _NUMBER_BYTES) != b",".join([skeleton] * len(raw)):
        return None  # some message differs from the first in more than its numbers
    flat = blob
    for key in layout:
        flat = flat.replace(orjson.dumps(key) + b":", b"")
    try:
        numbers = orjson.loads(b"[" + flat.translate(None, _BRACKETS) + b"]")
    except orjson.JSONDecodeError:
        return None  # e.g. "1-2" is no number: the strict path names it
    per_message = sum(max(w, 1) for w in widths)
    if len(numbers) != per_message * len(raw):
        return None
    table = np.array(numbers, dtype=np.float64).reshape(len(raw), per_message)
    cols: dict[str, NDArray[Any]] = {}
    at = 0
    for (key, value), width in zip(layout.items(), widths, strict=True):
        block = table[:, at:at + max(width, 1)]
        at += max(width, 1)
        kind = kinds.get(key)
        integer = (kind.items == INTEGER or kind.kind == INTEGER) if kind is not None else (
            all(type(v) is int for v in value) if width else type(value) is int)
        if integer:
            if not (np.all(block == np.rint(block)) and np.all(np.abs(block) < _EXACT_INT)):
                return None
            block = block.astype(np.int64)
        cols[key] = block.copy() if width else block[:, 0].copy()
    return cols


def _object(data: bytes) -> dict[str, Any] | None:
    """A message's JSON object (None: not valid JSON, or not an object)."""
    try:
        obj = orjson.loads(data)
    except orjson.JSONDecodeError:
        return None
    return obj if isinstance(obj, dict) else None


def compiled_columns(topic: str, payloads: list[bytes] | tuple[bytes, NDArray[np.int64],
                                                                NDArray[np.int64]]
                     ) -> dict[str, NDArray[Any]] | None:
    """The columns of :func:`columns`, from the compiled tokenizer (:mod:`vsctl.logio.kernels`),
    no Python object per message or per number. None when the channel is not a vsctl-log/1
    channel laid out like its first message with every value what its schema wants."""
    from vsctl.logio import kernels as K

    kinds = field_kinds(topic)
    if isinstance(payloads, tuple):  # (buffer, start, end): one buffer, no object a message
        blob, starts, ends = payloads
    else:
        blob = b"".join(payloads)
        lens = np.fromiter(map(len, payloads), dtype=np.int64, count=len(payloads))
        ends = np.cumsum(lens)
        starts = ends - lens
    n = len(starts)
    if not n or kinds is None:
        return None
    first = blob[int(starts[0]):int(ends[0])]
    layout = _object(first)
    if layout is None or set(layout) != set(kinds):
        return None  # a field missing or one vsctl-log/1 does not define: the checked path
    widths: dict[str, int] = {}  # 0: a scalar; k > 0: a list of k scalars
    for key, value in layout.items():
        if type(value) is list:
            if not value or any(type(x) in (list, dict) for x in value):
                return None
            widths[key] = len(value)
        elif type(value) is dict:
            return None
        else:
            widths[key] = 0
    buf = np.frombuffer(blob, dtype=np.uint8)
    skel = np.empty(len(first) + 1, dtype=np.uint8)
    none8, nonef, noneb, nonei = (np.empty(0, np.int8), np.empty(0, np.float64),
                                  np.empty(0, np.uint8), np.empty(0, np.int64))
    status, _, skel_len, nvals, _ = K.tokenize(buf, starts, ends, skel, 0, 0, none8, nonef,
                                               noneb, nonei, nonei, nonei, True)
    if status != K.T_OK or nvals != sum(max(w, 1) for w in widths.values()):
        return None
    size = n * nvals
    kind = np.empty(size, dtype=np.int8)
    values = np.empty(size, dtype=np.float64)
    text = np.empty(int((ends - starts).sum()) + size + 1, dtype=np.uint8)
    slots = np.empty(size, dtype=np.int64)
    str_start = np.empty(size, dtype=np.int64)
    str_end = np.empty(size, dtype=np.int64)
    status, _, text_len, nslots, _ = K.tokenize(buf, starts, ends, skel, skel_len, nvals, kind,
                                                values, text, slots, str_start, str_end, False)
    if status != K.T_OK:
        return None
    if nslots:
        try:
            parsed = orjson.loads(b"[" + text[:text_len - 1].tobytes() + b"]")
            values[slots[:nslots]] = np.array(parsed, dtype=np.float64)
        except (orjson.JSONDecodeError, OverflowError):
            return None
    kind2 = kind.reshape(n, nvals)
    values2 = values.reshape(n, nvals)
    spans = [max(w, 1) for w in widths.values()]  # a field's values in a message's
    at = dict(zip(widths, (np.cumsum(spans) - spans).tolist(), strict=True))  # its first
    cols: dict[str, NDArray[Any]] = {}
    for key, fk in kinds.items():
        w = widths[key]
        a = at[key]
        k = kind2[:, a:a + max(w, 1)]
        v = values2[:, a:a + max(w, 1)]
        col = _compiled_column(fk, w, k, v, blob, str_start.reshape(n, nvals)[:, a],
                               str_end.reshape(n, nvals)[:, a])
        if col is None:
            return None
        cols[key] = col
    return cols


def _compiled_column(fk: FieldKind, width: int, k: NDArray[np.int8], v: NDArray[np.float64],
                     blob: bytes, s: NDArray[np.int64], e: NDArray[np.int64]
                     ) -> NDArray[Any] | None:
    """One field from the tokenizer's kinds and values, held to its schema as the checked path
    holds it; None where the checked path must decide (and name the problem)."""
    from vsctl.logio import kernels as K

    numeric = (k == K.K_INT) | (k == K.K_FLOAT)
    if fk.items is None:
        if width:
            return None
        k1, v1 = k[:, 0], v[:, 0]
        if fk.kind == NUMBER:
            return v1.copy() if bool(np.all(numeric[:, 0])) and bool(
                np.all(np.isfinite(v1))) else None
        if fk.kind == INTEGER:
            return _exact_ints(k1, v1)
        if fk.kind == BOOLEAN:
            ok = np.all((k1 == K.K_TRUE) | (k1 == K.K_FALSE))
            return (k1 == K.K_TRUE) if ok else None
        if fk.kind == STRING and bool(np.all(k1 == K.K_STR)):
            spans = [blob[a:b] for a, b in zip(s.tolist(), e.tolist(), strict=True)]
            try:
                text = {raw: raw.decode("utf-8") for raw in set(spans)}
            except UnicodeDecodeError:
                return None
            if fk.choices and not set(text.values()) <= set(fk.choices):
                return None
            out = np.empty(len(spans), dtype=object)
            out[:] = [text[x] for x in spans]
            return out
        return None
    if not width or (fk.length is not None and fk.length != width):
        return None
    if fk.items == INTEGER:
        return _exact_ints(k, v)
    if fk.items != NUMBER:
        return None
    ok = numeric | ((k == K.K_NULL) if fk.nullable else False)
    if not bool(np.all(ok)) or not bool(np.all(np.isfinite(v) | (k == K.K_NULL))):
        return None
    return v.copy()


def _exact_ints(k: NDArray[np.int8], v: NDArray[np.float64]) -> NDArray[np.int64] | None:
    from vsctl.logio import kernels as K

    if not bool(np.all(k == K.K_INT)) or not bool(np.all(np.abs(v) < _EXACT_INT)):
        return None
    return v.astype(np.int64)
