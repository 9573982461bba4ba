"""The summary's chunk index and the chunk planner (:mod:`vsctl.logio.index`), unit by unit:
``read_summary`` against the ``mcap`` library's own summary of files it wrote, and refusing
each way a summary cannot be trusted; ``prelude_metadata`` at its end; ``plan`` against the
chunks worked out by brute force (every chunk a wanted channel's span meets), on many random
layouts, and each reason it cannot plan. Fast, no simulated trial (docs/testing.md, mutation
testing)."""

from __future__ import annotations

import io
import random
import struct
import zlib

import pytest
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from vsctl.logio.index import (
    CannotPlan,
    ChunkInfo,
    Span,
    Summary,
    _first,
    _reaches,
    plan,
    prelude_metadata,
    read_summary,
)

from .test_mut_scanner import HEAD, records  # (start, opcode, body length) of each record

MAGIC = b"\x89MCAP0\r\n"


def written(*, chunked: bool = True, metadata: int = 1) -> bytes:
    f = io.BytesIO()
    w = Writer(f, chunk_size=150, compression=CompressionType.NONE, use_chunking=chunked)
    w.start()
    for k in range(metadata):
        w.add_metadata(f"m{k}", {"k": str(k)})
    sid = w.register_schema("s", "jsonschema", b"{}")
    ids = [w.register_channel(t, "json", sid) for t in ("/a", "/b", "/c")]
    for i in range(40):
        cid = ids[0] if i < 25 else ids[1 + i % 2]  # /b and /c only in the later chunks
        w.add_message(cid, log_time=100 + 3 * i, publish_time=7 * i, data=b'{"v": %d}' % i)
    w.add_metadata("late", {"after": "chunks"})
    w.finish()
    return f.getvalue()


def summary_of(data: bytes) -> Summary | None:
    return read_summary(memoryview(data))


def footer(data: bytes) -> int:
    return len(data) - 8 - 29


def resealed(data: bytes) -> bytes:
    at = footer(data)
    start = struct.unpack_from("<Q", data, at + 9)[0]
    crc = zlib.crc32(data[start:at + 9 + 16])
    return data[:at + 9 + 16] + struct.pack("<I", crc) + data[at + 9 + 20:]


def test_the_summary_is_mcaps():
    data = written()
    s = summary_of(data)
    ref = make_reader(io.BytesIO(data)).get_summary()
    assert s is not None and ref is not None
    assert s.channels == {cid: ch.topic for cid, ch in ref.channels.items()}
    want = sorted((ci.chunk_start_offset, ci.message_start_time, ci.message_end_time,
                   frozenset(ci.message_index_offsets)) for ci in ref.chunk_indexes)
    assert len(want) >= 4
    assert [(c.offset, c.start_ns, c.end_ns, c.channels) for c in s.chunks] == want
    assert s.first_chunk == want[0][0] == min(p for p, op, _ in records(data)
                                              if op == Opcode.CHUNK)
    assert any(len(c.channels or ()) == 1 for c in s.chunks)  # chunks of /a alone


def test_chunk_indexes_out_of_file_order_are_sorted():
    data = written()
    idx = [(p, n) for p, op, n in records(data) if op == Opcode.CHUNK_INDEX]
    (a, na), (b, nb) = idx[0], idx[1]
    assert a + 9 + na == b
    swapped = data[:a] + data[b:b + 9 + nb] + data[a:a + 9 + na] + data[b + 9 + nb:]
    s, ref = summary_of(resealed(swapped)), summary_of(data)
    assert s is not None and s == ref


