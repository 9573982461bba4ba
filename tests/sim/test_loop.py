"""The compiled trial loop: the same numbers with the JIT off, across block boundaries, and at
the joint limits. (That it reproduces the previous implementation is pinned by the reference
trials, tests/control/test_reference_trials.py, and by firmware_logs' exact replay.)"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.logio.per_message import trial_samples
from vsctl.config import load_config
from vsctl.control.trial import make_controller
from vsctl.samples import EncoderSample, Event, TorqueSample
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.rig import Block, simulate

# the servo starts within a short trial; its 0.1 s PD move passes the default speed limits
SHORT = ["trajectory.pd_init_s=0.1", "robot.qd_max=[20.0, 20.0]"]
FIELDS = ("truth", "counts", "encoder", "torque", "dac", "controller", "frames")


def _arrays(blocks: list[Block]) -> dict[str, np.ndarray]:
    return {f: np.concatenate([getattr(b, f) for b in blocks]) for f in FIELDS
            if getattr(blocks[0], f) is not None}


def _trial(experiment: str, seconds: float, block_ticks: int = 1000) -> dict[str, np.ndarray]:
    config = load_config(overrides=SHORT)
    return _arrays(list(simulate(config, seconds, make_controller(config, experiment),
                                 block_ticks=block_ticks)))


SCRIPT = """
import sys
import numpy as np
from tests.sim.test_loop import _trial
np.savez(sys.argv[1], **_trial(sys.argv[2], float(sys.argv[3])))
"""


@pytest.mark.parametrize("experiment", ["visual-servo", "presliding"])
def test_the_loop_gives_the_same_numbers_with_the_jit_disabled(tmp_path: Path,
                                                                experiment: str) -> None:
    """The kernels run as plain Python under NUMBA_DISABLE_JIT=1 (debugging, coverage): the
    same bits as the compiled loop."""
    seconds = 0.25
    out = tmp_path / "plain.npz"
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1",
           "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, "-c", SCRIPT, str(out), experiment, str(seconds)],
                   check=True, env=env, cwd=root, timeout=600)
    compiled = _trial(experiment, seconds)
    with np.load(out) as plain:
        assert set(plain.files) == set(compiled)
        for name, values in compiled.items():
            np.testing.assert_array_equal(plain[name], values, err_msg=name)
    assert compiled["frames"].shape[0] >= 5  # frames were delivered
    if experiment == "visual-servo":
        assert np.any(compiled["controller"][:, 2] == 1.0)  # and the servo ran


def test_blocks_carry_the_whole_loop_state() -> None:
    """Cutting a trial into blocks of any size changes nothing (filter, frame queue, encoder
    history, controller and PID state are carried across)."""
    whole = _trial("visual-servo", 1.2, block_ticks=5000)
    cut = _trial("visual-servo", 1.2, block_ticks=137)
    for name, values in whole.items():
        np.testing.assert_array_equal(cut[name], values, err_msg=name)


def test_leaving_the_joint_limits_ends_the_trial_with_no_torque_after() -> None:
    config = load_config(overrides=[*SHORT, "robot.q_max=[3.0, 1.2]"])
    samples = trial_samples(trial_blocks(config, 3.0))
    limit = [s for s in samples if isinstance(s, Event) and s.code == "joint-limit"]
    assert len(limit) == 1
    stop = samples.index(limit[0])
    torques = [s for s in samples if isinstance(s, TorqueSample)]
    last_encoder = [s for s in samples[:stop] if isinstance(s, EncoderSample)][-1]
    assert torques[-1].tick == last_encoder.tick < round(3.0 * config.rates.control_hz) - 1
    assert limit[0].data is not None and limit[0].data["q"][1] > 1.2
    assert not any(isinstance(s, (EncoderSample, TorqueSample)) for s in samples[stop:])
    end = samples[-1]
    assert isinstance(end, Event) and end.code == "trial-end" and end.data is not None
    assert end.data["ticks"] == torques[-1].tick + 1 < end.data["planned_ticks"]
    assert "joint limits" in end.text


def test_more_frames_in_flight_than_the_loop_holds_is_a_config_error() -> None:
    from vsctl.errors import ConfigError

    config = load_config(overrides=["camera.latency_s=1.0", "rates.camera_hz=120"])
    with pytest.raises(ConfigError, match="frames in flight"):
        next(simulate(config, 0.1))
