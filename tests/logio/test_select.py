"""Reading a selection: only the chunks a window or a topic needs, the same messages as a whole
read cut to it, and every bad selection refused with one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.opcode import Opcode

from vsctl.errors import ConfigError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import read_log
from vsctl.logio.select import parse_time, selection, split_globs
from vsctl.logio.trial import TrialLog

from .test_damage import damaged_copy, records

NS = 1_000_000_000


def cut(full: TrialLog, topic: str, a: float, b: float) -> list[tuple[int, int, int, bytes]]:
    """A whole read's messages of ``topic`` with rig time in [a, b]."""
    ch = full.channels[topic]
    t0 = full.t0_ns
    keep = (ch.publish_time >= t0 + round(a * NS)) & (ch.publish_time <= t0 + round(b * NS))
    return [(int(ch.sequence[i]), int(ch.log_time[i]), int(ch.publish_time[i]), ch.raw[i])
            for i in np.flatnonzero(keep)]


def rows(log: TrialLog, topic: str) -> list[tuple[int, int, int, bytes]]:
    ch = log.channels[topic]
    return [(int(s), int(lt), int(pt), r)
            for s, lt, pt, r in zip(ch.sequence, ch.log_time, ch.publish_time, ch.raw,
                                    strict=True)]


@pytest.fixture(scope="module")
def full(paper_log: Path) -> TrialLog:
    return read_log(paper_log)


def test_a_one_second_window_of_a_30_s_trial_reads_a_small_fraction_of_its_chunks(
        paper_log, full):
    log = read_log(paper_log, select=selection(start="12", end="13"))
    q = log.quality
    assert q.chunks_expected == full.quality.chunks_expected == 299
    assert q.chunks_read <= 0.08 * q.chunks_expected  # 10 chunks of window, a few to find it
    assert q.chunks_read + q.chunks_skipped == q.chunks_expected
    assert q.complete and q.selection_note is None
    assert log.window is not None and (log.window.from_s, log.window.to_s) == (12.0, 13.0)
    for topic in full.channels:
        assert rows(log, topic) == cut(full, topic, 12.0, 13.0), topic
    assert len(log.channels[S.TOPIC_ENCODER]) == 1001  # closed at both ends: ticks 12000-13000


def test_windows_are_named_by_the_trial_end_its_pd_initialisation_and_its_events(
        paper_log, full):
    pd = full.config.trajectory.pd_init_s
    for frm, to, a, b in [("end-2", None, 28.0, 30.0), ("pd-end", "pd-end+0.25", pd, pd + 0.25),
                          ("start", "0.3", 0.0, 0.3), ("trial-end-0.5", "trial-end", 29.5, 30.0)]:
        log = read_log(paper_log, select=selection(start=frm, end=to))
        assert log.window is not None
        assert (log.window.from_s, log.window.to_s) == pytest.approx((a, b)), frm
        for topic in (S.TOPIC_ENCODER, S.TOPIC_CAMERA, S.TOPIC_EVENTS):
            assert rows(log, topic) == cut(full, topic, a, b), (frm, topic)


def test_a_topic_glob_reads_only_the_chunks_that_hold_it(paper_log, full):
    log = read_log(paper_log, select=selection(topics=["/rig/ev*"]))
    assert set(log.channels) == {S.TOPIC_EVENTS}
    assert log.quality.chunks_read == 2 and log.quality.complete  # trial start and trial end
    assert rows(log, S.TOPIC_EVENTS) == rows(full, S.TOPIC_EVENTS)
    both = read_log(paper_log, select=selection(topics=["/rig/camera,/sim/*"]))
    assert set(both.channels) == {S.TOPIC_CAMERA, S.TOPIC_TRUTH}


def test_a_command_that_needs_an_unselected_topic_says_so(short_log):
    log = read_log(short_log, select=selection(topics=["/rig/camera"]))
    with pytest.raises(LogError, match=r"/rig/encoder is not among the topics selected"):
        log.channel(S.TOPIC_ENCODER, "the velocity estimate")


def test_damage_in_a_chunk_the_window_does_not_read_is_still_found(short_log, tmp_path):
    chunks = [pos for op, pos, _ in records(short_log.read_bytes()) if op == Opcode.CHUNK]
    bad = damaged_copy(short_log, tmp_path / "late.mcap", chunks[-3] + 200)
    log = read_log(bad, select=selection(start="0.5", end="0.7"))
    q = log.quality
    assert not q.complete and q.chunks_skipped > 0
    assert "the data section fails its CRC" in q.crc_failures
    # a damaged chunk inside the window is skipped whole and named, as in a whole read
    inside = damaged_copy(short_log, tmp_path / "inside.mcap", chunks[6] + 200)
    q2 = read_log(inside, select=selection(start="0.5", end="0.7")).quality
    assert any(f.startswith(f"chunk at byte {chunks[6]}") for f in q2.crc_failures + q2.problems)


