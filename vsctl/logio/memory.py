"""A trial kept in memory as the writer writes it: the :class:`~vsctl.logio.trial.TrialLog`
that reading the file back would give, without reading it. :class:`KeptLog`, a tap of
:class:`vsctl.logio.writer.LogWriter` (``taps=``), keeps the Message records the writer packs
(the very bytes the file's chunks get); columns are decoded from them on first use.
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from vsctl.logio import schemas as S
from vsctl.logio.bulk_kernels import HEAD, gather
from vsctl.logio.quality import ReadQuality
from vsctl.logio.trial import ChannelData, Payload, TrialLog

if TYPE_CHECKING:
    from vsctl.logio.bulk import Packed
    from vsctl.logio.writer import LogWriter


class KeptLog:
    """The Message records of a trial, as packed (see the module's docstring)."""

    def __init__(self, topics: Collection[str] | None = None) -> None:
        self._wanted = topics  # the channels kept (None: every one)
        self._parts: list[bytes] = []
        # per part: its kept records' channel ids, log times, and starts and ends in the buffer
        self._records: list[tuple[NDArray[np.int64], ...]] = []
        self._size = 0
        self._topics: dict[int, str] = {}

    def records(self, packed: Packed, topics: dict[int, str]) -> None:
        n = packed.count
        if self._wanted is not None:
            topics = {cid: t for cid, t in topics.items() if t in self._wanted}
        self._topics = topics
        if n == 0:
            return
        start = packed.offset[:n]
        end = np.append(start[1:], packed.size)
        data = packed.data[:packed.size]
        channel = packed.channel[:n]
        keep = np.isin(channel, np.fromiter(topics, dtype=np.int64, count=len(topics)))
        if keep.all():
            start, end = start.copy(), end.copy()
        else:  # the kept records' bytes only
            start, end = start[keep], end[keep]
            length = end - start
            data = np.empty(int(length.sum()), dtype=np.uint8)
            gather(packed.data, start, end, data)
            end = np.cumsum(length)
            start = end - length
        self._parts.append(data.tobytes())
        self._records.append((channel[keep], packed.time[:n][keep], self._size + start,
                              self._size + end))
        self._size += len(data)

    def trial_log(self, path: Path, writer: LogWriter, rig_toml: str | None) -> TrialLog:
        """The trial as :func:`vsctl.logio.reader.read_log` reads ``path`` once ``writer``
        has finished it (``rig_toml``: its attachment)."""
        buffer = b"".join(self._parts)
        raw = np.frombuffer(buffer, dtype=np.uint8)
        joined = [np.concatenate(c) for c in zip(*self._records, strict=True)]
        channel, log_time, start, end = joined or [np.zeros(0, np.int64)] * 4
        # the record's sequence: u32 little-endian, 11 bytes into its header
        seq = raw[start[:, None] + np.arange(11, 15)].view("<u4")[:, 0].astype(np.int64)
        channels: dict[str, ChannelData] = {}
        for cid, topic in self._topics.items():
            mine = np.flatnonzero(channel == cid)
            channels[topic] = ChannelData(
                topic, S.SCHEMAS[topic][0], log_time[mine], log_time[mine].copy(), seq[mine],
                Payload(buffer, start[mine] + HEAD, end[mine]), str(path))
        span = (float(log_time.max() - log_time.min()) / 1e9) if len(log_time) else None
        quality = ReadQuality(str(path), footer=True, messages_read=len(start),
                              seconds_read=span)
        attachments = {} if rig_toml is None else {"rig.toml": rig_toml.encode("utf-8")}
        return TrialLog(path, writer.library, dict(writer.metadata_record),
                        writer.truth_record, attachments, channels, quality)
