"""Foreign and degenerate logs the analyses refuse with one line, or report as not measurable —
branches no other test reached under branch coverage (docs/testing.md, "Branch coverage").
The logs are copies of the short simulated trial with a configuration key, camera frames or
the arm's motion taken out (tests/coverage_logs.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.coverage_logs import edit_rig_config, rewrite_log
from tests.helpers import run
from vsctl.analysis.tracking import reversal_errors
from vsctl.errors import AnalysisError
from vsctl.logio import read_log


def _drop_cpr(config: dict[str, Any]) -> None:
    del config["encoder"]["cpr"]


def test_a_log_whose_configuration_lacks_the_encoder_resolution_is_refused_by_velocity(
        short_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = rewrite_log(short_log, tmp_path / "no-cpr.mcap", meta=edit_rig_config(_drop_cpr))
    code, out, err = run(["velocity", "--json", str(log)], capsys)
    assert (code, out) == (2, "")
    assert err == (f"vsctl: error: {log}: rig_config has no encoder.cpr, which the velocity "
                   "estimators need\n")


def test_the_rig_filter_on_a_window_of_one_sample_is_refused(short_log: Path,
                                                             capsys) -> None:
    code, out, err = run(["velocity", "--method", "rig", "--json", "--from", "start",
                          "--to", "0.0005", str(short_log)], capsys)
    assert (code, out) == (2, "")
    assert err == ("vsctl: error: the log has fewer than 2 encoder samples: too short for the "
                   "filter\n")
    # two samples are enough, and reproduce the logged qd exactly
    code, out, _ = run(["velocity", "--method", "rig", "--json", "--from", "start",
                        "--to", "0.001", str(short_log)], capsys)
    assert code == 0 and '"ticks": 2' in out and '"rms_vs_logged_qd": [\n    0.0,' in out


def test_comparing_the_estimators_on_half_a_second_or_less_is_refused(short_log: Path,
                                                                     capsys) -> None:
    code, out, err = run(["velocity", "--compare", "--from", "1.0", "--to", "1.05",
                          str(short_log)], capsys)
    assert (code, out) == (2, "")
    assert err == (f"vsctl: error: {short_log}: the log is too short to compare estimators "
                   "(needs more than 0.5 s)\n")


def test_a_camera_fit_from_fewer_than_20_frames_is_refused(short_log: Path, tmp_path: Path,
                                                          capsys) -> None:
    # the first 22 frames kept: those before the encoder record's start plus the latency
    # searched are not usable, so fewer than 20 remain
    log = rewrite_log(short_log, tmp_path / "few-frames.mcap",
                      edit=lambda topic, n, m: None if topic == "/rig/camera" and n >= 22
                      else m)
    code, out, err = run(["calibrate-camera", str(log)], capsys)
    assert (code, out) == (2, "")
    assert err.startswith(f"vsctl: error: {log}: ")
    assert err.endswith(" usable camera frames; the camera fit needs at least 20\n")
    usable = int(err.removeprefix(f"vsctl: error: {log}: ").split()[0])
    assert 0 < usable < 20


def _arm_still(topic: str, n: int, m: dict[str, Any]) -> dict[str, Any]:
    if topic == "/rig/encoder":
        m["counts"], m["q"], m["qd"] = [100, 200], [0.0, 0.0], [0.0, 0.0]
    return m


def test_a_camera_fit_of_a_landmark_that_does_not_move_is_refused(short_log: Path,
                                                                 tmp_path: Path,
                                                                 capsys) -> None:
    log = rewrite_log(short_log, tmp_path / "still.mcap", edit=_arm_still)
    code, out, err = run(["calibrate-camera", str(log)], capsys)
    assert (code, out) == (2, "")
    assert err == (f"vsctl: error: {log}: the landmark barely moves; the camera cannot be "
                   "fitted\n")


def _landmark_lost_after_init(topic: str, n: int, m: dict[str, Any]) -> dict[str, Any]:
    if topic == "/rig/camera" and m["t"] > 0.4:  # the PD initialisation lasts 0.5 s
        m["valid"] = False
    return m


def test_a_trial_with_no_valid_frame_after_the_initialisation_has_no_tracking_error(
        short_log: Path, tmp_path: Path, capsys) -> None:
    path = rewrite_log(short_log, tmp_path / "lost.mcap", edit=_landmark_lost_after_init)
    code, out, err = run(["info", str(path)], capsys)
    assert (code, err) == (0, "")
    assert (f"  no tracking summary: {path}: no valid camera frame after the PD "
            "initialisation; no tracking error can be measured\n") in out
    with pytest.raises(AnalysisError, match=r"no valid camera frame after the PD "
                                            r"initialisation; no error at the reversals can "
                                            r"be measured$"):
        reversal_errors(read_log(path))
