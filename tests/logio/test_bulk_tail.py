"""The bulk writer's tail, directly: the tick that ends a trial and the messages after the rows.

A block whose last tick left the joint limits has ``full`` < ``rows``: that tick's truth and
its irregular messages are written and nothing more, and irregular messages of a row beyond the
block follow its last row (:func:`vsctl.logio.bulk_kernels.pack_ticks`). Both are compared
here, byte for byte, with the per-sample writer on the same samples in the rig's order — with
and without the controller state, on random (asymmetric) values.
"""

from __future__ import annotations

import io

import numpy as np
import pytest

from vsctl.logio import schemas as S
from vsctl.logio.bulk import STATE_PAIRS
from vsctl.logio.writer import LogWriter, TrialMetadata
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

from .per_message import PerMessageWriter, block_samples

META = TrialMetadata("visual-servo", "sim", "sim", {"rates": {"control_hz": 1000.0}},
                     started_at_ns=1_765_000_000_123_456_789)
MODES = ("pd-init", "visual-servo")
K0, ROWS, FULL, N_THETA = 7, 5, 4, 3


def pair(a: np.ndarray) -> tuple[float, float]:
    return float(a[0]), float(a[1])


def case(with_state: bool, seed: int) -> tuple[TickBlock, list[tuple[int, Sample]],
                                               list[Sample]]:
    rng = np.random.default_rng(seed)
    t = (K0 + np.arange(ROWS)) / 1000.0
    truth = rng.normal(size=(ROWS, 8))
    encoder = rng.normal(size=(ROWS, 4))
    counts = rng.integers(-5000, 5000, size=(FULL, 2))
    torque = rng.normal(size=(FULL, 4))
    dac = rng.integers(-8192, 8191, size=(FULL, 2))
    state = rng.normal(size=(FULL, 14 + N_THETA)) if with_state else None
    mode = np.array([0, 0, 1, 1])[:FULL] if with_state else None
    irregular: list[tuple[int, Sample]] = [
        (1, PixelSample(3, float(t[1]) - 0.035, K0 + 1, (301.25, 188.0), True)),
        (1, Event(float(t[1]), "warning", "saturation", "joint 2 saturated", {"joint": 2})),
        (FULL, Event(float(t[FULL]), "error", "joint-limit", "joint 1 left its limits")),
        (ROWS, Event(float(t[-1]) + 0.0005, "info", "trial-end", "after the last row")),
        (ROWS + 3, Event(float(t[-1]) + 0.002, "info", "stopped", "later still")),
    ]
    block = TickBlock(K0, t, truth, counts, encoder, torque, dac, state, mode, irregular,
                      MODES if with_state else ())
    samples: list[Sample] = []
    j = 0
    for i in range(ROWS):
        tr = truth[i]
        samples.append(TruthSample(K0 + i, float(t[i]), pair(tr[0:2]), pair(tr[2:4]),
                                   pair(tr[4:6]), pair(tr[6:8])))
        while j < len(irregular) and irregular[j][0] == i:
            samples.append(irregular[j][1])
            j += 1
        if i >= FULL:
            break
        samples.append(EncoderSample(K0 + i, float(t[i]), (int(counts[i, 0]), int(counts[i, 1])),
                                     pair(encoder[i, 0:2]), pair(encoder[i, 2:4])))
        samples.append(TorqueSample(K0 + i, float(t[i]), pair(torque[i, 0:2]),
                                    pair(torque[i, 2:4]), (int(dac[i, 0]), int(dac[i, 1]))))
        if state is not None and mode is not None:
            s = state[i]
            fields = [pair(s[2 * k:2 * k + 2]) for k in range(len(STATE_PAIRS))]
            samples.append(ControllerStateSample(K0 + i, float(t[i]), MODES[mode[i]], *fields,
                                                 tuple(float(v) for v in s[14:])))
    samples += [s for _, s in irregular[j:]]
    return block, irregular, samples


def written(block: TickBlock, samples: list[Sample]) -> tuple[dict[str, int], dict[str, int]]:
    """The block by the bulk writer and its samples one message at a time: each one's
    message counts (bulk, per sample), its bytes checked equal."""
    per_sample, bulk = io.BytesIO(), io.BytesIO()
    a = PerMessageWriter(per_sample, META, topics=tuple(S.SCHEMAS))
    a.write_samples(samples)
    a.finish()
    b = LogWriter(bulk, META, topics=tuple(S.SCHEMAS))
    b.take(block)
    b.finish()
    assert bulk.getvalue() == per_sample.getvalue()
    return b.counts, a.counts


@pytest.mark.parametrize("with_state", [False, True], ids=["no-state", "state"])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_last_tick_and_the_messages_after_the_rows_are_the_per_sample_bytes(
        with_state: bool, seed: int) -> None:
    block, _, samples = case(with_state, seed)
    assert len([s for s in samples if isinstance(s, Event)]) == 4  # all four placed
    bulk, per_sample = written(block, samples)
    assert bulk == per_sample
    assert bulk[S.TOPIC_TRUTH] == ROWS and bulk[S.TOPIC_ENCODER] == FULL


@pytest.mark.parametrize("with_state", [False, True], ids=["no-state", "state"])
def test_ticks_without_truth_lead_each_row_with_its_irregular_messages(with_state: bool) -> None:
    """A replay's blocks: no /sim/truth, every tick full; a row's frames and events come
    before its encoder sample, those beyond the rows after the last."""
    rng = np.random.default_rng(5)
    t = (K0 + np.arange(ROWS)) / 1000.0
    encoder, torque = rng.normal(size=(ROWS, 4)), rng.normal(size=(ROWS, 4))
    counts, dac = rng.integers(-5000, 5000, size=(ROWS, 2)), rng.integers(-99, 99, (ROWS, 2))
    state = rng.normal(size=(ROWS, 14 + N_THETA)) if with_state else None
    mode = np.array([0, 0, 1, 1, 0]) if with_state else None
    irregular: list[tuple[int, Sample]] = [
        (0, Event(float(t[0]), "info", "trial-start", "first")),
        (2, PixelSample(3, float(t[2]) - 0.035, K0 + 2, (301.25, 188.0), False)),
        (2, Event(float(t[2]), "warning", "invalid-frame", "out of view")),
        (ROWS, Event(float(t[-1]) + 0.0005, "info", "trial-end", "after the last row")),
    ]
    block = TickBlock(K0, t, None, counts, encoder, torque, dac, state, mode, irregular,
                      MODES if with_state else ())
    samples = list(block_samples(block))
    assert not any(isinstance(s, TruthSample) for s in samples)
    assert [type(s).__name__ for s in samples[:3]] == ["Event", "EncoderSample",
                                                       "TorqueSample"]
    bulk, per_sample = written(block, samples)
    assert bulk == per_sample and bulk[S.TOPIC_TRUTH] == 0


def test_a_tick_without_truth_cannot_be_cut_short() -> None:
    block, _, _ = case(False, 0)
    cut = TickBlock(block.k0, block.t, None, block.counts, block.encoder, block.torque,
                    block.dac)
    with pytest.raises(ValueError, match="ticks without truth are all full"):
        LogWriter(io.BytesIO(), META, topics=tuple(S.SCHEMAS)).take(cut)
