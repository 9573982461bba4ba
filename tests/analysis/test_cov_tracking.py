"""The time to within 2 px of a window too short for its running RMS is not determined — the
branch of a trial's frames spanning less than 0.5 s, which no test reached under branch
coverage (docs/testing.md, "Branch coverage"); before it, one frame of a 10 ms window made a
running RMS of 0.5 s out of zeros and was reported as converged."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.coverage_logs import rewrite_log
from tests.helpers import run
from vsctl.analysis.tracking import CONVERGENCE_WINDOW_S


def test_a_window_of_one_frame_does_not_say_when_the_error_came_within_2_px(
        short_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["info", "--from", "1.0", "--to", "1.01", str(short_log)], capsys)
    assert (code, err) == (0, "")
    assert "  frames used / invalid  1 / 0\n" in out
    assert ("  within 2 px from       not determined (the frames span less than the 0.5 s "
            "running RMS)\n") in out


@pytest.mark.parametrize(("to", "determined"), [("1.4", False), ("1.6", True)])
def test_the_time_to_within_2_px_is_determined_from_half_a_second_of_frames(
        short_log: Path, capsys, to: str, determined: bool) -> None:
    code, out, _ = run(["info", "--json", "--from", "1.0", "--to", to, str(short_log)], capsys)
    assert code == 0
    tracking = json.loads(out)["tracking"]
    assert tracking["convergence_determined"] is determined
    assert (tracking["convergence_s"] is not None) is determined
    if determined:  # within the window, counted from the servo start (0.5 s)
        assert 0.5 <= tracking["convergence_s"] <= float(to) - 0.5
    assert CONVERGENCE_WINDOW_S == 0.5


def test_frames_off_by_more_than_2_px_to_the_end_are_never_within_2_px(
        short_log: Path, tmp_path: Path, capsys) -> None:
    def off(topic: str, n: int, m: dict[str, Any]) -> dict[str, Any]:
        if topic == "/rig/camera":
            m["xs"] = [m["xs"][0] + 40.0, m["xs"][1]]
        return m

    path = rewrite_log(short_log, tmp_path / "off.mcap", edit=off)
    code, out, _ = run(["info", "--json", str(path)], capsys)
    assert code == 0
    tracking = json.loads(out)["tracking"]
    assert tracking["convergence_determined"] is True
    assert tracking["convergence_s"] is None
    assert tracking["max_last10_px"] > 30.0
    code, out, _ = run(["info", str(path)], capsys)
    assert "  within 2 px from       never\n" in out
