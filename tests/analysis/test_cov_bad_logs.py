"""Analyses refuse a log whose per-tick channels disagree in length, or that servoes too
briefly, with one error naming it — branches no other test reached under branch coverage
(docs/testing.md, "Branch coverage"). The logs are copies of a simulated trial with some
messages left out."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from vsctl.analysis.friction.logdata import encoder_torque
from vsctl.analysis.sliding import MIN_SERVO_TICKS, signals_from_log
from vsctl.analysis.twin_gate import log_traces
from vsctl.errors import AnalysisError, LogError
from vsctl.logio import read_log


def copy_without(src: Path, dst: Path, drop: Callable[[str, int], bool]) -> Path:
    """``src`` rewritten with the mcap library, without the messages ``drop(topic, n)`` names
    (n: the message's index in its channel); metadata and attachments kept."""
    with open(src, "rb") as f_in, open(dst, "wb") as f_out:
        reader = make_reader(f_in)
        w = Writer(f_out)
        w.start()
        for m in reader.iter_metadata():
            w.add_metadata(m.name, dict(m.metadata))
        for a in reader.iter_attachments():
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        seen: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id not in channels:
                if schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(schema.name, schema.encoding,
                                                           schema.data)
                channels[channel.id] = w.register_channel(channel.topic,
                                                          channel.message_encoding,
                                                          schemas[schema.id])
            n = seen.get(channel.id, 0)
            seen[channel.id] = n + 1
            if not drop(channel.topic, n):
                w.add_message(channels[channel.id], message.log_time, message.data,
                              message.publish_time, message.sequence)
        w.finish()
    return dst


def test_torque_samples_missing_at_the_end_are_refused_by_the_fits_and_the_gate(short_log,
                                                                                 tmp_path):
    log = read_log(copy_without(short_log, tmp_path / "short-torque.mcap",
                                lambda topic, n: topic == "/rig/torque" and n >= 2990))
    with pytest.raises(LogError, match=r"/rig/encoder \(3000\) and /rig/torque \(2990\) have "
                                       r"different sample counts$"):
        encoder_torque(log, "friction identification")
    with pytest.raises(LogError, match=r"/rig/torque has 2990 samples for 3000 encoder "
                                       r"samples$"):
        log_traces(log)


def test_controller_state_unlike_the_encoder_is_refused_by_the_sliding_check(short_log,
                                                                           tmp_path):
    log = read_log(copy_without(short_log, tmp_path / "short-state.mcap",
                                lambda topic, n: topic == "/controller/state" and n == 1500))
    with pytest.raises(LogError, match=r"/controller/state and /rig/encoder differ in length$"):
        signals_from_log(log)


def test_a_log_that_servoes_too_briefly_is_refused_by_the_sliding_check(short_log, tmp_path):
    cut = 500 + MIN_SERVO_TICKS - 1  # the PD initialisation (0.5 s), then too short a servo
    log = read_log(copy_without(short_log, tmp_path / "brief.mcap",
                                lambda topic, n: topic != "/rig/events" and n >= cut))
    with pytest.raises(AnalysisError, match=r"less than .* s of visual servoing in the log$"):
        signals_from_log(log)
