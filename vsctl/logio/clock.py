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

import contextlib
import datetime as dt
import os
from pathlib import Path
from typing import BinaryIO

import numpy as np

from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.mcap_sink import McapSink
from vsctl.logio.scanner import ScanResult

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


def _started_at(t0_ns: int) -> str:
    started = dt.datetime.fromtimestamp(t0_ns / NS, tz=dt.UTC)
    return started.isoformat().replace("+00:00", "Z")


def write_remapped(raw: ScanResult, stream: BinaryIO, shift_ns: int) -> None:
    """Write everything ``raw`` holds to ``stream`` as one MCAP file: its metadata (the trial's
    start moved by ``shift_ns``), attachments, schemas and channels, then every message in
    log-time order (a channel's own order kept), each publish time moved by ``shift_ns``."""
    w = McapSink(stream, profile=raw.header.profile if raw.header else "",
                 library=raw.header.library if raw.header else "")
    for name, record in raw.metadata.items():
        record = dict(record)
        if name == S.TRIAL_METADATA and shift_ns and "started_at" in record:
            with contextlib.suppress(ValueError):
                old = dt.datetime.fromisoformat(record["started_at"].replace("Z", "+00:00"))
                record["started_at"] = _started_at(round(old.timestamp() * NS) + shift_ns)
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
    which = np.concatenate([np.full(len(ch), k, dtype=np.int64)
                            for k, ch in enumerate(channels)] or [np.empty(0, np.int64)])
    index = np.concatenate([np.arange(len(ch), dtype=np.int64) for ch in channels]
                           or [np.empty(0, np.int64)])
    log_time = np.concatenate([ch.log_time for ch in channels] or [np.empty(0, np.int64)])
    order = np.lexsort((index, which, log_time))  # by log time, then channel, then its order
    next_flush = int(log_time[order[0]]) + CHUNK_NS if len(order) else 0
    for k, i, lt in zip(which[order].tolist(), index[order].tolist(),
                        log_time[order].tolist(), strict=True):
        ch = channels[k]
        if lt >= next_flush:
            w.flush()
            next_flush = lt + CHUNK_NS
        w.add_message(ids[k], log_time=lt, data=ch.payload(i),
                      publish_time=int(ch.publish_time[i]) + shift_ns,
                      sequence=int(ch.sequence[i]))
    w.finish()


def remap_rig_clock(path: Path) -> int:
    """Rewrite the complete recorded log at ``path`` (in place: a sibling temporary file,
    then a rename) with its rig clock mapped by the whole trial's arrivals; returns the shift
    in ns. A damaged log is left as it is (``vsctl recover`` remaps what it salvages)."""
    from vsctl.logio.reader import scan

    raw = scan(path)
    if not raw.complete:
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
