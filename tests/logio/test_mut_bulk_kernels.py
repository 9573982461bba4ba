"""The bulk writer's kernels (vsctl/logio/bulk_kernels.py), fast with the JIT on or off,
against independent references: a block through :meth:`LogWriter.take` against the same
samples written one message at a time (each JSON by ``orjson``) and read back by ``mcap``'s
reader; the integers at every decimal edge; the 100 ms chunk rule at exact ties; the kernels
that find numbers in orjson's text, group index entries and gather byte ranges against the
same done in Python. Written for the mutants cosmic-ray made of the module that the tests of
its run let through (docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import io

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from vsctl.logio import bulk_kernels as BK
from vsctl.logio import schemas as S
from vsctl.logio.writer import LogWriter, TrialMetadata
from vsctl.samples import Event, PixelSample, Received, Sample, TickBlock

from .per_message import PerMessageWriter, block_samples

META = TrialMetadata("visual-servo", "sim", "sim", {"rates": {"control_hz": 1000.0}},
                     started_at_ns=1_765_000_000_123_456_789)
MODES = ("pd-init", "visual-servo", "hold")


def block_of(rows: int, t: np.ndarray, counts: np.ndarray, dac: np.ndarray, seed: int,
             irregular: list[tuple[int, Sample]] | None = None, k0: int = 0) -> TickBlock:
    rng = np.random.default_rng(seed)
    state = rng.normal(size=(rows, 14 + 3)) * 10.0 ** rng.integers(-5, 5, (rows, 17))
    return TickBlock(k0, t, rng.normal(size=(rows, 8)), counts, rng.normal(size=(rows, 4)),
                     rng.normal(size=(rows, 4)), dac, state, rng.integers(0, 3, rows),
                     irregular or [], MODES)


def both(block: TickBlock, every: float = 0.1) -> tuple[bytes, bytes]:
    """The block written by the bulk writer and one message at a time."""
    ref, bulk = io.BytesIO(), io.BytesIO()
    a = PerMessageWriter(ref, META, topics=tuple(S.SCHEMAS), flush_interval_s=every)
    a.write_samples(block_samples(block))
    a.finish()
    b = LogWriter(bulk, META, topics=tuple(S.SCHEMAS), flush_interval_s=every)
    b.take(block)
    b.finish()
    assert b.counts == a.counts
    return bulk.getvalue(), ref.getvalue()


def chunks_of(data: bytes) -> list[Chunk]:
    return [r for r in StreamReader(io.BytesIO(data), emit_chunks=True).records
            if isinstance(r, Chunk)]


EDGES = [0, 1, -1, 9, -9, 10, -10, 99, 100, -100, 999, 1000, 12345, -98765, 10**9 - 1, 10**9,
         2**31, -(2**31) - 1, 10**15, 2**53 + 1, 10**18, -(10**18) + 7, 2**62 + 11, -(2**62)]


def test_integers_at_every_decimal_edge_are_written_as_orjson_writes_them():
    n = len(EDGES)
    counts = np.array([EDGES, EDGES[::-1]], dtype=np.int64).T
    dac = np.array([EDGES[::-1], [e // 3 for e in EDGES]], dtype=np.int64).T
    bulk, ref = both(block_of(n, np.arange(n) / 1000.0, counts, dac, seed=3))
    assert bulk == ref
    encoder = [orjson.loads(m.data) for _, _, m in make_reader(io.BytesIO(bulk)).iter_messages(
        topics=[S.TOPIC_ENCODER])]
    assert [e["counts"] for e in encoder] == counts.tolist()
    assert [e["tick"] for e in encoder] == list(range(n))


def test_the_tick_numbers_of_a_block_far_into_a_trial():
    """Ticks counted from k0 = 99 999 995: they cross from eight digits to nine in the block."""
    counts = np.array([[1, 2]] * 10, dtype=np.int64)
    block = block_of(10, (99_999_995 + np.arange(10)) / 1000.0, counts, counts, seed=4,
                     k0=99_999_995)
    bulk, ref = both(block)
    assert bulk == ref
    ticks = [orjson.loads(m.data)["tick"] for _, _, m in
             make_reader(io.BytesIO(bulk)).iter_messages(topics=[S.TOPIC_TORQUE])]
    assert ticks == list(range(99_999_995, 100_000_005))


@pytest.mark.parametrize("every", [2 / 1024, 3 / 1024, 5 / 1024])
def test_the_chunk_rule_at_exact_ties_and_between_them(every):
    """Rig times k/1024 s and flush intervals of whole 1/1024 s are exact in binary: a message
    at exactly the next flush time ends its chunk (t ≥ next), and the next flush is its time
    plus the interval — the same chunks as writing one message at a time, and as many as the
    rule gives worked out here."""
    rows = 40
    t = np.arange(rows) / 1024.0
    counts = np.arange(2 * rows, dtype=np.int64).reshape(rows, 2) - 7
    irregular: list[tuple[int, Sample]] = [
        (5, PixelSample(1, float(t[5]) - 0.03, 5, (320.5, 200.25), True)),
        (17, Event(float(t[17]), "warning", "saturation", "joint 2", {"joint": 2})),
        (rows + 1, Event(float(t[-1]) + 0.5, "info", "trial-end", "after the rows"))]
    bulk, ref = both(block_of(rows, t, counts, -counts, seed=5, irregular=irregular), every)
    assert bulk == ref
    # worked out: message times in order (a tick's four, its irregular ones), the rule applied
    times = []
    for i in range(rows):
        times.append(t[i])  # truth
        times += [s.t for r, s in irregular if r == i]
        times += [t[i]] * 3  # encoder, torque, state
    times += [irregular[-1][1].t]
    flushes, pending, next_flush = 0, 0, every
    for x in times:
        pending += 1
        if x >= next_flush:
            flushes, pending, next_flush = flushes + 1, 0, x + every
    assert flushes > 5
    assert len(chunks_of(bulk)) == flushes + (pending > 0)


@pytest.mark.parametrize("values", [[], [1.5], [-2.0, 3e-9], [0.0, -0.0, 1e300, -5e-324, 7.0]])
def test_number_bounds_finds_each_number_of_orjsons_text(values):
    text = orjson.dumps(np.array(values, dtype=np.float64), option=orjson.OPT_SERIALIZE_NUMPY)
    starts = np.full(len(values) + 1, -1, dtype=np.int64)
    ends = np.full(len(values) + 1, -1, dtype=np.int64)
    n = BK.number_bounds(np.frombuffer(text, dtype=np.uint8), starts, ends)
    assert n == len(values)
    got = [orjson.loads(text[a:b]) for a, b in zip(starts[:n].tolist(), ends[:n].tolist(),
                                                   strict=True)]
    assert got == values and (n == 0 or text[ends[n - 1]:] == b"]")


def test_group_by_channel_groups_in_order_of_first_appearance():
    rng = np.random.default_rng(6)
    channels = rng.choice(np.array([7, 2, 11, 0, 5]), size=60)
    times = rng.integers(0, 2**62, 60)
    offsets = np.cumsum(rng.integers(31, 90, 60))
    entries = np.full((60, 2), 3, dtype=np.uint64)
    ids, counts = np.full(12, -1, dtype=np.int64), np.full(12, -1, dtype=np.int64)
    n = BK.group_by_channel(channels, times, offsets, 1000, entries, ids, counts)
    order = list(dict.fromkeys(channels.tolist()))
    assert n == len(order) and ids[:n].tolist() == order
    assert counts[:n].tolist() == [int((channels == c).sum()) for c in order]
    want = [(int(times[i]), 1000 + int(offsets[i])) for c in order
            for i in range(60) if channels[i] == c]
    assert [tuple(e) for e in entries.tolist()] == want


def test_gather_copies_each_range_one_after_the_other():
    data = np.frombuffer(bytes(range(256)) * 2, dtype=np.uint8)
    starts = np.array([5, 300, 0, 40, 511], dtype=np.int64)
    ends = np.array([9, 301, 0, 77, 512], dtype=np.int64)
    out = np.zeros(int((ends - starts).sum()), dtype=np.uint8)
    BK.gather(data, starts, ends, out)
    raw = data.tobytes()
    assert out.tobytes() == b"".join(raw[a:b] for a, b in zip(starts, ends, strict=True))


def test_received_messages_keep_the_rigs_sequences_zero_included():
    """Messages a rig link delivered carry the rig's sequence — 0 as well as any other — and
    their arrival as log time; one without (None) takes its channel's next."""
    rows = 6
    t = np.arange(rows) / 1000.0
    counts = np.arange(2 * rows, dtype=np.int64).reshape(rows, 2)
    frames: list[tuple[int, Sample]] = [
        (k, PixelSample(k, float(t[k]) - 0.03, k, (300.0 + k, 200.5), True)) for k in (1, 3)]
    late = orjson.dumps({"frame": 9, "t": 0.004, "tick": 5, "xs": [1.5, 2.5], "valid": False})
    received = [Received(S.TOPIC_CAMERA, 0.004, late, META.started_at_ns + 10**9, 0),
                Received(S.TOPIC_CAMERA, 0.0045, late, META.started_at_ns + 10**9 + 7, 41),
                Received(S.TOPIC_CAMERA, 0.005, late, META.started_at_ns + 10**9 + 9, None)]
    block = TickBlock(0, t, np.zeros((rows, 8)), counts, np.ones((rows, 4)),
                      np.ones((rows, 4)), counts, irregular=frames, received=received)
    ref, bulk = io.BytesIO(), io.BytesIO()
    a = PerMessageWriter(ref, META, topics=tuple(S.SCHEMAS))
    a.write_samples(block_samples(block))
    for r in received:
        a.write_raw(r.topic, r.t, r.data, r.log_time_ns, r.sequence)
    a.finish()
    b = LogWriter(bulk, META, topics=tuple(S.SCHEMAS))
    b.take(block)
    b.finish()
    assert bulk.getvalue() == ref.getvalue()
    camera = [(m.sequence, m.log_time) for _, _, m in
              make_reader(io.BytesIO(bulk.getvalue())).iter_messages(topics=[S.TOPIC_CAMERA])]
    arrived = META.started_at_ns + 10**9
    assert [s for s, _ in camera] == [0, 1, 0, 41, 42]  # the two frames, then as received
    assert [lt for _, lt in camera[2:]] == [arrived, arrived + 7, arrived + 9]
