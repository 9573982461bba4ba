"""The vsctl-log/1 writer: one chunked, zstd-compressed MCAP file per trial.

Metadata, truth and the configuration attachment are written first, so a file whose writer was
killed still carries them; the open chunk is flushed at least every ``flush_interval_s`` of rig
time (default 100 ms), so such a file loses at most that much.
"""

from __future__ import annotations

import datetime as dt
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol

import numpy as np
import orjson

from vsctl import __version__
from vsctl.logio import schemas as S
from vsctl.logio.mcap_sink import McapSink
from vsctl.samples import (
    ControllerStateSample,
    EncoderSample,
    Event,
    PixelSample,
    Sample,
    TickBlock,
    TorqueSample,
    TruthSample,
)

if TYPE_CHECKING:
    from vsctl.logio.bulk import Irregular, Packed, TickEncoder

# the channels a writer registers unless told (a simulated trial adds /sim/truth)
TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_STATE, S.TOPIC_EVENTS)


def started_at(t0_ns: int) -> str:
    """The ``started_at`` text (ISO 8601, UTC, ``Z``) of epoch ns ``t0_ns``."""
    started = dt.datetime.fromtimestamp(t0_ns / S.NS, tz=dt.UTC)
    return started.isoformat().replace("+00:00", "Z")


@dataclass(frozen=True)
class TrialMetadata:
    experiment: str
    source: str  # "sim" or "rig"
    rig_id: str
    rig_config: dict[str, Any]
    experiment_params: dict[str, Any] = field(default_factory=dict)
    started_at_ns: int = 0  # epoch ns of trial start (0: now)

    def record(self, t0_ns: int) -> dict[str, str]:
        return {
            "format": S.FORMAT, "experiment": self.experiment, "source": self.source,
            "rig_id": self.rig_id, "started_at": started_at(t0_ns),
            "vsctl_version": __version__,
            "rig_config": orjson.dumps(self.rig_config).decode(),
            "experiment_params": orjson.dumps(self.experiment_params).decode(),
        }


# The vsctl-log/1 channel of each sample type; a sample's fields, in order, are its message's
# JSON object (tuples become JSON arrays).
_TOPIC_OF: dict[type, str] = {
    EncoderSample: S.TOPIC_ENCODER, TorqueSample: S.TOPIC_TORQUE,
    ControllerStateSample: S.TOPIC_STATE, PixelSample: S.TOPIC_CAMERA,
    TruthSample: S.TOPIC_TRUTH, Event: S.TOPIC_EVENTS,
}


def sample_message(sample: Sample) -> tuple[str, float, dict[str, Any]]:
    """(topic, rig time in s, JSON object) of a sample."""
    topic = _TOPIC_OF.get(type(sample))
    if topic is None:
        raise TypeError(f"not a sample: {sample!r}")
    return topic, sample.t, sample._asdict()


class RecordTap(Protocol):
    """Takes the Message records :meth:`LogWriter.take` packs, as it packs them (the live
    view, the log kept in memory): ``topics`` names each channel id."""

    def records(self, packed: Packed, topics: dict[int, str]) -> None: ...


