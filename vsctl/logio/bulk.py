"""The bulk encoder: a :class:`~vsctl.samples.TickBlock` into MCAP Message records, in one pass
(see docs/speed.md, *The writer*).

Per message: the JSON of its sample record (keys in field order, orjson's number format), its
sequence, log and publish time, and the 100 ms chunk rule. The block's floats are formatted by
one ``orjson`` call and :func:`vsctl.logio.bulk_kernels.pack_ticks` assembles the records; the
irregular messages (frames, events) come encoded one by one. A tick's messages are, in order:
``/sim/truth``; the tick's irregular messages; ``/rig/encoder``, ``/rig/torque`` and (when
given) ``/controller/state``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import orjson
from numpy.typing import NDArray

from vsctl.logio import bulk_kernels as BK
from vsctl.logio import schemas as S
from vsctl.samples import TickBlock

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Columns of a block's float matrix (one row per tick; orjson formats it in one call) and of
# its integer matrix.
F_T, F_TRUTH, F_ENCODER, F_TORQUE, F_STATE = 0, 1, 9, 13, 17
I_COUNTS, I_DAC, I_MODE = 0, 2, 4
INT_COLUMNS = 5
STATE_PAIRS = ("xsd", "xsd_dot", "xs_hat", "xs_dot_hat", "s_sdelta", "sq_hat", "xr_dot")

# A field's value (kind, column, count): "tick" (the tick number), "f" (the float in that
# column), "floats" (a JSON array of the floats in ``count`` consecutive columns), "ints" (of
# integers), "s" (the string whose index is in that integer column).
Value = tuple[str, int, int]
TICK: Value = ("tick", 0, 1)
T: Value = ("f", F_T, 1)


def channel_fields(n_theta: int) -> dict[str, list[tuple[str, Value]]]:
    """Each one-per-tick channel's JSON fields (its sample record's, in order) and where
    their values are in a block's matrices."""
    state: list[tuple[str, Value]] = [("tick", TICK), ("t", T), ("mode", ("s", I_MODE, 1))]
    state += [(name, ("floats", F_STATE + 2 * k, 2)) for k, name in enumerate(STATE_PAIRS)]
    state.append(("theta_hat", ("floats", F_STATE + 14, n_theta)))
    return {
        S.TOPIC_TRUTH: [("tick", TICK), ("t", T), ("q", ("floats", F_TRUTH, 2)),
                        ("qd", ("floats", F_TRUTH + 2, 2)), ("z", ("floats", F_TRUTH + 4, 2)),
                        ("xs", ("floats", F_TRUTH + 6, 2))],
        S.TOPIC_ENCODER: [("tick", TICK), ("t", T), ("counts", ("ints", I_COUNTS, 2)),
                          ("q", ("floats", F_ENCODER, 2)), ("qd", ("floats", F_ENCODER + 2, 2))],
        S.TOPIC_TORQUE: [("tick", TICK), ("t", T), ("tau", ("floats", F_TORQUE, 2)),
                         ("tau_demand", ("floats", F_TORQUE + 2, 2)),
                         ("dac", ("ints", I_DAC, 2))],
        S.TOPIC_STATE: state,
    }


class _Program:
    """Operations (literal, value) that write a channel's JSON object, all channels' literals
    in one byte string."""

    def __init__(self) -> None:
        self.lits = bytearray()
        self.ops: list[tuple[int, int, int, int, int]] = []
        self.pending = b""

    def literal(self, text: bytes) -> None:
        self.pending += text

    def value(self, kind: int, col: int = 0, count: int = 1) -> None:
        self.ops.append((len(self.lits), len(self.pending), kind, col, count))
        self.lits += self.pending
        self.pending = b""

    def fields(self, fields: list[tuple[str, Value]]) -> None:
        self.literal(b"{")
        for n, (key, (kind, col, count)) in enumerate(fields):
            self.literal((b"," if n else b"") + orjson.dumps(key) + b":")
            if kind == "tick":
                self.value(BK.OP_TICK)
            elif kind == "f":
                self.value(BK.OP_FLOATS, col)
            elif kind == "s":
                self.value(BK.OP_STRING, col)
            elif kind == "floats":
                self.literal(b"[")
                if count:
                    self.value(BK.OP_FLOATS, col, count)
                self.literal(b"]")
            elif kind == "ints":
                self.literal(b"[")
                for e in range(count):
                    self.literal(b"," if e else b"")
                    self.value(BK.OP_INT, col + e)
                self.literal(b"]")
            else:
                raise ValueError(f"field {key}: unknown value kind {kind!r}")
        self.literal(b"}")
        self.value(BK.OP_LITERAL)


