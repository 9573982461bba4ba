"""The chunk index: the galloping search finds what a linear search finds, and a channel whose
times go backwards makes the reader read every chunk instead of trusting the order."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vsctl.logio import schemas as S
from vsctl.logio.index import _first
from vsctl.logio.reader import read_log
from vsctl.logio.select import selection
from vsctl.logio.writer import LogWriter
from vsctl.samples import Event, TickBlock, TorqueSample

from .test_roundtrip import META


@given(st.integers(0, 60), st.integers(0, 60), st.integers(-5, 70))
def test_the_galloping_search_finds_the_first_true_of_a_monotone_predicate(n, cut, start):
    cut = min(cut, n)
    looked: list[int] = []

    def pred(i: int) -> bool:
        assert 0 <= i < n
        looked.append(i)
        return i >= cut

    assert _first(n, start, pred) == cut
    assert len(set(looked)) <= 2 * (n.bit_length() + 1) + 2


def test_a_channel_out_of_time_order_is_read_whole(tmp_path: Path):
    path = tmp_path / "shuffled.mcap"
    with open(path, "wb") as f:
        w = LogWriter(f, META, topics=(S.TOPIC_EVENTS, S.TOPIC_TORQUE), flush_interval_s=0.1)
        samples: list[TorqueSample | Event] = []
        for k in range(2000):
            t = k / 1000
            samples.append(TorqueSample(k, t, (0.0, 0.0), (0.0, 0.0), (0, 0)))
            if k % 500 == 0:  # events at 0, 0.5, 1 s, then one stamped 0.3 s written at 1.5 s
                te = t - 1.2 if k == 1500 else t
                samples.append(Event(te, "info", f"e{k}", ""))
        w.take(TickBlock.of(samples))
        w.finish()
    whole = read_log(path)
    log = read_log(path, select=selection(start="0.2", end="0.4"))
    q = log.quality
    assert q.selection_note is not None and "backwards" in q.selection_note
    assert q.chunks_read == whole.quality.chunks_read and q.complete
    t = log.channels[S.TOPIC_EVENTS]["t"]
    assert t.tolist() == pytest.approx([0.3])  # tick 1500's event, stamped 0.3 s
