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


# --- column() and the fast paths at the edges the mutation run's survivors stood on -----------

NUMBERS2 = S.FieldKind("array", S.NUMBER, 2)


def _column(values, kind):
    from vsctl.logio.columns import column
    return column("/x", "f", values, kind, SEQ)


def test_a_wrong_element_is_named_in_its_own_message_not_in_a_good_one_before_it():
    """The first message whose list holds a wrong element is named, though earlier messages'
    lists hold finite numbers (each element is judged, finite numbers pass)."""
    with pytest.raises(LogError, match=r"of message 1 \(sequence 11\) is \[1.0,\"x\"\]"):
        _column([[1.0, 2.0], [1.0, "x"]], NUMBERS2)


def test_an_array_without_a_schema_length_takes_the_first_messages_length():
    kind = S.FieldKind("array", S.NUMBER)
    assert _column([[1.0, 2.0], [3.0, 4.0]], kind).tolist() == [[1.0, 2.0], [3.0, 4.0]]
    with pytest.raises(LogError, match=r"of message 1 \(sequence 11\) is \[1.0,2.0,3.0\], "
                                       r"expected a list of numbers$"):
        _column([[1.0, 2.0], [1.0, 2.0, 3.0]], kind)


def test_a_value_that_is_not_a_list_in_an_array_field_is_named_not_a_crash():
    with pytest.raises(LogError, match=r"of message 1 \(sequence 11\) is 5, expected a list "
                                       r"of 2 numbers$"):
        _column([[1.0, 2.0], 5], NUMBERS2)


def test_nulls_in_a_nullable_array_are_nan_and_elsewhere_refused():
    nullable = S.FieldKind("array", S.NUMBER, 2, nullable=True)
    got = _column([[1.0, None], [2.0, 3.0]], nullable)
    assert got.shape == (2, 2) and got[0, 0] == 1.0 and np.isnan(got[0, 1])
    assert got[1].tolist() == [2.0, 3.0]
    with pytest.raises(LogError, match=r"of message 0 \(sequence 10\) is \[1.0,null\]"):
        _column([[1.0, None], [2.0, 3.0]], NUMBERS2)


@pytest.mark.parametrize("first", [b"{", b"not json", b"[1, 2]"])
def test_the_numeric_path_leaves_a_first_message_that_is_no_json_object_to_the_checked_one(
        first):
    rng = random.Random(5)
    raw = [first] + [json.dumps(message(S.TOPIC_ENCODER, i, rng)).encode() for i in (1, 2)]
    assert numeric_columns(S.TOPIC_ENCODER, raw) is None


@pytest.mark.parametrize("data", [True, "text"])
def test_an_object_field_holding_booleans_or_strings_is_left_to_the_checked_path(data):
    """``data`` (an object or null) holding true, or a string, in every message: the compiled
    path must not hand it over as a boolean or a string column; the checked path names it."""
    rng = random.Random(5)
    msgs = [message(S.TOPIC_EVENTS, i, rng) for i in range(4)]
    for m in msgs:
        m["data"] = data
    raw = [json.dumps(m, ensure_ascii=False).encode() for m in msgs]  # no escapes: the
    # compiled path reads every field (an escape would send the channel to the checked one)
    assert compiled_columns(S.TOPIC_EVENTS, raw) is None
    with pytest.raises(LogError, match=r"field 'data' of message 0 \(sequence 10\) is "
                                       r".*, expected an object or null$"):
        columns(S.TOPIC_EVENTS, decode(S.TOPIC_EVENTS, raw, SEQ), SEQ)


def test_an_array_field_without_a_schema_length_names_a_non_list_in_a_later_message():
    kind = S.FieldKind("array", S.NUMBER)
    with pytest.raises(LogError, match=r"of message 1 \(sequence 11\) is 5, expected a list "
                                       r"of numbers$"):
        _column([[1.0, 2.0], 5], kind)


def test_a_non_finite_number_is_named_before_a_later_wrong_type():
    """Message 0 holds inf (not a finite number; shown as JSON shows it, null), message 1 a
    string: message 0 is named."""
    with pytest.raises(LogError, match=r"of message 0 \(sequence 10\) is \[null,1.0\]"):
        _column([[float("inf"), 1.0], [1.0, "x"]], NUMBERS2)


def test_the_compiled_path_takes_a_long_array_of_numbers_it_leaves_to_orjson():
    """/controller/state's θ̂ has no schema length: 300 numbers of 24 significant digits each
    (beyond what the tokenizer converts itself, so their text is copied out for orjson) in
    every message, beside a string field — the compiled path's text buffer must hold them."""
    long = "0.10000000000000000000001"
    theta = "[" + ",".join([long] * 300) + "]"
    raw = [(f'{{"tick":{i},"t":{i / 1000},"mode":"servo","xsd":[1.5,2.5],"xsd_dot":[0.5,0.25],'
            f'"xs_hat":[3.5,null],"xs_dot_hat":[1.0,2.0],"s_sdelta":[0.5,1.5],'
            f'"sq_hat":[0.125,0.25],"xr_dot":[2.0,4.0],"theta_hat":{theta}}}').encode()
           for i in range(3)]
    want = expected(S.TOPIC_STATE, [json.loads(r) for r in raw])
    got = compiled_columns(S.TOPIC_STATE, raw)
    assert got is not None
    assert got["theta_hat"].shape == (3, 300) and np.all(got["theta_hat"] == 0.1)
    for key in ("tick", "t", "xsd", "sq_hat"):
        assert got[key].tolist() == want[key].tolist(), key
    assert np.isnan(got["xs_hat"][:, 1]).all() and got["mode"].tolist() == ["servo"] * 3
