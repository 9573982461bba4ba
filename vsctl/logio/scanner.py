"""The record scanner: one linear pass over an MCAP file's records into channels of raw
payloads (:class:`ScanResult`), checking every CRC the file carries and stopping cleanly at a
torn record. :mod:`vsctl.logio.reader` calls it for a whole file and
:mod:`vsctl.logio.selective` with a plan of the chunks to decompress.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Container, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Header, Metadata, Schema, Statistics
from numpy.typing import NDArray

from vsctl.errors import LogError
from vsctl.logio.chunks import (
    FOOTER,
    HEAD,
    MAGIC,
    MSG,
    U32,
    ChunkDamage,
    Part,
    parse,
    part_of,
    read_chunk,
)
from vsctl.logio.compiled import use_compiled
from vsctl.logio.index import ChunkPlan
from vsctl.logio.quality import ReadQuality
from vsctl.logio.select import Window

NS = 1_000_000_000
# every opcode of MCAP 0x01-0x0F; anything else in a vsctl-log/1 file is damage
_KNOWN_OPCODES = frozenset(int(op) for op in Opcode)


def _none() -> NDArray[np.int64]:
    return np.empty(0, dtype=np.int64)


@dataclass
class RawChannel:
    """One channel as read: its parts while reading (one per chunk), then, after
    :func:`finish`, its MCAP fields as arrays and its payloads as spans of one buffer."""

    topic: str
    schema_name: str
    message_encoding: str
    schema_encoding: str
    schema_data: bytes
    parts: list[Part] = field(default_factory=list)
    log_time: NDArray[np.int64] = field(default_factory=_none)
    publish_time: NDArray[np.int64] = field(default_factory=_none)
    sequence: NDArray[np.int64] = field(default_factory=_none)
    start: NDArray[np.int64] = field(default_factory=_none)
    end: NDArray[np.int64] = field(default_factory=_none)
    buffer: bytes = b""

    def __len__(self) -> int:
        return len(self.start)

    @property
    def data(self) -> list[bytes]:
        """Every payload as bytes (one object per message: for tests and recovery)."""
        b = self.buffer
        return [b[s:e] for s, e in zip(self.start.tolist(), self.end.tolist(), strict=True)]

    def payload(self, i: int) -> bytes:
        return self.buffer[int(self.start[i]):int(self.end[i])]

    def keep(self, which: slice | NDArray[np.int64]) -> None:
        """Keep only the messages ``which`` selects."""
        self.log_time, self.publish_time = self.log_time[which], self.publish_time[which]
        self.sequence, self.start, self.end = self.sequence[which], self.start[which], \
            self.end[which]


def finish(channels: Iterable[RawChannel]) -> None:
    """Join the parts of every channel: one buffer of every chunk read (shared), arrays."""
    chans = list(channels)
    datas: dict[int, bytes] = {}
    for ch in chans:
        for part in ch.parts:
            datas.setdefault(id(part.data), part.data)
    buffer = b"".join(datas.values())
    lengths = [len(data) for data in datas.values()]
    base = dict(zip(datas, np.cumsum(lengths) - lengths, strict=True))  # each data's offset
    for ch in chans:
        parts, ch.parts = ch.parts, []
        if not parts:
            continue
        ch.buffer = buffer
        ch.log_time = np.concatenate([p.log_time for p in parts])
        ch.publish_time = np.concatenate([p.publish_time for p in parts])
        ch.sequence = np.concatenate([p.sequence for p in parts])
        ch.start = np.concatenate([p.start + base[id(p.data)] for p in parts])
        ch.end = np.concatenate([p.end + base[id(p.data)] for p in parts])


@dataclass
class ScanResult:
    header: Header | None = None
    channels: dict[int, RawChannel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    quality: ReadQuality = field(default_factory=lambda: ReadQuality(""))
    window: Window | None = None  # the rig-time window read (None: the whole trial)
    selected: frozenset[str] | None = None  # the topics read (None: every topic)


_RECORD_ERRORS = (McapError, struct.error, UnicodeDecodeError)  # a torn or garbled record


def scan_records(path: Path, buf: memoryview, size: int, topics: Container[str] | None,
          chunk_plan: ChunkPlan | None = None) -> ScanResult:
    out = ScanResult(quality=ReadQuality(str(path)))
    q = out.quality
    if bytes(buf[:8]) != MAGIC:
        raise LogError(f"{path}: not an MCAP file (no MCAP magic at its start)")
    schemas: dict[int, Schema] = {}
    compiled = use_compiled(size // 100)  # ≈ 100 bytes a message, compressed
    wanted: set[int] | None = None if topics is None else set()
    columns: dict[int, list[Part]] = {}
    summary_channels: dict[int, Channel] = {}
    summary_schemas: dict[int, Schema] = {}
    stats: Statistics | None = None
    chunk_indexes = 0
    in_summary = False
    schema_ids: set[int] = set()  # the schemas the data section's channels name

    def on_schema(record: Schema) -> None:
        schemas.setdefault(record.id, record)

    def on_channel(record: Channel) -> None:
        if record.id in out.channels:
            return
        schema_ids.add(record.schema_id)
        sc = schemas.get(record.schema_id)
        ch = RawChannel(record.topic, sc.name if sc else "", record.message_encoding,
                        sc.encoding if sc else "", sc.data if sc else b"")
        out.channels[record.id] = ch
        columns[record.id] = ch.parts
        if wanted is not None and topics is not None and record.topic in topics:
            wanted.add(record.id)

    pos = 8
    while pos != size:
        if pos + 9 > size:
            q.stopped_at = f"byte {pos} (a record header cut short by the end of the file)"
            break
        opcode, length = HEAD.unpack_from(buf, pos)
        body_at = pos + 9
        end = body_at + length
        if end > size:
            q.stopped_at = f"byte {pos} (a record runs past the end of the file)"
            break
        body = buf[body_at:end]
        where = f"byte {pos}"
        if pos == 8 and opcode != Opcode.HEADER:
            raise LogError(f"{path}: not an MCAP file (no header record)")
        try:
            if opcode == Opcode.CHUNK:
                if in_summary:
                    q.problems.append(f"a chunk after the data section at {where}")
                decoded = None if chunk_plan is None else chunk_plan.decoded.get(pos)
                try:
                    if chunk_plan is not None and decoded is None and pos not in chunk_plan.offsets:
                        q.chunks_skipped += 1  # not needed by the selection: not decompressed
                    elif decoded is None:
                        read_chunk(body, wanted, columns, on_schema, on_channel, compiled)
                        q.chunks_read += 1
                    elif isinstance(decoded, ChunkDamage):
                        raise decoded
                    else:
                        _merge(decoded, wanted, columns)
                        q.chunks_read += 1
                except ChunkDamage as err:
                    (q.crc_failures if err.crc else q.problems).append(f"chunk at {where} {err}")
            elif opcode == Opcode.MESSAGE_INDEX:
                pass  # offsets into the chunk just read: not needed for a linear read
            elif opcode == Opcode.MESSAGE:
                channel_id, seq, log_time, publish_time = MSG.unpack_from(body, 0)
                if wanted is None or channel_id in wanted:
                    parts = columns.get(channel_id)
                    if parts is None:
                        q.problems.append(f"a message on unknown channel {channel_id} at {where}")
                    else:
                        parts.append(part_of(bytes(body), [(log_time, publish_time, seq, 22,
                                                            len(body))]))
            elif opcode == Opcode.SCHEMA:
                schema = parse(Schema.read, body)
                (summary_schemas if in_summary else schemas).setdefault(schema.id, schema)
            elif opcode == Opcode.CHANNEL:
                channel = parse(Channel.read, body)
                if in_summary:
                    summary_channels.setdefault(channel.id, channel)
                else:
                    on_channel(channel)
            elif opcode == Opcode.HEADER:
                if out.header is not None:
                    q.problems.append(f"a second header record at {where}")
                else:
                    out.header = parse(Header.read, body)
            elif opcode == Opcode.METADATA:
                meta = parse(Metadata.read, body)
                out.metadata.setdefault(meta.name, dict(meta.metadata))
            elif opcode == Opcode.ATTACHMENT:
                if len(body) < 4:
                    raise struct.error("attachment record too short")
                (crc,) = U32.unpack_from(body, len(body) - 4)
                if crc != 0 and zlib.crc32(body[:-4]) != crc:
                    q.crc_failures.append(f"attachment at {where} fails its CRC")
                else:
                    att = parse(Attachment.read, body)
                    out.attachments.setdefault(att.name, bytes(att.data))
            elif opcode == Opcode.DATA_END:
                (data_crc,) = U32.unpack_from(body, 0)
                if data_crc != 0 and zlib.crc32(buf[:pos]) != data_crc:
                    q.crc_failures.append("the data section fails its CRC")
                in_summary = True
            elif opcode == Opcode.STATISTICS:
                stats = parse(Statistics.read, body)
            elif opcode == Opcode.CHUNK_INDEX:
                chunk_indexes += 1
            elif opcode == Opcode.FOOTER:
                summary_start, _, summary_crc = FOOTER.unpack_from(body, 0)
                q.footer = True
                if bytes(buf[end:end + 8]) != MAGIC:
                    q.problems.append("the file does not end with the MCAP magic after its "
                                      "footer")
                elif end + 8 != size:  # a read ends exactly at the closing magic
                    extra = size - end - 8
                    q.problems.append(f"{extra} byte{'s' if extra != 1 else ''} after the "
                                      f"closing magic (from byte {end + 8}), where the file "
                                      "should end")
                if summary_crc != 0 and summary_start and (
                        summary_start > pos
                        or zlib.crc32(buf[summary_start:body_at + 16]) != summary_crc):
                    q.crc_failures.append("the summary section fails its CRC")
                    stats = None  # not evidence of anything: the chunks read are what there is
                    chunk_indexes = 0
                    summary_channels.clear()
                    summary_schemas.clear()
                break
            elif opcode not in _KNOWN_OPCODES:
                q.problems.append(f"a record of unknown opcode 0x{opcode:02x} at {where}")
        except _RECORD_ERRORS as err:
            q.problems.append(f"an unreadable {_name(opcode)} record at {where} "
                              f"({type(err).__name__})")
        pos = end
    if out.header is None:
        raise LogError(f"{path}: not an MCAP file")
    finish(out.channels.values())
    _cross_check(out, stats, summary_channels, summary_schemas, schemas, schema_ids,
                 chunk_indexes, topics, None if chunk_plan is None else chunk_plan.counted)
    if chunk_plan is not None:
        q.selection_note = chunk_plan.note
    count_read(out)
    return out


def count_read(out: ScanResult) -> None:
    q = out.quality
    q.messages_read = sum(len(ch) for ch in out.channels.values())
    times = [t for ch in out.channels.values() if len(ch)
             for t in (int(ch.log_time.min()), int(ch.log_time.max()))]
    q.seconds_read = (max(times) - min(times)) / NS if times else None


def _merge(decoded: dict[int, list[Part]], wanted: Container[int] | None,
           columns: dict[int, list[Part]]) -> None:
    """Append a chunk decoded while planning to the parts of the wanted channels."""
    for cid, parts in decoded.items():
        if parts and (wanted is None or cid in wanted):
            if cid not in columns:
                raise ChunkDamage(f"has a message on unknown channel {cid}")
            columns[cid].extend(parts)


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"0x{opcode:02x}"


def _cross_check(out: ScanResult, stats: Statistics | None,
                 summary_channels: dict[int, Channel], summary_schemas: dict[int, Schema],
                 schemas: dict[int, Schema], schema_ids: set[int],
                 chunk_indexes: int, topics: Container[str] | None,
                 counted: set[int] | None) -> None:
    """Compare what was read with what the summary says the file holds (a summary that fails
    its CRC comes here empty: the chunk count is then unknown). ``schemas`` are the data
    section's schema records by id, ``schema_ids`` the ids its channel records name. A channel
    or schema the summary lists and the data section never mentions (the mcap library writes a
    channel without messages in the summary only) is no disagreement: the channel is added,
    without messages, and the summary's message count for it is checked like any other."""
    q = out.quality
    if not q.footer:
        return
    if stats is not None:
        q.chunks_expected = stats.chunk_count
        if chunk_indexes and chunk_indexes != stats.chunk_count:
            q.problems.append(f"the summary indexes {chunk_indexes} chunks but counts "
                              f"{stats.chunk_count}")
    elif chunk_indexes:
        q.chunks_expected = chunk_indexes
    for cid, sch in summary_channels.items():
        ch = out.channels.get(cid)
        if ch is None:
            sc = schemas.get(sch.schema_id) or summary_schemas.get(sch.schema_id)
            out.channels[cid] = RawChannel(sch.topic, sc.name if sc else "",
                                           sch.message_encoding, sc.encoding if sc else "",
                                           sc.data if sc else b"")
        elif ch.topic != sch.topic or ch.message_encoding != sch.message_encoding:
            q.problems.append(f"channel {cid} ({sch.topic}) differs between the data section "
                              "and the summary")
    for sid, ss in summary_schemas.items():
        ds = schemas.get(sid)
        if ds is None and sid not in schema_ids:
            continue  # never mentioned by the data section
        if ds is None or (ds.name, ds.encoding, ds.data) != (ss.name, ss.encoding, ss.data):
            q.problems.append(f"schema {sid} ({ss.name}) differs between the data section "
                              "and the summary")
    if stats is not None and (q.chunks_read == q.chunks_expected or counted is not None):
        for cid, count in stats.channel_message_counts.items():
            ch = out.channels.get(cid)
            if ch is None or (topics is not None and ch.topic not in topics):
                continue
            if counted is not None and cid not in counted:
                continue  # some of its chunks were not read (the selection)
            if len(ch) != count:
                q.problems.append(f"channel {ch.topic}: read {len(ch)} messages, the "
                                  f"summary counts {count}")


