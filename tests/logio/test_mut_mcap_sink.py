"""The MCAP sink (:mod:`vsctl.logio.mcap_sink`) on its own, against the ``mcap`` package's
readers and a walk over the file's bytes written here: every record in the data section and
the summary, the data section's CRC (the mcap stream reader checks it), every chunk's CRC, its
message index records entry by entry against the decompressed chunk, the chunk, attachment and
metadata indexes against the records they point at, the summary offsets against their groups
and the footer's summary CRC computed with ``zlib``. Written for the mutants cosmic-ray made of
the module that the tests of its run let through (docs/testing.md, "Mutation testing with
cosmic-ray")."""

from __future__ import annotations

import io
import struct
import zlib
from typing import Any

import numpy as np
import orjson
import pytest
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader

from tests.logio.per_message import add_message
from vsctl.logio.mcap_sink import MAGIC, McapSink

OPCODE = {Header: 0x01, Schema: 0x03, Channel: 0x04, Message: 0x05, Chunk: 0x06,
          MessageIndex: 0x07, ChunkIndex: 0x08, Attachment: 0x09, AttachmentIndex: 0x0A,
          Statistics: 0x0B, Metadata: 0x0C, MetadataIndex: 0x0D, SummaryOffset: 0x0E,
          DataEnd: 0x0F, Footer: 0x02}
MessageTuple = tuple[int, int, bytes, int, int]  # channel, log time, data, publish, sequence


def walk(data: bytes, start: int = len(MAGIC)) -> list[tuple[int, int, int, bytes]]:
    """The records of ``data`` from ``start`` to the footer: (offset, opcode, length, body)."""
    out, pos = [], start
    while pos < len(data) - len(MAGIC):
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, length, data[pos + 9:pos + 9 + length]))
        pos += 9 + length
        if op == 0x02:
            break
    assert data[pos:] == MAGIC
    return out


def record_at(data: bytes, offset: int) -> Any:
    """The record at ``offset``, read by the mcap package's stream reader."""
    return next(iter(StreamReader(io.BytesIO(data[offset:]), skip_magic=True,
                                  emit_chunks=True).records))


def packed(messages: list[MessageTuple]) -> tuple[bytes, np.ndarray, np.ndarray, np.ndarray]:
    """Message records written out here (log time = publish time), for add_packed."""
    parts, offsets, pos = [], [], 0
    for cid, log, body, _, seq in messages:
        rec = struct.pack("<BQHIQQ", 0x05, 22 + len(body), cid, seq, log, log) + body
        parts.append(rec)
        offsets.append(pos)
        pos += len(rec)
    return (b"".join(parts), np.array([m[0] for m in messages], dtype=np.int64),
            np.array([m[1] for m in messages], dtype=np.int64),
            np.array(offsets, dtype=np.int64))