def test_a_summary_not_to_be_trusted_is_none():
    data = written()
    at = footer(data)
    assert summary_of(data) is not None
    assert summary_of(data[:-1] + b"\x00") is None  # no closing magic
    assert summary_of(written(chunked=False)) is None  # no chunk index
    assert summary_of(MAGIC + data[-37:]) is None  # too short to hold a header before it
    for pos, value, fmt in [(at, Opcode.DATA_END, "<B"), (at + 1, 21, "<Q"), (at + 1, 19, "<Q"),
                            (at + 9, 0, "<Q"), (at + 9, at + 1, "<Q"), (at + 25, 0, "<I")]:
        bad = bytearray(data)
        struct.pack_into(fmt, bad, pos, value)
        assert summary_of(bytes(bad)) is None, (pos, value)
    (crc,) = struct.unpack_from("<I", data, at + 25)
    for wrong in (crc ^ 1, (crc + 1) % 2**32, (crc - 1) % 2**32):
        assert summary_of(data[:at + 25] + struct.pack("<I", wrong) + data[at + 29:]) is None


def test_a_summary_at_the_footer_itself_holds_no_chunk():
    data = bytearray(written())
    at = footer(bytes(data))
    struct.pack_into("<Q", data, at + 9, at)
    struct.pack_into("<I", data, at + 25, zlib.crc32(bytes(data[at:at + 25])))
    assert summary_of(bytes(data)) is None


def test_statistics_counting_other_chunks_than_indexed_is_none():
    data = bytearray(written())
    st = next(p for p, op, _ in records(bytes(data)) if op == Opcode.STATISTICS)
    n = struct.unpack_from("<I", data, st + 9 + 22)[0]
    for k in (n - 1, n + 1):
        struct.pack_into("<I", data, st + 9 + 22, k)
        assert summary_of(resealed(bytes(data))) is None
    struct.pack_into("<I", data, st + 9 + 22, n)
    assert summary_of(resealed(bytes(data))) is not None


@pytest.mark.parametrize("opcode", [Opcode.CHANNEL, Opcode.CHUNK_INDEX, Opcode.STATISTICS])
def test_a_garbled_summary_record_is_none(opcode):
    data = bytearray(written())
    start = struct.unpack_from("<Q", data, footer(bytes(data)) + 9)[0]
    pos = next(p for p, op, _ in records(bytes(data)) if op == opcode and p >= start)
    length = HEAD.unpack_from(data, pos)[1]
    data[pos + 9:pos + 9 + length] = b"\xff" * length
    assert summary_of(resealed(bytes(data))) is None


def test_prelude_metadata_reads_up_to_its_end():
    data = written(metadata=3)
    s = summary_of(data)
    assert s is not None
    buf = memoryview(data)
    assert prelude_metadata(buf, s.first_chunk) == {f"m{k}": {"k": str(k)} for k in range(3)}
    metas = [p for p, op, _ in records(data) if op == Opcode.METADATA]
    third = metas[2]
    assert list(prelude_metadata(buf, third + 9)) == ["m0", "m1", "m2"]
    assert list(prelude_metadata(buf, third + 8)) == ["m0", "m1"]
    assert prelude_metadata(buf, len(data))["late"] == {"after": "chunks"}
    bad = bytearray(data)
    struct.pack_into("<I", bad, metas[1] + 9, 10**6)  # m1's name runs past the file
    assert prelude_metadata(memoryview(bytes(bad)), s.first_chunk) == {"m0": {"k": "0"}}


def test_a_name_written_twice_keeps_the_first():
    data = bytearray(written(metadata=2))
    metas = [p for p, op, _ in records(bytes(data)) if op == Opcode.METADATA]
    i = data.index(b"m1", metas[1])
    data[i:i + 2] = b"m0"
    assert prelude_metadata(memoryview(bytes(data)), len(data))["m0"] == {"k": "0"}


def test_a_chunk_holds_what_its_index_lists_or_anything_when_it_lists_nothing():
    assert ChunkInfo(0, 0, 0, frozenset({2})).holds(2)
    assert not ChunkInfo(0, 0, 0, frozenset({2})).holds(3)
    assert ChunkInfo(0, 0, 0, None).holds(3)


