"""The summary section's chunk indexes, and which chunks a selection needs (the steps:
docs/log-format.md, *Reading part of a log*). Each channel's messages are in rig-time order in
the file, so a galloping search over a channel's chunks, from where the index's log times put
the window, finds the first that reaches the window's start and the last that begins before its
end, decoding only the chunks it looks at; a file where the order does not hold is read whole.
"""

from __future__ import annotations

import itertools
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Metadata, Statistics

from vsctl.logio.chunks import FOOTER, HEAD, MAGIC, ChunkDamage, Part, R, parse

_ERRORS = (McapError, struct.error, UnicodeDecodeError, ValueError)


@dataclass(frozen=True)
class ChunkInfo:
    offset: int  # of the Chunk record in the file
    start_ns: int  # log time of its first and last message
    end_ns: int
    channels: frozenset[int] | None  # channel ids it holds (None: the index does not say)

    def holds(self, cid: int) -> bool:
        return self.channels is None or cid in self.channels


@dataclass(frozen=True)
class Summary:
    """What the (CRC-checked) summary section says; None from :func:`read_summary` when the
    file has no usable summary (no footer, a CRC failure, no chunk index): then the file is
    read linearly, whole."""

    channels: dict[int, str]  # id → topic
    chunks: list[ChunkInfo]  # in file order
    first_chunk: int  # offset of the first chunk (the data section's prelude ends there)


def read_summary(buf: memoryview) -> Summary | None:
    size = len(buf)
    at = size - 8 - 29
    if at < 8 or bytes(buf[size - 8:]) != MAGIC:
        return None
    opcode, length = HEAD.unpack_from(buf, at)
    if opcode != Opcode.FOOTER or length != 20:
        return None
    summary_start, _, crc = FOOTER.unpack_from(buf, at + 9)
    if not summary_start or summary_start > at:
        return None
    if crc == 0 or zlib.crc32(buf[summary_start:at + 9 + 16]) != crc:
        return None  # the linear read reports it; an unchecked summary is not trusted
    channels: dict[int, str] = {}
    chunks: list[ChunkInfo] = []
    stats = None
    pos = summary_start
    try:
        while pos < at:
            opcode, length = HEAD.unpack_from(buf, pos)
            body = buf[pos + 9:pos + 9 + length]
            pos += 9 + length
            if opcode == Opcode.CHANNEL:
                ch = parse(Channel.read, body)
                channels[ch.id] = ch.topic
            elif opcode == Opcode.CHUNK_INDEX:
                ci = parse(ChunkIndex.read, body)
                keys = frozenset(ci.message_index_offsets) if ci.message_index_offsets else None
                chunks.append(ChunkInfo(ci.chunk_start_offset, ci.message_start_time,
                                        ci.message_end_time, keys))
            elif opcode == Opcode.STATISTICS:
                stats = parse(Statistics.read, body)
    except _ERRORS:
        return None
    if not chunks or (stats is not None and stats.chunk_count != len(chunks)):
        return None
    chunks.sort(key=lambda c: c.offset)
    return Summary(channels, chunks, chunks[0].offset)


def prelude(buf: memoryview, end: int, opcode: int, read: Callable[[Any], R]) -> list[R]:
    """The records of ``opcode`` before byte ``end`` (the first chunk: vsctl writes its
    metadata and channels there), parsed by ``read``, up to the first that does not parse
    (the linear read that follows names the damage)."""
    out: list[R] = []
    pos = 8
    try:
        while pos + 9 <= end:
            op, length = HEAD.unpack_from(buf, pos)
            if op == opcode:
                out.append(parse(read, buf[pos + 9:pos + 9 + length]))
            pos += 9 + length
    except _ERRORS:
        pass
    return out


def prelude_metadata(buf: memoryview, end: int) -> dict[str, dict[str, str]]:
    """The Metadata records before byte ``end``, by name (the first of a name)."""
    out: dict[str, dict[str, str]] = {}
    for meta in prelude(buf, end, Opcode.METADATA, Metadata.read):
        out.setdefault(meta.name, dict(meta.metadata))
    return out


