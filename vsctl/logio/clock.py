"""The rig clock on the host clock, estimated from a whole trial's arrivals.

A recorded message has two times: its log time, when the recorder received it (host clock),
and its publish time, when the rig sampled it (rig time mapped onto the epoch). While it
records, the recorder maps rig time 0 to a host time taken before the trial starts: a guess, as
the rig's clock and the host's are not the same clock (the rig may run a few ms ahead of its
pace, the link delays each sample differently). Once the trial's arrivals are all in, the
mapping is fixed from all of them: rig time 0 is placed as late as it can be such that no
message arrived before it was sampled — the lower envelope of (arrival − rig time), which is
the best estimate a one-way link gives (its error is the smallest latency of the trial, not
the latency of one sample). The log is then rewritten with every publish time moved by that
one shift, and its messages in log-time order, so every chunk's log times rise monotonically.

:func:`remap_rig_clock` does it to a recorded log in place; :func:`write_remapped` is the
rewrite itself (``vsctl recover`` uses it too).
"""

from __future__ import annotations

import bisect
import contextlib
import datetime as dt
import os
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.mcap_sink import McapSink
from vsctl.logio.scanner import RawChannel, ScanResult
from vsctl.logio.writer import started_at

NS = 1_000_000_000
CHUNK_NS = 100_000_000  # a chunk holds 100 ms of log time, as the recorder's writer does


def clock_shift_ns(raw: ScanResult) -> int:
    """The shift of every publish time that places rig time 0 as late as the trial's arrivals
    allow: min over all messages of (log time − publish time). Positive when the recorder's
    provisional mapping was early (the usual case), negative when some samples appeared to
    arrive before they were sampled; 0 for a log without messages."""
    lows = [int(np.min(ch.log_time - ch.publish_time)) for ch in raw.channels.values()
            if len(ch)]
    return min(lows) if lows else 0


def write_remapped(raw: ScanResult, stream: BinaryIO, shift_ns: int) -> None:
    """Write everything ``raw`` holds to ``stream`` as one MCAP file: its metadata (the trial's
    start moved by ``shift_ns``), attachments, schemas and channels, then every message in
    log-time order (a channel's own order kept), each publish time moved by ``shift_ns``, in
    chunks of ``CHUNK_NS`` of log time — packed at once, through the writer's bulk path
    (:meth:`McapSink.add_packed`)."""
    w = McapSink(stream, profile=raw.header.profile if raw.header else "",
                 library=raw.header.library if raw.header else "")
    for name, record in raw.metadata.items():
        record = dict(record)
        if name == S.TRIAL_METADATA and shift_ns and "started_at" in record:
            with contextlib.suppress(ValueError):
                old = dt.datetime.fromisoformat(record["started_at"].replace("Z", "+00:00"))
                record["started_at"] = started_at(round(old.timestamp() * NS) + shift_ns)
        w.add_metadata(name, record)
    for name, data in raw.attachments.items():
        w.add_attachment(0, 0, name, "application/toml" if name.endswith(".toml")
                         else "application/octet-stream", data)
    schema_ids: dict[tuple[str, str, bytes], int] = {}
    channels = list(raw.channels.values())
    ids = []
    for ch in channels:
        key = (ch.schema_name, ch.schema_encoding, ch.schema_data)
        if key not in schema_ids:
            schema_ids[key] = w.register_schema(ch.schema_name, ch.schema_encoding,
                                                ch.schema_data)
        ids.append(w.register_channel(ch.topic, ch.message_encoding, schema_ids[key]))
    records, channel, log_time, offset = _records(channels, np.array(ids, dtype=np.int64),
                                                  shift_ns)
    n = len(log_time)
    for first, last in _chunks(log_time.tolist()):
        if first:
            w.flush()
        end = offset[last] if last < n else len(records)
        w.add_packed(records[offset[first]:end], channel[first:last], log_time[first:last],
                     offset[first:last] - offset[first])
    w.finish()


# a Message record's header: opcode, record length, channel id, sequence, log and publish time
_MESSAGE_HEAD = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"),
                          ("sequence", "<u4"), ("log_time", "<u8"), ("publish_time", "<u8")])
