"""The bulk encoder (:mod:`vsctl.logio.bulk`): blocks packed by :meth:`LogWriter.take`
against the same samples written one message at a time (each JSON by ``orjson`` from the
writer's message objects) and read back by ``mcap``'s reader and the standard library's
``json``; the encoder's own checks, its programs and its buffer's size at the longest values
each field can hold. Fast with the JIT on or off. Written for the mutants cosmic-ray made of
the module (docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from mcap.reader import make_reader

from vsctl.logio import bulk_kernels as BK
from vsctl.logio import schemas as S
from vsctl.logio.bulk import STATE_PAIRS, TickEncoder, _Program, state_theta
from vsctl.logio.writer import LogWriter, TrialMetadata
from vsctl.samples import Event, TickBlock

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


def longest_block(with_state: bool, rows: int = 40) -> TickBlock:
    """A block whose every value is as long as it can be: integers of 20 characters, floats of
    24, a tick of 19 digits and a rig time of 18 characters."""
    t = 1234567.1234567891 + np.arange(rows) * 2**-29
    ints = np.full((rows, 2), LONGEST_INT, dtype=np.int64)
    state = np.full((rows, 17), LONGEST_FLOAT) if with_state else None
    mode = np.zeros(rows, dtype=np.int64) if with_state else None
    return TickBlock(9 * 10**18, t, np.full((rows, 8), LONGEST_FLOAT), ints,
                     np.full((rows, 4), LONGEST_FLOAT), np.full((rows, 4), LONGEST_FLOAT),
                     ints, state, mode, (), ("a-mode-of-some-length",) if with_state else ())


@pytest.mark.parametrize("with_state", [False, True], ids=["no-state", "state"])
def test_ticks_whose_every_value_is_as_long_as_it_can_be_fit_the_buffer(with_state):
    """Every integer 20 characters, every float 24, the tick 19 digits, a rig time of 18
    characters that each of a tick's messages copies: the packed bytes are the per-message
    bytes (a buffer sized for one copy of t per tick was overrun — an IndexError with the JIT
    off, a corrupted heap with it on)."""
    block = longest_block(with_state)
    bulk, ref = both(block)
    assert bulk == ref


def test_the_mode_strings_of_unequal_lengths_fit_at_the_longest():
    """The buffer allows each string field the longest mode's length."""
    rows = 30
    t = 0.1 + np.arange(rows) * 2**-29
    ints = np.full((rows, 2), LONGEST_INT, dtype=np.int64)
    full = np.full((rows, 4), LONGEST_FLOAT)
    block = TickBlock(10**18, t, np.full((rows, 8), LONGEST_FLOAT), ints, full, full, ints,
                      np.full((rows, 17), LONGEST_FLOAT), np.ones(rows, dtype=np.int64), (),
                      ("s", "a-mode-name-of-forty-characters-or-more", "mid-length"))
    bulk, ref = both(block)
    assert bulk == ref


def test_a_long_event_after_one_tick_fits_the_buffer():
    """An irregular message's JSON is copied whole: a 20 kB event after a single tick."""
    t = np.array([0.001])
    ints = np.array([[1, 2]], dtype=np.int64)
    text = "x" * 20_000
    block = TickBlock(1, t, np.zeros((1, 8)), ints, np.ones((1, 4)), np.ones((1, 4)), ints,
                      irregular=[(0, Event(0.001, "info", "note", text)),
                                 (1, Event(0.0015, "info", "late", text[:9_000]))])
    bulk, ref = both(block)
    assert bulk == ref
    events = [json.loads(m.data) for _, _, m in make_reader(io.BytesIO(bulk)).iter_messages(
        topics=[S.TOPIC_EVENTS])]
    assert [(e["code"], len(e["text"])) for e in events] == [("note", 20_000), ("late", 9_000)]


def test_a_state_without_theta_writes_an_empty_array():
    rows = 4
    t = np.arange(rows) / 1000.0
    ints = np.arange(2 * rows, dtype=np.int64).reshape(rows, 2)
    state = np.arange(14 * rows, dtype=np.float64).reshape(rows, 14) / 8
    block = TickBlock(0, t, np.zeros((rows, 8)), ints, np.ones((rows, 4)), np.ones((rows, 4)),
                      ints, state, np.zeros(rows, dtype=np.int64), (), ("hold",))
    assert state_theta(block) == 0
    bulk, ref = both(block)
    assert bulk == ref
    states = [json.loads(m.data) for _, _, m in make_reader(io.BytesIO(bulk)).iter_messages(
        topics=[S.TOPIC_STATE])]
    assert [s["theta_hat"] for s in states] == [[]] * rows
    assert states[1]["xr_dot"] == [(14 + 12) / 8, (14 + 13) / 8]


