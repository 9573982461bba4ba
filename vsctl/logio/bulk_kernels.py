"""Compiled kernels of the bulk writer (:mod:`vsctl.logio.bulk`): a block's MCAP Message
records assembled byte by byte into one preallocated buffer.

:func:`number_bounds` finds where each number starts and ends in ``orjson``'s text of the
block's floats; :func:`pack_ticks` copies them into each message's JSON following a program per
channel (literal bytes, then one value: the tick, a run of floats, an integer — in decimal, as
``orjson`` writes it — or one of a few strings). A record is little-endian: opcode 0x05, record
length, channel id u16, sequence u32, log and publish time, then the JSON. A message at rig time
``t ≥ next_flush`` ends the open chunk after it, and ``next_flush = t + every``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np
from numpy.typing import NDArray

from vsctl.jit import kernel

F = TypeVar("F", bound=Callable[..., Any])
Bytes = NDArray[np.uint8]
Ints = NDArray[np.int64]

# program operations (literal start, literal length, kind, column, columns): literal bytes,
# then a value of this kind — for OP_FLOATS a run of numbers of consecutive columns with the
# commas between them, as in the text
OP_LITERAL, OP_TICK, OP_FLOATS, OP_INT, OP_STRING = 0, 1, 2, 3, 4
HEAD = 31  # opcode (1), record length (8), channel (2), sequence (4), log (8), publish (8)
MESSAGE_OPCODE = 0x05


def _inline(fn: F) -> F:
    """A helper of the kernels below, compiled on its own (inlined, ``inline="always"``, the
    writer's kernels compile slower and run no faster); the function itself, JIT off."""
    return cast(F, numba.njit(cache=True)(fn))


@kernel
def number_bounds(text: Bytes, starts: Ints, ends: Ints) -> int:
    """Where each number of a flat JSON array of numbers (``[n0,n1,…]``, no spaces: what
    ``orjson`` writes) starts and ends; returns how many there are (``starts`` and ``ends`` hold
    at least that many)."""
    size = text.shape[0]
    if size <= 2:
        return 0
    n = np.uint64(0)
    starts[0] = 1
    for p in range(np.uint64(1), np.uint64(size - 1)):
        if text[p] == 44:  # ','
            ends[n] = p
            n += np.uint64(1)
            starts[n] = p + 1
    ends[n] = size - 1
    return int(n) + 1


@_inline
def _put_le(buf: Bytes, pos: int, value: int, width: int) -> None:
    """``value`` as a little-endian unsigned integer of ``width`` bytes."""
    for k in range(width):
        buf[pos + k] = (value >> (8 * k)) & 0xFF


@_inline
def _put_bytes(buf: Bytes, pos: int, src: Bytes, start: int, length: int) -> int:
    """``length`` bytes of ``src`` from ``start`` (unsigned indexes: compiled, they need no
    wrap-around check for negative indexes)."""
    to, at = np.uint64(pos), np.uint64(start)
    for k in range(np.uint64(length)):
        buf[to + k] = src[at + k]
    return pos + length


@_inline
def _put_int(buf: Bytes, pos: int, value: int) -> int:
    """``value`` in decimal, as JSON (and ``orjson``) write an integer."""
    if value < 0:
        buf[pos] = 45  # '-'
        pos += 1
        value = -value
    digits = 1
    rest = value // 10
    while rest > 0:
        digits += 1
        rest //= 10
    for k in range(digits):
        buf[pos + digits - 1 - k] = 48 + value % 10
        value //= 10
    return pos + digits


@_inline
def _put_head(buf: Bytes, pos: int, channel: int, sequence: int, log_ns: int, publish_ns: int,
              length: int) -> None:
    """The Message record's header before ``length`` bytes of JSON at ``pos + HEAD``."""
    buf[pos] = MESSAGE_OPCODE
    _put_le(buf, pos + 1, 22 + length, 8)
    _put_le(buf, pos + 9, channel, 2)
    _put_le(buf, pos + 11, sequence, 4)
    _put_le(buf, pos + 15, log_ns, 8)
    _put_le(buf, pos + 23, publish_ns, 8)


@_inline
def _run_program(buf: Bytes, pos: int, ops: Ints, first: int, last: int, lits: Bytes,
                 strings: Ints, text: Bytes, starts: Ints, ends: Ints, row0: int, tick: int,
                 ints: Ints, row: int) -> int:
    """One message's JSON: operations ``first ≤ o < last`` for row ``row`` (its numbers are
    ``row0 …`` of the text); returns the position after it."""
    for o in range(first, last):
        pos = _put_bytes(buf, pos, lits, ops[o, 0], ops[o, 1])
        kind, col = ops[o, 2], ops[o, 3]
        if kind == OP_TICK:
            pos = _put_int(buf, pos, tick)
        elif kind == OP_FLOATS:
            first_number = starts[row0 + col]
            pos = _put_bytes(buf, pos, text, first_number,
                             ends[row0 + col + ops[o, 4] - 1] - first_number)
        elif kind == OP_INT:
            pos = _put_int(buf, pos, ints[row, col])
        elif kind == OP_STRING:
            s = ints[row, col]
            pos = _put_bytes(buf, pos, lits, strings[s, 0], strings[s, 1])
    return pos


@_inline
def _record(buf: Bytes, pos: int, m: int, channel: int, length: int, sequence: int,
            log_ns: int, publish_ns: int, t: float, seqs: Ints, next_flush: float,
            every: float, msg_channel: Ints, msg_time: Ints, msg_offset: Ints,
            msg_flush: NDArray[np.bool_]) -> tuple[int, float]:
    """Close message ``m``, whose ``length`` bytes of JSON are at ``pos + HEAD``: its header
    (``sequence``, after which its channel counts on), its index entry, the flush rule (at
    rig time ``t``). Returns (the position after it, the next flush time)."""
    _put_head(buf, pos, channel, sequence, log_ns, publish_ns, length)
    seqs[channel] = sequence + 1
    msg_channel[m], msg_time[m], msg_offset[m] = channel, log_ns, pos
    msg_flush[m] = t >= next_flush
    if msg_flush[m]:
        next_flush = t + every
    return pos + HEAD + length, next_flush


@_inline
def _copy(buf: Bytes, pos: int, m: int, j: int, irr_channel: Ints, irr_t: NDArray[np.float64],
          irr_ns: Ints, irr_log: Ints, irr_seq: Ints, irr_start: Ints, irr_len: Ints,
          blob: Bytes, seqs: Ints, next_flush: float, every: float, msg_channel: Ints,
          msg_time: Ints, msg_offset: Ints, msg_flush: NDArray[np.bool_]) -> tuple[int, float]:
    """Message ``m``: irregular message ``j``, already encoded in ``blob``, published at
    ``irr_ns[j]`` and logged at ``irr_log[j]``, its sequence ``irr_seq[j]`` (< 0: its
    channel's next)."""
    length = irr_len[j]
    _put_bytes(buf, pos + HEAD, blob, irr_start[j], length)
    channel = irr_channel[j]
    sequence = irr_seq[j] if irr_seq[j] >= 0 else seqs[channel]
    return _record(buf, pos, m, channel, length, sequence, irr_log[j], irr_ns[j], irr_t[j],
                   seqs, next_flush, every, msg_channel, msg_time, msg_offset, msg_flush)


@kernel
def pack_ticks(text: Bytes, starts: Ints, ends: Ints, n_cols: int, rows: int, full: int,
               k0: int, ints: Ints, t_s: NDArray[np.float64], t_ns: Ints,
               ops: Ints, programs: Ints, channels: Ints, lits: Bytes, strings: Ints,
               irr_row: Ints, irr_channel: Ints, irr_t: NDArray[np.float64], irr_ns: Ints,
               irr_log: Ints, irr_seq: Ints, irr_start: Ints, irr_len: Ints, blob: Bytes,
               seqs: Ints, next_flush: float, every: float, lead: bool,
               buf: Bytes, msg_channel: Ints, msg_time: Ints, msg_offset: Ints,
               msg_flush: NDArray[np.bool_]) -> tuple[int, int, float]:
    """The Message records of ``rows`` ticks (tick k0 + i at row i), in the rig's order: per
    row, program 0's message (truth), the row's irregular messages (``irr_*``, sorted by row,
    their JSON in ``blob``, published at ``irr_ns``, logged at ``irr_log``, sequences
    ``irr_seq``, those < 0 numbered by their channel), then, for the first ``full`` rows only,
    programs 1 … (``programs[p] … programs[p + 1]`` are program p's operations, ``channels[p]``
    its channel); irregular messages of a row ≥ ``rows`` follow the last row. ``lead`` (no
    truth): a row's irregular messages come first (and every row is full). Row i's numbers are
    ``i · n_cols …`` of ``text``, its integers (and string indexes) ``ints[i]``, its time
    ``t_s[i]`` s, ``t_ns[i]`` ns. ``seqs`` (per channel id, the next sequence) is updated. Fills
    ``buf`` and, per message, its channel, log time, offset in ``buf`` and whether the chunk
    ends after it; returns (messages, bytes, the next flush time)."""
    n_prog = programs.shape[0] - 1
    n_irr = irr_row.shape[0]
    pos = m = j = 0
    for i in range(rows):
        while lead and j < n_irr and irr_row[j] == i:
            pos, next_flush = _copy(buf, pos, m, j, irr_channel, irr_t, irr_ns, irr_log,
                                    irr_seq, irr_start, irr_len, blob, seqs, next_flush, every,
                                    msg_channel, msg_time, msg_offset, msg_flush)
            m += 1
            j += 1
        for p in range(n_prog):
            end = _run_program(buf, pos + HEAD, ops, programs[p], programs[p + 1], lits,
                               strings, text, starts, ends, i * n_cols, k0 + i, ints, i)
            channel = channels[p]
            pos, next_flush = _record(buf, pos, m, channel, end - pos - HEAD, seqs[channel],
                                      t_ns[i], t_ns[i], t_s[i], seqs, next_flush, every,
                                      msg_channel, msg_time, msg_offset, msg_flush)
            m += 1
            if p == 0 and not lead:  # the tick's truth is followed by its irregular messages
                while j < n_irr and irr_row[j] == i:
                    pos, next_flush = _copy(buf, pos, m, j, irr_channel, irr_t, irr_ns,
                                            irr_log, irr_seq, irr_start, irr_len, blob, seqs,
                                            next_flush, every, msg_channel, msg_time,
                                            msg_offset, msg_flush)
                    m += 1
                    j += 1
                if i >= full:  # the tick that left the joint limits: nothing more
                    break
    while j < n_irr:  # after the last row
        pos, next_flush = _copy(buf, pos, m, j, irr_channel, irr_t, irr_ns, irr_log, irr_seq,
                                irr_start, irr_len, blob, seqs, next_flush, every, msg_channel,
                                msg_time, msg_offset, msg_flush)
        m += 1
        j += 1
    return m, pos, next_flush


@kernel
def group_by_channel(channels: Ints, times: Ints, offsets: Ints, base: int,
                     entries: NDArray[np.uint64], ids: Ints, counts: Ints) -> int:
    """The message index entries of packed records: (log time, ``base`` + offset) in
    ``entries``, grouped by channel in order of the channels' first appearance and in record
    order within a channel (what per-message indexing gives). ``ids[c]``/``counts[c]`` are
    the c-th channel's id and entries (capacity: the largest id + 1); returns how many
    channels."""
    n = channels.shape[0]
    slot = np.full(ids.shape[0], -1, dtype=np.int64)  # a channel id's group
    n_ids = 0
    for i in range(n):
        c = channels[i]
        if slot[c] < 0:
            slot[c] = n_ids
            ids[n_ids] = c
            counts[n_ids] = 0
            n_ids += 1
        counts[slot[c]] += 1
    start = np.zeros(n_ids, dtype=np.int64)
    for g in range(1, n_ids):
        start[g] = start[g - 1] + counts[g - 1]
    for i in range(n):
        g = slot[channels[i]]
        entries[start[g], 0] = times[i]
        entries[start[g], 1] = base + offsets[i]
        start[g] += 1
    return n_ids


@kernel
def gather(data: Bytes, starts: Ints, ends: Ints, out: Bytes) -> None:
    """``data[starts[i]:ends[i]]`` for every i, one after the other, into ``out`` (exactly
    their total length)."""
    pos = 0
    for i in range(starts.shape[0]):
        pos = _put_bytes(out, pos, data, starts[i], ends[i] - starts[i])
