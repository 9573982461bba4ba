"""The reader's JSON tokenizer (vsctl/logio/kernels.py) at a size that also runs with the JIT
off: logio/test_kernels.py skips itself there (40 000 numbers and whole logs through byte loops
in Python), so coverage saw none of the tokenizer's branches. Here small channels — every
spelling of a number JSON allows, the literals null/true/false, broken literals, escapes and
other layouts — give what the checked Python path gives, or are left to it (docs/testing.md,
"Branch coverage")."""

from __future__ import annotations

import numpy as np
import orjson
import pytest

from vsctl.logio import schemas as S
from vsctl.logio.columns import compiled_columns

from .test_kernels import assert_same, checked


def _encoder(text: str, n: int = 6) -> list[bytes]:
    return [(f'{{"tick":{k},"t":{text},"counts":[{k},{-k}],"q":[0.5,{text}],'
             f'"qd":[0.0,-0.0]}}').encode() for k in range(n)]


@pytest.mark.parametrize("text", [
    "0", "-0", "7", "-12", "0.5", "-0.0", "100.5", "1e5", "1E-7", "2.5e+3", "-1.5e-3", "0e0",
    "1e22", "1e23", "123456789012345678", "9007199254740993", "1234567890123456789012",
    "0.1000000000000000055511151231257827", "4.9406564584124654e-324",
    "1.7976931348623157e308", "3.000000000000000000001", "12345678901234567890e-30"])
def test_every_spelling_of_a_number_reads_as_the_checked_path_reads_it(text):
    raw = _encoder(text)
    assert_same(compiled_columns(S.TOPIC_ENCODER, raw), checked(S.TOPIC_ENCODER, raw), text)


def test_random_doubles_convert_to_the_bits_orjson_gives():
    rng = np.random.default_rng(7)
    x = rng.normal(size=400) * 10.0 ** rng.integers(-320, 300, 400)
    raw = [orjson.dumps({"tick": k, "t": float(a), "counts": [k, -k], "q": [float(b), 1.0],
                         "qd": [0.0, -0.0]}) for k, (a, b) in enumerate(x.reshape(-1, 2))]
    assert_same(compiled_columns(S.TOPIC_ENCODER, raw), checked(S.TOPIC_ENCODER, raw), "random")


def _camera(valid: list[str]) -> list[bytes]:
    return [(f'{{"frame":{k},"t":{k / 30},"tick":{k * 33},"xs":[{-1 if v == "false" else 320},'
             f'240],"valid":{v}}}').encode() for k, v in enumerate(valid)]


def _state(xs_hat: list[str]) -> list[bytes]:
    return [(f'{{"tick":{k},"t":{k / 1000},"mode":"visual-servo","xsd":[1.0,2.0],'
             f'"xsd_dot":[0.0,0.0],"xs_hat":{x},"xs_dot_hat":[0.0,0.0],"s_sdelta":[0.0,0.0],'
             f'"sq_hat":[0.0,0.0],"xr_dot":[0.0,0.0],"theta_hat":[0.1,0.2]}}').encode()
            for k, x in enumerate(xs_hat)]


def test_true_false_and_null_read_as_the_checked_path_reads_them():
    raw = _camera(["true", "false", "true", "true", "false"])
    got = compiled_columns(S.TOPIC_CAMERA, raw)
    assert_same(got, checked(S.TOPIC_CAMERA, raw), "camera")
    assert got is not None and got["valid"].tolist() == [True, False, True, True, False]
    raw = _state(["[null,null]", "[null,null]", "[3.5,4.0]"][:2])  # nulls in the template
    assert_same(compiled_columns(S.TOPIC_STATE, raw), checked(S.TOPIC_STATE, raw), "nulls")


@pytest.mark.parametrize(("make", "row", "old", "new"), [
    (_camera, 2, b"true", b"tru"),  # broken literals
    (_camera, 1, b"false", b"fals"),
    (_camera, 1, b"false", b"nul"),
    (_camera, 3, b"true", b"null"),  # another kind than the template's
    (_camera, 3, b"true", b"false,\"x\":1"),  # another layout
    (_state, 1, b"[null,null]", b"[nul,null]"),
    (_state, 1, b"[null,null]", b"[true,null]"),
    (_state, 1, b'"visual-servo"', b'"visual\\u002dservo"'),  # an escape
    (_state, 1, b'"visual-servo"', b'"visual\x01servo"'),  # a control byte
    (_state, 1, b'"visual-servo"', b'"visual-servo'),  # a string that never ends
    (_state, 1, b"[0.1,0.2]", b"[0.1,0.2,0.3]"),  # a longer array
    (_state, 1, b"[0.1,0.2]", b"[0.1,-]"),  # a minus without digits
    (_state, 1, b"[0.1,0.2]", b"[0.1,1.e5]"),  # a point without digits
    (_state, 1, b"[0.1,0.2]", b"[0.1,1e+]"),  # an exponent without digits
    (_state, 1, b"[0.1,0.2]", b"[0.1,1e99999]"),  # an exponent beyond any double
], ids=lambda v: v.decode() if isinstance(v, bytes) else getattr(v, "__name__", str(v)))
def test_anything_else_is_left_to_the_checked_path(make, row, old, new):
    raw = make(["true", "false", "true", "true"]) if make is _camera else make(
        ["[null,null]"] * 4)
    assert old in raw[row]
    raw[row] = raw[row].replace(old, new, 1)
    topic = S.TOPIC_CAMERA if make is _camera else S.TOPIC_STATE
    assert compiled_columns(topic, raw) is None