def check(data: bytes, chunks: list[list[MessageTuple]], *, schemas: list[Schema],
          channels: list[Channel], metadata: list[Metadata], attachments: list[Attachment],
          library: str = "lib 1", profile: str = "") -> None:
    """Every record of ``data`` against what was written: the chunks' messages in order."""
    # the whole stream through the mcap package, every CRC checked (chunks, data section)
    stream = list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    assert stream[0] == Header(profile=profile, library=library)
    messages = [r for r in stream if isinstance(r, Message)]
    flat = [m for c in chunks for m in c]
    assert [(m.channel_id, m.log_time, m.data, m.publish_time, m.sequence) for m in messages
            ] == flat
    records = walk(data)
    data_end = next(i for i, r in enumerate(records) if r[1] == 0x0F)
    assert struct.unpack("<I", records[data_end][3]) == (zlib.crc32(data[:records[data_end][0]]),)
    # the data section: header, the structure in the order written, then chunks each followed
    # by its message indexes
    data_section = [record_at(data, r[0]) for r in records[:data_end]]
    assert [r for r in data_section if isinstance(r, Schema)] == schemas
    assert [r for r in data_section if isinstance(r, Channel)] == channels
    assert [r for r in data_section if isinstance(r, Metadata)] == metadata
    assert [r for r in data_section if isinstance(r, Attachment)] == attachments
    got_chunks: list[tuple[int, Chunk]] = [(r[0], data_section[i]) for i, r in
                                           enumerate(records[:data_end]) if r[1] == 0x06]
    assert len(got_chunks) == len(chunks)
    summary_start, summary_offset_start, summary_crc = struct.unpack("<QQI", records[-1][3])
    assert records[-1][1] == 0x02 and records[data_end + 1][0] == summary_start
    summary = walk(data, summary_start)[:-1]
    assert zlib.crc32(data[summary_start:records[-1][0] + 9 + 16]) == summary_crc
    recs = [record_at(data, r[0]) for r in summary]
    # summary offsets: one per non-empty group, each spanning exactly its group's records
    offsets = [r for r in recs if isinstance(r, SummaryOffset)]
    assert summary[len(recs) - len(offsets)][0] == summary_offset_start
    groups: dict[int, list[int]] = {}
    for (pos, op, length, _), r in zip(summary, recs, strict=True):
        if not isinstance(r, SummaryOffset):
            groups.setdefault(op, []).append(pos)
            groups.setdefault(-op, []).append(pos + 9 + length)
    assert [(o.group_opcode, o.group_start, o.group_length) for o in offsets] == [
        (op, groups[op][0], groups[-op][-1] - groups[op][0]) for op in groups if op > 0]
    assert [r for r in recs if isinstance(r, Schema)] == schemas
    assert [r for r in recs if isinstance(r, Channel)] == channels
    (stats,) = [r for r in recs if isinstance(r, Statistics)]
    counts: dict[int, int] = {}
    for m in flat:
        counts[m[0]] = counts.get(m[0], 0) + 1
    times = [m[1] for m in flat] or [0]
    assert stats == Statistics(
        message_count=len(flat), schema_count=len(schemas), channel_count=len(channels),
        attachment_count=len(attachments), metadata_count=len(metadata),
        chunk_count=len(chunks), message_start_time=min(times), message_end_time=max(times),
        channel_message_counts=counts)
    # chunk indexes against the chunks and their message indexes
    indexes = [r for r in recs if isinstance(r, ChunkIndex)]
    assert len(indexes) == len(chunks)
    for (start, chunk), index, want in zip(got_chunks, indexes, chunks, strict=True):
        raw = zstandard.ZstdDecompressor().decompress(chunk.data,
                                                      max_output_size=chunk.uncompressed_size)
        assert chunk.compression == "zstd" and len(raw) == chunk.uncompressed_size
        assert zlib.crc32(raw) == chunk.uncompressed_crc
        # zstd at level 1 (the level the module documents, measured by benchmarks/speed.py)
        assert chunk.data == zstandard.ZstdCompressor(level=1).compress(raw)
        lo, hi = min(m[1] for m in want), max(m[1] for m in want)
        assert (chunk.message_start_time, chunk.message_end_time) == (lo, hi)
        i = next(k for k, r in enumerate(records) if r[0] == start)
        chunk_length = 9 + records[i][2]
        mi = []  # the chunk's message index records, as they follow it
        for pos, op, length, _ in records[i + 1:]:
            if op != 0x07:
                break
            mi.append((pos, length, record_at(data, pos)))
        cids = list(dict.fromkeys(m[0] for m in want))  # in order of first appearance
        assert [r.channel_id for _, _, r in mi] == cids
        at = {}
        pos = 0
        while pos < len(raw):
            op, length = struct.unpack_from("<BQ", raw, pos)
            assert op == 0x05
            at[pos] = Message.read(ReadDataStream(io.BytesIO(raw[pos + 9:pos + 9 + length])),
                                   length)
            pos += 9 + length
        for _, _, r in mi:
            entries = [(m.log_time, off) for off, m in at.items() if m.channel_id == r.channel_id]
            assert r.records == entries
        assert index == ChunkIndex(
            message_start_time=lo, message_end_time=hi, chunk_start_offset=start,
            chunk_length=chunk_length,
            message_index_offsets={r.channel_id: pos for pos, _, r in mi},
            message_index_length=sum(9 + length for _, length, _ in mi), compression="zstd",
            compressed_size=len(chunk.data), uncompressed_size=len(raw))
    # attachment and metadata indexes point at their records
    att = [r for r in recs if isinstance(r, AttachmentIndex)]
    assert len(att) == len(attachments)
    for index, a in zip(att, attachments, strict=True):
        (pos, _, length, _), = [r for r in records if r[0] == index.offset]
        assert record_at(data, index.offset) == a and index.length == 9 + length
        assert (index.create_time, index.log_time, index.data_size, index.name,
                index.media_type) == (a.create_time, a.log_time, len(a.data), a.name,
                                      a.media_type)
    meta = [r for r in recs if isinstance(r, MetadataIndex)]
    assert len(meta) == len(metadata)
    for index, m in zip(meta, metadata, strict=True):
        (pos, _, length, _), = [r for r in records if r[0] == index.offset]
        assert record_at(data, index.offset) == m and index.length == 9 + length
        assert index.name == m.name
    # and the library's seeking reader agrees
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    assert [(m.channel_id, m.log_time, m.data, m.publish_time, m.sequence) for _, _, m in
            reader.iter_messages(log_time_order=False)] == flat
    assert list(reader.iter_metadata()) == metadata
    assert list(reader.iter_attachments()) == attachments



