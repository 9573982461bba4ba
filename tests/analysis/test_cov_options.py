"""Bad options of the sliding prediction and the twin gate refused with one line, before any
trial is simulated — branches no other test reached under branch coverage (docs/testing.md,
"Branch coverage")."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import run
from vsctl.analysis.sliding_predict import PredictOptions
from vsctl.analysis.twin_gate import validate_twin
from vsctl.errors import ConfigError, VsctlError


@pytest.mark.parametrize(("option", "line"), [
    (["--trial-s", "0.5"], "trial length 0.5 s: at least 1 s of circle"),
    (["--trial-s", "nan"], "trial length nan s: at least 1 s of circle"),
    (["--confirm-s", "-2"], "confirmation length -2 s: expected ≥ 0"),
    (["--g-max", "0"], "G_max 0: expected a positive γs2 in px/s²"),
    (["--g-max", "-40"], "G_max -40: expected a positive γs2 in px/s²"),
], ids=["short trial", "nan trial", "negative confirmation", "zero G_max", "negative G_max"])
def test_a_bad_prediction_option_is_one_line_and_exit_2(short_log, capsys, option, line):
    code, out, err = run(["check-sliding", str(short_log), *option], capsys)
    assert (code, out, err) == (2, "", f"vsctl: error: {line}\n")


@pytest.mark.parametrize(("grid", "rounds"), [(1, 2), (3, -1)])
def test_a_search_without_a_grid_or_with_negative_rounds_is_refused(grid, rounds):
    with pytest.raises(VsctlError, match="the search needs a grid of ≥ 2 points and ≥ 0 rounds"):
        PredictOptions(grid=grid, rounds=rounds)
    assert PredictOptions(grid=2, rounds=0).grid == 2  # the smallest search there is


def test_the_twin_gate_needs_two_seeds_and_a_log(tmp_path: Path):
    missing = tmp_path / "no-plant.toml"  # never read: the options are refused first
    with pytest.raises(ConfigError, match="--seeds 1: the noise floor needs at least 2 runs"):
        validate_twin(missing, [tmp_path / "a.mcap"], seeds=1)
    with pytest.raises(ConfigError, match="validate-twin needs at least one log"):
        validate_twin(missing, [])
