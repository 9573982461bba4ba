"""The recorder tells its progress task the trial's length, the rig seconds that arrived, and
the samples, losses and pixel error so far."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from vsctl.config import load_config
from vsctl.record import Recorder


class Task:
    def __init__(self) -> None:
        self.total: float | None = None
        self.done = 0.0
        self.said: list[str] = []

    def advance(self, n: float = 1) -> None:
        assert n >= 0
        self.done += n

    def describe(self, text: str) -> None:
        self.said.append(text)

    def set_total(self, total: float) -> None:
        self.total = total


def test_a_recordings_progress_is_its_rig_seconds_samples_losses_and_pixel_error(
        tmp_path: Path) -> None:
    task = Task()
    result = Recorder(load_config(overrides=["trajectory.pd_init_s=0.5"]), "visual-servo", 1.5,
                      tmp_path / "t.mcap", rig=None, token=None, arm=False, confirm=None,
                      speed="max", progress=task).run()
    assert result.reason == "complete" and result.lost == 0
    assert task.total == 1.5
    assert task.done == pytest.approx(result.rig_time, abs=1e-9) and result.rig_time > 1.4
    last = re.fullmatch(r"(\d+) samples, 0 lost, pixel error (\d+\.\d\d) px", task.said[-1])
    assert last is not None, task.said[-1]
    assert int(last.group(1)) >= 3 * 1500  # encoder, torque and state per tick at least
