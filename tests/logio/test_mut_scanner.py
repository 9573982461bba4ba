"""The record scanner (:mod:`vsctl.logio.scanner`) against the ``mcap`` library: files the
library wrote — several chunks, two channels, unequal times, attachments, metadata, CRCs over
the data section — read by the scanner and by ``mcap``'s own reader, message by message; then
each check the scanner makes, at its edge (a cut at every byte of a record's header, a CRC one
off, a count one off). Written for the survivors of a mutation run (docs/testing.md)."""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from vsctl.errors import LogError
from vsctl.logio.chunks import ChunkDamage, part_of
from vsctl.logio.index import ChunkPlan
from vsctl.logio.scanner import RawChannel, ScanResult, count_read, finish, scan_records

HEAD = struct.Struct("<BQ")
MAGIC = b"\x89MCAP0\r\n"
# (topic, log time, publish time, sequence, payload): two channels, times apart on purpose
MESSAGES = [("/a" if i % 3 else "/b", 1_000 + 7 * i, 2_000 + 5 * i, 40 - i,
             b'{"i": %d, "pad": "%s"}' % (i, b"x" * (i % 5))) for i in range(30)]


def written(*, chunked: bool = True, chunk_size: int = 200, data_crc: bool = False,
            extras: bool = True) -> bytes:
    """MESSAGES as the mcap library writes them (small chunks: several of them)."""
    f = io.BytesIO()
    w = Writer(f, chunk_size=chunk_size, compression=CompressionType.NONE,
               use_chunking=chunked, enable_data_crcs=data_crc)
    w.start(profile="", library="test-writer")
    sid = w.register_schema("s", "jsonschema", b'{"type": "object"}')
    ids = {t: w.register_channel(t, "json", sid) for t in ("/a", "/b")}
    for topic, log_time, publish_time, seq, data in MESSAGES:
        w.add_message(ids[topic], log_time=log_time, data=data, publish_time=publish_time,
                      sequence=seq)
    if extras:
        w.add_attachment(5, 6, "notes.txt", "text/plain", b"attached bytes")
        w.add_metadata("trial", {"format": "x", "k": "v"})
    w.finish()
    return f.getvalue()


def scanned(data: bytes, topics: set[str] | None = None,
            plan: ChunkPlan | None = None) -> ScanResult:
    return scan_records(Path("t.mcap"), memoryview(data), len(data), topics, plan)


def by_mcap(data: bytes) -> dict[str, list[tuple[int, int, int, bytes]]]:
    """Every message, per topic, as mcap's own reader gives it."""
    out: dict[str, list[tuple[int, int, int, bytes]]] = {}
    for _, channel, m in make_reader(io.BytesIO(data)).iter_messages(log_time_order=False):
        out.setdefault(channel.topic, []).append(
            (m.log_time, m.publish_time, m.sequence, bytes(m.data)))
    return out


def rows(ch: RawChannel) -> list[tuple[int, int, int, bytes]]:
    return list(zip(ch.log_time.tolist(), ch.publish_time.tolist(), ch.sequence.tolist(),
                    ch.data, strict=True))


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(start, opcode, body length) of every top-level record."""
    pos, out = 8, []
    while pos + 9 <= len(data):
        op, length = HEAD.unpack_from(data, pos)
        out.append((pos, op, length))
        pos += 9 + length
    return out


def where(data: bytes, opcode: int, nth: int = 0) -> tuple[int, int]:
    found = [(p, n) for p, op, n in records(data) if op == opcode]
    return found[nth]


def resealed(data: bytes) -> bytes:
    """The footer's summary CRC recomputed after a change inside the summary."""
    at, _ = where(data, Opcode.FOOTER)
    start = struct.unpack_from("<Q", data, at + 9)[0]
    crc = zlib.crc32(data[start:at + 9 + 16])
    return data[:at + 9 + 16] + struct.pack("<I", crc) + data[at + 9 + 20:]