_OPCODE_MESSAGE = 0x05


def _records(channels: list[RawChannel], ids: NDArray[np.int64], shift_ns: int
             ) -> tuple[memoryview, NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Every message of ``channels`` as a Message record (channel ``ids[k]``, publish time
    moved by ``shift_ns``), in log-time order (then by channel, then in its channel's order),
    back to back: the records, and per record its channel id, log time and offset."""
    from vsctl.logio.bulk_kernels import gather

    buffers: dict[int, tuple[int, bytes]] = {}
    for ch in channels:
        if id(ch.buffer) not in buffers:
            buffers[id(ch.buffer)] = (sum(len(b) for _, b in buffers.values()), ch.buffer)

    def column(values: list[NDArray[np.int64]]) -> NDArray[np.int64]:
        return np.concatenate(values) if values else np.empty(0, dtype=np.int64)

    which = column([np.full(len(ch), k, dtype=np.int64) for k, ch in enumerate(channels)])
    index = column([np.arange(len(ch), dtype=np.int64) for ch in channels])
    log_time = column([ch.log_time for ch in channels])
    order = np.lexsort((index, which, log_time))  # by log time, then channel, then its order
    base = column([np.full(len(ch), buffers[id(ch.buffer)][0], dtype=np.int64)
                   for ch in channels])
    start = (column([ch.start for ch in channels]) + base)[order]
    end = (column([ch.end for ch in channels]) + base)[order]
    n = len(order)
    head = np.zeros(n, dtype=_MESSAGE_HEAD)
    head["opcode"], head["length"] = _OPCODE_MESSAGE, 22 + end - start
    head["channel"], head["sequence"] = ids[which[order]], column(
        [ch.sequence for ch in channels])[order]
    head["log_time"] = log_time[order]
    head["publish_time"] = column([ch.publish_time for ch in channels])[order] + shift_ns
    payloads = b"".join(b for _, b in buffers.values())
    # record i: its head (after the payloads), then its payload
    starts = np.empty(2 * n, dtype=np.int64)
    starts[0::2] = len(payloads) + _MESSAGE_HEAD.itemsize * np.arange(n)
    starts[1::2] = start
    ends = starts.copy()
    ends[0::2] += _MESSAGE_HEAD.itemsize
    ends[1::2] = end
    sizes = _MESSAGE_HEAD.itemsize + end - start
    out = np.empty(int(sizes.sum()), dtype=np.uint8)
    gather(np.concatenate((np.frombuffer(payloads, dtype=np.uint8), head.view(np.uint8))),
           starts, ends, out)
    return (out.data, ids[which[order]], log_time[order],
            np.cumsum(sizes) - sizes)


def _chunks(log_time: list[int]) -> list[tuple[int, int]]:
    """The chunks of messages in log-time order, as (first, end) indexes: a message logged
    ``CHUNK_NS`` or more after its chunk's first message (the one that opened it) starts the
    next."""
    out, first = [], 0
    while first < len(log_time):
        last = bisect.bisect_left(log_time, log_time[first] + CHUNK_NS, first)
        out.append((first, last))
        first = last
    return out


def remap_rig_clock(path: Path) -> int:
    """Rewrite the complete recorded log at ``path`` (in place: a sibling temporary file,
    then a rename) with its rig clock mapped by the whole trial's arrivals; returns the shift
    in ns. A damaged log is left as it is (``vsctl recover`` remaps what it salvages)."""
    from vsctl.logio.reader import scan

    raw = scan(path)
    if not raw.quality.complete:
        return 0
    shift = clock_shift_ns(raw)
    tmp = path.with_name(path.name + ".remap")
    try:
        with open(tmp, "wb") as stream:
            write_remapped(raw, stream, shift)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except OSError as err:  # the recorded log stays as it was written: complete, kept
        raise LogError(f"{path}: the recorded log is complete but could not be rewritten "
                       f"with its rig clock mapped ({err.strerror or err}); `vsctl recover "
                       f"{path}` does it") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    return shift
