"""Columns of a channel vsctl-log/1 does not define (their types inferred from the values), and
payloads that are not JSON objects — branches no other test reached under branch coverage
(docs/testing.md, "Branch coverage")."""

from __future__ import annotations

import numpy as np
import pytest

from vsctl.errors import LogError
from vsctl.logio.columns import columns, decode

SEQ = np.array([10, 11, 12])


def test_a_foreign_channels_columns_take_the_type_of_their_values():
    messages = [
        {"flag": True, "n": 1, "big": 1, "x": 0.5, "maybe": None, "ints": [1, 2],
         "floats": [0.5, 1.0], "ragged": [1], "name": "a"},
        {"flag": False, "n": 2, "big": 2**70, "x": 1.5, "maybe": 2.0, "ints": [3, 4],
         "floats": [1.5, 2.0], "ragged": [1, 2], "name": "b"},
    ]
    cols = columns("/lab/notes", messages, SEQ)
    assert cols["flag"].dtype == bool and cols["flag"].tolist() == [True, False]
    assert cols["n"].dtype == np.int64 and cols["n"].tolist() == [1, 2]
    assert cols["big"].dtype == np.float64 and cols["big"].tolist() == [1.0, 2.0**70]
    assert cols["x"].dtype == np.float64 and cols["x"].tolist() == [0.5, 1.5]
    assert cols["maybe"].dtype == np.float64 and np.isnan(cols["maybe"][0])
    assert cols["ints"].dtype == np.int64 and cols["ints"].tolist() == [[1, 2], [3, 4]]
    assert cols["floats"].dtype == np.float64 and cols["floats"].shape == (2, 2)
    assert cols["ragged"].dtype == object and cols["ragged"].tolist() == [[1], [1, 2]]
    assert cols["name"].dtype == object and cols["name"].tolist() == ["a", "b"]
    assert columns("/lab/notes", [], SEQ) == {}


def test_a_field_missing_from_a_later_message_is_named():
    with pytest.raises(LogError, match=r"/lab/notes: message 1 \(sequence 11\) has no field 'x'"):
        columns("/lab/notes", [{"x": 1, "y": 2}, {"y": 3}], SEQ)


@pytest.mark.parametrize(("raw", "what"), [
    ([b'{"a": 1}', b'{"a": 1', b"{}"], r"message 1 \(sequence 11\) is not valid JSON"),
    ([b'{"a": 1}', b"{}", b"[1, 2]"], r"message 2 \(sequence 12\) is not a JSON object"),
])
def test_a_payload_that_is_not_a_json_object_is_named(raw, what):
    with pytest.raises(LogError, match=f"^/lab/notes: {what}$"):
        decode("/lab/notes", raw, SEQ)
    assert decode("/lab/notes", [b'{"a": 1}'], SEQ) == [{"a": 1}]
