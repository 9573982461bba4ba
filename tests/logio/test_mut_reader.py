"""The log reader's front (:mod:`vsctl.logio.reader`) on small files the ``mcap`` library wrote,
against what ``mcap``'s own reader finds in them: what each kind of path that is no log is
called, an empty file, a format that sorts after vsctl-log/1, the channels a topic list or a
selection leaves out, messages stored in reverse sequence order, the writer's library. Written
for the survivors of a mutation run (docs/testing.md)."""

from __future__ import annotations

import os
from pathlib import Path

import orjson
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from vsctl.errors import LogError
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.select import Selection

TRIAL = {"format": S.FORMAT, "rig_config": '{"rig": {"id": "x"}}'}


def write(path: Path, trial: dict[str, str], channels: dict[str, list[int]]) -> Path:
    """A log of the given channels, each with messages of the given sequences, in that order
    (the message's tick is its sequence)."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata(S.TRIAL_METADATA, trial)
        for topic, seqs in channels.items():
            sid = w.register_schema(S.SCHEMAS[topic][0], "jsonschema", S.schema_bytes(topic))
            cid = w.register_channel(topic, "json", sid)
            for s in seqs:
                w.add_message(cid, log_time=1000 + s, publish_time=1000 + s,
                              data=orjson.dumps({"t": s / 1000, "tick": s}), sequence=s)
        w.finish()
    return path


def mcap_messages(path: Path) -> dict[str, list[tuple[int, int, bytes]]]:
    """Per topic, (sequence, log time, payload) of every message, as mcap's reader reads them."""
    out: dict[str, list[tuple[int, int, bytes]]] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append(
                (message.sequence, message.log_time, message.data))
    return out


def test_a_character_device_is_named_as_one_not_as_a_directory():
    with pytest.raises(LogError, match=r"^/dev/null: not a regular file \(a character device\), "
                                       r"expected an MCAP log file$"):
        read_log("/dev/null")


def test_a_named_pipe_is_named_as_one_not_as_a_directory(tmp_path):
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    with pytest.raises(LogError, match=r"pipe\.mcap: not a regular file \(a named pipe \(FIFO\)\), "
                                       r"expected an MCAP log file$"):
        read_log(fifo)


def test_a_path_the_system_cannot_open_is_one_error_with_its_reason(tmp_path):
    path = tmp_path / ("x" * 300)  # longer than a file name may be: open raises ENAMETOOLONG
    with pytest.raises(LogError, match=r"x: cannot be read \(File name too long\)$"):
        read_log(path)


def test_an_empty_file_is_refused_as_empty(tmp_path):
    path = tmp_path / "empty.mcap"
    path.write_bytes(b"")
    with pytest.raises(LogError, match=r"empty\.mcap: empty file, expected an MCAP log$"):
        read_log(path)


@pytest.mark.parametrize("fmt", ["vsctl-log/2", "vsctl-log/10", "zz", "vsctl-log/0", ""])
def test_a_format_before_or_after_vsctl_log_1_is_refused(tmp_path, fmt):
    path = write(tmp_path / "f.mcap", {"format": fmt}, {S.TOPIC_ENCODER: [0]})
    with pytest.raises(LogError, match=f"format '{fmt}' is not vsctl-log/1$"):
        read_log(path)


def test_the_library_is_the_one_the_header_names(tmp_path):
    path = write(tmp_path / "lib.mcap", TRIAL, {S.TOPIC_ENCODER: [0]})
    with open(path, "rb") as f:
        library = make_reader(f).get_header().library
    assert library  # mcap's writer names itself
    assert read_log(path).library == library


TWO = {S.TOPIC_ENCODER: [0, 1, 2], S.TOPIC_TORQUE: [0, 1]}


def test_a_topic_list_leaves_the_other_channels_out(tmp_path):
    path = write(tmp_path / "two.mcap", TRIAL, TWO)
    log = read_log(path, topics=(S.TOPIC_TORQUE,))
    assert list(log.channels) == [S.TOPIC_TORQUE]
    want = mcap_messages(path)[S.TOPIC_TORQUE]
    assert log.channels[S.TOPIC_TORQUE].raw == [d for _, _, d in want]


def test_a_selection_of_topics_leaves_the_other_channels_out(tmp_path):
    path = write(tmp_path / "two.mcap", TRIAL, TWO)
    log = read_log(path, select=Selection((S.TOPIC_ENCODER,)))
    assert list(log.channels) == [S.TOPIC_ENCODER]
    assert log.selected == frozenset({S.TOPIC_ENCODER})
    want = mcap_messages(path)[S.TOPIC_ENCODER]
    assert log.channels[S.TOPIC_ENCODER].raw == [d for _, _, d in want]


@pytest.mark.parametrize("order", [[4, 3, 2, 1, 0], [1, 0], [0, 1, 2, 3, 4], [3, 0, 4, 1, 2]])
def test_messages_in_any_stored_order_are_read_in_sequence_order(tmp_path, order):
    path = write(tmp_path / "order.mcap", TRIAL, {S.TOPIC_ENCODER: order})
    stored = mcap_messages(path)[S.TOPIC_ENCODER]
    assert [s for s, _, _ in stored] == order  # mcap reads them as stored
    ch = read_log(path).channel(S.TOPIC_ENCODER)
    want = sorted(stored)
    assert ch.sequence.tolist() == [s for s, _, _ in want]
    assert ch.log_time.tolist() == [t for _, t, _ in want]
    assert ch.publish_time.tolist() == [t for _, t, _ in want]
    assert ch.raw == [d for _, _, d in want]
