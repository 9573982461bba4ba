"""A read restricted to a :class:`~vsctl.logio.select.Selection`, topics and a rig-time
window (docs/log-format.md, *Reading part of a log*): the chunks :func:`vsctl.logio.index.plan`
finds are decompressed, every other is skipped, the records between them still walked and the
data section's CRC still checked. Without an intact summary the whole file is read, then cut.
"""

from __future__ import annotations

from collections.abc import Container
from pathlib import Path

import numpy as np
import orjson
from mcap.opcode import Opcode
from mcap.records import Channel, Schema

from vsctl.errors import LogError
from vsctl.logio import index as ix
from vsctl.logio import schemas as S
from vsctl.logio.chunks import HEAD, ChunkDamage, Part, read_chunk
from vsctl.logio.compiled import use_compiled
from vsctl.logio.index import ChunkPlan
from vsctl.logio.scanner import RawChannel, ScanResult, count_read, finish, scan_records
from vsctl.logio.select import Selection, TrialTimes, Window, resolve
from vsctl.logio.trial import T0_TOPICS


def read_selected(path: Path, buf: memoryview, topics: Container[str] | None,
                  select: Selection) -> ScanResult:
    """A read restricted to ``select``: through the chunk index when the file has an intact
    summary, otherwise a whole linear read whose messages are then cut to the selection."""
    summary = ix.read_summary(buf)
    if summary is None:
        return _linear(path, buf, topics, select, "the file has no intact summary")
    chosen = select.matching(sorted(set(summary.channels.values())), str(path), topics)
    wanted = {cid for cid, topic in summary.channels.items() if topic in chosen}
    decoded: dict[int, dict[int, list[Part]] | ChunkDamage] = {}
    # chunks holding schema or channel records (as the mcap library writes them): decoded to
    # plan, then read again in order so that the read registers their channels
    in_order: set[int] = set()
    # the ids of the channels whose record has been seen
    defined = {ch.id for ch in ix.prelude(buf, summary.first_chunk, Opcode.CHANNEL, Channel.read)}

    def decode(k: int) -> dict[int, list[Part]] | None:
        offset = summary.chunks[k].offset
        if offset not in decoded:
            decoded[offset], records = _decode_chunk(buf, offset, summary.channels,
                                                     use_compiled(len(buf) // 100), defined)
            if records:
                in_order.add(offset)
        got = decoded[offset]
        return None if isinstance(got, ChunkDamage) else got

    # every channel's record is read, wherever the writer put it (a chunk of other topics)
    first = 0
    while first < len(summary.chunks) and not defined.issuperset(summary.channels):
        decode(first)
        first += 1
    keep = {k for k, c in enumerate(summary.chunks) if any(c.holds(cid) for cid in wanted)}
    window: Window | None = None
    lo = hi = 0
    note = None
    if select.windowed:
        raw: dict[int, RawChannel] = {}
        for k in _probe_chunks(summary):
            got = decode(k)
            if got is None:  # the trial's start, end or events may be in it
                return _linear(path, buf, topics, select, f"chunk {k}, which places the "
                               "window, is damaged")
            for cid, parts in got.items():
                topic = summary.channels.get(cid, "")
                raw.setdefault(cid, RawChannel(topic, "", "", "", b"")).parts.extend(parts)
        finish(raw.values())
        metadata = ix.prelude_metadata(buf, summary.first_chunk)
        window, lo, hi = _window(raw, metadata, select, path)
        dlo, dhi = _delays(raw)
        try:
            keep = ix.plan(summary, wanted, lo, hi, lambda k: _spans(decode(k)),
                           lambda c: c.end_ns >= lo + dlo and c.start_ns <= hi + dhi)
        except ix.CannotPlan as why:
            note = f"every chunk of the selected topics read ({why})"
    offsets = {summary.chunks[k].offset for k in keep} | in_order
    read = offsets | set(decoded)
    counted = {cid for cid in wanted
               if all(c.offset in read for c in summary.chunks if c.holds(cid))}
    merge = {offset: got for offset, got in decoded.items() if offset not in in_order}
    out = scan_records(path, buf, len(buf), chosen, ChunkPlan(offsets, merge, counted, note))
    return _narrowed(out, chosen, select, window, lo, hi)


def _linear(path: Path, buf: memoryview, topics: Container[str] | None, select: Selection,
            why: str) -> ScanResult:
    """A whole linear read cut to ``select``. A window is placed on the whole trial (its end,
    its events), as through the index: every topic is read for it."""
    out = scan_records(path, buf, len(buf), None if select.windowed else topics)
    chosen = select.matching(sorted({ch.topic for ch in out.channels.values()}), str(path),
                             topics)
    window, lo, hi = (_window(out.channels, out.metadata, select, path) if select.windowed
                      else (None, 0, 0))
    out.quality.selection_note = f"{why}: every chunk read, then cut to the selection"
    return _narrowed(out, chosen, select, window, lo, hi)


def _narrowed(out: ScanResult, chosen: set[str], select: Selection, window: Window | None,
              lo: int, hi: int) -> ScanResult:
    """``out`` cut to the ``chosen`` topics and (``window`` not None) to the messages with
    publish time in [lo, hi] (the window, closed); its messages and span counted again."""
    for ch in out.channels.values():
        if ch.topic not in chosen:
            ch.keep(slice(0, 0))
        elif window is not None and len(ch):
            ch.keep(np.flatnonzero((ch.publish_time >= lo) & (ch.publish_time <= hi)))
    out.window = window
    out.selected = frozenset(chosen) if select.topics else None
    count_read(out)
    return out


def _decode_chunk(buf: memoryview, offset: int, channels: dict[int, str], compiled: bool,
                  defined: set[int]) -> tuple[dict[int, list[Part]] | ChunkDamage, bool]:
    """The chunk at ``offset`` decoded onto the summary's ``channels`` (id → topic), and
    whether it holds schema or channel records (each channel must be the summary's channel
    of its id; their ids are added to ``defined``)."""
    head = HEAD.unpack_from(buf, offset)
    body = buf[offset + 9:offset + 9 + head[1]]
    cols: dict[int, list[Part]] = {cid: [] for cid in channels}
    records: list[Schema | Channel] = []

    def in_chunk(record: Channel) -> None:
        if channels.get(record.id) != record.topic:
            raise ChunkDamage(f"holds channel {record.id} ({record.topic}), which the "
                              "summary does not list")
        records.append(record)
        defined.add(record.id)

    try:
        read_chunk(body, None, cols, records.append, in_chunk, compiled)
    except ChunkDamage as err:
        return err, bool(records)
    return cols, bool(records)


def _spans(cols: dict[int, list[Part]] | None) -> dict[int, ix.Span] | None:
    if cols is None:
        return None
    out: dict[int, ix.Span] = {}
    for cid, parts in cols.items():
        if parts:
            pub = np.concatenate([p.publish_time for p in parts])
            out[cid] = (int(pub.min()), int(pub.max()), bool(np.all(np.diff(pub) >= 0)))
    return out


def _probe_chunks(summary: ix.Summary) -> list[int]:
    """The chunks that give the trial's start (the first), its end (the last of each channel)
    and its events (every chunk of /rig/events)."""
    chunks = summary.chunks
    ks = {0, len(chunks) - 1}
    for cid, topic in summary.channels.items():
        holding = [k for k, c in enumerate(chunks) if c.holds(cid)]
        if holding:
            ks.add(holding[-1])
            if topic == S.TOPIC_EVENTS:
                ks.update(holding)
    return sorted(ks)


def _delays(raw: dict[int, RawChannel]) -> tuple[int, int]:
    """The least and greatest log time − publish time seen (0, 0 for simulated trials)."""
    lo = hi = 0
    for ch in raw.values():
        if len(ch):
            d = ch.log_time - ch.publish_time
            lo, hi = min(lo, int(d.min())), max(hi, int(d.max()))
    return lo, hi


def _window(raw: dict[int, RawChannel], metadata: dict[str, dict[str, str]],
            select: Selection, path: Path) -> tuple[Window, int, int]:
    """The window on this trial, and its ends as publish times (epoch ns)."""
    by_topic = {ch.topic: ch for ch in raw.values() if len(ch)}
    t0 = None
    for topic in (*T0_TOPICS, *sorted(by_topic)):
        ch = by_topic.get(topic)
        if ch is not None:
            i = int(np.argmin(ch.publish_time))
            t = _field_t(ch.payload(i))
            if t is not None:
                t0 = int(ch.publish_time[i]) - round(t * S.NS)
                break
    if t0 is None:
        raise LogError(f"{path}: no message with a rig time t: a window cannot be placed")
    last = max(int(ch.publish_time.max()) for ch in by_topic.values())
    events: list[tuple[float, str]] = []
    ev = by_topic.get(S.TOPIC_EVENTS)
    for data in ev.data if ev is not None else []:
        try:
            obj = orjson.loads(data)
            events.append((float(obj["t"]), str(obj["code"])))
        except (orjson.JSONDecodeError, KeyError, TypeError, ValueError):
            raise LogError(f"{path}: an event on {S.TOPIC_EVENTS} has no rig time t and "
                           "code: a window cannot be placed by events") from None
    trial = metadata.get(S.TRIAL_METADATA, {})
    times = TrialTimes((last - t0) / S.NS, tuple(sorted(events)), _pd_end(trial),
                       trial.get("experiment", "?"))
    window = resolve(select, times, str(path))
    return window, t0 + round(window.from_s * S.NS), t0 + round(window.to_s * S.NS)


def _field_t(data: bytes) -> float | None:
    try:
        t = orjson.loads(data).get("t")
    except (orjson.JSONDecodeError, AttributeError):
        return None
    return float(t) if isinstance(t, int | float) and not isinstance(t, bool) else None


def _pd_end(trial: dict[str, str]) -> float | None:
    """``trajectory.pd_init_s`` of the trial's own configuration (visual-servo trials)."""
    if trial.get("experiment") != "visual-servo":
        return None
    try:
        value = orjson.loads(trial.get("rig_config", "{}"))["trajectory"]["pd_init_s"]
    except (orjson.JSONDecodeError, KeyError, TypeError):
        return None
    return float(value) if isinstance(value, int | float) else None
