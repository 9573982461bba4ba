"""What the log reader refuses, and one thing it repairs, on small MCAP files written with the
``mcap`` library — branches no other test reached under branch coverage (docs/testing.md,
"Branch coverage"): a folder given as a log, a foreign format, a channel not in JSON, missing
or malformed configuration metadata, an empty log's start time, and messages stored out of
sequence order."""

from __future__ import annotations

from pathlib import Path

import orjson
import pytest
from mcap.writer import Writer

from vsctl.errors import LogError
from vsctl.logio import read_log
from vsctl.logio import schemas as S


def write(path: Path, trial: dict[str, str], messages: list[tuple[int, bytes]],
          encoding: str = "json", topic: str = S.TOPIC_ENCODER) -> Path:
    """A log of one channel: (sequence, JSON text) messages in the order given."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata(S.TRIAL_METADATA, trial)
        sid = w.register_schema("vsctl.EncoderSample", "jsonschema", b"{}")
        cid = w.register_channel(topic, encoding, sid)
        for seq, data in messages:
            w.add_message(cid, log_time=seq, publish_time=seq, data=data, sequence=seq)
        w.finish()
    return path


TRIAL = {"format": S.FORMAT, "rig_config": '{"rig": {"id": "x"}}'}


def test_a_folder_is_not_a_log(tmp_path):
    with pytest.raises(LogError, match=r": is a directory, expected an MCAP log file$"):
        read_log(tmp_path)


def test_a_log_of_another_format_is_refused(tmp_path):
    path = write(tmp_path / "other.mcap", {"format": "other-log/3"}, [(0, b"{}")])
    with pytest.raises(LogError, match=r"format 'other-log/3' is not vsctl-log/1$"):
        read_log(path)


def test_a_channel_not_in_json_is_refused(tmp_path):
    path = write(tmp_path / "cbor.mcap", TRIAL, [(0, b"\xa0")], encoding="cbor")
    with pytest.raises(LogError, match=r"channel /rig/encoder has message encoding 'cbor', "
                                       r"vsctl-log/1 requires json$"):
        read_log(path)


def test_messages_stored_out_of_sequence_order_are_read_in_sequence_order(tmp_path):
    order = [2, 0, 3, 1]
    path = write(tmp_path / "shuffled.mcap", TRIAL,
                 [(s, orjson.dumps({"t": s / 1000, "tick": s})) for s in order])
    ch = read_log(path).channel(S.TOPIC_ENCODER)
    assert ch.sequence.tolist() == [0, 1, 2, 3]
    assert [orjson.loads(m)["tick"] for m in ch.raw] == [0, 1, 2, 3]
    assert ch.log_time.tolist() == [0, 1, 2, 3]  # the times travel with their messages


@pytest.mark.parametrize(("rig_config", "what"), [
    (None, "the log has no rig_config in its vsctl.trial metadata"),
    ("[1, 2]", "rig_config metadata is not a JSON object"),
    ("{oops", "rig_config metadata is not valid JSON"),
])
def test_missing_or_malformed_configuration_metadata_is_one_error(tmp_path, rig_config, what):
    trial = {"format": S.FORMAT} | ({} if rig_config is None else {"rig_config": rig_config})
    log = read_log(write(tmp_path / "meta.mcap", trial, [(0, b'{"t": 0.0}')]))
    with pytest.raises(LogError, match=f"meta.mcap: {what}$"):
        _ = log.config


def test_a_log_without_rig_time_starts_at_epoch_zero_and_names_the_missing_channel(tmp_path):
    log = read_log(write(tmp_path / "empty.mcap", TRIAL, [], topic=S.TOPIC_STATE))
    assert log.t0_ns == 0
    with pytest.raises(LogError, match=r"empty\.mcap: the log has no /controller/state channel, "
                                       r"which the check needs$"):
        log.channel(S.TOPIC_STATE, "the check")
