"""The writer's one path (:meth:`LogWriter.take`) writes what writing message by message (the
reference, :class:`tests.logio.per_message.PerMessageWriter`) writes: a block of samples, and
a block of messages as a rig link delivered them (their log times and the rig's sequences)."""

import io

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader

from vsctl.config import load_config
from vsctl.logio import schemas as S
from vsctl.logio.writer import LogWriter, TrialMetadata, sample_message
from vsctl.samples import Event, Received, TickBlock
from vsctl.sim.log_blocks import trial_blocks

from .per_message import PerMessageWriter, block_samples, trial_samples

META = TrialMetadata("visual-servo", "sim", "sim", {"rates": {"control_hz": 1000.0}},
                     started_at_ns=1_765_000_000_123_456_789)


@pytest.fixture(scope="module")
def samples() -> list:  # type: ignore[type-arg]
    config = load_config(overrides=['trajectory.pd_init_s=0.5'])
    return trial_samples(trial_blocks(config, 1.5))


def _write(samples: list, bulk: bool) -> bytes:  # type: ignore[type-arg]
    buf = io.BytesIO()
    if bulk:
        w = LogWriter(buf, META, topics=tuple(S.SCHEMAS))
        w.take(TickBlock.of(samples))
    else:
        w = PerMessageWriter(buf, META, topics=tuple(S.SCHEMAS))
        w.write_samples(samples)
    w.finish()
    return buf.getvalue()


def test_a_block_of_samples_gives_the_bytes_of_writing_them_message_by_message(samples):
    assert {type(s).__name__ for s in samples} >= {"EncoderSample", "TorqueSample", "Event",
                                                    "PixelSample", "TruthSample",
                                                    "ControllerStateSample"}
    assert _write(samples, bulk=True) == _write(samples, bulk=False)


def test_chunks_still_close_every_100_ms_of_rig_time(samples):
    reader = make_reader(io.BytesIO(_write(samples, bulk=True)))
    summary = reader.get_summary()
    assert summary is not None
    ends = np.array([c.message_end_time for c in summary.chunk_indexes])
    assert len(ends) >= 14  # 1.5 s of trial
    # a chunk is written once 100 ms of rig time have passed since the last: at most one tick
    # (1 ms) later
    assert np.all(np.diff(ends) <= 101_000_000)
    messages = sum(1 for _ in reader.iter_messages())
    assert messages == len(samples)


def test_a_foreign_object_or_an_unregistered_topic_is_refused():
    w = LogWriter(io.BytesIO(), META, topics=(S.TOPIC_EVENTS,))
    with pytest.raises(TypeError, match="not a sample"):
        w.take(TickBlock.of([object()]))  # type: ignore[list-item]
    with pytest.raises(TypeError, match="not a sample"):
        sample_message(object())  # type: ignore[arg-type]
    w.take(TickBlock.of([Event(0.0, "info", "x", "text", {"a": [1, 2]})]))
    with pytest.raises(KeyError, match="not registered"):
        truth = next(block_samples([*trial_blocks(load_config(), 0.002)][1]))
        w.take(TickBlock.of([truth]))


def test_received_messages_keep_their_json_arrival_times_and_the_rigs_sequences(samples):
    """What the recorder hands the writer: the rig's messages as they came (gaps in the
    sequences where samples were lost, arrival times that are not the rig's), its own events
    among them numbered by their channel."""
    rng = np.random.default_rng(7)
    received, seq = [], dict.fromkeys(S.SCHEMAS, 0)
    arrival = META.started_at_ns
    for n, s in enumerate(samples):
        topic, t, obj = sample_message(s)
        arrival += int(rng.integers(0, 400_000))
        seq[topic] += 1 + int(rng.random() < 0.02)  # now and then one lost before
        received.append(Received(topic, t, orjson.dumps(obj), arrival, seq[topic]))
        if n % 250 == 0:  # one of the recorder's own
            _, _, own = sample_message(Event(t, "warning", "samples-lost", f"{n}"))
            received.append(Received(S.TOPIC_EVENTS, t, orjson.dumps(own), arrival))
    assert any(m.sequence is None for m in received)
    bulk, one = io.BytesIO(), io.BytesIO()
    w = LogWriter(bulk, META, topics=tuple(S.SCHEMAS))
    for start in range(0, len(received), 997):  # blocks of any size, the chunks across them
        w.take(TickBlock.of(received=received[start:start + 997]))
    w.finish()
    ref = PerMessageWriter(one, META, topics=tuple(S.SCHEMAS))
    for m in received:
        ref.write_raw(m.topic, m.t, m.data, m.log_time_ns, m.sequence)
    ref.finish()
    assert w.counts == ref.counts and sum(w.counts.values()) == len(received)
    assert bulk.getvalue() == one.getvalue()
    # in the file: each message's arrival time, the rig's sequence or its channel's next
    after: dict[str, int] = {}
    want = []
    for m in received:
        n = after.get(m.topic, 0) if m.sequence is None else m.sequence
        after[m.topic] = n + 1
        want.append((m.topic, m.log_time_ns, n, m.data))
    log = make_reader(io.BytesIO(bulk.getvalue()))
    got = [(c.topic, m.log_time, m.sequence, m.data)
           for _, c, m in log.iter_messages(log_time_order=False)]
    assert got == want
