"""The bulk encoder (:mod:`vsctl.logio.bulk`): blocks packed by :meth:`LogWriter.take`
against the same samples written one message at a time (each JSON by ``orjson`` from the
writer's message objects) and read back by ``mcap``'s reader and the standard library's
``json``; the encoder's own checks, its programs and its buffer's size at the longest values
each field can hold. Fast with the JIT on or off. Written for the mutants cosmic-ray made of
the module (docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import io

import numpy as np
import pytest

from vsctl.logio import schemas as S
from vsctl.logio.writer import LogWriter, TrialMetadata
from vsctl.samples import TickBlock

from .per_message import PerMessageWriter, block_samples

META = TrialMetadata("visual-servo", "sim", "sim", {"rates": {"control_hz": 1000.0}},
                     started_at_ns=1_765_000_000_123_456_789)
LONGEST_INT = -(2**63 - 1)  # 20 characters, as many as an int64 can need
LONGEST_FLOAT = -1.2345678901234567e-300  # 24 characters: sign, 17 digits, point, exponent


def both(block: TickBlock) -> tuple[bytes, bytes]:
    """The block by the bulk writer and its samples one message at a time."""
    ref, bulk = io.BytesIO(), io.BytesIO()
    a = PerMessageWriter(ref, META, topics=tuple(S.SCHEMAS))
    a.write_samples(block_samples(block))
    a.finish()
    b = LogWriter(bulk, META, topics=tuple(S.SCHEMAS))
    b.take(block)
    b.finish()
    assert b.counts == a.counts
    return bulk.getvalue(), ref.getvalue()


@pytest.mark.parametrize("with_state", [False, True], ids=["no-state", "state"])
def test_ticks_whose_every_value_is_as_long_as_it_can_be_fit_the_buffer(with_state):
    """Every integer 20 characters, every float 24, the tick 19 digits, a rig time of 18
    characters that each of a tick's messages copies: the packed bytes are the per-message
    bytes (a buffer sized for one copy of t per tick was overrun — an IndexError with the JIT
    off, a corrupted heap with it on)."""
    rows = 40
    t = 1234567.1234567891 + np.arange(rows) * 2**-29
    ints = np.full((rows, 2), LONGEST_INT, dtype=np.int64)
    state = np.full((rows, 17), LONGEST_FLOAT) if with_state else None
    mode = np.zeros(rows, dtype=np.int64) if with_state else None
    block = TickBlock(9 * 10**18, t, np.full((rows, 8), LONGEST_FLOAT), ints,
                      np.full((rows, 4), LONGEST_FLOAT), np.full((rows, 4), LONGEST_FLOAT),
                      ints, state, mode, (), ("a-mode-of-some-length",) if with_state else ())
    bulk, ref = both(block)
    assert bulk == ref
