"""The recorder writes what arrived before the rig's ``trial-finished`` before it marks the
trial ended, however many samples came with that message in one poll of the link.

A rig link whose last half second of samples is decoded in the same batch as the
``trial-finished`` after them (a link that delivered them late, all in one read) — held back
here at the recorder's side of the real client, so the batch does not depend on how the
kernel splits a TCP stream: every sample the rig produced is in the log; and where the disk
fills the moment the trial is marked ended, the partial file keeps them in complete chunks,
all but the last flush interval's.
"""

from __future__ import annotations

import errno
import io
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.reader import scan
from vsctl.logio.recover import recover
from vsctl.record import Recorder
from vsctl.riglink import protocol as P
from vsctl.riglink.client import RigClient

DURATION_S = 1.0
HELD_S = 0.5  # the samples of the trial's last HELD_S arrive with its trial-finished
FLUSH_S = 0.1  # the writer flushes a chunk every 100 ms of rig time (vsctl.logio.writer)


class FullWhen(io.FileIO):
    """A file whose disk is full once ``full()``: every write after raises ENOSPC."""

    def __init__(self, path: Path, full: Callable[[], bool]) -> None:
        super().__init__(path, "wb")
        self.full = full

    def write(self, data: bytes | bytearray | memoryview) -> int:  # type: ignore[override]
        if self.full():
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().write(data) or 0


class LateBatch(Recorder):
    """A recorder whose rig link delivers every sample from rig time ``DURATION_S −
    HELD_S`` on in the batch that brings ``trial-finished``, just before it."""

    held: list[tuple[int, int, float, dict[str, Any], bytes | None]]
    batched = 0

    def _connect(self, host: str, port: int) -> RigClient:
        self.held = []

        def on_data(stream: int, seq: int, t: float, obj: dict[str, Any],
                    raw: bytes | None) -> None:
            if t >= DURATION_S - HELD_S and self.finished is None:
                self.held.append((stream, seq, t, obj, raw))
            else:
                self._on_data(stream, seq, t, obj, raw)

        def on_control(msg: dict[str, Any]) -> None:
            if msg.get("type") == "trial-finished":
                self.batched = sum(1 for h in self.held if h[0] == P.STREAM_ENCODER)
                for h in self.held:
                    self._on_data(*h)
                self.held = []
            self._on_control(msg)

        return RigClient(host, port, self.token, on_data=on_data, on_control=on_control)


def recorder(out: Path, open_output: Callable[[Path], io.FileIO] | None = None) -> LateBatch:
    return LateBatch(load_config(overrides=["trajectory.pd_init_s=0.5"]), "visual-servo",
                     DURATION_S, out, rig=None, token=None, arm=False, confirm=None,
                     speed="max", open_output=open_output)


def test_the_samples_that_came_with_trial_finished_are_all_in_the_log(tmp_path: Path) -> None:
    out = tmp_path / "trial.mcap"
    rec = recorder(out)
    result = rec.run()
    assert result.reason == "complete" and result.lost == 0, result.outcome()
    ticks = round(DURATION_S * load_config().rates.control_hz)
    assert rec.batched >= 0.9 * HELD_S / DURATION_S * ticks  # the batch held what it should
    assert result.produced_ticks == result.received_ticks == ticks
    assert rec.finished is not None
    log = read_log(out)
    for key, topic in ((P.STREAM_ENCODER, S.TOPIC_ENCODER), (P.STREAM_TORQUE, S.TOPIC_TORQUE),
                       (P.STREAM_CAMERA, S.TOPIC_CAMERA)):
        ch = log.channel(topic)
        assert len(ch) == int(rec.finished["next_seq"][str(key)])
        assert np.array_equal(ch.sequence, np.arange(len(ch)))


def test_a_disk_full_once_the_trial_is_marked_ended_keeps_those_samples_in_complete_chunks(
        tmp_path: Path) -> None:
    out = tmp_path / "trial.mcap"
    rec = recorder(out, lambda path: FullWhen(path, lambda: rec.finished is not None))
    result = rec.run()
    partial = out.with_name(out.name + ".partial")
    assert result.reason == "write-failed-late" and result.path == partial
    assert rec.finished is not None and rec.finished["reason"] == "complete"
    ticks = round(DURATION_S * load_config().rates.control_hz)
    fs = load_config().rates.control_hz
    # the complete chunks hold every tick but the last flush interval's (the open chunk the
    # trial's end would have flushed): the half second that came with trial-finished included
    kept = sum(len(ch) for ch in scan(partial).channels.values() if ch.topic == S.TOPIC_ENCODER)
    assert result.received_ticks == kept
    assert ticks - FLUSH_S * fs - 1 <= kept < ticks
    salvaged = recover(partial, tmp_path / "salvaged.mcap")
    assert salvaged.messages[S.TOPIC_ENCODER] == kept
    enc = read_log(tmp_path / "salvaged.mcap").channel(S.TOPIC_ENCODER)
    assert np.array_equal(enc.sequence, np.arange(kept))
