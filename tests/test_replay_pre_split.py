"""Logs written before the plant/firmware split (the shipped firmware_logs/*.mcap: one
``[camera]``, no ``[task_camera]``) replay bit for bit: open loop reproduces every logged torque
exactly, and closed loop writes the trial the code before the split wrote."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from vsctl.config import config_to_table, load_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.writer import TrialMetadata, write_trial
from vsctl.replay import REPLAY_TOPICS, closed_loop, open_loop, replay_config
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.trial import SIM_TOPICS

LOGS = Path(__file__).resolve().parents[1] / "firmware_logs"

# sha256 of the closed-loop replay of sim-circle-sosm-friction.mcap (no -c, no --set) as the
# code before the split wrote it (main at 2015fe5): counts, qd, tau, dac, camera xs, θ̂ in turn
CLOSED_LOOP_BEFORE_SPLIT = "0947d6c88347119a177f6f22ac0a03a5b7384169591f85911d4d523cf3e59891"
DIGEST_FIELDS = ((S.TOPIC_ENCODER, "counts"), (S.TOPIC_ENCODER, "qd"), (S.TOPIC_TORQUE, "tau"),
                 (S.TOPIC_TORQUE, "dac"), (S.TOPIC_CAMERA, "xs"), (S.TOPIC_STATE, "theta_hat"))


@pytest.mark.parametrize("name", ["sim-circle-sosm-friction.mcap", "sim-circle-sosm.mcap"])
def test_an_old_log_replays_open_loop_with_no_torque_difference(name):
    log = read_log(LOGS / name, topics=(*REPLAY_TOPICS, S.TOPIC_TORQUE))
    assert "task_camera" not in log.rig_config_table  # written before the split
    config = replay_config(log)
    camera = log.rig_config_table["camera"]
    assert (config.task_camera.alpha, config.task_camera.theta,
            list(config.task_camera.beta)) == (camera["alpha"], camera["theta"], camera["beta"])
    result = open_loop(log, config, tolerance=1e-300)
    assert result.tau_max_abs_error == (0.0, 0.0) and result.demand_max_abs_error == (0.0, 0.0)
    assert result.divergence is None


def test_an_old_log_replays_closed_loop_as_before_the_split(tmp_path):
    log = read_log(LOGS / "sim-circle-sosm-friction.mcap", topics=REPLAY_TOPICS)
    out = tmp_path / "closed.mcap"
    result = closed_loop(log, [], [], None, out)
    assert result.plant.kind == "log"
    replayed = read_log(out)
    digest = hashlib.sha256()
    for topic, field in DIGEST_FIELDS:
        digest.update(np.ascontiguousarray(np.asarray(replayed.channel(topic)[field])).tobytes())
    assert digest.hexdigest() == CLOSED_LOOP_BEFORE_SPLIT


def test_an_old_log_of_another_camera_maps_its_task_through_that_camera(tmp_path):
    """A log as written before the split by a lab whose nominal camera is not the reference
    rig's: its one [camera] was both the task's and the simulated one."""
    config = load_config(overrides=["camera.alpha=860", "task_camera.alpha=860",
                                    "camera.theta=0.05", "task_camera.theta=0.05",
                                    "trajectory.pd_init_s=0.5"])
    table = config_to_table(config)
    del table["task_camera"]
    path = tmp_path / "old.mcap"
    write_trial(path, trial_blocks(config, 1.5),
                TrialMetadata("visual-servo", "sim", config.rig.id, table), topics=SIM_TOPICS)
    log = read_log(path)
    assert replay_config(log).task_camera == config.task_camera
    result = open_loop(log, replay_config(log), tolerance=1e-300)
    assert result.tau_max_abs_error == (0.0, 0.0) and result.divergence is None