def test_the_fields_of_each_channel_are_the_writers_in_its_order():
    """Keys and order of every one-per-tick message as the per-message writer writes them,
    and each value read from the block's own arrays."""
    rows, n_theta = 3, 2
    rng = np.random.default_rng(8)
    t = np.array([0.25, 0.5, 0.75])
    truth, enc, tq = rng.normal(size=(rows, 8)), rng.normal(size=(rows, 4)), rng.normal(
        size=(rows, 4))
    counts = rng.integers(-99, 99, (rows, 2))
    dac = rng.integers(-99, 99, (rows, 2))
    state = rng.normal(size=(rows, 14 + n_theta))
    block = TickBlock(40, t, truth, counts, enc, tq, dac, state, np.array([1, 0, 1]), (),
                      ("pd-init", "visual-servo"))
    bulk, ref = both(block)
    assert bulk == ref
    got: dict[str, list[dict]] = {}
    for _, channel, m in make_reader(io.BytesIO(bulk)).iter_messages():
        got.setdefault(channel.topic, []).append(json.loads(m.data))
    for i in range(rows):
        assert got[S.TOPIC_TRUTH][i] == {"tick": 40 + i, "t": t[i], "q": truth[i, 0:2].tolist(),
                                         "qd": truth[i, 2:4].tolist(),
                                         "z": truth[i, 4:6].tolist(),
                                         "xs": truth[i, 6:8].tolist()}
        assert list(got[S.TOPIC_TRUTH][i]) == ["tick", "t", "q", "qd", "z", "xs"]
        assert got[S.TOPIC_ENCODER][i] == {"tick": 40 + i, "t": t[i],
                                           "counts": counts[i].tolist(),
                                           "q": enc[i, 0:2].tolist(), "qd": enc[i, 2:4].tolist()}
        assert list(got[S.TOPIC_ENCODER][i]) == ["tick", "t", "counts", "q", "qd"]
        assert got[S.TOPIC_TORQUE][i] == {"tick": 40 + i, "t": t[i], "tau": tq[i, 0:2].tolist(),
                                          "tau_demand": tq[i, 2:4].tolist(),
                                          "dac": dac[i].tolist()}
        assert list(got[S.TOPIC_TORQUE][i]) == ["tick", "t", "tau", "tau_demand", "dac"]
        s = got[S.TOPIC_STATE][i]
        assert list(s) == ["tick", "t", "mode", *STATE_PAIRS, "theta_hat"]
        assert (s["tick"], s["t"], s["mode"]) == (40 + i, t[i], ["visual-servo", "pd-init",
                                                                 "visual-servo"][i])
        for k, name in enumerate(STATE_PAIRS):
            assert s[name] == state[i, 2 * k:2 * k + 2].tolist()
        assert s["theta_hat"] == state[i, 14:].tolist()


def test_a_field_of_an_unknown_kind_is_refused():
    with pytest.raises(ValueError, match=r"^field x: unknown value kind 'float'$"):
        _Program().fields([("tick", ("tick", 0, 1)), ("x", ("float", 3, 1))])


def test_a_program_is_its_literals_and_values_in_order():
    """``{"tick":<tick>,"v":[<floats 2..4>],"n":[<int 5>,<int 6>],"m":<string 1>}``."""
    p = _Program()
    p.fields([("tick", ("tick", 0, 1)), ("v", ("floats", 2, 3)), ("n", ("ints", 5, 2)),
              ("m", ("s", 1, 1)), ("e", ("floats", 9, 0)), ("f", ("f", 7, 1))])
    lits = bytes(p.lits)
    parts = [(lits[a:a + n], kind, col, count) for a, n, kind, col, count in p.ops]
    assert parts == [(b'{"tick":', BK.OP_TICK, 0, 1), (b',"v":[', BK.OP_FLOATS, 2, 3),
                     (b'],"n":[', BK.OP_INT, 5, 1), (b",", BK.OP_INT, 6, 1),
                     (b'],"m":', BK.OP_STRING, 1, 1), (b',"e":[],"f":', BK.OP_FLOATS, 7, 1),
                     (b"}", BK.OP_LITERAL, 0, 1)]
    assert p.pending == b""