def structure(sink: McapSink) -> dict[str, list[Any]]:
    """Two schemas, three channels (one without schema), two metadata records and an
    attachment, as a trial's header writes them."""
    schemas = [Schema(id=1, name="a", encoding="jsonschema", data=b'{"type":"object"}'),
               Schema(id=2, name="b é", encoding="jsonschema", data=b"{}")]
    for s in schemas:
        assert sink.register_schema(s.name, s.encoding, s.data) == s.id
    channels = [Channel(id=0, topic="/x", message_encoding="json", schema_id=1, metadata={}),
                Channel(id=1, topic="/y", message_encoding="json", schema_id=2, metadata={}),
                Channel(id=2, topic="/z", message_encoding="cbor", schema_id=1, metadata={})]
    for c in channels:
        assert sink.register_channel(c.topic, c.message_encoding, c.schema_id) == c.id
    metadata = [Metadata(name="vsctl.trial", metadata={"k": "v", "n": "1"}),
                Metadata(name="vsctl.truth", metadata={})]
    attachments = [Attachment(create_time=7, log_time=9, name="rig.toml",
                              media_type="application/toml", data=b"x = 1\n")]
    sink.add_metadata(metadata[0].name, metadata[0].metadata)
    a = attachments[0]
    sink.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
    sink.add_metadata(metadata[1].name, metadata[1].metadata)
    return {"schemas": schemas, "channels": channels, "metadata": metadata,
            "attachments": attachments}


T = 1_765_000_000_000_000_000


def test_messages_one_by_one_out_of_order_in_three_chunks():
    buf = io.BytesIO()
    sink = McapSink(buf, profile="", library="lib 1")
    header = structure(sink)
    chunks: list[list[MessageTuple]] = [
        [(1, T + 50, b'{"a":1}', T + 50, 0), (0, T + 20, b"{}", T + 20, 0),
         (1, T + 90, b'{"b":[1,2]}', T + 90, 1), (0, T + 10, b'{"c":"\xc3\xa9"}', T + 11, 7)],
        [(2, T + 5, b"\x01\x02", T + 5, 3)],  # a chunk earlier than the first
        [(0, T + 300, b"[]", T + 300, 8), (2, T + 400, b"{}", T + 390, 4),
         (0, T + 200, b"1", T + 200, 9)]]
    for chunk in chunks:
        for m in chunk:
            add_message(sink, *m)
        sink.flush()
        sink.flush()  # an empty chunk is not written
    sink.finish()
    check(buf.getvalue(), chunks, **header)


def test_packed_records_and_single_messages_mixed_in_one_chunk():
    """A channel's index entries from single messages and packed blocks, interleaved."""
    buf = io.BytesIO()
    sink = McapSink(buf, profile="p", library="lib 2")
    header = structure(sink)
    first = [(0, T + 3, b"{}", T + 3, 0), (2, T + 1, b"[1]", T + 1, 0)]
    block = [(1, T + 4, b'{"q":[0.5]}', T + 4, 0), (0, T + 2, b"{}", T + 2, 1),
             (1, T + 8, b"{}", T + 8, 1), (2, T + 6, b"2", T + 6, 1)]
    last = [(0, T + 9, b"3", T + 9, 2)]
    second = [(2, T + 20, b"{}", T + 20, 2), (0, T + 30, b"{}", T + 30, 3)]
    for m in first:
        add_message(sink, *m)
    sink.add_packed(*packed(block))
    sink.add_packed(*packed([]))  # nothing
    for m in last:
        add_message(sink, *m)
    sink.flush()
    sink.add_packed(*packed(second))  # a chunk of packed records only
    sink.finish()
    check(buf.getvalue(), [first + block + last, second], library="lib 2", profile="p",
          **header)


