"""Analyses refuse a log whose per-tick channels disagree in length, or that servoes too
briefly, with one error naming it — branches no other test reached under branch coverage
(docs/testing.md, "Branch coverage"). The logs are copies of a simulated trial with some
messages left out."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from tests.coverage_logs import rewrite_log
from vsctl.analysis.friction.logdata import encoder_torque
from vsctl.analysis.sliding import MIN_SERVO_TICKS, signals_from_log
from vsctl.calibration.twin_gate import log_traces
from vsctl.errors import AnalysisError, LogError
from vsctl.logio import read_log


def copy_without(src: Path, dst: Path, drop: Callable[[str, int], bool]) -> Path:
    """``src`` rewritten with the mcap library, without the messages ``drop(topic, n)`` names
    (n: the message's index in its channel); the other messages' bytes, metadata and
    attachments kept."""
    return rewrite_log(src, dst, drop=drop)


def test_torque_samples_missing_at_the_end_are_refused_by_the_fits_and_the_gate(short_log,
                                                                                 tmp_path):
    log = read_log(copy_without(short_log, tmp_path / "short-torque.mcap",
                                lambda topic, n: topic == "/rig/torque" and n >= 2990))
    with pytest.raises(LogError, match=r"/rig/encoder \(3000\) and /rig/torque \(2990\) have "
                                       r"different sample counts$"):
        encoder_torque(log, "friction identification")
    with pytest.raises(LogError, match=r"/rig/torque has 2990 samples for 3000 encoder "
                                       r"samples$"):
        log_traces(log)


def test_controller_state_unlike_the_encoder_is_refused_by_the_sliding_check(short_log,
                                                                           tmp_path):
    log = read_log(copy_without(short_log, tmp_path / "short-state.mcap",
                                lambda topic, n: topic == "/controller/state" and n == 1500))
    with pytest.raises(LogError, match=r"/controller/state and /rig/encoder differ in length$"):
        signals_from_log(log)


def test_a_log_that_servoes_too_briefly_is_refused_by_the_sliding_check(short_log, tmp_path):
    cut = 500 + MIN_SERVO_TICKS - 1  # the PD initialisation (0.5 s), then too short a servo
    log = read_log(copy_without(short_log, tmp_path / "brief.mcap",
                                lambda topic, n: topic != "/rig/events" and n >= cut))
    with pytest.raises(AnalysisError, match=r"less than .* s of visual servoing in the log$"):
        signals_from_log(log)
