"""The sliding check needs the torque demand to rule out saturation: a log without it, or with
fewer torque samples than controller states, is refused with one line instead of judged
without the saturation condition — branches no test reached under branch coverage
(docs/testing.md, "Branch coverage"); before, such a log could be said to hold."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.coverage_logs import rewrite_log
from tests.helpers import run
from vsctl.analysis.sliding import signals_from_log
from vsctl.errors import LogError
from vsctl.logio import read_log


def test_a_log_without_torque_is_not_judged(short_log: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    log = rewrite_log(short_log, tmp_path / "no-torque.mcap",
                      edit=lambda topic, n, m: None if topic == "/rig/torque" else m)
    code, out, err = run(["check-sliding", "--no-predict", str(log)], capsys)
    assert (code, out) == (2, "")
    assert err == (f"vsctl: error: {log}: the log has no /rig/torque channel, which the "
                   "sliding check (a torque demand beyond the limits) needs\n")


def test_torque_samples_missing_in_the_middle_are_refused(short_log: Path,
                                                         tmp_path: Path) -> None:
    log = rewrite_log(short_log, tmp_path / "torque-hole.mcap",
                      edit=lambda topic, n, m: None if topic == "/rig/torque"
                      and 1500 <= n < 1510 else m)
    with pytest.raises(LogError, match=r"/rig/torque and /controller/state differ in length$"):
        signals_from_log(read_log(log))
    assert signals_from_log(read_log(short_log)).tau_demand is not None  # the intact log


def test_a_log_without_controller_state_is_not_judged(short_log: Path, tmp_path: Path,
                                                      capsys) -> None:
    log = rewrite_log(short_log, tmp_path / "no-state.mcap",
                      edit=lambda topic, n, m: None if topic == "/controller/state" else m)
    code, out, err = run(["check-sliding", "--no-predict", str(log)], capsys)
    assert (code, out) == (2, "")
    assert err == (f"vsctl: error: {log}: the log has no /controller/state channel, which the "
                   "sliding check needs (Ssδ and ẋr as the controller computed them)\n")
