"""Chunk records built byte by byte from the MCAP specification: the compressions the reader
knows, and each kind of damage it must refuse rather than deliver — branches no other test
reached under branch coverage (docs/testing.md, "Branch coverage")."""

from __future__ import annotations

import struct
import sys
import zlib

import lz4.frame
import pytest
import zstandard

from vsctl.logio.chunks import MAX_CHUNK_BYTES, ChunkDamage, Part, chunk_payload, read_chunk


def message(channel: int, seq: int, t: int, payload: bytes) -> bytes:
    """A Message record (opcode 0x05): channel, sequence, log and publish time, data."""
    body = struct.pack("<HIQQ", channel, seq, t, t + 1) + payload
    return struct.pack("<BQ", 0x05, len(body)) + body


def chunk(records: bytes, compression: str = "", *, size: int | None = None,
          crc: bool = True) -> bytes:
    """A Chunk record's body: times, uncompressed size and CRC, compression, records."""
    data = {"": records, "zstd": zstandard.ZstdCompressor().compress(records),
            "lz4": lz4.frame.compress(records)}.get(compression, records)
    name = compression.encode()
    return (struct.pack("<QQQI", 0, 10, len(records) if size is None else size,
                        zlib.crc32(records) if crc else 0)
            + struct.pack("<I", len(name)) + name + struct.pack("<Q", len(data)) + data)


TWO = message(1, 0, 100, b'{"a":1}') + message(2, 0, 101, b'{"b":22}')


def decode(body: bytes, compiled: bool, wanted: set[int] | None = None
           ) -> tuple[int, dict[int, list[Part]]]:
    channels: dict[int, list[Part]] = {1: [], 2: []}
    kept = read_chunk(body, wanted, channels, lambda s: None, lambda c: None, compiled)
    return kept, channels


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "kernel"])
@pytest.mark.parametrize("compression", ["", "zstd", "lz4"])
def test_each_known_compression_gives_back_the_messages(compression, compiled):
    kept, channels = decode(chunk(TWO, compression), compiled)
    assert kept == 2
    [one], [two] = channels[1], channels[2]
    assert one.payload(0) == b'{"a":1}' and two.payload(0) == b'{"b":22}'
    assert (one.log_time.tolist(), one.publish_time.tolist(), two.log_time.tolist()) == (
        [100], [101], [101])


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "kernel"])
def test_only_the_wanted_channels_are_kept(compiled):
    kept, channels = decode(chunk(TWO), compiled, wanted={2})
    assert kept == 1 and channels[1] == [] and channels[2][0].payload(0) == b'{"b":22}'


def test_lz4_without_the_lz4_package_is_damage_named_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "lz4.frame", None)  # import lz4.frame raises ImportError
    with pytest.raises(ChunkDamage, match="lz4-compressed and the lz4 package is not installed"):
        chunk_payload(chunk(TWO, "lz4"))


def test_corrupt_lz4_data_is_damage():
    body = bytearray(chunk(TWO, "lz4"))
    body[-5:] = b"\xff" * 5  # the frame's content checksum and end mark overwritten
    with pytest.raises(ChunkDamage, match="does not decompress"):
        chunk_payload(bytes(body))


@pytest.mark.parametrize(("body", "what"), [
    (chunk(TWO, "brotli"), "has unknown compression 'brotli'"),
    (chunk(TWO)[:30], "is shorter than a chunk header"),
    (chunk(TWO)[:28] + struct.pack("<I", 10_000) + chunk(TWO)[32:],
     "has a compression name running past the record"),
    (chunk(TWO)[:-1], "has records running past the chunk record"),
    (chunk(TWO, size=MAX_CHUNK_BYTES + 1, crc=False),
     f"claims {MAX_CHUNK_BYTES + 1} bytes decompressed"),
    (chunk(TWO, size=len(TWO) - 1, crc=False),
     f"decompresses to {len(TWO)} bytes, its header says {len(TWO) - 1}"),
    (chunk(TWO, "zstd", size=len(TWO) + 7, crc=False),
     f"decompresses to {len(TWO)} bytes, its header says {len(TWO) + 7}"),
], ids=["unknown compression", "short header", "long name", "records past the end",
        "huge size", "size mismatch", "zstd size mismatch"])
def test_a_damaged_chunk_header_is_damage_naming_what(body, what):
    with pytest.raises(ChunkDamage, match=what.replace("(", r"\(")) as err:
        chunk_payload(body)
    assert not err.value.crc


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "kernel"])
def test_a_message_on_a_channel_not_declared_is_damage_and_keeps_nothing(compiled):
    body = chunk(TWO + message(7, 0, 102, b"{}"))
    channels: dict[int, list[Part]] = {1: [], 2: []}
    with pytest.raises(ChunkDamage, match="has a message on unknown channel 7"):
        read_chunk(body, None, channels, lambda s: None, lambda c: None, compiled)
    assert channels == {1: [], 2: []}
    kept, _ = decode(body, compiled, wanted={1})  # not wanted: not looked at
    assert kept == 1


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "kernel"])
def test_a_record_chunks_may_not_hold_is_damage(compiled):
    header = struct.pack("<BQ", 0x01, 8) + struct.pack("<I", 0) + struct.pack("<I", 0)
    with pytest.raises(ChunkDamage, match="holds a record of opcode 0x01, which chunks may not"):
        decode(chunk(TWO + header), compiled)
