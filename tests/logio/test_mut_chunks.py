"""Chunk decoding (vsctl/logio/chunks.py) at the edges its other tests do not stand on: the
size limit, compression names sorting either side of the known ones, a chunk of no records, a
checksum off in either direction, a message with an empty payload, records of opcodes above
the ones chunks may hold, schema and channel records damaged each way ``mcap``'s parser can
fail, and a chunk of message records framed by the kernel alone. Built byte by byte from the
MCAP specification; written for the mutants cosmic-ray made of the module that the tests of its
run let through (docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import struct
import zlib

import pytest

from vsctl.logio import chunks as C
from vsctl.logio.chunks import ChunkDamage, Part, chunk_payload, read_chunk

from .test_cov_chunks import TWO, chunk, message


def decode(records: bytes, compiled: bool) -> tuple[int, dict[int, list[Part]]]:
    channels: dict[int, list[Part]] = {1: [], 2: []}
    kept = read_chunk(chunk(records), None, channels, lambda s: None, lambda c: None, compiled)
    return kept, channels


def test_a_chunk_claiming_more_than_one_gib_is_damage():
    with pytest.raises(ChunkDamage, match="claims 1073741825 bytes decompressed"):
        chunk_payload(chunk(TWO, size=2**30 + 1, crc=False))


@pytest.mark.parametrize("name", ["zz", "zstd2", "lz", "lz5", "a", "LZ4", "ZSTD"])
def test_compression_names_near_the_known_ones_are_unknown(name):
    with pytest.raises(ChunkDamage, match=f"has unknown compression '{name}'"):
        chunk_payload(chunk(TWO, name))


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "kernel"])
def test_a_chunk_of_no_records_holds_no_message(compiled):
    assert chunk_payload(chunk(b"")) == b""
    assert decode(b"", compiled) == (0, {1: [], 2: []})


@pytest.mark.parametrize("delta", [1, -1, 2**31])
def test_a_checksum_off_either_way_is_a_crc_failure(delta):
    body = bytearray(chunk(TWO))
    crc = (zlib.crc32(TWO) + delta) % 2**32
    body[24:28] = struct.pack("<I", crc)
    with pytest.raises(ChunkDamage, match="fails its CRC") as err:
        chunk_payload(bytes(body))
    assert err.value.crc


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "kernel"])
def test_a_message_with_an_empty_payload_is_a_message(compiled):
    kept, channels = decode(message(1, 4, 100, b"") + message(1, 5, 101, b"{}"), compiled)
    [part] = channels[1]
    assert kept == 2 and part.payload(0) == b"" and part.payload(1) == b"{}"
    assert part.sequence.tolist() == [4, 5]


@pytest.mark.parametrize("opcode", [0x06, 0x07, 0x08, 0x0C, 0x0F, 0x21])
@pytest.mark.parametrize("compiled", [False, True], ids=["python", "kernel"])
def test_records_of_opcodes_above_schema_and_channel_are_not_taken_for_them(opcode, compiled):
    other = struct.pack("<BQ", opcode, 4) + b"\x00\x00\x00\x00"
    with pytest.raises(ChunkDamage, match=f"holds a record of opcode 0x{opcode:02x}, which"):
        decode(TWO + other, compiled)


def _schema(name: bytes, encoding: bytes = b"jsonschema", data: bytes = b"{}") -> bytes:
    body = (struct.pack("<H", 1) + struct.pack("<I", len(name)) + name
            + struct.pack("<I", len(encoding)) + encoding + struct.pack("<I", len(data)) + data)
    return struct.pack("<BQ", 0x03, len(body)) + body


@pytest.mark.parametrize("record", [
    struct.pack("<BQ", 0x03, 0),  # nothing to read: mcap's EndOfFile (an McapError)
    struct.pack("<BQ", 0x03, 1) + b"\x01",  # a field cut short: struct.error
    _schema(b"\xff\xfe"),  # a name that is not UTF-8: UnicodeDecodeError
    struct.pack("<BQ", 0x04, 0),  # a channel record with nothing in it
], ids=["empty", "cut", "not-utf8", "empty-channel"])
def test_each_way_a_schema_or_channel_record_fails_to_parse_is_damage(record):
    schemas: list[object] = []
    with pytest.raises(ChunkDamage, match="has an unreadable schema or channel record"):
        read_chunk(chunk(record + TWO), None, {1: [], 2: []}, schemas.append,
                   lambda c: None, False)
    assert schemas == []
    good = _schema(b"vsctl.EncoderSample")
    kept = read_chunk(chunk(good + TWO), None, {1: [], 2: []}, schemas.append, lambda c: None,
                      False)
    assert kept == 2 and [s.name for s in schemas] == ["vsctl.EncoderSample"]  # type: ignore


def test_a_chunk_of_message_records_is_framed_by_the_kernel_alone(monkeypatch):
    """With ``compiled``, a chunk of message records is not walked again in Python (the
    kernel's answer is the answer), and a chunk with another record is."""
    monkeypatch.setattr(C, "HEAD", None)  # the Python walk's first step would fail
    kept, channels = decode(TWO, True)
    assert kept == 2 and channels[2][0].payload(0) == b'{"b":22}'
    with pytest.raises(AttributeError):
        decode(TWO, False)


@pytest.mark.parametrize("short", [1, 4, 7, 8])
def test_a_compression_name_that_leaves_less_than_the_records_length_is_damage(short):
    """A name ending ``8 - short`` bytes before the record's end: the 8-byte records length
    after it does not fit (by ``short`` bytes)."""
    body = chunk(b"")
    name_len = len(body) - 32 - 8 + short
    damaged = body[:28] + struct.pack("<I", name_len) + body[32:]
    assert 32 + name_len <= len(damaged) < 32 + name_len + 8
    with pytest.raises(ChunkDamage, match="has a compression name running past the record"):
        chunk_payload(damaged)