@pytest.mark.parametrize("chunked", [True, False], ids=["chunks", "no-chunks"])
def test_every_message_reads_as_mcaps_reader_reads_it(chunked):
    data = written(chunked=chunked)
    if chunked:
        assert sum(op == Opcode.CHUNK for _, op, _ in records(data)) >= 4
    raw = scanned(data)
    q = raw.quality
    assert q.complete and q.problems == [] and q.crc_failures == [] and q.stopped_at is None
    assert q.footer and q.chunks_read == q.chunks_expected == (
        sum(op == Opcode.CHUNK for _, op, _ in records(data)))
    got = {ch.topic: rows(ch) for ch in raw.channels.values()}
    assert got == by_mcap(data)
    for ch in raw.channels.values():
        assert (ch.schema_name, ch.message_encoding, ch.schema_encoding, ch.schema_data) == (
            "s", "json", "jsonschema", b'{"type": "object"}')
        assert [ch.payload(i) for i in range(len(ch))] == ch.data
    assert raw.header is not None and raw.header.library == "test-writer"
    assert raw.attachments == {"notes.txt": b"attached bytes"}
    assert raw.metadata == {"trial": {"format": "x", "k": "v"}}
    assert q.messages_read == len(MESSAGES)
    times = [m[1] for m in MESSAGES]  # the first is on /b, the last on /a
    assert q.seconds_read == (max(times) - min(times)) / 1e9
    assert raw.quality.complete and raw.quality.damage() is None


def test_only_the_topics_asked_for_are_kept():
    raw = scanned(written(), topics={"/b"})
    chans = {ch.topic: ch for ch in raw.channels.values()}
    assert len(chans["/a"]) == 0
    assert rows(chans["/b"]) == by_mcap(written())["/b"]
    assert raw.quality.messages_read == len(by_mcap(written())["/b"])
    assert raw.quality.problems == []  # the summary's counts of /a are not held against it


def test_finish_joins_parts_of_shared_chunks_into_one_buffer():
    one, two = b"AAAA" + b"bb", b"cccDD"
    a = RawChannel("/a", "s", "json", "", b"")
    b = RawChannel("/b", "s", "json", "", b"")
    a.parts = [part_of(one, [(1, 2, 3, 0, 4)]), part_of(two, [(5, 6, 7, 3, 5)])]
    b.parts = [part_of(one, [(8, 9, 10, 4, 6)]), part_of(two, [(11, 12, 13, 0, 3)])]
    empty = RawChannel("/e", "s", "json", "", b"")
    finish([a, b, empty])
    assert a.buffer is b.buffer and a.buffer == one + two
    assert a.data == [b"AAAA", b"DD"] and b.data == [b"bb", b"ccc"]
    assert a.log_time.tolist() == [1, 5] and a.publish_time.tolist() == [2, 6]
    assert a.sequence.tolist() == [3, 7] and b.sequence.tolist() == [10, 13]
    assert a.parts == [] and len(empty) == 0 and empty.buffer == b""
    a.keep(np.array([1], dtype=np.int64))
    assert a.data == [b"DD"] and a.log_time.tolist() == [5] and a.publish_time.tolist() == [6]
    assert a.sequence.tolist() == [7]
    b.keep(slice(0, 1))
    assert b.data == [b"bb"]


def test_count_read_over_channels_with_and_without_messages():
    out = ScanResult()
    out.channels = {1: RawChannel("/a", "", "", "", b""), 2: RawChannel("/b", "", "", "", b"")}
    count_read(out)
    assert out.quality.messages_read == 0 and out.quality.seconds_read is None
    out.channels[1].log_time = np.array([3 * 10**9, 5 * 10**9], dtype=np.int64)
    out.channels[1].start = np.zeros(2, dtype=np.int64)
    out.channels[2].log_time = np.array([4 * 10**9, 9 * 10**9 + 10**8, 6 * 10**9],
                                        dtype=np.int64)
    out.channels[2].start = np.zeros(3, dtype=np.int64)
    count_read(out)
    assert out.quality.messages_read == 5 and out.quality.seconds_read == 6.1


