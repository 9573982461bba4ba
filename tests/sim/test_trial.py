"""simulate_to_file: written from the loop's blocks without a live view, from the samples with
one — the same file either way — and its progress reported per block."""

from __future__ import annotations

import io
import time
from pathlib import Path

import pytest

from vsctl.config import load_config
from vsctl.config.load import config_to_table
from vsctl.control.trial import make_controller
from vsctl.logio.writer import TrialMetadata, write_trial
from vsctl.progress import LineReporter, reporting
from vsctl.sim.rig import run_trial, true_plant
from vsctl.sim.trial import sim_topics, simulate_to_file

STARTED = 1_765_000_000_987_654_321
OVERRIDES = ["trajectory.pd_init_s=0.1"]


def test_simulate_to_file_writes_the_file_of_the_per_sample_path(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch
                                                                  ) -> None:
    config = load_config(overrides=OVERRIDES)
    monkeypatch.setattr(time, "time_ns", lambda: STARTED)
    stream = io.StringIO()
    with reporting(LineReporter(stream, verbose=True)):
        result = simulate_to_file(config, tmp_path / "bulk.mcap", duration_s=2.5,
                                  rig_toml="[rig]\n")
    controller = make_controller(config, "visual-servo")
    meta = TrialMetadata(experiment="visual-servo", source="sim", rig_id=config.rig.id,
                         rig_config=config_to_table(config),
                         experiment_params={**controller.params_record(), "duration_s": 2.5},
                         started_at_ns=STARTED)
    counts = write_trial(tmp_path / "samples.mcap", run_trial(config, 2.5, controller), meta,
                         rig_toml="[rig]\n", truth=true_plant(config),
                         topics=sim_topics(controller))
    assert (tmp_path / "bulk.mcap").read_bytes() == (tmp_path / "samples.mcap").read_bytes()
    assert result.counts == counts
    # reported per block of 1000 ticks (1 s): 1 s, 2 s, then the whole 2.5 s
    done = [ln.split("(")[1].split(" /")[0] for ln in stream.getvalue().splitlines()[:-1]]
    assert sorted(set(done), key=float) == ["1", "2", "2.5"]


def test_the_progress_of_a_trial_ended_at_the_joint_limits_still_reaches_its_end(
        tmp_path: Path) -> None:
    config = load_config(overrides=[*OVERRIDES, "robot.q_max=[3.0, 1.2]"])
    stream = io.StringIO()
    with reporting(LineReporter(stream, verbose=True)):
        simulate_to_file(config, tmp_path / "limit.mcap", duration_s=3.0)
    assert stream.getvalue().splitlines()[-1].startswith("simulating visual-servo: 3 s in ")
