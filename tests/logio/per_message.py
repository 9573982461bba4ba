"""The reference the log writer's one path (:meth:`LogWriter.take`, the bulk encoder and its
compiled kernel) is checked against: each message written on its own — its JSON by
``orjson.dumps`` of the sample's object, one ``McapSink.add_message`` each, the 100 ms chunk
rule applied per message. The header (metadata, truth, attachment, schemas, channels) is the
writer's own; only the messages are written here, through the writer's sink."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import orjson

from vsctl.logio.writer import NS, LogWriter, sample_message
from vsctl.samples import Sample


class PerMessageWriter(LogWriter):
    def write_sample(self, sample: Sample) -> None:
        topic, t, obj = sample_message(sample)
        self.write_message(topic, t, obj)

    def write_samples(self, samples: Iterable[Sample]) -> None:
        for sample in samples:
            self.write_sample(sample)

    def write_message(self, topic: str, t: float, obj: dict[str, Any],
                      log_time_ns: int | None = None, sequence: int | None = None) -> None:
        self.write_raw(topic, t, orjson.dumps(obj), log_time_ns, sequence)

    def write_raw(self, topic: str, t: float, data: bytes, log_time_ns: int | None = None,
                  sequence: int | None = None) -> None:
        """One message: published at rig time ``t``, logged at ``log_time_ns`` (default the
        publish time), ``sequence`` (default its channel's next; the channel counts on after
        it)."""
        channel = self._channels.get(topic)
        if channel is None:
            raise KeyError(f"topic {topic} was not registered with this writer")
        publish = self.t0_ns + round(t * NS)
        seq = self._seq[topic] if sequence is None else sequence
        self._seq[topic] = seq + 1
        self._mcap.add_message(channel, log_time=publish if log_time_ns is None else log_time_ns,
                               data=data, publish_time=publish, sequence=seq)
        self.counts[topic] += 1
        if t >= self._next_flush:
            self._mcap.flush()
            self._next_flush = t + self._flush_every