# an irregular message: row, topic, rig time (s), JSON, log time (ns; None: its publish time),
# sequence (None: its channel's next)
Irregular = tuple[int, str, float, bytes, int | None, int | None]


@dataclass
class Packed:
    """A block's Message records: ``data[:size]``, and per message (``count``) its channel,
    log time, offset in ``data``, and whether the chunk ends after it."""

    data: NDArray[np.uint8]
    size: int
    channel: IntArray
    time: IntArray
    offset: IntArray
    flush: NDArray[np.bool_]
    count: int


def state_theta(b: TickBlock) -> int | None:
    """θ̂'s length in a block's state records (None: the block has no state)."""
    return None if b.state is None else b.state.shape[1] - 2 * len(STATE_PAIRS)


class TickEncoder:
    """Packs blocks for one writer: its channel ids, the state record's θ̂ length and mode
    strings; ``ticks`` False: blocks of samples only (no tick rows; no channel needed);
    ``truth`` False: ticks without ``/sim/truth`` (a row's irregular messages then lead it)."""

    def __init__(self, channels: dict[str, int], n_theta: int | None,
                 modes: tuple[str, ...] = (), *, ticks: bool = True, truth: bool = True
                 ) -> None:
        topics = ([S.TOPIC_TRUTH] if truth else []) + [S.TOPIC_ENCODER, S.TOPIC_TORQUE]
        topics = topics if ticks else []
        if n_theta is not None and ticks:
            topics.append(S.TOPIC_STATE)
        for topic in topics:
            if topic not in channels:
                raise KeyError(f"topic {topic} was not registered with this writer")
        fields = channel_fields(n_theta or 0)
        program = _Program()
        bounds = [0]
        for topic in topics:
            program.fields(fields[topic])
            bounds.append(len(program.ops))
        self.ticks = ticks
        self.truth = truth
        self.n_theta = n_theta
        self.n_cols = F_STATE + 14 + n_theta if n_theta is not None else F_STATE
        self.channels = np.array([channels[t] for t in topics], dtype=np.int64)
        self.programs = np.array(bounds, dtype=np.int64)
        strings = np.zeros((max(1, len(modes)), 2), dtype=np.int64)
        for k, mode in enumerate(modes):
            strings[k] = len(program.lits), len(orjson.dumps(mode))
            program.lits += orjson.dumps(mode)
        self.strings = strings
        self.ops = np.array(program.ops, dtype=np.int64).reshape(-1, 5)
        self.lits = np.frombuffer(bytes(program.lits), dtype=np.uint8)
        # bytes of a tick's messages beyond their numbers: headers, literals, integers (at
        # most 20 characters) and strings
        kinds = self.ops[:, 2]
        values = (20 * np.count_nonzero((kinds == BK.OP_TICK) | (kinds == BK.OP_INT))
                  + int(strings[:, 1].max()) * np.count_nonzero(kinds == BK.OP_STRING))
        self.per_tick = BK.HEAD * len(topics) + int(self.ops[:, 1].sum()) + int(values)
        # the float columns a tick's messages copy more than once (t, in every message), with
        # how many copies beyond the one orjson's text holds
        uses = np.zeros(self.n_cols, dtype=np.int64)
        for _, _, kind, col, count in program.ops:
            if kind == BK.OP_FLOATS:
                uses[col:col + count] += 1
        self.again = [(c, int(u) - 1) for c, u in enumerate(uses.tolist()) if u > 1]

    def matrices(self, b: TickBlock) -> tuple[Array, IntArray]:
        """The block's float and integer matrices (rows beyond ``full`` padded with 0)."""
        rows, full = len(b.t), len(b.counts)
        f = np.zeros((rows, self.n_cols))
        f[:, F_T] = b.t
        if self.truth:
            if b.truth is None:
                raise ValueError("this writer's ticks carry /sim/truth: truth is needed")
            f[:, F_TRUTH:F_TRUTH + 8] = b.truth
        f[:, F_ENCODER:F_ENCODER + 4] = b.encoder
        f[:full, F_TORQUE:F_TORQUE + 4] = b.torque
        ints = np.zeros((rows, INT_COLUMNS), dtype=np.int64)
        ints[:full, I_COUNTS:I_COUNTS + 2] = b.counts
        ints[:full, I_DAC:I_DAC + 2] = b.dac
        if self.n_theta is not None:
            if b.state is None or b.mode is None:
                raise ValueError("this writer's ticks carry /controller/state: state and mode "
                                 "are needed")
            f[:full, F_STATE:] = b.state
            ints[:full, I_MODE] = b.mode
        return f, ints

    def pack(self, b: TickBlock, irregular: list[Irregular], channels: dict[str, int],
             seqs: IntArray, t0_ns: int, next_flush: float, every: float
             ) -> tuple[Packed, float]:
        """The Message records of a block, with ``irregular`` messages (row, topic, rig time,
        JSON, log time or None: the publish time, sequence or None: the channel's next),
        sorted by row, placed after their row's truth (rows ≥ the block's after it). ``seqs``
        (per channel id) is updated. Returns the records and the next flush time."""
        rows, full = len(b.t), len(b.counts)
        if rows and not self.ticks:
            raise ValueError("this encoder packs blocks of samples only (no ticks)")
        if full < rows and not self.truth:
            raise ValueError("a tick without encoder and torque has only its truth to write: "
                             "ticks without truth are all full")
        f, ints = self.matrices(b)
        text = np.frombuffer(orjson.dumps(f.ravel(), option=orjson.OPT_SERIALIZE_NUMPY),
                             dtype=np.uint8)
        starts = np.empty(f.size, dtype=np.int64)
        ends = np.empty(f.size, dtype=np.int64)
        found = BK.number_bounds(text, starts, ends)
        if found != f.size:
            raise AssertionError(f"orjson wrote {found} numbers for {f.size}")
        t_ns = t0_ns + np.rint(b.t * S.NS).astype(np.int64)
        n_irr = len(irregular)
        blob = b"".join(m[3] for m in irregular)
        irr_len = np.array([len(m[3]) for m in irregular], dtype=np.int64)
        irr_start = np.cumsum(irr_len) - irr_len
        irr_t = np.array([m[2] for m in irregular], dtype=np.float64)
        irr_row = np.array([m[0] for m in irregular], dtype=np.int64)
        irr_ns = np.array([t0_ns + round(t * S.NS) for t in irr_t.tolist()], dtype=np.int64)
        irr_log = np.array([ns if m[4] is None else m[4] for m, ns in
                            zip(irregular, irr_ns.tolist(), strict=True)], dtype=np.int64)
        irr_seq = np.array([-1 if m[5] is None else m[5] for m in irregular], dtype=np.int64)
        if n_irr and (irr_row[0] < 0 or np.any(np.diff(irr_row) < 0)):
            raise ValueError(f"irregular messages must come sorted by row, rows ≥ 0: {irr_row}")
        widths = (ends - starts).reshape(rows, self.n_cols)
        again = sum(n * int(widths[:, c].sum()) for c, n in self.again)
        capacity = len(text) + rows * self.per_tick + again + len(blob) + BK.HEAD * n_irr
        count = rows * len(self.channels) + n_irr
        packed = Packed(np.empty(capacity, dtype=np.uint8), 0, np.empty(count, dtype=np.int64),
                        np.empty(count, dtype=np.int64), np.empty(count, dtype=np.int64),
                        np.empty(count, dtype=np.bool_), 0)
        packed.count, packed.size, next_flush = BK.pack_ticks(
            text, starts, ends, self.n_cols, rows, full, b.k0, ints, np.ascontiguousarray(b.t),
            t_ns, self.ops, self.programs, self.channels, self.lits, self.strings, irr_row,
            np.array([channels[m[1]] for m in irregular], dtype=np.int64), irr_t, irr_ns,
            irr_log, irr_seq, irr_start, irr_len, np.frombuffer(blob, dtype=np.uint8), seqs,
            next_flush, every, not self.truth, packed.data, packed.channel, packed.time,
            packed.offset, packed.flush)
        return packed, next_flush