def test_a_cut_at_every_byte_of_a_record_is_told_by_what_was_cut():
    data = written(extras=False)
    for pos, op, length in records(data):
        if op == Opcode.FOOTER or pos == 8:
            continue
        for cut in range(pos, pos + 9 + min(length, 3) + 1):
            q = scanned(data[:cut]).quality
            assert not q.complete and not q.footer
            if cut == pos:
                assert q.stopped_at is None, cut
                assert q.damage() == "the file ends early (no footer)"
            elif cut < pos + 9:
                assert q.stopped_at == f"byte {pos} (a record header cut short by the end " \
                                       "of the file)", cut
            elif length > 0 or cut > pos + 9:
                assert q.stopped_at == f"byte {pos} (a record runs past the end of the " \
                                       "file)", cut


def test_not_an_mcap_file():
    data = written()
    with pytest.raises(LogError, match=r"t\.mcap: not an MCAP file \(no MCAP magic"):
        scanned(b"\x89MCAP1\r\n" + data[8:])
    with pytest.raises(LogError, match=r"^t\.mcap: not an MCAP file$"):
        scanned(MAGIC)


def test_the_data_section_crc_is_checked_to_the_byte():
    data = written(data_crc=True)
    at, _ = where(data, Opcode.DATA_END)
    (crc,) = struct.unpack_from("<I", data, at + 9)
    assert crc == zlib.crc32(data[:at]) != 0
    assert scanned(data).quality.crc_failures == []
    for wrong in (crc ^ 1, crc - 1 if crc else 1):
        bad = data[:at + 9] + struct.pack("<I", wrong) + data[at + 13:]
        q = scanned(bad).quality
        assert q.crc_failures == ["the data section fails its CRC"] and not q.complete
    zero = data[:at + 9] + struct.pack("<I", 0) + data[at + 13:]
    assert scanned(zero).quality.complete  # 0: no CRC written


def test_an_attachment_is_checked_against_its_crc():
    data = written()
    at, length = where(data, Opcode.ATTACHMENT)
    i = data.index(b"attached bytes", at)
    bad = data[:i] + b"A" + data[i + 1:]
    raw = scanned(bad)
    assert raw.quality.crc_failures == [f"attachment at byte {at} fails its CRC"]
    assert raw.attachments == {}
    end = at + 9 + length
    (crc,) = struct.unpack_from("<I", data, end - 4)
    for wrong in ((crc - 1) % 2**32, (crc + 1) % 2**32):  # the bytes intact, the CRC one off
        q = scanned(data[:end - 4] + struct.pack("<I", wrong) + data[end:]).quality
        assert q.crc_failures == [f"attachment at byte {at} fails its CRC"]
    unchecked = bad[:end - 4] + b"\x00" * 4 + bad[end:]
    raw = scanned(unchecked)
    assert raw.quality.crc_failures == [] and raw.attachments == {"notes.txt": b"Attached bytes"}


