"""Branches of the simulated rig's loop that no test of tests/sim reached under branch coverage
(docs/testing.md, "Branch coverage"): joint 2 under its torque ramp, the camera's pixel noise
taken per frame from its own draw (and none without it), the open-loop replay of camera frames,
and a trial that leaves the joint limits at the first tick of a block. Short trials: they also
run with the JIT off."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.logio.per_message import block_samples
from vsctl.config import load_config
from vsctl.control.trial import make_controller
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.replay import open_loop, replay_config
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.rig import Block, simulate
from vsctl.sim.trial import simulate_to_file

# the presliding experiment shrunk to 0.7 s: no move (the pose is the start) of 0.1 s, 0.05 s
# holds, one 0.2 s ramp cycle for joint 1 from 0.2 s, then joint 2's from 0.45 s
RAMPS = ["experiments.friction_sweep.pose=[-0.2, 1.0]", "experiments.move_s=0.1",
         "experiments.settle_after_move_s=0.05", "experiments.presliding.settle_s=0.05",
         "experiments.presliding.cycles=1", "experiments.presliding.ramp_s=0.2"]


def _whole(blocks: list[Block]) -> dict[str, np.ndarray]:
    return {f: np.concatenate([getattr(b, f) for b in blocks])
            for f in ("t", "torque", "encoder", "frames", "truth")}


def _triangle(phase: np.ndarray) -> np.ndarray:
    """0 → +1 → 0 → −1 → 0 over one cycle (docs/friction.md's ramp), written out again."""
    return np.interp(phase, [0.0, 0.25, 0.75, 1.0], [0.0, 1.0, -1.0, 0.0])


def test_each_joints_ramp_is_its_open_loop_torque_while_the_other_holds_its_pd():
    config = load_config(overrides=RAMPS)
    ctrl = make_controller(config, "presliding")
    blocks = list(simulate(config, 0.7, ctrl))
    got = _whole(blocks)
    t, demand = got["t"], got["torque"][:, 2:4]
    peaks = 0.6 * np.asarray(config.friction.fs)  # presliding.peak_fraction of Fs
    for j, start in ((0, 0.2), (1, 0.45)):
        on = (t >= start - 1e-9) & (t < start + 0.2 - 1e-9)
        assert on.sum() == 200
        want = peaks[j] * _triangle((t[on] - start) / 0.2)
        np.testing.assert_allclose(demand[on, j], want, rtol=0, atol=1e-12)
        # the other joint holds the pose under its PD (no integral: ki = 0), on the encoder
        # angle and the rig's velocity, as the rig's firmware computes it
        k = 1 - j
        q, qd = got["encoder"][on, k], got["encoder"][on, 2 + k]
        sweep = config.experiments.friction_sweep
        pd = sweep.kp[k] * (sweep.pose[k] - q) - sweep.kv[k] * qd
        assert np.any(pd != 0.0)
        np.testing.assert_allclose(demand[on, k], pd, rtol=1e-12, atol=1e-12)
    starts = [(b.k0 + row, e.code, e.text) for b in blocks for row, e in b.events]
    assert starts == [(200, "ramp-start", "joint 1 torque ramps"),
                      (450, "ramp-start", "joint 2 torque ramps")]


def test_pixel_noise_is_each_frames_own_draw_and_a_noise_free_camera_adds_none():
    """A PD hold does not look at the camera, so the arm moves the same with and without
    pixel noise: the unrounded frames then differ by exactly the seeded draw, frame by frame."""
    sigma = 0.25
    frames = {}
    for noise in (0.0, sigma):
        config = load_config(overrides=[f"camera.pixel_noise_px={noise}"])
        blocks = list(simulate(config, 0.5, make_controller(config, "pd-hold"),
                               round_pixels=False))
        frames[noise] = _whole(blocks)["frames"]
    clean, noisy = frames[0.0], frames[sigma]
    assert len(clean) == len(noisy) >= 12
    n = len(clean) + 2  # frames drawn for a trial: more than it delivers
    draw = np.random.default_rng(config.sim.seed).normal(0.0, sigma, (n + 10, 2))
    np.testing.assert_array_equal(noisy[:, 0], clean[:, 0])
    np.testing.assert_allclose(noisy[:, 3:5] - clean[:, 3:5],
                               draw[clean[:, 0].astype(int)], rtol=0, atol=1e-9)
    assert np.all(clean[:, 3:5] != np.round(clean[:, 3:5]))  # unrounded: not whole pixels


def test_the_open_loop_replay_of_a_servo_log_reproduces_every_torque(tmp_path: Path):
    """Frames arrive during the servo part of the log, so the replay kernel takes each one at
    the tick it reached the controller."""
    config = load_config(overrides=["trajectory.pd_init_s=0.1",  # a fast PD move: above
                                    "robot.qd_max=[20.0, 20.0]"])  # the default speed stop
    path = tmp_path / "servo.mcap"
    simulate_to_file(config, path, duration_s=0.4)
    log = read_log(path)
    result = open_loop(log, replay_config(log))
    assert result.divergence is None
    assert max(result.tau_max_abs_error) <= 1e-9
    assert len(log.channel(S.TOPIC_CAMERA)) >= 10


def test_leaving_the_limits_at_a_blocks_first_tick_gives_the_same_trial():
    """Joint 2 runs below its lower limit in the PD initialisation's first 50 ms: cutting the
    trial into blocks that end just there (the next block has no complete tick) changes no
    sample."""
    config = load_config(overrides=["trajectory.pd_init_s=0.1", "robot.q_min=[-2.6, 0.95]",
                                    "experiments.friction_sweep.pose=[0.0, 1.0]",
                                    "experiments.pd_hold.pose=[-0.2, 1.0]"])
    whole = list(trial_blocks(config, 0.3, block_ticks=5000))
    ticks = whole[1].full
    assert 10 < ticks < 100 and whole[2].rows == 0  # the start, one block, the end
    cut = list(trial_blocks(config, 0.3, block_ticks=ticks))
    assert [(b.k0, b.full) for b in cut[1:3]] == [(0, ticks), (ticks, 0)]
    samples = [[repr(s) for b in run for s in block_samples(b)] for run in (whole, cut)]
    assert samples[0] == samples[1]  # repr: NaN (no image estimate yet) equals NaN
    limit = [s for b in cut for s in block_samples(b) if getattr(s, "code", "") == "joint-limit"]
    assert len(limit) == 1 and limit[0].data["q"][1] < 0.95
