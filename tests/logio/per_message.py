"""The reference the log writer's one path (:meth:`LogWriter.take`, the bulk encoder and its
compiled kernel) is checked against: each message written on its own — its JSON by
``orjson.dumps`` of the sample's object, one :func:`add_message` each, the 100 ms chunk
rule applied per message. The header (metadata, truth, attachment, schemas, channels) is the
writer's own; only the messages are written here, through the writer's sink."""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np
import orjson

from vsctl.logio.mcap_sink import McapSink
from vsctl.logio.schemas import NS
from vsctl.logio.writer import LogWriter, sample_message
from vsctl.samples import (
    ControllerStateSample,
    EncoderSample,
    Sample,
    TickBlock,
    TorqueSample,
    TruthSample,
)

_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish


def add_message(sink: McapSink, channel_id: int, log_time: int, data: bytes, publish_time: int,
                sequence: int) -> None:
    """One Message record into ``sink``'s open chunk (through :meth:`McapSink.add_packed`)."""
    record = _MESSAGE_HEAD.pack(0x05, 22 + len(data), channel_id, sequence, log_time,
                                publish_time) + data
    sink.add_packed(record, np.array([channel_id], dtype=np.int64),
                    np.array([log_time], dtype=np.int64), np.zeros(1, dtype=np.int64))


def block_samples(block: TickBlock) -> Iterator[Sample]:
    """The block sample by sample, in the order the writer writes them (and the rig link
    streams them, one frame each): per tick its truth, its irregular samples, its encoder,
    torque and state; then the irregular samples after the last tick; not the ``received``
    messages, which are JSON already."""
    b = block
    t, enc = b.t.tolist(), b.encoder.tolist()
    truth = None if b.truth is None else b.truth.tolist()
    counts, torque, dac = b.counts.tolist(), b.torque.tolist(), b.dac.tolist()
    state = None if b.state is None else b.state.tolist()
    mode = None if b.mode is None else b.mode.tolist()
    irregular, j, full = b.irregular, 0, len(counts)
    for i, ti in enumerate(t):
        k = b.k0 + i
        if truth is not None:
            tr = truth[i]
            yield TruthSample(k, ti, (tr[0], tr[1]), (tr[2], tr[3]), (tr[4], tr[5]),
                              (tr[6], tr[7]))
        while j < len(irregular) and irregular[j][0] == i:
            yield irregular[j][1]
            j += 1
        if i >= full:  # the tick that left the joint limits: nothing more
            break
        e, tq = enc[i], torque[i]
        yield EncoderSample(k, ti, (counts[i][0], counts[i][1]), (e[0], e[1]), (e[2], e[3]))
        yield TorqueSample(k, ti, (tq[0], tq[1]), (tq[2], tq[3]), (dac[i][0], dac[i][1]))
        if state is not None and mode is not None:
            o = state[i]
            yield ControllerStateSample(
                k, ti, b.modes[mode[i]], (o[0], o[1]), (o[2], o[3]), (o[4], o[5]),
                (o[6], o[7]), (o[8], o[9]), (o[10], o[11]), (o[12], o[13]), tuple(o[14:]))
    for _, sample in irregular[j:]:
        yield sample


def trial_samples(blocks: Iterable[TickBlock]) -> list[Sample]:
    """A trial's blocks sample by sample (:func:`block_samples`)."""
    return [s for block in blocks for s in block_samples(block)]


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
        seq = int(self._seqs[channel]) if sequence is None else sequence
        self._seqs[channel] = seq + 1
        add_message(self._mcap, channel, log_time=publish if log_time_ns is None else log_time_ns,
                    data=data, publish_time=publish, sequence=seq)
        self.counts[topic] += 1
        if t >= self._next_flush:
            self._mcap.flush()
            self._next_flush = t + self._flush_every
