"""simulate_to_file: the simulated rig's blocks piped into the writer, the progress and the
tracking summary — the bytes of the rig daemon's samples written one by one, the bytes main
wrote before — and the trial kept in memory equal to the log read back."""

from __future__ import annotations

import hashlib
import io
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from vsctl.analysis.tracking import tracking_summary
from vsctl.config import load_config
from vsctl.config.load import config_to_table
from vsctl.control.trial import make_controller
from vsctl.errors import AnalysisError
from vsctl.logio import schemas as S
from vsctl.logio.reader import read_log
from vsctl.logio.writer import TrialMetadata
from vsctl.progress import LineReporter, reporting
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.rig import true_plant
from vsctl.sim.trial import SIM_TOPICS, sim_topics, simulate_to_file

from ..logio.per_message import PerMessageWriter, trial_samples

STARTED = 1_765_000_000_987_654_321
OVERRIDES = ["trajectory.pd_init_s=0.1", "robot.qd_max=[20.0, 20.0]"]  # a fast PD move


def test_simulate_to_file_writes_the_rig_daemons_samples_message_by_message(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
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
    with open(tmp_path / "samples.mcap", "wb") as out:
        writer = PerMessageWriter(out, meta, rig_toml="[rig]\n", truth=true_plant(config),
                                  topics=sim_topics(controller))
        writer.write_samples(trial_samples(trial_blocks(config, 2.5, controller)))
        writer.finish()
    assert (tmp_path / "bulk.mcap").read_bytes() == (tmp_path / "samples.mcap").read_bytes()
    assert result.counts == writer.counts
    # reported per block of 1000 ticks (1 s): 1 s, 2 s, then the whole 2.5 s
    done = [ln.split("(")[1].split(" /")[0] for ln in stream.getvalue().splitlines()[:-1]]
    assert sorted(set(done), key=float) == ["1", "2", "2.5"]


# sha256 of the files the reference trials (tests/control/reference_trials.py, their
# configurations and lengths; and a pre-sliding run and a trial stopped at the joint limits)
# write with the clock at STARTED and rig_toml "[rig]\n": the bytes main wrote before the
# blocks became the one path (the per-sample writer and the bulk writer gave these same bytes);
# since the configuration holds [task_camera] (the firmware's camera model of the task, equal
# to [camera] here) its rig_config metadata has that table more: every message, the truth
# record and the other metadata are those bytes, record by record (checked when re-pinned);
# since the bristle design's ranges are configuration keys ([experiments.bristle]) the
# rig_config metadata holds them too: re-pinned to what main at cf79852 writes (its own code,
# checked against it), which this branch gives byte for byte; since the firmware stops at the
# speed limits the trial stopped at the joint limits raises them (its 0.1 s PD move passes
# 3 rad/s): re-pinned to what main before the speed stop writes with the same overrides;
# re-pinned when the event schema's `level` got the description the format requires (every
# message, metadata and attachment record the same, checked)
FAST = "robot.qd_max=[20.0, 20.0]"
PINNED = {
    ("visual-servo", ("trajectory.pd_init_s=0.5",), 3.0):
        "619bac5d2db87ae906f05c3ef651b1d03734224e77e7df51f6355f20e36afdb0",
    ("visual-servo", ("trajectory.pd_init_s=0.5", "controller.kind=sosm"), 3.0):
        "80e426934d3621f67724fac56acad2cac33577af58c03b659c2071b1e65be386",
    ("friction-sweep", (), 3.0):
        "30adf2810b8f7b936e7399bbf40cbf6fdd79c8d822a63cfd3ab6a178a95e5684",
    ("presliding", (), 3.0):
        "3919621e476ee59f4ba746a3b941a3b378ee2cb5f34be7ea2e7252fc22218f96",
    ("visual-servo", ("trajectory.pd_init_s=0.1", "robot.q_max=[3.0, 1.2]", FAST), 2.5):
        "4ccdb0ba30a4c55be8799a4b9caa0b874e269a3e87dc214da9e70d9e4bd46ca0",
}


@pytest.mark.parametrize("trial", list(PINNED), ids=lambda t: f"{t[0]} {' '.join(t[1])}")
def test_the_reference_trials_files_keep_their_bytes(
        trial: tuple[str, tuple[str, ...], float], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    experiment, overrides, seconds = trial
    monkeypatch.setattr(time, "time_ns", lambda: STARTED)
    out = tmp_path / "trial.mcap"
    simulate_to_file(load_config(overrides=list(overrides)), out, duration_s=seconds,
                     experiment=experiment, rig_toml="[rig]\n")
    assert hashlib.sha256(out.read_bytes()).hexdigest() == PINNED[trial]


@pytest.mark.parametrize("experiment, overrides, seconds", [
    ("visual-servo", [*OVERRIDES, "camera.width=300"], 2.0),
    ("visual-servo", [*OVERRIDES, "robot.q_max=[3.0, 1.2]"], 3.0),
    ("friction-sweep", [], 1.5)])
def test_the_trial_kept_in_memory_is_the_log_read_back(
        experiment: str, overrides: list[str], seconds: float, tmp_path: Path) -> None:
    out = tmp_path / "trial.mcap"
    result = simulate_to_file(load_config(overrides=overrides), out, duration_s=seconds,
                              experiment=experiment, rig_toml="[rig]\n", keep=SIM_TOPICS)
    kept, read = result.log, read_log(out)
    assert kept is not None and kept.complete and kept.path == out
    assert kept.metadata == read.metadata and kept.truth_record == read.truth_record
    assert kept.attachments == read.attachments and kept.library == read.library
    assert set(kept.channels) == set(read.channels)
    for topic, ch in read.channels.items():
        mine = kept.channels[topic]
        assert mine.schema_name == ch.schema_name
        for field in ("log_time", "publish_time", "sequence"):
            assert np.array_equal(getattr(mine, field), getattr(ch, field)), (topic, field)
        assert mine.raw == ch.raw, topic
        assert mine.columns.keys() == ch.columns.keys()
        for key, col in ch.columns.items():
            assert mine.columns[key].dtype == col.dtype, (topic, key)
            np.testing.assert_array_equal(mine.columns[key], col, err_msg=f"{topic} {key}")
    # the running summary is the one of the file read back
    if experiment == "visual-servo":
        assert _outcome(result.tracking) == _outcome(lambda: tracking_summary(read))
    else:
        assert result.tracking() is None


def _outcome(summary: Callable[[], object]) -> object:
    """A summary, or the one line of the AnalysisError it raised."""
    try:
        return summary()
    except AnalysisError as err:
        return str(err)


def test_a_trial_kept_for_some_topics_holds_those_only(tmp_path: Path) -> None:
    out = tmp_path / "sweep.mcap"
    topics = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_EVENTS)
    result = simulate_to_file(load_config(), out, duration_s=1.0, experiment="friction-sweep",
                              keep=topics)
    assert result.log is not None and set(result.log.channels) == set(topics)
    read = read_log(out, topics)
    for topic in topics:
        assert result.log.channels[topic].raw == read.channels[topic].raw


def test_the_progress_of_a_trial_ended_at_the_joint_limits_still_reaches_its_end(
        tmp_path: Path) -> None:
    config = load_config(overrides=[*OVERRIDES, "robot.q_max=[3.0, 1.2]"])
    stream = io.StringIO()
    with reporting(LineReporter(stream, verbose=True)):
        simulate_to_file(config, tmp_path / "limit.mcap", duration_s=3.0)
    last = stream.getvalue().splitlines()[-1]
    assert last.startswith("simulating visual-servo: 3 s of trial in ")
