"""The reader facade: a vsctl-log/1 file into numpy arrays and pandas frames.

One linear pass over the file (``mcap.stream_reader.StreamReader``), so a file whose writer
died — no footer, no summary — is read up to its last complete chunk, and the result says so
(``complete`` is False). Analysis code uses :class:`TrialLog`, never ``mcap`` itself.
"""

from __future__ import annotations

import gc
import struct
import zlib
from collections import defaultdict
from collections.abc import Callable, Container, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cached_property
from io import BytesIO
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, TypeVar

import numpy as np
import orjson
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Header, Metadata, Schema, Statistics
from numpy.typing import NDArray

if TYPE_CHECKING:
    import pandas as pd

from vsctl.config.load import config_from_table
from vsctl.config.schema import RigConfig
from vsctl.errors import ConfigError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.chunks import ChunkDamage, Columns, read_chunk
from vsctl.logio.columns import columns, decode, numeric_columns
from vsctl.logio.quality import ReadQuality, notice

NS = 1_000_000_000
MAGIC = b"\x89MCAP0\r\n"
_HEAD = struct.Struct("<BQ")
_FOOTER = struct.Struct("<QQI")
_U32 = struct.Struct("<I")
# every opcode of MCAP 0x01-0x0F; anything else in a vsctl-log/1 file is damage
_KNOWN_OPCODES = frozenset(int(op) for op in Opcode)
R = TypeVar("R")


@dataclass
class RawChannel:
    topic: str
    schema_name: str
    message_encoding: str
    schema_encoding: str
    schema_data: bytes
    log_time: list[int] = field(default_factory=list)
    publish_time: list[int] = field(default_factory=list)
    sequence: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)

    @property
    def columns(self) -> Columns:
        return self.log_time, self.publish_time, self.sequence, self.data


