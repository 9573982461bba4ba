"""Bad values inside an intact log are refused in one line naming topic, field and message."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pytest

from tests.helpers import run
from tests.logio.per_message import add_message
from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.columns import column
from vsctl.logio.mcap_sink import McapSink
from vsctl.logio.reader import read_log, scan


def rewrite(src: Path, dst: Path, topic: str, index: int,
            change: Callable[[dict[str, Any]], object]) -> Path:
    """Copy ``src`` (intact, CRCs right) with message ``index`` of ``topic`` changed."""
    raw = scan(src)
    with open(dst, "wb") as stream:
        sink = McapSink(stream, profile=raw.header.profile if raw.header else "",
                        library="test")
        for name, record in raw.metadata.items():
            sink.add_metadata(name, record)
        for ch in raw.channels.values():
            sid = sink.register_schema(ch.schema_name, ch.schema_encoding, ch.schema_data)
            cid = sink.register_channel(ch.topic, ch.message_encoding, sid)
            for i, (lt, pt, seq, data) in enumerate(zip(ch.log_time, ch.publish_time,
                                                        ch.sequence, ch.data, strict=True)):
                if ch.topic == topic and i == index:
                    obj = orjson.loads(data)
                    out = change(obj)
                    data = out if isinstance(out, bytes) else orjson.dumps(obj)
                add_message(sink, cid, log_time=lt, data=data, publish_time=pt, sequence=seq)
            sink.flush()
        sink.finish()
    return dst


def _set(key: str, value: object, item: int | None = None) -> Callable[[dict[str, Any]], None]:
    def change(obj: dict[str, Any]) -> None:
        if item is None:
            obj[key] = value
        else:
            obj[key][item] = value
    return change


CASES = [  # topic, message index, change, what the error names
    (S.TOPIC_ENCODER, 1500, _set("q", None, 1), "field 'q' of message 1500"),
    (S.TOPIC_ENCODER, 7, _set("counts", "12", 0), "field 'counts' of message 7"),
    (S.TOPIC_TORQUE, 10, _set("tau", "0.5", 1), "field 'tau' of message 10"),
    (S.TOPIC_CAMERA, 20, _set("t", None), "field 't' of message 20"),
    (S.TOPIC_CAMERA, 30, _set("valid", 1), "field 'valid' of message 30"),
    (S.TOPIC_STATE, 2000, _set("xsd", [1.0]), "field 'xsd' of message 2000"),
    (S.TOPIC_ENCODER, 3, lambda o: o.pop("tick"), "message 3 (sequence 3) has no field 'tick'"),
    (S.TOPIC_ENCODER, 5, lambda o: b"[1, 2]", "message 5 (sequence 5) is not a JSON object"),
    (S.TOPIC_ENCODER, 6, lambda o: b'{"tick": ', "message 6 (sequence 6) is not valid JSON"),
]


@pytest.fixture(scope="module")
def bad_logs(short_log: Path, tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("bad-values")
    return [rewrite(short_log, folder / f"bad{i}.mcap", topic, index, change)
            for i, (topic, index, change, _) in enumerate(CASES)]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_a_bad_value_is_one_error_naming_topic_field_and_message(case, bad_logs):
    topic, _, _, what = CASES[case]
    log = read_log(bad_logs[case])
    assert log.complete  # the file is intact: the value is wrong, not the container
    pattern = rf"^{re.escape(str(bad_logs[case]))}: {topic}: .*{re.escape(what)}"
    with pytest.raises(LogError, match=pattern):
        _ = log.channels[topic].columns


def test_the_copy_without_a_change_reads_like_the_original(short_log, tmp_path):
    copy = rewrite(short_log, tmp_path / "same.mcap", S.TOPIC_ENCODER, 0, lambda o: None)
    a, b = read_log(short_log), read_log(copy)
    for topic, ch in a.channels.items():
        for key, col in ch.columns.items():
            assert np.array_equal(col, b.channels[topic][key],
                                  equal_nan=col.dtype.kind == "f"), (topic, key)


@pytest.mark.parametrize("args", [
    ["info"], ["replay"], ["velocity"], ["check-sliding"], ["calibrate-camera"],
    ["report", "-o", "{tmp}/r.pdf"], ["export", "-O", "{tmp}/tables"],
])
def test_reading_commands_answer_a_bad_value_in_one_line(args, bad_logs, tmp_path, capsys):
    path = bad_logs[0]  # null in /rig/encoder q
    code, _out, err = run([*(a.format(tmp=tmp_path) for a in args), str(path)], capsys)
    assert code == 2
    [line] = err.strip().splitlines()
    assert re.fullmatch(rf"vsctl: error: {re.escape(str(path))}: /rig/encoder: field 'q' of "
                        r"message 1500 \(sequence 1500\) is \[-?[0-9.e-]+,null\], expected a "
                        "list of 2 numbers", line), line


@pytest.mark.parametrize("values, kind_topic, key, message", [
    ([1.0, 2, True], S.TOPIC_ENCODER, "t", "message 2 (sequence 2) is true"),
    ([[1, 2], [1, 2.5]], S.TOPIC_ENCODER, "counts", "message 1 (sequence 1) is [1,2.5]"),
    ([[1.0, 2.0], [1.0, 2.0, 3.0]], S.TOPIC_ENCODER, "q", "message 1 (sequence 1)"),
    ([2**40, 2**63], S.TOPIC_ENCODER, "tick", "message 1 (sequence 1)"),
    (["info", "fatal"], S.TOPIC_EVENTS, "level", "message 1 (sequence 1) is \"fatal\""),
])
def test_column_checks_name_the_first_bad_message(values, kind_topic, key, message):
    kind = S.field_kinds(kind_topic)[key]  # type: ignore[index]
    with pytest.raises(LogError, match=message.replace("(", ".").replace(")", ".")
                       .replace("[", ".").replace("]", ".")):
        column(kind_topic, key, values, kind, np.arange(len(values)))


def test_nullable_pairs_read_as_nan_and_integers_as_int64():
    kinds = S.field_kinds(S.TOPIC_STATE)
    assert kinds is not None
    col = column(S.TOPIC_STATE, "xs_hat", [[None, None], [1.5, 2]], kinds["xs_hat"],
                 np.arange(2))
    assert np.isnan(col[0]).all() and col[1].tolist() == [1.5, 2.0]
    enc = S.field_kinds(S.TOPIC_ENCODER)
    assert enc is not None
    counts = column(S.TOPIC_ENCODER, "counts", [[1, -2], [3, 4]], enc["counts"], np.arange(2))
    assert counts.dtype == np.int64 and counts.shape == (2, 2)


def test_the_fast_numeric_path_equals_the_checked_path(short_log):
    from vsctl.logio.columns import columns, decode, numeric_columns

    log = read_log(short_log)
    fast_channels = 0
    for topic, ch in log.channels.items():
        fast = numeric_columns(topic, ch.raw)
        if fast is None:
            continue
        fast_channels += 1
        slow = columns(topic, decode(topic, ch.raw, ch.sequence), ch.sequence)
        assert list(fast) == list(slow), topic
        for key, col in slow.items():
            assert fast[key].dtype == col.dtype and fast[key].shape == col.shape, (topic, key)
            assert np.array_equal(fast[key], col), (topic, key)
    assert fast_channels >= 3  # encoder, torque, truth at least


@pytest.mark.parametrize("payloads", [
    [b'{"t":0.5,"q":[1,2]}', b'{"t":"0.5","q":[1,2]}'],
    [b'{"t":0.5,"q":[1,2]}', b'{"t":null,"q":[1,2]}'],
    [b'{"t":0.5,"q":[1,2]}', b'{"q":[1,2],"t":0.5}'],
    [b'{"t":0.5,"q":[1,2]}', b'{"t":0.5,"q":[1,2,3]}'],
    [b'{"t":0.5,"q":[1,2]}', b'{"t":1-2,"q":[1,2]}'],
    [b'{"t":0.5,"q":[1,2]}', b'{"tee":0.5,"q":[1,2]}'],
])
def test_the_fast_path_leaves_anything_unusual_to_the_checked_path(payloads):
    from vsctl.logio.columns import numeric_columns

    assert numeric_columns("/sim/truth-like", payloads) is None  # not a vsctl topic
    kinds_topic = S.TOPIC_TRUTH
    body = [p.replace(b"}", b',"tick":1,"qd":[0,0],"z":[0,0],"xs":[0,0]}') for p in payloads]
    assert numeric_columns(kinds_topic, body[:1]) is not None
    assert numeric_columns(kinds_topic, body) is None