def test_reaches_at_its_edges():
    assert _reaches((5, 9, True), 9, True) and not _reaches((5, 9, True), 10, True)
    assert _reaches((5, 9, True), 4, False) and not _reaches((5, 9, True), 5, False)
    assert not _reaches(None, -10**9, True) and not _reaches(None, -10**9, False)


def test_first_of_nothing_and_out_of_range_starts():
    assert _first(0, 3, lambda i: True) == 0
    assert _first(5, -3, lambda i: i >= 2) == 2
    assert _first(5, 99, lambda i: i >= 2) == 2
    assert _first(5, 99, lambda i: False) == 5
    assert _first(5, -3, lambda i: True) == 0


def layout(rng: random.Random, n: int) -> tuple[Summary, dict[int, dict[int, Span]]]:
    """n chunks; channels 1, 2, 3 each in a random subset, their publish times rising."""
    spans: dict[int, dict[int, Span]] = {k: {} for k in range(n)}
    for cid in (1, 2, 3):
        t = rng.randrange(0, 50)
        for k in range(n):
            if rng.random() < 0.7:
                lo = t + rng.randrange(0, 20)
                hi = lo + rng.randrange(0, 20)
                spans[k][cid] = (lo, hi, True)
                t = hi + rng.randrange(0, 3)  # the next chunk may start at this one's end
    chunks = [ChunkInfo(1000 + 10 * k, min((s[0] for s in spans[k].values()), default=0),
                        max((s[1] for s in spans[k].values()), default=0),
                        frozenset(spans[k])) for k in range(n)]
    return Summary({1: "/a", 2: "/b", 3: "/c"}, chunks, 1000), spans


def brute(spans: dict[int, dict[int, Span]], wanted: set[int], lo: int, hi: int) -> set[int]:
    return {k for k, per in spans.items() for cid, s in per.items()
            if cid in wanted and s[1] >= lo and s[0] <= hi}


def test_the_plan_is_every_chunk_a_wanted_span_meets():
    rng = random.Random(7)
    for case in range(400):
        n = rng.randrange(1, 40)
        summary, spans = layout(rng, n)
        wanted = set(rng.sample([1, 2, 3], rng.randrange(1, 4)))
        lo = rng.randrange(-10, 400)
        hi = lo + rng.randrange(0, 200)
        g = rng.randrange(3)
        guesses = [lambda c: False, lambda c: True,
                   lambda c, lo=lo, hi=hi: c.end_ns >= lo and c.start_ns <= hi]
        decoded: list[int] = []

        def decode(k: int, spans=spans, decoded=decoded) -> dict[int, Span]:
            decoded.append(k)
            return spans[k]

        got = plan(summary, wanted, lo, hi, decode, guesses[g])
        assert got == brute(spans, wanted, lo, hi), (case, n, wanted, lo, hi, g)
        per = sum(1 for k in range(n) for cid in wanted if cid in spans[k])
        bound = len(wanted) * 4 * (max(per, 1).bit_length() + 2) + len(got)
        assert len(set(decoded)) <= bound, case


def test_a_plan_decodes_few_chunks_of_a_long_log():
    spans = {k: {1: (10 * k, 10 * k + 9, True)} for k in range(1024)}
    chunks = [ChunkInfo(k, 10 * k, 10 * k + 9, frozenset({1})) for k in range(1024)]
    decoded: list[int] = []

    def decode(k: int) -> dict[int, Span]:
        decoded.append(k)
        return spans[k]

    got = plan(Summary({1: "/a"}, chunks, 0), {1}, 9000, 9015, decode, lambda c: False)
    assert got == {900, 901}
    assert len(set(decoded)) <= 2 * 2 * (1024).bit_length() + 4  # galloping from chunk 0