def test_an_encoder_needs_each_of_its_channels_registered():
    ids = {S.TOPIC_TRUTH: 1, S.TOPIC_ENCODER: 2, S.TOPIC_TORQUE: 3, S.TOPIC_STATE: 4}
    for missing in ids:
        channels = {k: v for k, v in ids.items() if k != missing}
        with pytest.raises(KeyError, match=f"topic {missing} was not registered"):
            TickEncoder(channels, 3)
    TickEncoder({S.TOPIC_ENCODER: 2, S.TOPIC_TORQUE: 3}, None, truth=False)  # needs no more
    TickEncoder({}, 3, ticks=False)  # samples only: no channel needed
    enc = TickEncoder(ids, 3)
    assert enc.channels.tolist() == [1, 2, 3, 4] and enc.n_cols == 17 + 14 + 3
    assert TickEncoder(ids, None).channels.tolist() == [1, 2, 3]
    assert TickEncoder(ids, None).n_cols == 17


def test_an_encoder_refuses_a_block_it_cannot_write():
    ids = {S.TOPIC_TRUTH: 0, S.TOPIC_ENCODER: 1, S.TOPIC_TORQUE: 2, S.TOPIC_STATE: 3}
    rows = 2
    t = np.array([0.0, 0.001])
    ints = np.zeros((rows, 2), dtype=np.int64)
    seqs = np.zeros(4, dtype=np.int64)
    plain = TickBlock(0, t, None, ints, np.zeros((rows, 4)), np.zeros((rows, 4)), ints)
    with pytest.raises(ValueError, match=r"^this writer's ticks carry /sim/truth: truth is "
                                         r"needed$"):
        TickEncoder(ids, None).pack(plain, [], ids, seqs, 0, 0.1, 0.1)
    truth = TickBlock(0, t, np.zeros((rows, 8)), ints, np.zeros((rows, 4)),
                      np.zeros((rows, 4)), ints)
    with pytest.raises(ValueError, match=r"^this writer's ticks carry /controller/state: "
                                         r"state and mode are needed$"):
        TickEncoder(ids, 3).pack(truth, [], ids, seqs, 0, 0.1, 0.1)
    with pytest.raises(ValueError, match=r"^this encoder packs blocks of samples only"):
        TickEncoder(ids, None, ticks=False).pack(truth, [], ids, seqs, 0, 0.1, 0.1)
    event = b'{"t":0.0}'
    for rows_of in ([-1], [1, 0]):
        irregular = [(r, S.TOPIC_TRUTH, 0.0, event, None, None) for r in rows_of]
        with pytest.raises(ValueError, match=r"^irregular messages must come sorted by row, "
                                             r"rows ≥ 0"):
            TickEncoder(ids, None).pack(truth, irregular, ids, seqs, 0, 0.1, 0.1)
    # rows in order, equal ones and ones past the block are fine
    packed, _ = TickEncoder(ids, None).pack(
        truth, [(r, S.TOPIC_TRUTH, 0.0, event, None, None) for r in (0, 0, 1, 5)], ids, seqs,
        0, 0.1, 0.1)
    assert packed.count == rows * 3 + 4


def test_state_theta_is_the_state_columns_beyond_the_seven_pairs():
    t = np.zeros(1)
    ints = np.zeros((1, 2), dtype=np.int64)
    base = (0, t, np.zeros((1, 8)), ints, np.zeros((1, 4)), np.zeros((1, 4)), ints)
    assert state_theta(TickBlock(*base)) is None
    assert state_theta(TickBlock(*base, np.zeros((1, 21)), np.zeros(1, dtype=np.int64))) == 7


@pytest.mark.parametrize("with_state", [False, True], ids=["no-state", "state"])
def test_the_buffer_at_the_longest_values_has_no_room_beyond_what_is_worked_out(with_state):
    """At the longest values (integers of 20 characters, ticks of 19 digits) the buffer's
    only spare bytes are orjson's separators the messages do not copy — its brackets and the
    commas between fields and rows (per row: the number of columns, less the commas inside
    the arrays a tick's messages copy) — and one per tick field (19 digits of 20 allowed)."""
    rows = 40
    block = longest_block(with_state, rows)
    ids = {S.TOPIC_TRUTH: 0, S.TOPIC_ENCODER: 1, S.TOPIC_TORQUE: 2, S.TOPIC_STATE: 3}
    encoder = TickEncoder(ids, 3 if with_state else None, block.modes)
    packed, _ = encoder.pack(block, [], ids, np.zeros(4, dtype=np.int64), 0, 0.1, 0.1)
    # columns: t, truth 8, encoder 4, torque 4 (, state 14 + θ̂ 3); commas copied: one in
    # each pair (truth 4, encoder 2, torque 2, state 7) and θ̂'s 2; tick fields: one a message
    columns, copied, ticks = (34, 17, 4) if with_state else (17, 8, 3)
    spare = (rows * columns + 1) - rows * copied + rows * ticks
    assert len(packed.data) - packed.size == spare
    assert packed.count == rows * ticks