@dataclass
class ScanResult:
    header: Header | None = None
    channels: dict[int, RawChannel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    quality: ReadQuality = field(default_factory=lambda: ReadQuality(""))

    @property
    def complete(self) -> bool:
        """The whole file was read and every CRC and count matched."""
        return self.quality.complete

    @property
    def damage(self) -> str | None:
        return self.quality.damage()


@contextmanager
def gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector: decoding allocates ~10^5 objects that hold no
    cycles, and the collector's passes over them cost several times the decoding itself."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _parse(record_type: Callable[[ReadDataStream], R], body: bytes | memoryview) -> R:
    return record_type(ReadDataStream(BytesIO(body)))


_RECORD_ERRORS = (McapError, struct.error, UnicodeDecodeError)  # a torn or garbled record


def _open(path: Path) -> BinaryIO:
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except OSError as err:
        raise LogError(f"{path}: cannot be read ({err.strerror})") from None
    if path.is_dir():
        raise LogError(f"{path}: is a directory, expected an MCAP log file")
    if not path.is_file():
        raise LogError(f"{path}: not a regular file, expected an MCAP log file")
    if size == 0:
        raise LogError(f"{path}: empty file, expected an MCAP log")
    try:
        return open(path, "rb")
    except OSError as err:
        raise LogError(f"{path}: cannot be read ({err.strerror})") from None


def scan(path: Path, topics: Container[str] | None = None) -> ScanResult:
    """Read every record of an MCAP file, checking every CRC it carries, stopping cleanly at a
    torn record. Chunks that fail a check are skipped and counted; messages of channels whose
    topic is not in ``topics`` (None: all) are skipped undecoded; message indexes are not
    parsed (the reader does not need them). What was found is in ``result.quality``."""
    stream = _open(path)
    with stream:
        try:
            data = stream.read()
        except OSError as err:
            raise LogError(f"{path}: cannot be read ({err.strerror})") from None
    with gc_paused():
        return _scan(path, memoryview(data), len(data), topics)


def _scan(path: Path, buf: memoryview, size: int, topics: Container[str] | None) -> ScanResult:
    out = ScanResult(quality=ReadQuality(str(path)))
    q = out.quality
    if bytes(buf[:8]) != MAGIC:
        raise LogError(f"{path}: not an MCAP file (no MCAP magic at its start)")
    schemas: dict[int, Schema] = {}
    wanted: set[int] | None = None if topics is None else set()
    columns: dict[int, Columns] = {}
    summary_channels: dict[int, Channel] = {}
    summary_schemas: dict[int, Schema] = {}
    stats: Statistics | None = None
    chunk_indexes = 0
    in_summary = False
    data_crc: int | None = None  # the DataEnd record's data_section_crc, checked when not 0

    def on_schema(record: Schema) -> None:
        schemas.setdefault(record.id, record)

    def on_channel(record: Channel) -> None:
        if record.id in out.channels:
            return
        sc = schemas.get(record.schema_id)
        ch = RawChannel(record.topic, sc.name if sc else "", record.message_encoding,
                        sc.encoding if sc else "", sc.data if sc else b"")
        out.channels[record.id] = ch
        columns[record.id] = ch.columns
        if wanted is not None and topics is not None and record.topic in topics:
            wanted.add(record.id)

    pos = 8
    while True:
        if pos == size:
            break
        if pos + 9 > size:
            q.stopped_at = f"byte {pos} (a record header cut short by the end of the file)"
            break
        opcode, length = _HEAD.unpack_from(buf, pos)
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
                try:
                    read_chunk(body, wanted, columns, on_schema, on_channel)
                    q.chunks_read += 1
                except ChunkDamage as err:
                    (q.crc_failures if err.crc else q.problems).append(f"chunk at {where} {err}")
            elif opcode == Opcode.MESSAGE_INDEX:
                pass  # offsets into the chunk just read: not needed for a linear read
            elif opcode == Opcode.MESSAGE:
                channel_id, seq, log_time, publish_time = struct.unpack_from("<HIQQ", body, 0)
                if wanted is None or channel_id in wanted:
                    cols = columns.get(channel_id)
                    if cols is None:
                        q.problems.append(f"a message on unknown channel {channel_id} at {where}")
                    else:
                        cols[0].append(log_time)
                        cols[1].append(publish_time)
                        cols[2].append(seq)
                        cols[3].append(bytes(body[22:]))
            elif opcode == Opcode.SCHEMA:
                schema = _parse(Schema.read, body)
                if in_summary:
                    summary_schemas.setdefault(schema.id, schema)
                else:
                    on_schema(schema)
            elif opcode == Opcode.CHANNEL:
                channel = _parse(Channel.read, body)
                if in_summary:
                    summary_channels.setdefault(channel.id, channel)
                else:
                    on_channel(channel)
            elif opcode == Opcode.HEADER:
                if out.header is not None:
                    q.problems.append(f"a second header record at {where}")
                else:
                    out.header = _parse(Header.read, body)
            elif opcode == Opcode.METADATA:
                meta = _parse(Metadata.read, body)
                out.metadata.setdefault(meta.name, dict(meta.metadata))
            elif opcode == Opcode.ATTACHMENT:
                if len(body) < 4:
                    raise struct.error("attachment record too short")
                (crc,) = _U32.unpack_from(body, len(body) - 4)
                if crc != 0 and zlib.crc32(body[:-4]) != crc:
                    q.crc_failures.append(f"attachment at {where} fails its CRC")
                else:
                    att = _parse(Attachment.read, body)
                    out.attachments.setdefault(att.name, bytes(att.data))
            elif opcode == Opcode.DATA_END:
                (data_crc,) = _U32.unpack_from(body, 0)
                if data_crc != 0 and zlib.crc32(buf[:pos]) != data_crc:
                    q.crc_failures.append("the data section fails its CRC")
                in_summary = True
            elif opcode == Opcode.STATISTICS:
                stats = _parse(Statistics.read, body)
            elif opcode == Opcode.CHUNK_INDEX:
                chunk_indexes += 1
            elif opcode == Opcode.FOOTER:
                summary_start, _, summary_crc = _FOOTER.unpack_from(body, 0)
                q.footer = True
                if bytes(buf[end:end + 8]) != MAGIC:
                    q.problems.append("the file does not end with the MCAP magic after its "
                                      "footer")
                if summary_crc != 0 and summary_start and (
                        summary_start > pos
                        or zlib.crc32(buf[summary_start:body_at + 16]) != summary_crc):
                    q.crc_failures.append("the summary section fails its CRC")
                    stats = None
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
    _cross_check(out, stats, summary_channels, summary_schemas, chunk_indexes, topics)
    q.messages_read = sum(len(ch.data) for ch in out.channels.values())
    times = [t for ch in out.channels.values() if ch.log_time
             for t in (min(ch.log_time), max(ch.log_time))]
    q.seconds_read = (max(times) - min(times)) / NS if times else None
    return out


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"0x{opcode:02x}"


def _cross_check(out: ScanResult, stats: Statistics | None,
                 summary_channels: dict[int, Channel], summary_schemas: dict[int, Schema],
                 chunk_indexes: int, topics: Container[str] | None) -> None:
    """Compare what was read with what the (CRC-checked) summary says the file holds."""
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
        if ch is None or ch.topic != sch.topic or ch.message_encoding != sch.message_encoding:
            q.problems.append(f"channel {cid} ({sch.topic}) differs between the data section "
                              "and the summary")
    for sid, ss in summary_schemas.items():
        if not any(ch.schema_name == ss.name and ch.schema_data == ss.data
                   for ch in out.channels.values()):
            q.problems.append(f"schema {sid} ({ss.name}) differs between the data section "
                              "and the summary")
    if stats is not None and q.chunks_read == q.chunks_expected:
        for cid, count in stats.channel_message_counts.items():
            ch = out.channels.get(cid)
            if ch is None or (topics is not None and ch.topic not in topics):
                continue
            if len(ch.data) != count:
                q.problems.append(f"channel {ch.topic}: read {len(ch.data)} messages, the "
                                  f"summary counts {count}")


@dataclass
class ChannelData:
    """One channel: MCAP times and sequences, and its JSON fields as columns (decoded and
    checked against the channel's schema on first use; a bad value is one LogError)."""

    topic: str
    schema_name: str
    log_time: NDArray[np.int64]
    publish_time: NDArray[np.int64]
    sequence: NDArray[np.int64]
    raw: list[bytes]  # JSON payloads, decoded on first use
    path: str = ""  # the file, named in errors

    def __len__(self) -> int:
        return len(self.raw)

    @cached_property
    def _decoded(self) -> list[dict[str, Any]]:
        with gc_paused(), self._named():
            return decode(self.topic, self.raw, self.sequence)

    @cached_property
    def columns(self) -> dict[str, NDArray[Any]]:
        with gc_paused():
            fast = numeric_columns(self.topic, self.raw)
        if fast is not None:
            return fast
        decoded = self._decoded
        with gc_paused(), self._named():
            return columns(self.topic, decoded, self.sequence)

    @contextmanager
    def _named(self) -> Iterator[None]:
        try:
            yield
        except LogError as err:
            raise LogError(f"{self.path}: {err}" if self.path else str(err)) from None

    @property
    def messages(self) -> list[dict[str, Any]]:
        """The decoded JSON objects, after their fields passed the schema check."""
        _ = self.columns
        return self._decoded

    def __getitem__(self, key: str) -> NDArray[Any]:
        try:
            return self.columns[key]
        except KeyError:
            raise LogError(f"channel {self.topic}: no field {key!r}") from None

    def frame(self) -> pd.DataFrame:
        """A pandas table: array fields ``x[i]`` become columns ``x_1, x_2, ...``."""
        import pandas as pd

        data: dict[str, Any] = {"log_time_ns": self.log_time, "publish_time_ns": self.publish_time,
                                "sequence": self.sequence}
        for key, col in self.columns.items():
            if col.ndim == 2:
                for i in range(col.shape[1]):
                    data[f"{key}_{i + 1}"] = col[:, i]
            else:
                data[key] = col if col.dtype != object else [
                    orjson.dumps(v).decode() if isinstance(v, dict | list) else v for v in col]
        return pd.DataFrame(data)


@dataclass
class TrialLog:
    path: Path
    library: str
    metadata: dict[str, str]
    truth_record: dict[str, str] | None
    attachments: dict[str, bytes]
    channels: dict[str, ChannelData]
    quality: ReadQuality

    @property
    def complete(self) -> bool:
        """The whole file was read and every check passed."""
        return self.quality.complete

    @property
    def damage(self) -> str | None:
        """What is wrong with the file (None when complete)."""
        return self.quality.damage()

    @property
    def experiment(self) -> str:
        return self.metadata.get("experiment", "")

    @property
    def source(self) -> str:
        return self.metadata.get("source", "")

    @cached_property
    def rig_config_table(self) -> dict[str, Any]:
        raw = self.metadata.get("rig_config")
        if raw is None:
            raise LogError(f"{self.path}: the log has no rig_config in its vsctl.trial metadata")
        try:
            table = orjson.loads(raw)
        except orjson.JSONDecodeError:
            raise LogError(f"{self.path}: rig_config metadata is not valid JSON") from None
        if not isinstance(table, dict):
            raise LogError(f"{self.path}: rig_config metadata is not a JSON object")
        return table

    @cached_property
    def config(self) -> RigConfig:
        """The trial's configuration, validated; LogError if incomplete for vsctl."""
        try:
            return config_from_table(self.rig_config_table)
        except ConfigError as err:
            raise LogError(f"{self.path}: the log's rig_config is not a complete vsctl "
                           f"configuration ({err})") from None

    @cached_property
    def experiment_params(self) -> dict[str, Any]:
        raw = self.metadata.get("experiment_params", "{}")
        try:
            value = orjson.loads(raw)
        except orjson.JSONDecodeError:
            raise LogError(f"{self.path}: experiment_params metadata is not valid JSON") from None
        return value if isinstance(value, dict) else {}

    def has(self, topic: str) -> bool:
        return topic in self.channels and len(self.channels[topic]) > 0

    def channel(self, topic: str, needed_for: str = "this command") -> ChannelData:
        """A channel with at least one message, or one clear LogError."""
        ch = self.channels.get(topic)
        if ch is None or len(ch) == 0:
            raise LogError(f"{self.path}: the log has no {topic} channel, which {needed_for} "
                           "needs")
        return ch

    def events(self) -> list[dict[str, Any]]:
        ch = self.channels.get(S.TOPIC_EVENTS)
        return list(ch.messages) if ch else []

    @property
    def t0_ns(self) -> int:
        """Epoch ns of the trial start (publish_time of rig time 0)."""
        for topic in (S.TOPIC_ENCODER, S.TOPIC_EVENTS, S.TOPIC_TORQUE, S.TOPIC_CAMERA):
            ch = self.channels.get(topic)
            if ch is not None and len(ch):
                return int(ch.publish_time[0]) - round(float(ch["t"][0]) * NS)
        return 0


def read_log(path: Path | str, topics: tuple[str, ...] | None = None) -> TrialLog:
    """Load a vsctl-log/1 file; LogError (one line) if it is missing, empty, foreign or broken.

    ``topics`` restricts which channels are decoded (all by default)."""
    path = Path(path)
    raw = scan(path, topics)
    notice(raw.quality)  # every damaged read is told to the user (the CLI watches)
    trial = raw.metadata.get(S.TRIAL_METADATA)
    if trial is None:
        raise LogError(f"{path}: not a vsctl-log/1 file (no {S.TRIAL_METADATA} metadata record)")
    if trial.get("format") != S.FORMAT:
        raise LogError(f"{path}: format {trial.get('format')!r} is not {S.FORMAT}")
    channels: dict[str, ChannelData] = {}
    for ch in raw.channels.values():
        if topics is not None and ch.topic not in topics:
            continue  # skipped undecoded by scan
        if ch.message_encoding != "json":
            raise LogError(f"{path}: channel {ch.topic} has message encoding "
                           f"{ch.message_encoding!r}, vsctl-log/1 requires json")
        seq = np.array(ch.sequence, dtype=np.int64)
        log_time = np.array(ch.log_time, dtype=np.int64)
        publish_time = np.array(ch.publish_time, dtype=np.int64)
        data = ch.data
        if np.any(np.diff(seq) < 0):  # a writer may interleave; analyses want sequence order
            order = np.argsort(seq, kind="stable")
            seq, log_time, publish_time = seq[order], log_time[order], publish_time[order]
            data = [data[i] for i in order]
        channels[ch.topic] = ChannelData(ch.topic, ch.schema_name, log_time, publish_time, seq,
                                         data, str(path))
    library = raw.header.library if raw.header else ""
    return TrialLog(path, library, trial, raw.metadata.get(S.TRUTH_METADATA), raw.attachments,
                    channels, raw.quality)


def group_events(events: list[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = defaultdict(int)
    for e in events:
        out[str(e.get("level", "?"))] += 1
    return dict(out)
