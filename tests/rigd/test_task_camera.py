"""The C firmware maps the task through [task_camera], as vsctl's does, never through the
plant's [camera] (which only its simulated HAL uses)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from tests.rigd.conftest import rigd
from tests.riglink.rigtools import record_cmd
from vsctl.control.trajectory import circle_from_config, desired_image_array
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.replay import open_loop, replay_config


def test_the_c_firmware_servos_onto_the_task_camera_path(rigd_binary: Path, tmp_path: Path):
    out = tmp_path / "task.mcap"
    with rigd(rigd_binary) as daemon:
        done = subprocess.run(record_cmd(daemon.port, out, "--duration", "1.5",
                                         "--set", "task_camera.alpha=760",
                                         "--set", "camera.alpha=840"),
                              capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    log = read_log(out)
    config = log.config
    assert (config.task_camera.alpha, config.camera.alpha) == (760.0, 840.0)
    state = log.channel(S.TOPIC_STATE)
    t = np.asarray(state["t"], dtype=float)
    logged = np.asarray(state["xsd"], dtype=float)
    assert np.allclose(logged, desired_image_array(circle_from_config(config), t), atol=1e-9)
    result = open_loop(log, replay_config(log), tolerance=1e-9)
    assert result.divergence is None
