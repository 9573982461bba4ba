"""The reader: a vsctl-log/1 file into a :class:`~vsctl.logio.trial.TrialLog`.

One linear pass over the file's records, checking every CRC it carries: a file whose writer
died is read up to its last complete chunk, and the result says so (docs/log-format.md,
*Damaged logs*). A :class:`~vsctl.logio.select.Selection` decompresses only the chunks that can
hold a selected message (:mod:`vsctl.logio.selective`). Analysis code uses :class:`TrialLog`,
never ``mcap`` itself.
"""

from __future__ import annotations

import os
from collections.abc import Container
from pathlib import Path
from typing import BinaryIO

import numpy as np

from vsctl.errors import LogError
from vsctl.inputs import NotRegularFile, open_regular
from vsctl.logio import schemas as S
from vsctl.logio.quality import notice
from vsctl.logio.scanner import ScanResult, scan_records
from vsctl.logio.select import Selection
from vsctl.logio.selective import read_selected
from vsctl.logio.trial import ChannelData, Payload, TrialLog, group_events
from vsctl.processes import gc_paused

__all__ = ["ChannelData", "TrialLog", "group_events", "read_log", "scan"]

def _open(path: Path) -> BinaryIO:
    """The log opened for reading: a regular, non-empty file, checked before a byte is read
    and without blocking (a FIFO is refused, not waited on)."""
    try:
        stream = open_regular(path)
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except NotRegularFile as err:
        if err.kind == "a directory":
            raise LogError(f"{path}: is a directory, expected an MCAP log file") from None
        raise LogError(f"{path}: not a regular file ({err.kind}), expected an MCAP log file"
                       ) from None
    except OSError as err:
        raise LogError(f"{path}: cannot be read ({err.strerror})") from None
    if os.fstat(stream.fileno()).st_size == 0:
        stream.close()
        raise LogError(f"{path}: empty file, expected an MCAP log")
    return stream


def scan(path: Path, topics: Container[str] | None = None,
         select: Selection | None = None) -> ScanResult:
    """Every record of an MCAP file read, every CRC it carries checked, stopping cleanly at a
    torn record (what was found is in ``result.quality``). Messages of channels whose topic is
    not in ``topics`` (None: all) are skipped undecoded; ``select`` narrows the topics further
    (globs) and to a rig-time window: only the chunks that can hold a selected message are
    decompressed."""
    stream = _open(path)
    with stream:
        try:
            data = stream.read()
        except OSError as err:
            raise LogError(f"{path}: cannot be read ({err.strerror})") from None
    with gc_paused():
        if select is None or select.everything:
            return scan_records(path, memoryview(data), len(data), topics)
        return read_selected(path, memoryview(data), topics, select)


def read_log(path: Path | str, topics: tuple[str, ...] | None = None,
             select: Selection | None = None) -> TrialLog:
    """Load a vsctl-log/1 file; LogError (one line) if it is missing, empty, foreign or broken.

    ``topics`` restricts which channels are decoded (all by default): the ones a command
    needs. ``select`` is what the user asked for (``--topics``, ``--from/--to``)."""
    path = Path(path)
    raw = scan(path, topics, select)
    notice(raw.quality)  # every damaged read is told to the user (the CLI watches)
    trial = raw.metadata.get(S.TRIAL_METADATA)
    if trial is None:
        raise LogError(f"{path}: not a vsctl-log/1 file (no {S.TRIAL_METADATA} metadata record)")
    if trial.get("format") != S.FORMAT:
        raise LogError(f"{path}: format {trial.get('format')!r} is not {S.FORMAT}")
    channels: dict[str, ChannelData] = {}
    for ch in raw.channels.values():
        if (topics is not None and ch.topic not in topics) or (
                raw.selected is not None and ch.topic not in raw.selected):
            continue  # skipped undecoded by scan
        if ch.message_encoding != "json":
            raise LogError(f"{path}: channel {ch.topic} has message encoding "
                           f"{ch.message_encoding!r}, vsctl-log/1 requires json")
        if np.any(np.diff(ch.sequence) < 0):  # a writer may interleave; analyses want
            ch.keep(np.argsort(ch.sequence, kind="stable"))  # sequence order
        channels[ch.topic] = ChannelData(ch.topic, ch.schema_name, ch.log_time,
                                         ch.publish_time, ch.sequence,
                                         Payload(ch.buffer, ch.start, ch.end), str(path))
    library = raw.header.library if raw.header else ""
    return TrialLog(path, library, trial, raw.metadata.get(S.TRUTH_METADATA), raw.attachments,
                    channels, raw.quality, raw.window, raw.selected)
