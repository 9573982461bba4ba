"""A recorder whose file stops taking data (a full disk) stops the trial on the rig at once,
keeps the salvageable ``.partial`` and says, in one line, the file, the rig time and the ticks
kept."""

from __future__ import annotations

import errno
import io
import os
import shutil
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.riglink.rigtools import daemon, record_cmd
from vsctl.config import load_config
from vsctl.errors import VsctlError
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.reader import scan
from vsctl.logio.recover import recover
from vsctl.record import Recorder

SHORT = ["trajectory.pd_init_s=0.5"]


class FullDisk(io.FileIO):
    """A file on a disk with ``capacity`` bytes free (none once ``full()``): the write that
    does not fit writes what fits and raises ENOSPC, as a full filesystem does."""

    def __init__(self, path: Path, capacity: int, full: Callable[[], bool] = bool) -> None:
        super().__init__(path, "wb")
        self.left, self.full = capacity, full

    def write(self, data: bytes | bytearray | memoryview) -> int:  # type: ignore[override]
        view = memoryview(data).cast("B")
        if self.full():
            self.left = 0
        if len(view) > self.left:
            super().write(view[:self.left])
            self.left = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.left -= len(view)
        return super().write(view) or 0


def recorder(out: Path, capacity: int, duration_s: float = 10.0) -> Recorder:
    return Recorder(load_config(overrides=SHORT), "visual-servo", duration_s, out, rig=None,
                    token=None, arm=False, confirm=None, speed="1",
                    open_output=lambda path: FullDisk(path, capacity))


def test_a_full_disk_stops_the_trial_on_the_rig_at_once_and_keeps_the_partial_file(
        tmp_path: Path) -> None:
    out = tmp_path / "trial.mcap"
    rec = recorder(out, 250_000)  # about 0.6 s of a trial's data
    start = time.monotonic()
    result = rec.run()
    wall = time.monotonic() - start
    partial = out.with_name(out.name + ".partial")
    assert result.reason == "write-failed" and result.exit_code == 1
    # the rig stopped the trial on the recorder's request, long before its 10 s (or its
    # watchdog's 2 s after the recorder went quiet)
    assert rec.finished is not None and rec.finished["reason"] == "stopped"
    assert result.rig_time < 3.0 and wall < 8.0
    assert result.path == partial and partial.exists() and not out.exists()
    # the ticks kept are the ones in the partial file's complete chunks, which recover salvages
    kept = sum(len(ch) for ch in scan(partial).channels.values()
               if ch.topic == S.TOPIC_ENCODER)
    salvaged = recover(partial, tmp_path / "salvaged.mcap")
    assert salvaged.messages[S.TOPIC_ENCODER] == result.received_ticks == kept
    assert 100 < result.received_ticks < 3000
    enc = read_log(tmp_path / "salvaged.mcap").channel(S.TOPIC_ENCODER)
    assert np.array_equal(enc.sequence, np.arange(len(enc)))
    line = result.outcome()
    assert "\n" not in line
    assert line.startswith(f"{partial}: cannot be written (No space left on device): the "
                           "trial was stopped on the rig at rig time "
                           f"{result.rig_time:.2f} s of 10 s")
    assert f"{partial} keeps {result.received_ticks} ticks" in line


def test_a_disk_that_fills_as_the_trial_ends_keeps_the_partial_and_says_the_trial_ended(
        tmp_path: Path) -> None:
    out = tmp_path / "trial.mcap"
    rec = Recorder(load_config(overrides=SHORT), "visual-servo", 1.0, out, rig=None,
                   token=None, arm=False, confirm=None, speed="max",
                   open_output=lambda path: FullDisk(path, 1 << 40,
                                                     lambda: rec.finished is not None))
    result = rec.run()
    partial = out.with_name(out.name + ".partial")
    assert result.reason == "write-failed-late" and result.exit_code == 1
    assert rec.finished is not None and rec.finished["reason"] == "complete"
    assert result.path == partial and partial.exists() and not out.exists()
    assert result.outcome().startswith(f"{partial}: cannot be written (No space left on "
                                       "device); the trial had ended (complete) at rig time ")
    assert 0 < result.received_ticks <= 1000


def test_a_disk_full_before_the_trial_starts_is_one_line_and_nothing_moves(
        tmp_path: Path) -> None:
    out = tmp_path / "trial.mcap"
    rec = recorder(out, 100)
    with pytest.raises(VsctlError, match=r"trial\.mcap\.partial: cannot be written \(No space "
                                         r"left on device\): the trial was not started"):
        rec.run()
    assert rec.finished is None and rec.samples == 0


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare(1)")
def test_record_rig_onto_a_full_tmpfs_exits_1_with_one_line(tmp_path: Path) -> None:
    """The whole command on a real full filesystem: a 300 kB tmpfs in a private mount
    namespace (skipped where user namespaces are not allowed)."""
    probe = subprocess.run(["unshare", "-rm", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("user and mount namespaces are not available here")
    mnt = tmp_path / "small"
    mnt.mkdir()
    out = mnt / "trial.mcap"
    with daemon("--speed", "1") as rig:
        cmd = " ".join(f"'{a}'" for a in record_cmd(rig.port, out, "--duration", "10"))
        done = subprocess.run(["unshare", "-rm", "sh", "-c",
                               f"mount -t tmpfs -o size=300k tmpfs '{mnt}' && exec {cmd}"],
                              capture_output=True, text=True, timeout=60)
        deadline = time.monotonic() + 5
        while "finished (" not in rig.log and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "finished (stopped)" in rig.log, rig.log  # by the recorder, not the watchdog
    assert done.returncode == 1, done.stderr
    errors = [ln for ln in done.stderr.splitlines() if ln.startswith("vsctl:")]
    assert len(errors) == 1, done.stderr
    assert errors[0].startswith(f"vsctl: incomplete: {out}.partial: cannot be written (No space "
                                "left on device): the trial was stopped on the rig at rig "
                                "time ")
    assert " keeps " in errors[0] and " ticks (salvage them with `vsctl recover " in errors[0]
