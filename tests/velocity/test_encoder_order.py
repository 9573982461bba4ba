"""``velocity`` names what is wrong with an encoder record that is not gap-free in tick order:
a scrambled or repeated tick is said to be out of order, a gap is counted as ticks missing —
never a negative number of ticks missing."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import orjson

from tests.helpers import run
from tests.logio.per_message import add_message
from vsctl.logio import schemas as S
from vsctl.logio.mcap_sink import McapSink
from vsctl.logio.reader import scan


def rewrite(src: Path, dst: Path, change: Callable[[int, dict[str, Any]], bool]) -> Path:
    """Copy ``src`` (CRCs right) with its encoder messages changed in place by ``change(i,
    message)``, and dropped where it returns False."""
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
                if ch.topic == S.TOPIC_ENCODER:
                    obj = orjson.loads(data)
                    if not change(i, obj):
                        continue
                    data = orjson.dumps(obj)
                add_message(sink, cid, log_time=lt, data=data, publish_time=pt, sequence=seq)
            sink.flush()
        sink.finish()
    return dst


def test_scrambled_ticks_are_named_out_of_order(short_log: Path, tmp_path: Path, capsys):
    def scramble(i: int, obj: dict[str, Any]) -> bool:
        if i == 1200:
            obj["tick"] = 7  # message 1200 claims tick 7: the record goes backwards
        return True

    log = rewrite(short_log, tmp_path / "scrambled.mcap", scramble)
    code, _out, err = run(["velocity", str(log)], capsys)
    assert code == 2
    assert err.strip() == (f"vsctl: error: {log}: /rig/encoder ticks are out of order or "
                           "repeated at 1 of 3000 samples (first: tick 1199 followed by 7); the "
                           "velocity estimators need a gap-free record in tick order")
    assert "misses" not in err


def test_a_gap_is_counted_as_missing_ticks(short_log: Path, tmp_path: Path, capsys):
    def drop(i: int, obj: dict[str, Any]) -> bool:
        return not 1200 <= i < 1249  # 49 ticks lost

    log = rewrite(short_log, tmp_path / "gap.mcap", drop)
    code, _out, err = run(["velocity", str(log)], capsys)
    assert code == 2
    assert "/rig/encoder misses 49 ticks in 1 gap (first after tick 1199)" in err
