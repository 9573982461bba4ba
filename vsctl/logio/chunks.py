"""Decoding MCAP chunks, checked: the reader's hot path (docs/log-format.md, *How it reads*).

Message records are sliced straight out of the decompressed chunk, no record object per
message, and only the wanted channels are kept; the rare schema and channel records inside
chunks are parsed by ``mcap``'s classes. A chunk is delivered whole or not at all: it must
decompress to the size its header states, match its ``uncompressed_crc`` (when the writer
recorded one) and hold only well-framed schema, channel and message records. Anything else
raises :class:`ChunkDamage`, and the reader skips the chunk.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Container
from dataclasses import dataclass
from io import BytesIO
from typing import TypeVar

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Schema
from numpy.typing import NDArray

MAGIC = b"\x89MCAP0\r\n"
HEAD = struct.Struct("<BQ")  # opcode, record length
MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
FOOTER = struct.Struct("<QQI")  # summary start, summary offset start, summary CRC
_CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, uncompressed CRC
U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
MAX_CHUNK_BYTES = 1 << 30  # a chunk claiming more than this decompressed is damaged, not big
R = TypeVar("R")


def parse(read: Callable[[ReadDataStream], R], body: bytes | memoryview) -> R:
    """One of the ``mcap`` package's records (``read``: its ``Schema.read``, …) from its
    body; raises what ``read`` raises for a garbled one."""
    return read(ReadDataStream(BytesIO(body)))


@dataclass(frozen=True)
class Part:
    """One chunk's messages of one channel: MCAP times and sequences, and where each payload is
    in ``data`` (the decompressed chunk, or a message record): ``data[start[i]:end[i]]``."""

    data: bytes
    log_time: NDArray[np.int64]
    publish_time: NDArray[np.int64]
    sequence: NDArray[np.int64]
    start: NDArray[np.int64]
    end: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.start)

    def payload(self, i: int) -> bytes:
        return self.data[int(self.start[i]):int(self.end[i])]


def part_of(data: bytes, rows: list[tuple[int, int, int, int, int]]) -> Part:
    """A Part from (log time, publish time, sequence, start, end) rows."""
    arr = np.array(rows, dtype=np.int64).reshape(len(rows), 5)
    return Part(data, *(np.ascontiguousarray(arr[:, k]) for k in range(5)))


class ChunkDamage(Exception):
    """The chunk cannot be trusted; ``crc`` tells a checksum mismatch from other damage."""

    def __init__(self, what: str, *, crc: bool = False) -> None:
        super().__init__(what)
        self.crc = crc


def _decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    if compression == "zstd":
        try:
            return bytes(zstandard.ZstdDecompressor().decompress(data, max_output_size=size))
        except zstandard.ZstdError as err:
            raise ChunkDamage(f"does not decompress ({err})") from None
    if compression == "lz4":
        try:
            import lz4.frame
        except ImportError:
            raise ChunkDamage("is lz4-compressed and the lz4 package is not installed"
                              ) from None
        try:
            return bytes(lz4.frame.decompress(bytes(data)))
        except RuntimeError as err:
            raise ChunkDamage(f"does not decompress ({err})") from None
    if compression == "":
        return bytes(data)
    raise ChunkDamage(f"has unknown compression {compression!r}")


def chunk_payload(body: bytes | memoryview) -> bytes:
    """The decompressed, CRC-checked records of a Chunk record's body."""
    end = len(body)
    if end < _CHUNK_HEAD.size + 4:
        raise ChunkDamage("is shorter than a chunk header")
    _, _, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    (name_len,) = U32.unpack_from(body, 28)
    pos = 32 + name_len
    if pos + 8 > end:
        raise ChunkDamage("has a compression name running past the record")
    try:
        compression = bytes(body[32:pos]).decode("ascii")
    except UnicodeDecodeError:
        raise ChunkDamage("has an unreadable compression name") from None
    (records_len,) = _U64.unpack_from(body, pos)
    pos += 8
    if pos + records_len > end:
        raise ChunkDamage("has records running past the chunk record")
    if size > MAX_CHUNK_BYTES:
        raise ChunkDamage(f"claims {size} bytes decompressed")
    data = _decompress(compression, body[pos:pos + records_len], size)
    if len(data) != size:
        raise ChunkDamage(f"decompresses to {len(data)} bytes, its header says {size}")
    if crc != 0 and zlib.crc32(data) != crc:
        raise ChunkDamage("fails its CRC", crc=True)
    return data


