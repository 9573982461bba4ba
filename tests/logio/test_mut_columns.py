"""The three column paths of :mod:`vsctl.logio.columns` — the checked one (``decode`` +
``columns``), the numeric fast path and the compiled tokenizer's — against columns built
from the standard library's ``json`` on vsctl-log/1 channels, and each wrong value named as
the checked path names it while the fast paths hand it over (None). Written for the
survivors of a mutation run (docs/testing.md)."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest

from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.columns import columns, compiled_columns, decode, numeric_columns

SEQ = np.arange(10, 30, dtype=np.int64)


def message(topic: str, i: int, rng: random.Random) -> dict[str, object]:
    if topic == S.TOPIC_ENCODER:
        return {"tick": i, "t": i / 1000, "counts": [rng.randrange(-9000, 9000), 3 * i - 7],
                "q": [rng.uniform(-3, 3), -0.5 * i], "qd": [rng.uniform(-1, 1), 2.25]}
    if topic == S.TOPIC_TORQUE:
        return {"tick": i, "t": i / 1000, "tau": [rng.uniform(-4, 4), 0.125 * i],
                "tau_demand": [rng.uniform(-4, 4), -1.5], "dac": [rng.randrange(-2048, 2048), i]}
    if topic == S.TOPIC_CAMERA:
        return {"frame": i, "t": i / 30, "tick": 33 * i, "xs": [rng.uniform(0, 640), 0.5 * i],
                "valid": i % 3 != 0}
    return {"t": i / 10, "level": ("info", "warning", "error")[i % 3], "code": f"c{i % 2}",
            "text": f"event {i} é", "data": {"k": i} if i % 2 else None}


def expected(topic: str, msgs: list[dict[str, object]]) -> dict[str, np.ndarray]:
    out = {}
    for key, kind in (S.field_kinds(topic) or {}).items():
        values = [m[key] for m in msgs]
        dtype = {S.NUMBER: np.float64, S.INTEGER: np.int64, S.BOOLEAN: bool}.get(
            kind.items or kind.kind, object)
        out[key] = np.array(values, dtype=dtype) if dtype is not object else np.array(
            [*values, None], dtype=object)[:-1]
    return out


def same(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    assert list(got) == list(want)
    for key in want:
        assert got[key].dtype == want[key].dtype, key
        assert got[key].shape == want[key].shape, key
        assert got[key].tolist() == want[key].tolist(), key


TOPICS = [S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_EVENTS]


@pytest.mark.parametrize("topic", TOPICS)
def test_every_path_gives_the_columns_json_gives(topic):
    rng = random.Random(3)
    msgs = [message(topic, i, rng) for i in range(20)]
    raw = [json.dumps(m).encode() for m in msgs]
    want = expected(topic, msgs)
    same(columns(topic, decode(topic, raw, SEQ), SEQ), want)
    compiled = compiled_columns(topic, raw)
    if topic == S.TOPIC_EVENTS:  # an object field: the checked path decides
        assert compiled is None
    else:
        assert compiled is not None
        same(compiled, want)
        blob = b"".join(raw)
        ends = np.cumsum([len(r) for r in raw])
        same(compiled_columns(topic, (blob, ends - [len(r) for r in raw], ends)) or {}, want)
    fast = numeric_columns(topic, raw)
    if topic in (S.TOPIC_ENCODER, S.TOPIC_TORQUE):
        assert fast is not None
        same({k: fast[k] for k in want}, want)
    else:  # a bool or a string: not all numbers
        assert fast is None


BAD = [
    (S.TOPIC_ENCODER, "tick", 1.5, "1.5", "an integer"),
    (S.TOPIC_ENCODER, "tick", 2**63, str(2**63), "an integer"),
    (S.TOPIC_ENCODER, "t", "x", '"x"', "a finite number"),
    (S.TOPIC_ENCODER, "counts", [1, 2, 3], "[1,2,3]", "a list of 2 integers"),
    (S.TOPIC_ENCODER, "counts", [1, 2.5], "[1,2.5]", "a list of 2 integers"),
    (S.TOPIC_ENCODER, "counts", [1, 2**64], "[1,1.8446744073709552e+19]", "a list of 2 integers"),
    (S.TOPIC_ENCODER, "q", [1.0, None], "[1.0,null]", "a list of 2 numbers"),
    (S.TOPIC_ENCODER, "q", [1.0, "a" * 70], '[1.0,"' + "a" * 51 + "...",
     "a list of 2 numbers"),
    (S.TOPIC_CAMERA, "valid", 1, "1", "true or false"),
    (S.TOPIC_EVENTS, "level", "loud", '"loud"', "one of info, warning, error"),
    (S.TOPIC_EVENTS, "code", 5, "5", "a string"),
    (S.TOPIC_EVENTS, "data", [1], "[1]", "an object or null"),
]


@pytest.mark.parametrize(("topic", "key", "value", "shown", "wants"), BAD)
def test_a_wrong_value_is_named_by_the_checked_path_and_left_to_it(topic, key, value, shown,
                                                                    wants):
    rng = random.Random(5)
    msgs = [message(topic, i, rng) for i in range(4)]
    msgs[2][key] = value
    raw = [json.dumps(m).encode() for m in msgs]
    with pytest.raises(LogError) as err:
        columns(topic, decode(topic, raw, SEQ), SEQ)
    assert str(err.value) == (f"{topic}: field {key!r} of message 2 (sequence 12) is {shown}, "
                              f"expected {wants}")
    assert compiled_columns(topic, raw) is None
    assert numeric_columns(topic, raw) is None


@pytest.mark.parametrize(("width", "shown"), [(58, '"' + "a" * 58 + '"'),
                                               (59, '"' + "a" * 56 + "...")])
def test_a_value_is_shown_whole_up_to_60_characters(width, shown):
    rng = random.Random(5)
    msgs = [message(S.TOPIC_ENCODER, i, rng) for i in range(3)]
    msgs[1]["t"] = "a" * width  # shown with its quotes: 60 and 61 characters
    raw = [json.dumps(m).encode() for m in msgs]
    with pytest.raises(LogError, match=f"is {shown}, expected a finite number$"):
        columns(S.TOPIC_ENCODER, decode(S.TOPIC_ENCODER, raw, SEQ), SEQ)


@pytest.mark.parametrize("fast", [numeric_columns, compiled_columns])
def test_the_fast_paths_take_integers_below_2_to_the_53_only(fast):
    rng = random.Random(5)
    msgs = [message(S.TOPIC_ENCODER, i, rng) for i in range(3)]
    for tick, taken in [(2**53 - 1, True), (-(2**53 - 1), True), (2**53, False),
                        (-(2**53), False)]:
        msgs[1]["tick"] = tick
        got = fast(S.TOPIC_ENCODER, [json.dumps(m).encode() for m in msgs])
        if taken:
            assert got is not None and got["tick"].tolist() == [0, tick, 2], tick
        else:
            assert got is None, tick