def test_a_channel_in_no_chunk_and_chunks_that_do_not_say():
    chunks = [ChunkInfo(0, 0, 9, None), ChunkInfo(10, 10, 19, None), ChunkInfo(20, 20, 29, None)]
    spans = [{1: (0, 9, True)}, {2: (10, 19, True)}, {1: (20, 29, True)}]
    s = Summary({}, chunks, 0)
    assert plan(s, {1}, 5, 25, lambda k: spans[k], lambda c: False) == {0, 1, 2}
    assert plan(s, {1}, 21, 25, lambda k: spans[k], lambda c: False) == {2}
    listed = Summary({}, [ChunkInfo(0, 0, 9, frozenset({1}))], 0)
    assert plan(listed, {5}, 0, 99, lambda k: pytest.fail("decoded"), lambda c: True) == set()


def test_each_reason_a_plan_cannot_be_made():
    chunks = [ChunkInfo(k, 0, 0, frozenset({1})) for k in range(3)]
    s = Summary({1: "/a"}, chunks, 0)
    cases = [
        ([{1: (0, 9, True)}, None, {1: (20, 29, True)}], "chunk 1 is damaged"),
        ([{1: (0, 9, True)}, {2: (10, 19, True)}, {1: (20, 29, True)}],
         "chunk 1 lacks channel 1, which the index lists"),
        ([{1: (0, 9, True)}, {1: (8, 19, True)}, {1: (20, 29, True)}],
         "channel 1's times go backwards between chunks"),
        ([{1: (0, 9, True)}, {1: (10, 19, False)}, {1: (20, 29, True)}],
         "channel 1's times go backwards inside a chunk"),
    ]
    for spans, message in cases:
        with pytest.raises(CannotPlan, match=f"^{message}$"):
            plan(s, {1}, 12, 14, lambda k, spans=spans: spans[k], lambda c: False)
    touching = [{1: (0, 9, True)}, {1: (9, 19, True)}, {1: (19, 29, True)}]  # equal is order
    assert plan(s, {1}, 9, 9, lambda k: touching[k], lambda c: False) == {0, 1}


def test_records_of_other_opcodes_in_the_prelude_are_passed_over():
    data = written(metadata=2)
    metas = [p for p, op, _ in records(data) if op == Opcode.METADATA]
    for opcode in (Opcode.METADATA_INDEX, Opcode.DATA_END, 0x7F):  # all above METADATA's
        stray = HEAD.pack(opcode, 3) + b"xyz"
        altered = data[:metas[1]] + stray + data[metas[1]:]
        assert list(prelude_metadata(memoryview(altered), metas[1] + len(stray) + 9)) == [
            "m0", "m1"], opcode


def test_a_metadata_record_whose_map_overruns_it_by_a_byte_ends_the_prelude():
    data = bytearray(written(metadata=3))
    at = [p for p, op, _ in records(bytes(data)) if op == Opcode.METADATA][1]
    length = HEAD.unpack_from(data, at)[1]
    body = at + 9  # name "m1": u32 2 + 2 bytes; the map's byte length; "k"; the value "1"
    struct.pack_into("<I", data, body + 6, struct.unpack_from("<I", data, body + 6)[0] + 1)
    struct.pack_into("<I", data, body + length - 5, 2)  # the value claims 2 bytes, holds 1
    assert prelude_metadata(memoryview(bytes(data)), len(data)) == {"m0": {"k": "0"}}


def test_the_galloping_search_is_exact_everywhere_and_cheap_near_its_start():
    for n in range(1, 34):
        for cut in range(n + 1):
            for start in range(-2, n + 3):
                assert _first(n, start, lambda i, cut=cut: i >= cut) == cut, (n, cut, start)
    for cut, start in [(1000, 1000), (1000, 999), (999, 1000), (3, 1020)]:
        looked: list[int] = []
        _first(1024, start, lambda i, cut=cut, looked=looked: looked.append(i) is None and i >= cut)
        distance = abs(cut - start) + 1
        assert len(looked) <= 2 * distance.bit_length() + 2, (cut, start, looked)