def read_chunk(body: bytes | memoryview, wanted: Container[int] | None,
               channels: dict[int, list[Part]], on_schema: Callable[[Schema], None],
               on_channel: Callable[[Channel], None], compiled: bool = False) -> int:
    """Decode one Chunk record's body into ``channels`` (channel id → its parts, created by
    ``on_channel`` for known channels): one :class:`Part` per channel with messages here;
    returns the number of messages kept. ``wanted``: the channel ids to keep (None: all),
    consulted after the chunk's own channel records are delivered. On :class:`ChunkDamage`
    nothing of the chunk is kept. ``compiled``: framed by the compiled kernel (a chunk holding
    another record than messages is then walked here, record by record)."""
    data = chunk_payload(body)
    if compiled:
        kept = _read_messages_compiled(data, wanted, channels)
        if kept is not None:
            return kept
    end = len(data)
    pos = 0
    head = HEAD.unpack_from
    msg = MSG.unpack_from
    message_op = Opcode.MESSAGE
    rows: dict[int, list[tuple[int, int, int, int, int]]] = {}
    while pos < end:
        if pos + 9 > end:
            raise ChunkDamage("has a record header cut off at its end")
        opcode, length = head(data, pos)
        body_at = pos + 9
        pos = body_at + length
        if pos > end:
            raise ChunkDamage("has a record running past its end")
        if opcode == message_op:
            if length < 22:
                raise ChunkDamage("has a message record shorter than a message header")
            channel_id, seq, log_time, publish_time = msg(data, body_at)
            if wanted is None or channel_id in wanted:
                if channel_id not in channels:
                    raise ChunkDamage(f"has a message on unknown channel {channel_id}")
                rows.setdefault(channel_id, []).append(
                    (log_time, publish_time, seq, body_at + 22, pos))
        elif opcode == Opcode.SCHEMA or opcode == Opcode.CHANNEL:
            try:
                record = parse(Schema.read if opcode == Opcode.SCHEMA else Channel.read,
                               data[body_at:pos])
            except (McapError, struct.error, UnicodeDecodeError):
                raise ChunkDamage("has an unreadable schema or channel record") from None
            if isinstance(record, Schema):
                on_schema(record)
            else:
                on_channel(record)
        else:
            raise ChunkDamage(f"holds a record of opcode 0x{opcode:02x}, which chunks "
                              "may not hold")
    for cid, r in rows.items():
        channels[cid].append(part_of(data, r))
    return sum(len(r) for r in rows.values())


_DAMAGE = {1: "has a record header cut off at its end", 2: "has a record running past its end",
           3: "has a message record shorter than a message header"}


def _read_messages_compiled(data: bytes, wanted: Container[int] | None,
                            channels: dict[int, list[Part]]) -> int | None:
    """:func:`read_chunk` for a chunk of message records only, framed by
    :func:`vsctl.logio.kernels.frame_messages`; None when the chunk holds another record."""
    from vsctl.logio import kernels as K

    arr = np.frombuffer(data, dtype=np.uint8)
    cap = len(data) // K.MIN_MESSAGE_RECORD + 1
    chan, seq, log_t, pub_t, start, stop = (np.empty(cap, dtype=np.int64) for _ in range(6))
    status, n, _ = K.frame_messages(arr, chan, seq, log_t, pub_t, start, stop)
    if status == K.OTHER_RECORD:
        return None
    if status != K.OK:
        raise ChunkDamage(_DAMAGE[status])
    chan = chan[:n]
    keep = [cid for cid in np.unique(chan).tolist() if wanted is None or cid in wanted]
    for cid in keep:
        if cid not in channels:
            raise ChunkDamage(f"has a message on unknown channel {cid}")
    kept = 0
    for cid in keep:
        idx = np.flatnonzero(chan == cid)
        channels[cid].append(Part(data, log_t[idx], pub_t[idx], seq[idx], start[idx],
                                  stop[idx]))
        kept += int(idx.size)
    return kept
