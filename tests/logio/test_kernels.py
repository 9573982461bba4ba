"""The reader's compiled kernels give exactly what its checked Python paths give: the same
columns (dtype, shape, every bit, NaN and −0 included), the same messages out of a chunk, and
anything unusual left to the checked path, which names it."""

from __future__ import annotations

from typing import Any

import numpy as np
import orjson
import pytest

from vsctl.jit import JIT_DISABLED
from vsctl.logio import scanner
from vsctl.logio import schemas as S
from vsctl.logio.columns import columns, compiled_columns, decode
from vsctl.logio.reader import read_log, scan

# with the JIT off the reader uses its Python paths, and these kernels would run as byte loops
pytestmark = pytest.mark.skipif(JIT_DISABLED, reason="compiled kernels only")


def checked(topic: str, raw: list[bytes]) -> dict[str, Any]:
    seq = np.arange(len(raw), dtype=np.int64)
    return columns(topic, decode(topic, raw, seq), seq)


def assert_same(fast: dict[str, Any] | None, slow: dict[str, Any], what: str) -> None:
    assert fast is not None, what
    assert list(fast) == list(slow), what
    for key, col in slow.items():
        got = fast[key]
        assert got.dtype == col.dtype and got.shape == col.shape, (what, key)
        if col.dtype == object:
            assert got.tolist() == col.tolist(), (what, key)
        else:
            assert np.array_equal(got, col, equal_nan=col.dtype.kind == "f"), (what, key)
        if col.dtype.kind == "f":
            assert np.array_equal(np.signbit(got), np.signbit(col)), (what, key)


def test_the_compiled_columns_equal_the_checked_columns_on_every_channel(short_log):
    log = read_log(short_log)
    compiled = 0
    for topic, ch in log.channels.items():
        fast = compiled_columns(topic, ch.raw)
        if topic == S.TOPIC_EVENTS:
            assert fast is None  # its data objects are left to the checked path
            continue
        assert_same(fast, checked(topic, ch.raw), topic)
        compiled += 1
    assert compiled == 5  # encoder, torque, camera, controller state (strings, nulls), truth


def _encoder_messages(values: np.ndarray) -> list[bytes]:
    return [orjson.dumps({"tick": k, "t": float(a), "counts": [k, -k], "q": [float(b), float(c)],
                          "qd": [float(d), -0.0]})
            for k, (a, b, c, d) in enumerate(values.reshape(-1, 4))]


def test_numbers_are_converted_to_the_same_bits_as_orjson_converts_them():
    rng = np.random.default_rng(2026)
    x = rng.normal(size=40_000) * 10.0 ** rng.integers(-320, 300, 40_000)
    x[:8] = [0.0, -0.0, 1e-300, 5e-324, 1.7976931348623157e308, 123456789012345680.0, 0.1, 2.0]
    raw = _encoder_messages(x)
    assert_same(compiled_columns(S.TOPIC_ENCODER, raw), checked(S.TOPIC_ENCODER, raw),
                "random doubles")


@pytest.mark.parametrize(("i", "replace"), [
    ('"tick":3', '"tick":3.0'),  # a float where an integer belongs
    ('"tick":3', '"tick":03'),  # not JSON
    ('"tick":3', '"tick": 3'),  # whitespace: another layout
    ('"tick":3,"t"', '"t":0.5,"tick":3,"x"'),  # another key order
    ('"q":[', '"q":[null,'),  # a null where a number belongs (and a longer list)
    ('"counts":[3', '"counts":[true'),
    ('"tick":3', '"tick":1e999'),
])
def test_anything_unusual_is_left_to_the_checked_path(i, replace):
    raw = _encoder_messages(np.linspace(0.5, 1.5, 40))
    assert i in raw[3].decode()
    raw[3] = raw[3].decode().replace(i, replace, 1).encode()
    assert compiled_columns(S.TOPIC_ENCODER, raw) is None


def test_strings_choices_and_nulls_of_the_controller_state(short_log):
    raw = list(read_log(short_log).channel(S.TOPIC_STATE).raw[:50])
    assert b"[null,null]" in raw[0] and b'"mode":"pd-init"' in raw[0]
    assert_same(compiled_columns(S.TOPIC_STATE, raw), checked(S.TOPIC_STATE, raw), "state")
    raw[7] = raw[7].replace(b'"mode":"pd-init"', b'"mode":"pd-\\u0069nit"')  # an escape
    assert compiled_columns(S.TOPIC_STATE, raw) is None
    assert checked(S.TOPIC_STATE, raw)["mode"][7] == "pd-init"  # which the checked path reads


def test_the_compiled_chunk_framing_yields_what_the_python_walk_yields(short_log, monkeypatch):
    def messages(compiled: bool) -> dict[str, list[tuple[int, int, int, bytes]]]:
        monkeypatch.setattr(scanner, "use_compiled", lambda n: compiled)
        return {ch.topic: list(zip(ch.sequence, ch.log_time, ch.publish_time, ch.data,
                                   strict=True)) for ch in scan(short_log).channels.values()}

    fast, slow = messages(True), messages(False)
    assert fast == slow and sum(map(len, fast.values())) > 10_000


@pytest.mark.parametrize("text", ["0.00001286092425898014", "100.5", "1e5", "-0", "0.0", "-0.0",
                                  "1E-7", "2.5e+3", "123456789012345678", "9007199254740993",
                                  "1234567890123456789012", "0.1000000000000000055511151231257827",
                                  "4.9406564584124654e-324", "1.7976931348623157e308"])
def test_a_number_written_any_way_json_allows_reads_as_orjson_reads_it(text):
    raw = [(f'{{"tick":{k},"t":{text},"counts":[{k},{-k}],"q":[0.5,{text}],'
            f'"qd":[0.0,-0.0]}}').encode() for k in range(12)]
    assert_same(compiled_columns(S.TOPIC_ENCODER, raw), checked(S.TOPIC_ENCODER, raw), text)
