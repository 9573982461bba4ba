"""A log as analyses see it: :class:`TrialLog` (metadata, configuration, channels) and
:class:`ChannelData` (one channel's times and JSON fields as numpy columns).

Built by :func:`vsctl.logio.reader.read_log`; analysis code uses these, never ``mcap``.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import orjson
from numpy.typing import NDArray

if TYPE_CHECKING:
    import pandas as pd

from vsctl.config.load import config_from_table
from vsctl.config.schema import RigConfig
from vsctl.errors import ConfigError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.columns import columns, compiled_columns, decode, numeric_columns
from vsctl.logio.compiled import use_compiled
from vsctl.logio.quality import ReadQuality
from vsctl.logio.select import Window
from vsctl.processes import gc_paused

# the channels whose first message places the trial's start (rig time 0), in this order
T0_TOPICS = (S.TOPIC_ENCODER, S.TOPIC_EVENTS, S.TOPIC_TORQUE, S.TOPIC_CAMERA)


class Payload(NamedTuple):
    """A channel's JSON payloads: ``buffer[start[i]:end[i]]`` is message i's."""

    buffer: bytes
    start: NDArray[np.int64]
    end: NDArray[np.int64]


@dataclass
class ChannelData:
    """One channel: MCAP times and sequences, and its JSON fields as columns (decoded and
    checked against the channel's schema on first use; a bad value is one LogError)."""

    topic: str
    schema_name: str
    log_time: NDArray[np.int64]
    publish_time: NDArray[np.int64]
    sequence: NDArray[np.int64]
    payload: Payload  # the JSON payloads, decoded on first use
    path: str = ""  # the file, named in errors

    def __len__(self) -> int:
        return len(self.payload.start)

    @cached_property
    def raw(self) -> list[bytes]:
        """Every JSON payload as bytes (one object per message: the checked path's input)."""
        b, s, e = self.payload
        return [b[i:j] for i, j in zip(s.tolist(), e.tolist(), strict=True)]

    @cached_property
    def _decoded(self) -> list[dict[str, Any]]:
        with gc_paused(), self._named():
            return decode(self.topic, self.raw, self.sequence)

    @cached_property
    def columns(self) -> dict[str, NDArray[Any]]:
        """Every field as a column: for a channel laid out as vsctl writes it, the compiled
        tokenizer's (or, where it does not pay or the JIT is off, the numeric fast path's);
        else the checked path's, which names the first bad value. All give the same columns."""
        with gc_paused():
            fast = (compiled_columns(self.topic, self.payload) if use_compiled(len(self))
                    else numeric_columns(self.topic, self.raw))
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
        """A pandas table: array fields ``x[i]`` become columns ``x_1, x_2, ...``; objects and
        nested lists are kept as their JSON text."""
        import pandas as pd

        data: dict[str, Any] = {"log_time_ns": self.log_time, "publish_time_ns": self.publish_time,
                                "sequence": self.sequence}
        for key, col in self.columns.items():
            if col.ndim == 2:
                for i in range(col.shape[1]):
                    data[f"{key}_{i + 1}"] = col[:, i]
            elif col.ndim > 2:  # a foreign channel's nested lists: each message's JSON text
                data[key] = [orjson.dumps(m[key]).decode() for m in self.messages]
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
    window: Window | None = None  # the rig-time window read (None: the whole trial)
    selected: frozenset[str] | None = None  # the topics read (None: every topic)

    @property
    def from_start(self) -> bool:
        """The data begins at the trial's first tick (no window, or one from 0 s)."""
        return self.window is None or self.window.from_start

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
        if self.selected is not None and topic not in self.selected:
            raise LogError(f"{self.path}: {topic} is not among the topics selected (--topics), "
                           f"and {needed_for} needs it")
        if ch is not None and len(ch) == 0 and self.window is not None:
            raise LogError(f"{self.path}: no {topic} message in the window "
                           f"{self.window.label()}, and {needed_for} needs it")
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
        for topic in T0_TOPICS:
            ch = self.channels.get(topic)
            if ch is not None and len(ch):
                return int(ch.publish_time[0]) - round(float(ch["t"][0]) * S.NS)
        return 0


def group_events(events: list[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = defaultdict(int)
    for e in events:
        out[str(e.get("level", "?"))] += 1
    return dict(out)