class LogWriter:
    """Write one trial: :meth:`take` per block of its source (the simulated rig's, a replay's,
    the recorder's rig link), then :meth:`finish`. ``stream`` is an open binary file."""

    def __init__(self, stream: IO[bytes], metadata: TrialMetadata, *,
                 rig_toml: str | None = None, truth: dict[str, Any] | None = None,
                 topics: tuple[str, ...] = TOPICS,
                 flush_interval_s: float = 0.1, taps: Sequence[RecordTap] = ()) -> None:
        self._taps = tuple(taps)
        self.library = f"vsctl {__version__}"
        self._mcap = McapSink(stream, profile="", library=self.library)
        self.t0_ns = metadata.started_at_ns or time.time_ns()  # epoch ns of rig time 0
        self.metadata_record = metadata.record(self.t0_ns)  # the vsctl.trial record
        self._mcap.add_metadata(S.TRIAL_METADATA, self.metadata_record)
        self.truth_record = None if truth is None else {"plant": orjson.dumps(truth).decode()}
        if self.truth_record is not None:
            self._mcap.add_metadata(S.TRUTH_METADATA, self.truth_record)
        if rig_toml is not None:
            self._mcap.add_attachment(self.t0_ns, self.t0_ns, "rig.toml", "application/toml",
                                      rig_toml.encode("utf-8"))
        self._channels: dict[str, int] = {}
        for topic in topics:
            name, _ = S.SCHEMAS[topic]
            sid = self._mcap.register_schema(name, "jsonschema", S.schema_bytes(topic))
            self._channels[topic] = self._mcap.register_channel(topic, "json", sid)
        self._seqs = np.zeros(len(topics), dtype=np.int64)  # per channel id, its next sequence
        self._flush_every = flush_interval_s
        self._next_flush = flush_interval_s
        self.counts: dict[str, int] = dict.fromkeys(topics, 0)
        self._topics = {cid: topic for topic, cid in self._channels.items()}
        self._ticks: tuple[Any, TickEncoder] | None = None
        self._mcap.flush()

    def take(self, block: TickBlock) -> None:
        """Write a block (:class:`vsctl.samples.TickBlock`: its ticks and irregular samples in
        the order it gives, packed by :class:`vsctl.logio.bulk.TickEncoder`), then its
        ``received`` messages as they arrived (their JSON, arrival time as log time, the rig's
        sequences). The records also go to the writer's ``taps``, as they are packed."""
        from vsctl.logio.bulk import TickEncoder, state_theta

        ticks = len(block.t) > 0
        truth = block.truth is not None
        key = (state_theta(block), block.modes, ticks, truth)
        if self._ticks is None or self._ticks[0] != key:
            self._ticks = (key, TickEncoder(self._channels, key[0], block.modes, ticks=ticks,
                                            truth=truth))
        encoder = self._ticks[1]
        encoded = [(row, sample_message(s)) for row, s in block.irregular]
        messages: list[Irregular] = [(row, topic, t, orjson.dumps(obj), None, None)
                                     for row, (topic, t, obj) in encoded]
        messages += [(len(block.t), *m) for m in block.received]
        for m in messages:
            if m[1] not in self._channels:
                raise KeyError(f"topic {m[1]} was not registered with this writer")
        ids = self._topics
        packed, self._next_flush = encoder.pack(block, messages, self._channels, self._seqs,
                                                self.t0_ns, self._next_flush,
                                                self._flush_every)
        written = np.bincount(packed.channel[:packed.count], minlength=len(ids)).tolist()
        for cid, topic in ids.items():
            self.counts[topic] += written[cid]
        data = packed.data.data
        first = 0
        for last in [*(np.flatnonzero(packed.flush[:packed.count]) + 1).tolist(), packed.count]:
            if last > first:
                end = packed.size if last == packed.count else int(packed.offset[last])
                begin = int(packed.offset[first])
                self._mcap.add_packed(data[begin:end], packed.channel[first:last],
                                      packed.time[first:last],
                                      packed.offset[first:last] - begin)
                if packed.flush[last - 1]:
                    self._mcap.flush()
            first = last
        for tap in self._taps:
            tap.records(packed, ids)

    def finish(self) -> None:
        """Write the last chunk, the summary and the footer, and flush the stream."""
        self._mcap.finish()


def write_trial(path: Path, blocks: Iterable[TickBlock], metadata: TrialMetadata, *,
                rig_toml: str | None = None, truth: dict[str, Any] | None = None,
                topics: tuple[str, ...] = TOPICS) -> dict[str, int]:
    """Write a trial's blocks to ``path`` (opened here); returns message counts."""
    with open(path, "wb") as stream:
        writer = LogWriter(stream, metadata, rig_toml=rig_toml, truth=truth, topics=topics)
        for block in blocks:
            writer.take(block)
        writer.finish()
    return writer.counts
