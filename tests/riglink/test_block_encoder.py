"""The block encoder: a block's frames at once are the frames of its samples one by one
(:func:`tests.riglink.rigtools.sample_frame`, the wire's reference), sequences counted on
across blocks."""

from __future__ import annotations

import numpy as np
import pytest

from tests.logio.per_message import block_samples
from tests.riglink.rigtools import sample_frame, stream_of
from vsctl.config import load_config
from vsctl.riglink import protocol as P
from vsctl.samples import EncoderSample, Event, Received, TickBlock
from vsctl.sim.log_blocks import trial_blocks


def one_by_one(blocks: list[TickBlock]) -> tuple[list[bytes], list[int], list[int], list[float]]:
    """Each sample's frame, stream, sequence and time, sample by sample."""
    seq: dict[int, int] = {}
    frames, streams, seqs, times = [], [], [], []
    for block in blocks:
        for sample in block_samples(block):
            stream = stream_of(sample)
            n = seq.get(stream, 0)
            seq[stream] = n + 1
            frames.append(sample_frame(stream, n, sample))
            streams.append(stream)
            seqs.append(n)
            times.append(sample.t)
    return frames, streams, seqs, times


@pytest.mark.parametrize("overrides", [
    ["trajectory.pd_init_s=0.1", "robot.q_max=[3.0, 1.2]",  # ends at the joint limits
     "robot.qd_max=[20.0, 20.0]"],  # (its fast PD move passes the default speed limits)
    ["trajectory.pd_init_s=0.5", "controller.kind=sosm"],
])
def test_a_trials_blocks_encoded_at_once_are_its_samples_frames_one_by_one(overrides):
    blocks = list(trial_blocks(load_config(overrides=overrides), 2.5, block_ticks=137))
    encoder = P.BlockEncoder()
    encoded = [encoder.encode(b) for b in blocks]
    frames, streams, seqs, times = one_by_one(blocks)
    assert b"".join(f.data for f in encoded) == b"".join(frames)
    assert np.concatenate([f.stream for f in encoded]).tolist() == streams
    assert np.concatenate([f.seq for f in encoded]).tolist() == seqs
    assert np.concatenate([f.t for f in encoded]).tolist() == times
    for f in encoded:
        lengths = np.diff(f.end, prepend=0)
        assert lengths.tolist() == [int.from_bytes(f.data[a:a + 4], "big") + 4
                                    for a in (f.end - lengths).tolist()]
    assert encoder.seq == {s: streams.count(s) for s in P.STREAM_NAMES}
    assert any(isinstance(s, Event) and s.code == "joint-limit" for b in blocks
               for _, s in b.irregular) == ("robot.q_max=[3.0, 1.2]" in overrides)


def test_samples_of_a_one_per_tick_stream_in_a_block_of_samples_number_on_and_a_head_cuts():
    encoder = P.BlockEncoder()
    encoder.seq[P.STREAM_ENCODER] = 7
    samples = [EncoderSample(3, 0.003, (1, -2), (0.1, 0.2), (0.3, 0.4)),
               Event(0.003, "info", "x", "text", {"a": [1, 2]}),
               EncoderSample(4, 0.004, (2, -3), (0.1, 0.2), (0.3, 0.4))]
    frames = encoder.encode(TickBlock.of(samples))
    assert frames.data == b"".join([sample_frame(P.STREAM_ENCODER, 7, samples[0]),
                                    sample_frame(P.STREAM_EVENTS, 0, samples[1]),
                                    sample_frame(P.STREAM_ENCODER, 8, samples[2])])
    assert encoder.seq[P.STREAM_ENCODER] == 9
    head = frames.head(2)
    assert head.data == frames.data[:int(frames.end[1])] and head.seq.tolist() == [7, 0]
    assert len(frames.head(0)) == 0 and frames.head(0).data == b""
    empty = encoder.encode(TickBlock.of([]))  # the end of a trial that ended by itself
    assert len(empty) == 0 and empty.data == b"" and encoder.seq[P.STREAM_ENCODER] == 9


def test_received_messages_and_counts_beyond_32_bits_are_refused():
    encoder = P.BlockEncoder()
    with pytest.raises(ValueError, match="received"):
        encoder.encode(TickBlock.of(received=[Received("/rig/events", 0.0, b"{}", 0)]))
    block = next(b for b in trial_blocks(load_config(), 0.01) if b.rows)
    counts = block.counts.copy()
    counts[0, 0] = 2**31
    wide = TickBlock(block.k0, block.t, block.truth, counts, block.encoder, block.torque,
                     block.dac, block.state, block.mode, block.irregular, block.modes)
    with pytest.raises(P.ProtocolError, match="32 bits"):
        encoder.encode(wide)