def test_a_summary_crc_one_off_drops_the_summary():
    data = bytearray(written())
    # the summary's statistics, channel and schema altered: not held against the data
    at, _ = where(bytes(data), Opcode.STATISTICS)
    struct.pack_into("<I", data, at + 9 + 22, 99)  # chunk count
    ch, length = where(bytes(data), Opcode.CHANNEL, nth=0)
    data[ch:ch + 9 + length] = data[ch:ch + 9 + length].replace(b"/a", b"/c")
    sc, length = where(bytes(data), Opcode.SCHEMA, nth=0)
    data[sc:sc + 9 + length] = data[sc:sc + 9 + length].replace(b'"object"', b'"thing!"')
    sealed = resealed(bytes(data))
    assert len(scanned(sealed).quality.problems) == 3
    foot, _ = where(sealed, Opcode.FOOTER)
    (crc,) = struct.unpack_from("<I", sealed, foot + 9 + 16)
    chunks = sum(op == Opcode.CHUNK for _, op, _ in records(sealed))
    for wrong in (crc ^ 1, (crc + 1) % 2**32):
        bad = sealed[:foot + 9 + 16] + struct.pack("<I", wrong) + sealed[foot + 9 + 20:]
        q = scanned(bad).quality
        assert q.crc_failures == ["the summary section fails its CRC"] and q.problems == []
        # nor its chunk indexes: the chunks the data section holds are what there is
        assert q.chunks_expected is None and q.chunks_read == chunks and not q.complete
        assert q.chunks_phrase() == f"recovered {chunks} chunks (total unknown)"
    data = written()
    foot, _ = where(data, Opcode.FOOTER)
    zero = data[:foot + 9 + 16] + struct.pack("<I", 0) + data[foot + 9 + 20:]
    assert scanned(zero).quality.complete  # a CRC of 0: the writer wrote none


def test_a_summary_start_past_the_footer_fails_the_crc():
    data = bytearray(written())
    foot, _ = where(bytes(data), Opcode.FOOTER)
    struct.pack_into("<Q", data, foot + 9, foot + 1)
    assert scanned(bytes(data)).quality.crc_failures == ["the summary section fails its CRC"]


def test_a_summary_start_at_the_footer_is_checked_over_the_footer_alone():
    data = bytearray(written())
    foot, _ = where(bytes(data), Opcode.FOOTER)
    struct.pack_into("<Q", data, foot + 9, foot)
    struct.pack_into("<I", data, foot + 9 + 16, zlib.crc32(bytes(data[foot:foot + 9 + 16])))
    assert scanned(bytes(data)).quality.crc_failures == []


def test_a_count_one_off_in_the_summary_is_told_per_channel():
    data = bytearray(written())
    at, _ = where(bytes(data), Opcode.STATISTICS)
    raw = scanned(bytes(data))
    ids = {ch.topic: cid for cid, ch in raw.channels.items()}
    # statistics: message count u64, schema u16, channel u32, attachment u32, metadata u32,
    # chunk u32, start u64, end u64, then the map's byte length u32 and (u16 id, u64 count)s
    pos = at + 9 + 8 + 2 + 4 + 4 + 4 + 4 + 8 + 8 + 4
    counts = {}
    while pos < at + 9 + HEAD.unpack_from(data, at)[1]:
        cid, n = struct.unpack_from("<HQ", data, pos)
        counts[cid] = (pos, n)
        pos += 10
    p, n = counts[ids["/b"]]
    for k in (n - 1, n + 1):
        struct.pack_into("<Q", data, p + 2, k)
        q = scanned(resealed(bytes(data))).quality
        assert q.problems == [f"channel /b: read {n} messages, the summary counts {k}"]


def test_a_summary_schema_unlike_the_data_sections_is_reported():
    data = written()
    at, length = where(data, Opcode.SCHEMA, nth=0)
    body = data[at:at + 9 + length].replace(b'"object"', b'"thing!"')
    q = scanned(resealed(data[:at] + body + data[at + 9 + length:])).quality
    assert q.problems == ["schema 1 (s) differs between the data section and the summary"]


@pytest.mark.parametrize("other", [b"jzon", b"jaon"])  # sorting after json and before it
def test_a_summary_channel_of_other_encoding_is_reported(other):
    data = written()
    at, length = where(data, Opcode.CHANNEL, nth=0)  # the summary's copy of /a
    body = data[at:at + 9 + length].replace(b"json", other)
    q = scanned(resealed(data[:at] + body + data[at + 9 + length:])).quality
    assert q.problems == ["channel 1 (/a) differs between the data section and the summary"]


