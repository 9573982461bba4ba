"""The writer's block path (:meth:`LogWriter.take`) writes what writing message by message
(:meth:`LogWriter.write_message`, the recorder's path) writes."""

import io

import numpy as np
import pytest
from mcap.reader import make_reader

from vsctl.config import load_config
from vsctl.logio import schemas as S
from vsctl.logio.writer import LogWriter, TrialMetadata, sample_message
from vsctl.samples import Event, TickBlock
from vsctl.sim.log_blocks import run_trial

META = TrialMetadata("visual-servo", "sim", "sim", {"rates": {"control_hz": 1000.0}},
                     started_at_ns=1_765_000_000_123_456_789)


@pytest.fixture(scope="module")
def samples() -> list:  # type: ignore[type-arg]
    config = load_config(overrides=['trajectory.pd_init_s=0.5'])
    return list(run_trial(config, 1.5))


def _write(samples: list, bulk: bool) -> bytes:  # type: ignore[type-arg]
    buf = io.BytesIO()
    w = LogWriter(buf, META, topics=tuple(S.SCHEMAS))
    if bulk:
        w.take(TickBlock.of(samples))
    else:
        for s in samples:
            w.write_message(*sample_message(s))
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
        w.take(TickBlock.of(list(run_trial(load_config(), 0.002))[1:2]))
