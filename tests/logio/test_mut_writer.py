"""The log writer (:mod:`vsctl.logio.writer`) against independent references: small blocks
built by hand, no trial run; every message's JSON written out here with the standard
library's ``json`` (not the writer's ``sample_message``), its times and sequence counted by
hand, the 100 ms chunk rule applied message by message, and the file read back by the
``mcap`` package's readers (CRCs checked): header, metadata, truth, attachment, schemas,
channels, chunks, message indexes and summary. Written for the mutants cosmic-ray made of the
module that the tests of its run let through (docs/testing.md, "Mutation testing with
cosmic-ray")."""

from __future__ import annotations

import datetime as dt
import io
import json
import struct
import time
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Chunk, Message, MessageIndex
from mcap.stream_reader import StreamReader

from vsctl import __version__
from vsctl.logio import schemas as S
from vsctl.logio.bulk import Packed
from vsctl.logio.writer import LogWriter, TrialMetadata, sample_message, write_trial
from vsctl.samples import Event, PixelSample, Received, TickBlock

T0 = 1_765_000_000_123_456_789
META = TrialMetadata("friction-id", "rig", "rig-7", {"rates": {"control_hz": 1000.0}},
                     {"amplitude": [0.5, 2.0]}, started_at_ns=T0)
MODES = ("pd-init", "visual-servo", "hold")
ALL = tuple(S.SCHEMAS)
DEFAULT = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_STATE, S.TOPIC_EVENTS)


def block_of(k0: int, rows: int, *, full: int | None = None, truth: bool = True,
             state: bool = True, theta: int = 3, seed: int = 0,
             irregular: list[tuple[int, Any]] | None = None) -> TickBlock:
    """Ticks k0 … k0 + rows − 1 at 1 kHz, every value unequal."""
    rng = np.random.default_rng(seed)
    full = rows if full is None else full
    t = (k0 + np.arange(rows)) / 1000.0
    return TickBlock(
        k0, t, rng.normal(size=(rows, 8)) if truth else None,
        rng.integers(-5000, 5000, (full, 2)), rng.normal(size=(rows, 4)),
        rng.normal(size=(full, 4)), rng.integers(-2048, 2048, (full, 2)),
        rng.normal(size=(full, 14 + theta)) if state else None,
        rng.integers(0, len(MODES), full) if state else None, irregular or [], MODES)


def pairs(row: list[float], n: int) -> list[list[float]]:
    return [row[2 * i:2 * i + 2] for i in range(n)]


def expected(block: TickBlock) -> list[tuple[str, float, dict[str, Any]]]:
    """(topic, rig time, object) of each message of a block, in the order vsctl-log/1's
    writer gives them, written out from the arrays."""
    out: list[tuple[str, float, dict[str, Any]]] = []
    irr = list(block.irregular)

    def irregular_of(i: int | None) -> None:
        """Row i's irregular samples (None: all that are left, after the last tick)."""
        while irr and (i is None or irr[0][0] == i):
            s = irr.pop(0)[1]
            if isinstance(s, Event):
                out.append((S.TOPIC_EVENTS, s.t, {"t": s.t, "level": s.level, "code": s.code,
                                                  "text": s.text, "data": s.data}))
            else:
                out.append((S.TOPIC_CAMERA, s.t, {"frame": s.frame, "t": s.t, "tick": s.tick,
                                                  "xs": list(s.xs), "valid": s.valid}))

    for i, t in enumerate(block.t.tolist()):
        k = block.k0 + i
        if block.truth is not None:
            q, qd, z, xs = pairs(block.truth[i].tolist(), 4)
            out.append((S.TOPIC_TRUTH, t, {"tick": k, "t": t, "q": q, "qd": qd, "z": z,
                                           "xs": xs}))
        irregular_of(i)
        if i >= len(block.counts):
            break
        q, qd = pairs(block.encoder[i].tolist(), 2)
        out.append((S.TOPIC_ENCODER, t, {"tick": k, "t": t, "counts": block.counts[i].tolist(),
                                         "q": q, "qd": qd}))
        tau, demand = pairs(block.torque[i].tolist(), 2)
        out.append((S.TOPIC_TORQUE, t, {"tick": k, "t": t, "tau": tau, "tau_demand": demand,
                                        "dac": block.dac[i].tolist()}))
        if block.state is not None and block.mode is not None:
            o = block.state[i].tolist()
            p = pairs(o, 7)
            out.append((S.TOPIC_STATE, t, {
                "tick": k, "t": t, "mode": MODES[int(block.mode[i])], "xsd": p[0],
                "xsd_dot": p[1], "xs_hat": p[2], "xs_dot_hat": p[3], "s_sdelta": p[4],
                "sq_hat": p[5], "xr_dot": p[6], "theta_hat": o[14:]}))
    irregular_of(None)
    return out


