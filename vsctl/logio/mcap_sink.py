"""A chunked MCAP writer with a fast message path (docs/speed.md, *The writer*): message
records, packed by the caller, go into the open chunk a block at a time; every structural
record (header, schemas, channels, metadata, attachments, chunks, message indexes, statistics,
summary, footer) is serialised by the ``mcap`` package's own record classes. Schemas and
channels are written in the data section before the first chunk (so a torn file keeps them)
and repeated in the summary.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from typing import IO, Any

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from numpy.typing import NDArray

MAGIC = b"\x89MCAP0\r\n"
ZSTD_LEVEL = 1  # with one reused compression context (benchmarks/speed.py weighs it)


class McapSink:
    def __init__(self, stream: IO[bytes], *, profile: str, library: str) -> None:
        self._stream = stream
        self._rb = RecordBuilder()
        self._data_crc = 0  # CRC-32 of the data section so far: the magic and every record
        self._write(MAGIC)
        Header(profile=profile, library=library).write(self._rb)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk = bytearray()
        self._compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        # per channel of the open chunk, arrays of its (log time, offset) entries
        self._index: dict[int, list[NDArray[np.uint64]]] = defaultdict(list)
        self._chunk_start = self._chunk_end = 0
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._message_count = 0
        self._start_time = self._end_time = 0
        self._flush_records()

    def _write(self, data: bytes) -> None:
        """Write data-section bytes, carrying the data section's CRC (the DataEnd record's
        data_section_crc, as the mcap package's writer computes it with enable_data_crcs)."""
        self._data_crc = zlib.crc32(data, self._data_crc)
        self._stream.write(data)

    def _flush_records(self) -> None:
        self._write(self._rb.end())  # type: ignore[no-untyped-call]

    def _put(self, record: Any) -> tuple[int, int]:
        """Write one of the ``mcap`` package's records; its offset and length in the file."""
        offset = self._stream.tell()
        record.write(self._rb)
        length = self._rb.count
        self._flush_records()
        return offset, length

    # --- structure ---------------------------------------------------------------------

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._schemas[sid] = schema
        self._put(schema)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        cid = len(self._channels)
        channel = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata={})
        self._channels[cid] = channel
        self._put(channel)
        return cid

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self.flush()
        offset, length = self._put(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str,
                       data: bytes) -> None:
        self.flush()
        offset, length = self._put(Attachment(create_time=create_time, log_time=log_time,
                                              name=name, media_type=media_type, data=data))
        self._attachment_indexes.append(AttachmentIndex(
            offset=offset, length=length, create_time=create_time, log_time=log_time,
            data_size=len(data), name=name, media_type=media_type))

    # --- messages ------------------------------------------------------------------------

    def add_packed(self, records: bytes | memoryview, channels: NDArray[np.int64],
                   log_times: NDArray[np.int64], offsets: NDArray[np.int64]) -> None:
        """Append Message records already packed (opcode 0x05): record i is on channel
        ``channels[i]`` at ``log_times[i]`` and starts ``offsets[i]`` bytes into ``records``;
        the chunk's message index and the statistics take them in."""
        n = len(channels)
        if n == 0:
            return
        chunk = self._chunk
        lo, hi = int(log_times.min()), int(log_times.max())
        if not chunk:
            self._chunk_start, self._chunk_end = lo, hi
        self._chunk_start, self._chunk_end = min(self._chunk_start, lo), max(self._chunk_end, hi)
        if self._message_count == 0:
            self._start_time, self._end_time = lo, hi
        self._start_time, self._end_time = min(self._start_time, lo), max(self._end_time, hi)
        self._message_count += n
        # index entries per channel, the channels in order of first appearance (the order of
        # the message index records)
        from vsctl.logio.bulk_kernels import group_by_channel

        entries = np.empty((n, 2), dtype="<u8")
        size = int(channels.max()) + 1
        ids, counts = np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64)
        n_ids = group_by_channel(channels, log_times, offsets, len(chunk), entries, ids, counts)
        end = 0
        for cid, count in zip(ids[:n_ids].tolist(), counts[:n_ids].tolist(), strict=True):
            self._index[cid].append(entries[end:end + count])
            self._counts[cid] += count
            end += count
        chunk += records

    def flush(self) -> None:
        """End the open chunk (if it has messages), write it and its indexes, flush the
        stream."""
        if self._chunk:
            raw = self._chunk  # compressed and checksummed in place (a new one follows)
            compressed = self._compressor.compress(raw)
            chunk = Chunk(compression="zstd", data=compressed,
                          message_start_time=self._chunk_start,
                          message_end_time=self._chunk_end,
                          uncompressed_crc=zlib.crc32(raw), uncompressed_size=len(raw))
            start, chunk_length = self._put(chunk)
            index_start = self._stream.tell()
            offsets = {}
            parts = []
            pos = index_start
            for cid, records in self._index.items():
                offsets[cid] = pos
                entries = b"".join(r.tobytes() for r in records)
                # a Message Index record (opcode 0x07): channel, byte length, (time, offset)s
                size = len(entries)
                part = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + size, cid, size) + entries
                parts.append(part)
                pos += len(part)
            index_length = pos - index_start
            self._write(b"".join(parts))
            self._chunk_indexes.append(ChunkIndex(
                message_start_time=self._chunk_start, message_end_time=self._chunk_end,
                chunk_start_offset=start, chunk_length=chunk_length,
                message_index_offsets=offsets, message_index_length=index_length,
                compression="zstd", compressed_size=len(compressed),
                uncompressed_size=len(raw)))
            self._chunk = bytearray()
            self._index = defaultdict(list)
        self._stream.flush()

    def finish(self) -> None:
        """Write the last chunk, the summary section and the footer."""
        self.flush()
        DataEnd(data_section_crc=self._data_crc).write(self._rb)
        self._stream.write(self._rb.end())  # type: ignore[no-untyped-call]
        summary_start = self._stream.tell()
        sb = RecordBuilder()
        groups: list[SummaryOffset] = []

        def group(opcode: Opcode, records: list[object]) -> None:
            begin = sb.count
            for record in records:
                record.write(sb)  # type: ignore[attr-defined]
            if records:
                groups.append(SummaryOffset(group_opcode=opcode,
                                            group_start=summary_start + begin,
                                            group_length=sb.count - begin))

        group(Opcode.SCHEMA, list(self._schemas.values()))
        group(Opcode.CHANNEL, list(self._channels.values()))
        group(Opcode.STATISTICS, [Statistics(
            message_count=self._message_count, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_time, message_end_time=self._end_time,
            channel_message_counts=dict(self._counts))])
        group(Opcode.CHUNK_INDEX, list(self._chunk_indexes))
        group(Opcode.ATTACHMENT_INDEX, list(self._attachment_indexes))
        group(Opcode.METADATA_INDEX, list(self._metadata_indexes))
        summary_offset_start = summary_start + sb.count
        for offset in groups:
            offset.write(sb)
        summary = sb.end()  # type: ignore[no-untyped-call]
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start,
                                     summary_offset_start), crc)
        self._stream.write(summary)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
               summary_crc=crc).write(self._rb)
        self._flush_records()
        self._stream.write(MAGIC)
        self._stream.flush()