def test_a_torn_file_is_read_whole_and_then_cut(short_log, tmp_path):
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(short_log.read_bytes()[:-5000])  # no footer, no summary
    whole = read_log(torn)
    log = read_log(torn, select=selection(start="1", end="1.5"))
    assert log.quality.selection_note is not None and "no intact summary" in \
        log.quality.selection_note
    assert log.quality.chunks_read == whole.quality.chunks_read
    for topic in whole.channels:
        assert rows(log, topic) == cut(whole, topic, 1.0, 1.5)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"start": "2", "end": "1"}, r"the window is empty: --from 2 \(2\.000 s\) is not before "
                                 r"--to 1 \(1\.000 s\)"),
    ({"start": "3"}, r"--from 3 is 3\.000 s, not before the trial's end \(3\.000 s\)"),
    ({"start": "-1"}, r"--from -1 is -1\.000 s, before the trial start"),
    ({"end": "4"}, r"--to 4 is 4\.000 s, after the trial's end \(3\.000 s\)"),
    ({"start": "landing"}, r"--from landing: no event 'landing' in the log \(names: start, "
                           r"end, pd-end, trial-end, trial-start\)"),
    ({"topics": ["/rig/nothing*"]}, r"--topics /rig/nothing\*: matches no topic of the log"),
])
def test_a_bad_selection_is_one_clear_error(short_log, kwargs, message):
    with pytest.raises(LogError, match=message):
        read_log(short_log, select=selection(**kwargs))


def test_times_parse_as_seconds_or_a_name_with_an_offset():
    assert parse_time("--from", "12.5").anchor is None
    spec = parse_time("--from", "pd-end-2")
    assert (spec.anchor, spec.offset_s) == ("pd-end", -2.0)
    assert (parse_time("--to", "invalid-frame").anchor,
            parse_time("--to", "invalid-frame").offset_s) == ("invalid-frame", 0.0)
    assert parse_time("--to", "end+.5").offset_s == 0.5
    for bad in ("", "nan", "5s", "+end"):
        with pytest.raises(ConfigError):
            parse_time("--from", bad)
    assert split_globs(["/rig/*,/sim/truth", "/rig/*"]) == ("/rig/*", "/sim/truth")
    with pytest.raises(ConfigError, match="empty topic pattern"):
        split_globs(["/rig/*,"])


@pytest.mark.parametrize("clock", ["speed max", "lagging recorder"])
def test_a_recorded_log_whose_log_times_are_not_rig_times_is_cut_exactly(tmp_path, clock):
    """log time is when the recorder received a message: at --speed max far behind rig time
    (here 8× faster), with a lagging recorder later by up to 0.4 s; the window is rig time."""
    import orjson

    from vsctl.logio.writer import LogWriter
    from vsctl.samples import Received, TickBlock

    from .test_roundtrip import META

    path = tmp_path / "recorded.mcap"
    t0 = META.started_at_ns
    with open(path, "wb") as f:
        w = LogWriter(f, META, topics=(S.TOPIC_EVENTS, S.TOPIC_TORQUE), flush_interval_s=0.1)
        received = []
        for k in range(3000):
            t = k / 1000
            recv = t / 8 if clock == "speed max" else t + 0.4 * (k % 7) / 7
            received.append(Received(S.TOPIC_TORQUE, t, orjson.dumps({
                "tick": k, "t": t, "tau": [0.0, 0.0], "tau_demand": [0.0, 0.0],
                "dac": [k, 0]}), t0 + round(recv * NS), k))
        w.take(TickBlock.of(received=received))
        w.finish()
    whole = read_log(path)
    log = read_log(path, select=selection(start="1", end="1.5"))
    q = log.quality
    assert q.complete and q.selection_note is None
    assert q.chunks_read < 0.5 * (q.chunks_expected or 0)
    assert rows(log, S.TOPIC_TORQUE) == cut(whole, S.TOPIC_TORQUE, 1.0, 1.5)
    assert log.channels[S.TOPIC_TORQUE]["tick"].tolist() == list(range(1000, 1501))