def written(blocks: list[TickBlock], topics: tuple[str, ...] = ALL, every: float = 0.1,
            **kwargs: Any) -> tuple[LogWriter, bytes]:
    buf = io.BytesIO()
    w = LogWriter(buf, META, topics=topics, flush_interval_s=every, **kwargs)
    for b in blocks:
        w.take(b)
    w.finish()
    return w, buf.getvalue()


def chunked(data: bytes) -> list[list[Message]]:
    """The file's messages chunk by chunk, as the mcap package's stream reader decompresses
    them (a chunk's messages end at its first Message Index record)."""
    groups: list[list[Message]] = [[]]
    for r in StreamReader(io.BytesIO(data), validate_crcs=True).records:
        if isinstance(r, Message):
            groups[-1].append(r)
        elif isinstance(r, MessageIndex) and groups[-1]:
            groups.append([])
    return [g for g in groups if g]


def chunk_rule(times: list[float], every: float) -> list[int]:
    """How many messages each chunk holds: a chunk ends after the first message at or past
    the next flush time (first ``every``, then that message's time + ``every``)."""
    sizes, n, due = [], 0, every
    for t in times:
        n += 1
        if t >= due:
            sizes.append(n)
            n, due = 0, t + every
    return [*sizes, n] if n else sizes