def test_a_packed_block_first_then_a_message_earlier_than_it():
    buf = io.BytesIO()
    sink = McapSink(buf, profile="", library="lib 1")
    header = structure(sink)
    block = [(2, T + 40, b"{}", T + 40, 0), (2, T + 30, b"{}", T + 30, 1),
             (1, T + 50, b"{}", T + 50, 0)]
    sink.add_packed(*packed(block))
    add_message(sink, 0, T + 10, b"{}", T + 10, 0)
    add_message(sink, 0, T + 60, b"{}", T + 60, 1)
    sink.flush()
    block2 = [(1, T + 70, b"{}", T + 70, 1)]
    sink.add_packed(*packed(block2))
    sink.finish()
    check(buf.getvalue(), [[*block, (0, T + 10, b"{}", T + 10, 0), (0, T + 60, b"{}", T + 60, 1)],
                           block2], **header)


def test_a_file_without_messages():
    buf = io.BytesIO()
    sink = McapSink(buf, profile="", library="lib 1")
    header = structure(sink)
    sink.finish()
    check(buf.getvalue(), [], **header)
    buf = io.BytesIO()
    McapSink(buf, profile="", library="lib 1").finish()
    check(buf.getvalue(), [], schemas=[], channels=[], metadata=[], attachments=[])


def test_a_chunk_of_a_trials_size():
    """2000 messages of 100 ms of a trial in one chunk (large enough that zstd's levels give
    different bytes), one channel's entries packed and the other's one by one."""
    rng = np.random.default_rng(5)
    buf = io.BytesIO()
    sink = McapSink(buf, profile="", library="lib 1")
    header = structure(sink)
    msgs = [(i % 2, T + 50_000 * i, orjson.dumps(
        {"tick": i, "t": i / 1000, "q": rng.uniform(-3, 3, 2).tolist()}), T + 50_000 * i, i // 2)
        for i in range(2000)]
    for m in msgs[:1000]:
        add_message(sink, *m)
    sink.add_packed(*packed(msgs[1000:]))
    sink.finish()
    check(buf.getvalue(), [msgs], **header)


def test_the_header_fields_are_keywords():
    """``McapSink(stream, profile=…, library=…)``: the two strings cannot be swapped by
    position."""
    with pytest.raises(TypeError):
        McapSink(io.BytesIO(), "", "lib 1")  # type: ignore[misc]


def message_indexes(data: bytes) -> list[list[tuple[int, int, int]]]:
    """Per chunk of ``data``, its messages as (channel, log time, offset in the decompressed
    chunk), taken from the records themselves, after checking that the chunk's Message Index
    records (which mcap's readers do not use) hold exactly these entries, channel by channel
    in order of first appearance, and that the chunk index points at them."""
    records = walk(data)
    summary_start = struct.unpack("<QQI", records[-1][3])[0]
    indexes = [r for r in (record_at(data, p[0]) for p in walk(data, summary_start)[:-1])
               if isinstance(r, ChunkIndex)]
    out = []
    chunk_at = [i for i, r in enumerate(records) if r[1] == 0x06]
    assert len(chunk_at) == len(indexes)
    for i, index in zip(chunk_at, indexes, strict=True):
        chunk = record_at(data, records[i][0])
        raw = zstandard.ZstdDecompressor().decompress(chunk.data,
                                                      max_output_size=chunk.uncompressed_size)
        found, pos = [], 0
        while pos < len(raw):
            op, length = struct.unpack_from("<BQ", raw, pos)
            cid, _, log = struct.unpack_from("<HIQ", raw, pos + 9)
            assert op == 0x05
            found.append((cid, log, pos))
            pos += 9 + length
        mi = []
        for pos, op, _, _ in records[i + 1:]:
            if op != 0x07:
                break
            mi.append((pos, record_at(data, pos)))
        assert [r.channel_id for _, r in mi] == list(dict.fromkeys(c for c, _, _ in found))
        for _, r in mi:
            assert r.records == [(log, off) for c, log, off in found if c == r.channel_id]
        assert index.chunk_start_offset == records[i][0]
        assert index.message_index_offsets == {r.channel_id: pos for pos, r in mi}
        out.append(found)
    return out
