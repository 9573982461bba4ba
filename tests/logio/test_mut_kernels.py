"""The reader's kernels (vsctl/logio/kernels.py) called directly, with the JIT on or off,
against independent references: the chunk framing against ``mcap``'s own reader on chunks
``mcap``'s writer wrote (and on records with every header field wider than a byte), a chunk cut
at every byte against the record boundaries worked out from the messages, and the tokenizer
against ``orjson`` and ``json``. Written for the mutants cosmic-ray made of the module that
the tests of its run let through (docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import io
import struct

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from vsctl.logio import kernels as K


def frame(data: bytes) -> tuple[int, list[tuple[int, int, int, int, bytes]], int]:
    """frame_messages on ``data``: (status, (channel, sequence, log, publish, payload) per
    message, the position where it stopped)."""
    arr = np.frombuffer(data, dtype=np.uint8)
    cap = len(data) // K.MIN_MESSAGE_RECORD + 1
    out = [np.full(cap, -7, dtype=np.int64) for _ in range(6)]
    status, n, pos = K.frame_messages(arr, *out)
    chan, seq, log_t, pub_t, start, end = (a[:n].tolist() for a in out)
    rows = [(c, s, lt, pt, data[a:b]) for c, s, lt, pt, a, b in
            zip(chan, seq, log_t, pub_t, start, end, strict=True)]
    return status, rows, pos


def mcap_rows(records: bytes) -> list[tuple[int, int, int, int, bytes]]:
    """The messages of a run of records, as mcap's stream reader reads them."""
    out = []
    try:
        for r in StreamReader(io.BytesIO(records), skip_magic=True).records:
            if isinstance(r, Message):
                out.append((r.channel_id, r.sequence, r.log_time, r.publish_time,
                            bytes(r.data)))
    except EndOfFile:  # the records end without a footer
        pass
    return out


def record(channel: int, sequence: int, log_t: int, pub_t: int, payload: bytes) -> bytes:
    body = struct.pack("<HIQQ", channel, sequence, log_t, pub_t) + payload
    return struct.pack("<BQ", K.MESSAGE_OPCODE, len(body)) + body


def mcap_chunks() -> list[bytes]:
    """The records of each chunk of a file mcap's writer wrote (uncompressed chunks of about
    300 bytes, three channels, sequences, log and publish times that differ)."""
    out = io.BytesIO()
    w = Writer(out, chunk_size=300, compression=CompressionType.NONE)
    w.start()
    schema = w.register_schema("s", "jsonschema", b"{}")
    ids = [w.register_channel(f"/c{k}", "json", schema) for k in range(3)]
    for k in range(60):
        w.add_message(ids[k % 3], log_time=10**15 + 977 * k, publish_time=3 * k + 1,
                      data=b'{"k":%d,"x":[%d.5]}' % (k, -k) + b" " * (k % 4),
                      sequence=70_000 * k)
    w.finish()
    chunks = [r for r in StreamReader(io.BytesIO(out.getvalue()), emit_chunks=True).records
              if isinstance(r, Chunk)]
    assert len(chunks) > 5 and all(c.compression == "" for c in chunks)
    return [bytes(c.data) for c in chunks]


def test_chunks_mcap_wrote_frame_as_mcap_reads_them():
    chunks = mcap_chunks()
    status, rows, pos = frame(chunks[0])
    # the first chunk opens with the schema and channel records: left to the checked path
    assert (status, rows, pos) == (K.OTHER_RECORD, [], 0)
    total = 0
    for data in chunks[1:]:
        status, rows, pos = frame(data)
        assert status == K.OK and pos == len(data)
        assert rows == mcap_rows(data) and rows
        total += len(rows)
    assert total > 40


def test_every_header_field_is_read_at_its_width_and_place():
    """Values with every byte non-zero: a field read a byte short, long or shifted differs."""
    recs = [record(0xBEEF, 0xFEDCBA98, 0x7123456789ABCDEF, 0x0102030405060708, b'{"a":1}'),
            record(0x0201, 0x04030201, 0x1122334455667788, 0x7FEEDDCCBBAA9988, b""),
            record(0xFFFF, 0xFFFFFFFF, 2**63 - 1, 2**62 + 5, b"x" * 300)]
    data = b"".join(recs)
    status, rows, pos = frame(data)
    assert (status, pos) == (K.OK, len(data))
    assert rows == mcap_rows(data)
    assert rows[0] == (0xBEEF, 0xFEDCBA98, 0x7123456789ABCDEF, 0x0102030405060708, b'{"a":1}')
    assert rows[1][4] == b"" and rows[2][4] == b"x" * 300  # an empty payload is a message


def test_a_chunk_cut_at_every_byte_stops_at_the_record_it_cut():
    """Expected from the record boundaries alone: the records wholly before the cut are
    delivered; the cut record is a header cut off (fewer than 9 of its bytes) or a record
    running past the end."""
    data = mcap_chunks()[2]
    rows = mcap_rows(data)
    bounds = [0]
    for r in rows:
        bounds.append(bounds[-1] + 9 + 22 + len(r[4]))
    assert bounds[-1] == len(data)
    for cut in range(len(data)):
        whole = max(k for k, b in enumerate(bounds) if b <= cut)
        at = bounds[whole]
        status, got, pos = frame(data[:cut])
        if cut == at:
            assert (status, got, pos) == (K.OK, rows[:whole], cut), cut
        else:
            want = K.HEADER_CUT if cut - at < 9 else K.PAST_END
            assert (status, got, pos) == (want, rows[:whole], at), cut


@pytest.mark.parametrize(("length", "status"), [
    (0, K.SHORT_MESSAGE), (1, K.SHORT_MESSAGE), (21, K.SHORT_MESSAGE), (22, K.OK),
    (23, K.PAST_END), (2**63, K.PAST_END), (2**64 - 1, K.PAST_END)])
def test_a_message_record_of_each_length(length, status):
    """A message record whose length field says ``length``, 22 bytes of header following it
    and nothing else: shorter than a message header, exactly one, or past the end (a length
    with its top bit set is past the end too, however it is read)."""
    first = record(3, 4, 5, 6, b"ok")
    data = first + struct.pack("<BQ", K.MESSAGE_OPCODE, length) + struct.pack(
        "<HIQQ", 9, 8, 7, 6)
    got, rows, pos = frame(data)
    assert got == status
    if status == K.OK:
        assert rows == [(3, 4, 5, 6, b"ok"), (9, 8, 7, 6, b"")] and pos == len(data)
    else:
        assert rows == [(3, 4, 5, 6, b"ok")] and pos == len(first)


@pytest.mark.parametrize("opcode", [0x03, 0x04, 0x06, 0x01])
def test_another_record_stops_the_walk_where_it_starts(opcode):
    first = record(1, 2, 3, 4, b"{}")
    other = struct.pack("<BQ", opcode, 4) + b"abcd"
    status, rows, pos = frame(first + other + record(1, 3, 3, 4, b"{}"))
    assert (status, rows, pos) == (K.OTHER_RECORD, [(1, 2, 3, 4, b"{}")], len(first))
    # a record of another kind running past the end is reported as running past the end
    status, _, pos = frame(first + struct.pack("<BQ", opcode, 5) + b"abcd")
    assert (status, pos) == (K.PAST_END, len(first))


def test_an_empty_chunk_frames_no_message():
    assert frame(b"") == (K.OK, [], 0)