@pytest.mark.parametrize("extra", [1, 2])
def test_bytes_after_the_closing_magic_are_counted(extra):
    data = written()
    q = scanned(data + b"\x00" * extra).quality
    assert q.problems == [f"{extra} byte{'s' if extra != 1 else ''} after the closing magic "
                          f"(from byte {len(data)}), where the file should end"]


def test_a_chunk_failing_its_crc_is_a_crc_failure_and_others_problems():
    data = written()
    at, length = where(data, Opcode.CHUNK, nth=1)
    body = bytearray(data[at + 9:at + 9 + length])
    body[-5] ^= 0x20  # a payload byte of the uncompressed records
    q = scanned(data[:at + 9] + bytes(body) + data[at + 9 + length:]).quality
    assert len(q.crc_failures) == 1 and q.crc_failures[0].startswith(f"chunk at byte {at} ")
    assert q.problems == [] and q.chunks_read == q.chunks_expected - 1


def test_a_garbled_schema_record_is_named():
    data = written()
    at, _ = where(data, Opcode.SCHEMA)
    bad = bytearray(data)
    struct.pack_into("<I", bad, at + 9 + 2, 10**6)  # the name's length, past the record
    q = scanned(bytes(bad)).quality
    assert q.problems[0].startswith(f"an unreadable schema record at byte {at} (")


def test_a_chunk_plan_skips_reads_and_merges():
    data = written()
    chunks = [p for p, op, _ in records(data) if op == Opcode.CHUNK]
    whole = scanned(data)
    ids = {ch.topic: cid for cid, ch in whole.channels.items()}
    # read nothing: every chunk skipped
    raw = scanned(data, plan=ChunkPlan(set(), {}, set(), note="why"))
    q = raw.quality
    assert q.chunks_skipped == len(chunks) and q.chunks_read == 0 and q.messages_read == 0
    # no chunk read, so no channel record either: the summary's channels, without messages
    assert q.selection_note == "why" and q.problems == []
    assert sorted((ch.topic, len(ch)) for ch in raw.channels.values()) == [("/a", 0), ("/b", 0)]
    # the first chunk read, the second handed over decoded (its /a part only wanted), the
    # third handed over as damaged
    first = scanned(data[:chunks[1]])  # the first chunk's messages, read whole
    a_first = rows(next(c for c in first.channels.values() if c.topic == "/a"))
    p1 = part_of(b"PAYLOADpayload", [(1, 2, 3, 0, 7)])
    p2 = part_of(b"PAYLOADpayload", [(4, 5, 6, 7, 14)])
    plan = ChunkPlan({chunks[0]}, {chunks[1]: {ids["/a"]: [p1], ids["/b"]: [p2]},
                                   chunks[2]: ChunkDamage("is broken")}, {ids["/a"]})
    raw = scanned(data, topics={"/a"}, plan=plan)
    q = raw.quality
    a = next(c for c in raw.channels.values() if c.topic == "/a")
    assert rows(a) == [*a_first, (1, 2, 3, b"PAYLOAD")]
    assert q.chunks_read == 2 and q.chunks_skipped == len(chunks) - 3
    assert q.problems[0] == f"chunk at byte {chunks[2]} is broken"
    # /a is counted but not all its chunks were read: its count is told
    assert any(p.startswith("channel /a: read ") for p in q.problems)


def test_a_decoded_chunk_with_a_message_on_an_unknown_channel_is_damage():
    data = written()
    chunks = [p for p, op, _ in records(data) if op == Opcode.CHUNK]
    p = part_of(b"xy", [(1, 2, 3, 0, 2)])
    plan = ChunkPlan(set(), {chunks[0]: {77: [p]}, chunks[1]: {78: []}}, set())
    q = scanned(data, plan=plan).quality
    assert q.problems[0] == f"chunk at byte {chunks[0]} has a message on unknown channel 77"
    assert not any("unknown channel 78" in p for p in q.problems)
    assert q.chunks_read == 1