def check_file(data: bytes, want: list[tuple[str, float, dict[str, Any]]], topics: tuple[str, ...],
               every: float = 0.1) -> None:
    """Every record of the file against what the writer must have written."""
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    header = reader.get_header()
    assert (header.profile, header.library) == ("", f"vsctl {__version__}")
    summary = reader.get_summary()
    assert summary is not None
    assert [(c.id, c.topic, c.message_encoding, c.schema_id) for c in
            summary.channels.values()] == [(i, t, "json", i + 1) for i, t in enumerate(topics)]
    assert [(s.id, s.name, s.encoding, s.data) for s in summary.schemas.values()] == [
        (i + 1, S.SCHEMAS[t][0], "jsonschema", S.schema_bytes(t)) for i, t in enumerate(topics)]
    got = [(c.topic, m) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert [t for t, _ in got] == [t for t, _, _ in want]
    seq: dict[str, int] = {}
    for (topic, m), (_, t, obj) in zip(got, want, strict=True):
        assert list(json.loads(m.data)) == list(obj)  # the fields in the format's order
        assert json.loads(m.data) == obj
        ns = T0 + round(t * 1e9)
        assert (m.log_time, m.publish_time, m.sequence) == (ns, ns, seq.get(topic, 0))
        seq[topic] = seq.get(topic, 0) + 1
    chunks = chunked(data)
    assert [len(c) for c in chunks] == chunk_rule([t for _, t, _ in want], every)
    stats = summary.statistics
    assert stats is not None
    ids = {t: i for i, t in enumerate(topics)}
    counts = {ids[t]: n for t, n in seq.items()}
    assert stats.channel_message_counts == counts
    assert stats.message_count == len(want) and stats.chunk_count == len(chunks)
    assert stats.channel_count == len(topics) == stats.schema_count
    times = [T0 + round(t * 1e9) for _, t, _ in want]
    assert (stats.message_start_time, stats.message_end_time) == (min(times), max(times))
    indexes = summary.chunk_indexes
    assert [(i.message_start_time, i.message_end_time) for i in indexes] == [
        (min(m.log_time for m in c), max(m.log_time for m in c)) for c in chunks]


def test_a_block_with_truth_state_and_irregular_samples_in_chunks_of_100_ms():
    frame = PixelSample(7, 0.0333, 33, (321.5, 17.25), True)
    event = Event(0.0405, "warning", "saturated", "joint 2 at 3.82 N·m", {"joint": 2})
    late = Event(0.299, "info", "end", "after the last tick", None)
    block = block_of(0, 300, irregular=[(33, frame), (40, event), (300, late)])
    _, data = written([block])
    want = expected(block)
    assert [t for t, _, _ in want].count(S.TOPIC_TRUTH) == 300
    check_file(data, want, ALL)
    assert len(chunked(data)) == 3  # 100 ms, 200 ms, then the rest


def test_blocks_across_chunks_their_sequences_counted_on():
    blocks = [block_of(0, 70, seed=1), block_of(70, 90, seed=2), block_of(160, 55, seed=3)]
    w, data = written(blocks, every=0.05)
    want = [m for b in blocks for m in expected(b)]
    check_file(data, want, ALL, every=0.05)
    assert w.counts == {t: sum(1 for m in want if m[0] == t) for t in ALL}
    assert w.counts[S.TOPIC_ENCODER] == 215


def test_a_block_whose_chunk_ends_at_its_last_message_and_one_chunk_after_another():
    """Flush times falling on a block's last tick, and several inside one block."""
    blocks = [block_of(0, 101, seed=4), block_of(101, 250, seed=5, state=False, theta=0)]
    _, data = written(blocks, every=0.02)
    check_file(data, [m for b in blocks for m in expected(b)], ALL, every=0.02)


def test_a_tick_with_truth_only_and_blocks_without_truth_or_state():
    cut = block_of(500, 12, full=11, seed=6)
    want = expected(cut)
    assert want[-1][0] == S.TOPIC_TRUTH and want[-2][0] != S.TOPIC_TRUTH
    _, data = written([cut])
    check_file(data, want, ALL)
    replay = [block_of(0, 30, truth=False, seed=7), block_of(30, 30, truth=False, state=False,
                                                             seed=8, theta=0)]
    _, data = written(replay, topics=DEFAULT)
    check_file(data, [m for b in replay for m in expected(b)], DEFAULT)


def test_the_encoder_follows_the_blocks_theta_and_modes():
    """A block with another θ̂ length after the first: the new length written."""
    blocks = [block_of(0, 20, seed=9, theta=3), block_of(20, 20, seed=10, theta=5),
              block_of(40, 20, seed=11, theta=5)]
    _, data = written(blocks)
    want = [m for b in blocks for m in expected(b)]
    check_file(data, want, ALL)
    theta = [len(m["theta_hat"]) for t, _, m in want if t == S.TOPIC_STATE]
    assert theta == [3] * 20 + [5] * 40


def test_samples_only_then_ticks_then_received():
    """A block of samples (no ticks), one of ticks, one as a rig link delivered it: each kind
    of block has its own packing; the received messages keep their arrival times and the rig's
    sequences."""
    ev = [Event(0.0, "info", "start", "é ✓", {"a": [1, 2]}), Event(0.001, "info", "b", "", None)]
    ticks = block_of(0, 5, truth=False, seed=12)
    rx = [Received(S.TOPIC_ENCODER, 0.005, b'{"tick":5}', T0 + 9_000_000, 41),
          Received(S.TOPIC_EVENTS, 0.006, b'{"t":0.006}', T0 + 9_500_000)]
    buf = io.BytesIO()
    w = LogWriter(buf, META, topics=DEFAULT)
    w.take(TickBlock.of(ev))
    w.take(ticks)
    w.take(TickBlock.of(received=rx))
    w.take(TickBlock.of())
    w.finish()
    got = [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in
           make_reader(io.BytesIO(buf.getvalue()), validate_crcs=True).iter_messages(
               log_time_order=False)]
    assert [g[3] for g in got[:2]] == [orjson.dumps(
        {"t": e.t, "level": e.level, "code": e.code, "text": e.text, "data": e.data})
        for e in ev]
    assert [(g[1], g[2]) for g in got[:2]] == [(T0, 0), (T0 + 1_000_000, 1)]
    assert len(got) == 2 + 15 + 2
    assert got[-2:] == [(S.TOPIC_ENCODER, T0 + 9_000_000, 41, b'{"tick":5}'),
                        (S.TOPIC_EVENTS, T0 + 9_500_000, 2, b'{"t":0.006}')]
    assert w.counts == {S.TOPIC_ENCODER: 6, S.TOPIC_TORQUE: 5, S.TOPIC_CAMERA: 0,
                        S.TOPIC_STATE: 5, S.TOPIC_EVENTS: 3}


def test_the_trials_metadata_truth_and_rig_toml():
    toml = 'rig_id = "rig-7"  # µ\n'
    truth = {"plant": "sim", "m": [1.5, 0.25]}
    _, data = written([block_of(0, 3)], truth=truth, rig_toml=toml)
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    meta = {m.name: m.metadata for m in reader.iter_metadata()}
    started = (dt.datetime(1970, 1, 1, tzinfo=dt.UTC)
               + dt.timedelta(microseconds=round((T0 % 10**9) / 1000), seconds=T0 // 10**9))
    assert started.isoformat() == "2025-12-06T05:46:40.123457+00:00"
    assert meta == {
        "vsctl.trial": {"format": "vsctl-log/1", "experiment": "friction-id", "source": "rig",
                        "rig_id": "rig-7", "started_at": "2025-12-06T05:46:40.123457Z",
                        "vsctl_version": __version__,
                        "rig_config": '{"rates":{"control_hz":1000.0}}',
                        "experiment_params": '{"amplitude":[0.5,2.0]}'},
        "vsctl.truth": {"plant": json.dumps(truth, separators=(",", ":"))}}
    (att,) = list(reader.iter_attachments())
    assert (att.name, att.media_type, att.data, att.create_time, att.log_time) == (
        "rig.toml", "application/toml", toml.encode("utf-8"), T0, T0)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert (summary.statistics.metadata_count, summary.statistics.attachment_count) == (2, 1)
    # without truth or rig.toml: the trial record only
    _, data = written([block_of(0, 3)])
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    assert [m.name for m in reader.iter_metadata()] == ["vsctl.trial"]
    assert list(reader.iter_attachments()) == []


def test_a_torn_file_keeps_its_header_metadata_and_channels():
    """Before any block: the trial record, schemas and channels are already in the file."""
    buf = io.BytesIO()
    LogWriter(buf, META, topics=DEFAULT, truth={"a": 1})
    records = []
    with pytest.raises(EndOfFile):  # the file ends there: no footer yet
        for r in StreamReader(io.BytesIO(buf.getvalue())).records:
            records.append(r)
    names = [type(r).__name__ for r in records]
    assert names == ["Header", "Metadata", "Metadata", *["Schema", "Channel"] * len(DEFAULT)]
    assert not any(isinstance(r, Chunk) for r in records)


def test_start_time_now_when_the_metadata_has_none():
    meta = TrialMetadata("visual-servo", "sim", "sim", {})
    before = time.time_ns()
    w = LogWriter(io.BytesIO(), meta)
    assert before <= w.t0_ns <= time.time_ns()
    assert w.library == f"vsctl {__version__}"
    assert w.metadata_record["experiment_params"] == "{}"
    assert w.truth_record is None


class Tap:
    def __init__(self) -> None:
        self.got: list[tuple[int, int, int, int, bytes]] = []
        self.topics: list[dict[int, str]] = []

    def records(self, packed: Packed, topics: dict[int, str]) -> None:
        self.topics.append(dict(topics))
        data = bytes(packed.data[:packed.size])
        for i in range(packed.count):
            at = int(packed.offset[i])
            op, length, cid, seq, log, pub = struct.unpack_from("<BQHIQQ", data, at)
            assert op == 0x05 and cid == packed.channel[i] and log == packed.time[i] == pub
            self.got.append((cid, seq, log, pub, data[at + 31:at + 9 + length]))


def test_the_taps_get_every_record_as_it_is_written():
    blocks = [block_of(0, 150, seed=13, truth=False), block_of(150, 40, seed=14, truth=False)]
    taps = (Tap(), Tap())
    _, data = written(blocks, topics=DEFAULT, taps=taps)
    file = [(c.id, m.sequence, m.log_time, m.publish_time, m.data) for _, c, m in
            make_reader(io.BytesIO(data)).iter_messages(log_time_order=False)]
    for tap in taps:
        assert tap.got == file
        assert tap.topics == [dict(enumerate(DEFAULT))] * 2


def test_write_trial_writes_the_file_and_returns_the_counts(tmp_path: Path):
    blocks = [block_of(0, 10, seed=15, truth=False)]
    path = tmp_path / "t.mcap"
    counts = write_trial(path, blocks, META, rig_toml="x = 1\n", truth={"b": 2})
    want = expected(blocks[0])
    check_file(path.read_bytes(), want, DEFAULT)
    assert counts == {S.TOPIC_ENCODER: 10, S.TOPIC_TORQUE: 10, S.TOPIC_CAMERA: 0,
                      S.TOPIC_STATE: 10, S.TOPIC_EVENTS: 0}
    reader = make_reader(io.BytesIO(path.read_bytes()))
    assert [m.name for m in reader.iter_metadata()] == ["vsctl.trial", "vsctl.truth"]
    assert [a.data for a in reader.iter_attachments()] == [b"x = 1\n"]
    mine = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_STATE, S.TOPIC_TRUTH)
    blocks = [block_of(0, 10, seed=16)]
    counts = write_trial(path, blocks, META, topics=mine)
    check_file(path.read_bytes(), expected(blocks[0]), mine)
    assert counts == dict.fromkeys(mine, 10)


def test_a_foreign_object_or_an_unregistered_topic_is_refused():
    with pytest.raises(TypeError, match="not a sample: 3"):
        sample_message(3)  # type: ignore[arg-type]
    w = LogWriter(io.BytesIO(), META, topics=(S.TOPIC_EVENTS,))
    with pytest.raises(KeyError, match="topic /rig/camera was not registered"):
        w.take(TickBlock.of([PixelSample(0, 0.0, 0, (1.0, 2.0), True)]))
    with pytest.raises(KeyError, match="topic /rig/torque was not registered"):
        w.take(TickBlock.of(received=[Received(S.TOPIC_TORQUE, 0.0, b"{}", T0)]))


def test_chunks_of_100_ms_by_default():
    block = block_of(0, 250, seed=17)
    buf = io.BytesIO()
    w = LogWriter(buf, META, topics=ALL)
    w.take(block)
    w.finish()
    check_file(buf.getvalue(), expected(block), ALL, every=0.1)
    assert len(chunked(buf.getvalue())) == 3


def test_a_shorter_theta_after_a_longer_one():
    blocks = [block_of(0, 10, seed=18, theta=5), block_of(10, 10, seed=19, theta=2),
              block_of(20, 10, seed=20, theta=2, truth=False)]
    _, data = written(blocks)  # each change of θ̂'s length or of truth: the block's own
    want = [m for b in blocks for m in expected(b)]  # packing
    check_file(data, want, ALL)
    assert [len(m["theta_hat"]) for t, _, m in want if t == S.TOPIC_STATE] == [5] * 10 + [2] * 20
    assert [t for t, _, _ in want].count(S.TOPIC_TRUTH) == 20


def test_the_options_are_keywords_and_the_metadata_frozen():
    buf = io.BytesIO()
    w = LogWriter(stream=buf, metadata=META, topics=DEFAULT)  # stream and metadata by name
    w.finish()
    with pytest.raises(TypeError):
        LogWriter(io.BytesIO(), META, "rig = 1")  # type: ignore[misc]
    with pytest.raises(AttributeError):  # dataclasses.FrozenInstanceError
        META.rig_id = "another"  # type: ignore[misc]


def test_a_writer_of_events_only_writes_blocks_of_events():
    """A block of no ticks needs no tick channel: a writer of /rig/events alone takes it."""
    ev = Event(0.5, "error", "stopped", "joint 1 limit", {"q": [1.25, -0.5]})
    w, data = written([TickBlock.of([ev])], topics=(S.TOPIC_EVENTS,))
    check_file(data, [(S.TOPIC_EVENTS, 0.5, {"t": 0.5, "level": "error", "code": "stopped",
                                             "text": "joint 1 limit",
                                             "data": {"q": [1.25, -0.5]}})], (S.TOPIC_EVENTS,))
    assert w.counts == {S.TOPIC_EVENTS: 1}