@dataclass
class ChunkPlan:
    """Which chunks to decompress (offsets), those decoded already while planning (offset →
    columns of every channel, or the damage found), and the channels every chunk of which is
    read (their message counts are checked against the summary)."""

    offsets: set[int]
    decoded: dict[int, dict[int, list[Part]] | ChunkDamage]
    counted: set[int]
    note: str | None = None  # why chunks could not be skipped, when they could not


# per decoded chunk and channel: (min, max) publish time, and whether in order inside it
Span = tuple[int, int, bool]
Decoder = Callable[[int], dict[int, Span] | None]  # chunk index → spans (None: damaged)


class CannotPlan(Exception):
    """Chunks cannot be skipped by time (the reason is the message): a channel's rig times go
    backwards in the file, a chunk looked at is damaged, or the index disagrees with it."""


def plan(summary: Summary, wanted: set[int], lo_ns: int, hi_ns: int, decode: Decoder,
         guess: Callable[[ChunkInfo], bool]) -> set[int]:
    """Indexes (into ``summary.chunks``) of the chunks that can hold a message of a wanted
    channel with publish time in [lo_ns, hi_ns]. ``guess(chunk)``: whether the index's log
    times put the chunk in the window (where each search starts). Raises CannotPlan."""
    chosen: set[int] = set()
    for cid in sorted(wanted):
        ks = [k for k, c in enumerate(summary.chunks) if c.holds(cid)]
        if not ks:
            continue
        spans: dict[int, Span | None] = {}

        def span(i: int, cid: int = cid, ks: list[int] = ks,
                 spans: dict[int, Span | None] = spans) -> Span | None:
            if i not in spans:
                got = decode(ks[i])
                if got is None:
                    raise CannotPlan(f"chunk {ks[i]} is damaged")
                if cid not in got and summary.chunks[ks[i]].channels is not None:
                    raise CannotPlan(f"chunk {ks[i]} lacks channel {cid}, which the index "
                                     "lists")
                spans[i] = got.get(cid)
                _check_order(spans, cid)
            return spans[i]

        start = next((i for i, k in enumerate(ks) if guess(summary.chunks[k])), 0)
        first = _first(len(ks), start, lambda i: _reaches(span(i), lo_ns, True))
        last = _first(len(ks), max(first, start), lambda i: _reaches(span(i), hi_ns, False)) - 1
        chosen.update(ks[i] for i in range(first, last + 1))
    return chosen


def _reaches(sp: Span | None, t: int, upper: bool) -> bool:
    """upper: the chunk's messages reach t or later (max ≥ t); else they begin after t."""
    if sp is None:  # the index does not say which channels the chunk holds, and not this
        return False
    return sp[1] >= t if upper else sp[0] > t


def _check_order(spans: dict[int, Span | None], cid: int) -> None:
    known = sorted((i, s) for i, s in spans.items() if s is not None)
    for (_, a), (_, b) in itertools.pairwise(known):
        if a[1] > b[0]:
            raise CannotPlan(f"channel {cid}'s times go backwards between chunks")
    if any(not s[2] for _, s in known):
        raise CannotPlan(f"channel {cid}'s times go backwards inside a chunk")


def _first(n: int, start: int, pred: Callable[[int], bool]) -> int:
    """The first i in [0, n) with pred(i) (pred is false…true, monotone), n if none: a
    galloping search from ``start``."""
    if n == 0:
        return 0
    start = min(max(start, 0), n - 1)
    up = pred(start)  # gallop down from start while pred holds, else up until it does
    lo, hi = (-1, start) if up else (start, n)  # not pred(lo) (or lo = -1), pred(hi) (or n)
    step = 1
    while lo < (probe := hi - step if up else lo + step) < hi:
        holds = pred(probe)
        if holds:
            hi = probe
        else:
            lo = probe
        if holds != up:
            break
        step *= 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if pred(mid):
            hi = mid
        else:
            lo = mid
    return hi
