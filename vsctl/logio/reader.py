"""The reader facade: a vsctl-log/1 file into numpy arrays and pandas frames.

One linear pass over the file (``mcap.stream_reader.StreamReader``), so a file whose writer
died — no footer, no summary — is read up to its last complete chunk, and the result says so
(``complete`` is False). Analysis code uses :class:`TrialLog`, never ``mcap`` itself.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Container
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import orjson
from mcap.exceptions import McapError
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import StreamReader
from numpy.typing import NDArray

if TYPE_CHECKING:
    import pandas as pd

from vsctl.config.load import config_from_table
from vsctl.config.schema import RigConfig
from vsctl.errors import ConfigError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.chunks import read_chunk

NS = 1_000_000_000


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


@dataclass
class ScanResult:
    header: Header | None = None
    channels: dict[int, RawChannel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = False  # footer reached
    damage: str | None = None  # what stopped the read early
    bytes_read: int = 0


def scan(path: Path, topics: Container[str] | None = None) -> ScanResult:
    """Read every record of an MCAP file linearly, stopping cleanly at damage. Messages of
    channels whose topic is not in ``topics`` (None: all) are skipped undecoded."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except OSError as err:
        raise LogError(f"{path}: cannot be read ({err.strerror})") from None
    if path.is_dir():
        raise LogError(f"{path}: is a directory, expected an MCAP log file")
    if size == 0:
        raise LogError(f"{path}: empty file, expected an MCAP log")
    out = ScanResult()
    schemas: dict[int, Schema] = {}
    wanted: set[int] | None = None if topics is None else set()

    def on_schema(record: Schema) -> None:
        schemas[record.id] = record

    def on_channel(record: Channel) -> None:
        if record.id in out.channels:
            return  # repeated in the summary section
        sc = schemas.get(record.schema_id)
        out.channels[record.id] = RawChannel(
            record.topic, sc.name if sc else "", record.message_encoding,
            sc.encoding if sc else "", sc.data if sc else b"")
        if wanted is not None and topics is not None and record.topic in topics:
            wanted.add(record.id)

    def on_message(channel_id: int, seq: int, log_time: int, publish_time: int,
                   data: bytes) -> None:
        ch = out.channels.get(channel_id)
        if ch is None:
            raise McapError(f"message on channel {channel_id} before its channel record")
        ch.log_time.append(log_time)
        ch.publish_time.append(publish_time)
        ch.sequence.append(seq)
        ch.data.append(data)

    with open(path, "rb") as stream:
        reader = StreamReader(stream, skip_magic=False, emit_chunks=True)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    read_chunk(record, wanted, on_message, on_schema, on_channel)
                elif isinstance(record, Message):
                    if wanted is None or record.channel_id in wanted:
                        on_message(record.channel_id, record.sequence, record.log_time,
                                   record.publish_time, bytes(record.data))
                elif isinstance(record, Header):
                    out.header = record
                elif isinstance(record, Schema):
                    on_schema(record)
                elif isinstance(record, Channel):
                    on_channel(record)
                elif isinstance(record, Metadata):
                    out.metadata.setdefault(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    out.attachments.setdefault(record.name, bytes(record.data))
                elif isinstance(record, Footer):
                    out.complete = True
        except (McapError, struct.error, EOFError, ValueError, KeyError) as err:
            if out.header is None:
                raise LogError(f"{path}: not an MCAP file ({type(err).__name__})") from None
            out.damage = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
        except Exception as err:  # zstd and lz4 raise their own error types on torn chunks
            if out.header is None:
                raise LogError(f"{path}: not an MCAP file ({type(err).__name__})") from None
            out.damage = type(err).__name__
        out.bytes_read = stream.tell()
    if out.header is None:
        raise LogError(f"{path}: not an MCAP file")
    return out


def _column(values: list[Any]) -> NDArray[Any]:
    first = values[0]
    if isinstance(first, bool):
        return np.asarray(values, dtype=bool)
    if isinstance(first, int) and not isinstance(first, bool):
        arr = np.asarray(values)
        return arr if arr.dtype.kind in "iu" else arr.astype(np.float64)
    if isinstance(first, float) or first is None:
        return np.asarray(values, dtype=np.float64)
    if isinstance(first, list):
        try:
            arr = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            return np.asarray(values, dtype=object)
        if all(isinstance(x, int) for x in first) and np.all(np.isfinite(arr)):
            return arr.astype(np.int64)
        return arr
    return np.asarray(values, dtype=object)


@dataclass
class ChannelData:
    """One channel: MCAP times and sequences, and its JSON fields as columns."""

    topic: str
    schema_name: str
    log_time: NDArray[np.int64]
    publish_time: NDArray[np.int64]
    sequence: NDArray[np.int64]
    raw: list[bytes]  # JSON payloads, decoded on first use

    def __len__(self) -> int:
        return len(self.raw)

    @cached_property
    def messages(self) -> list[dict[str, Any]]:
        try:
            out = [orjson.loads(d) for d in self.raw]
        except orjson.JSONDecodeError:
            raise LogError(f"channel {self.topic} holds a message that is not valid "
                           "JSON") from None
        if out and not all(isinstance(m, dict) for m in out):
            raise LogError(f"channel {self.topic} holds a message that is not a JSON object")
        return out

    @cached_property
    def columns(self) -> dict[str, NDArray[Any]]:
        if not self.messages:
            return {}
        keys = list(self.messages[0])
        cols: dict[str, NDArray[Any]] = {}
        for key in keys:
            try:
                cols[key] = _column([m[key] for m in self.messages])
            except KeyError:
                raise LogError(f"channel {self.topic}: field {key!r} missing in some "
                               "messages") from None
            except ValueError:
                cols[key] = np.asarray([m.get(key) for m in self.messages], dtype=object)
        return cols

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
    complete: bool
    damage: str | None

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
            if ch is not None and len(ch) and "t" in ch.messages[0]:
                return int(ch.publish_time[0]) - round(float(ch.messages[0]["t"]) * NS)
        return 0


def read_log(path: Path | str, topics: tuple[str, ...] | None = None) -> TrialLog:
    """Load a vsctl-log/1 file; LogError (one line) if it is missing, empty, foreign or broken.

    ``topics`` restricts which channels are decoded (all by default)."""
    path = Path(path)
    raw = scan(path, topics)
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
        order = np.argsort(np.asarray(ch.sequence, dtype=np.int64), kind="stable")
        seq = np.asarray(ch.sequence, dtype=np.int64)[order]
        channels[ch.topic] = ChannelData(
            ch.topic, ch.schema_name, np.asarray(ch.log_time, dtype=np.int64)[order],
            np.asarray(ch.publish_time, dtype=np.int64)[order], seq,
            [ch.data[i] for i in order])
    library = raw.header.library if raw.header else ""
    return TrialLog(path, library, trial, raw.metadata.get(S.TRUTH_METADATA), raw.attachments,
                    channels, raw.complete, raw.damage)


def group_events(events: list[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = defaultdict(int)
    for e in events:
        out[str(e.get("level", "?"))] += 1
    return dict(out)
