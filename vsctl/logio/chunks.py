"""Fast decoding of MCAP chunks: the reader's hot path.

``mcap``'s own chunk parser builds a record object per message through a byte stream
(≈ 8 µs a message); a trial has ~120 000 messages. Here message records are sliced straight out
of the decompressed chunk with ``struct.unpack_from`` and only the wanted channels are kept;
the rare schema and channel records inside chunks are still parsed by ``mcap``'s classes.
Tested to yield exactly what ``mcap.stream_reader`` yields.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Container
from io import BytesIO

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Schema

_HEAD = struct.Struct("<BQ")  # opcode, record length
_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time

MessageSink = Callable[[int, int, int, int, bytes], None]  # channel, seq, log, publish, data


def chunk_bytes(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        return bytes(zstandard.decompress(chunk.data, chunk.uncompressed_size))
    if chunk.compression == "lz4":
        try:
            import lz4.frame
        except ImportError:
            raise UnsupportedCompressionError("lz4") from None
        return bytes(lz4.frame.decompress(chunk.data))
    if chunk.compression == "":
        return bytes(chunk.data)
    raise UnsupportedCompressionError(chunk.compression)


def read_chunk(chunk: Chunk, wanted: Container[int] | None, on_message: MessageSink,
               on_schema: Callable[[Schema], None],
               on_channel: Callable[[Channel], None]) -> None:
    """Decode one chunk. ``wanted`` is a container of channel ids to keep (None: all); it is
    consulted after the chunk's own channel records are delivered."""
    data = chunk_bytes(chunk)
    end = len(data)
    pos = 0
    head = _HEAD.unpack_from
    msg = _MSG.unpack_from
    message_op = Opcode.MESSAGE
    while pos < end:
        opcode, length = head(data, pos)
        body = pos + 9
        pos = body + length
        if pos > end:
            raise struct.error("chunk record runs past the end of its chunk")
        if opcode == message_op:
            channel_id, seq, log_time, publish_time = msg(data, body)
            if wanted is None or channel_id in wanted:
                on_message(channel_id, seq, log_time, publish_time, data[body + 22:pos])
        elif opcode == Opcode.SCHEMA:
            on_schema(Schema.read(ReadDataStream(BytesIO(data[body:pos]))))
        elif opcode == Opcode.CHANNEL:
            on_channel(Channel.read(ReadDataStream(BytesIO(data[body:pos]))))
