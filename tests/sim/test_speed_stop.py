"""The rig's speed stop: the first tick whose velocity estimate (the rig's own ``qd``, the one
the controller sees) exceeds ``robot.qd_max`` on either joint ends the trial with zero torque,
and no tick before it did — checked per joint, with unequal limits."""

from __future__ import annotations

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.samples import Event
from vsctl.sim.log_blocks import trial_blocks


def _run(overrides: list[str]) -> tuple[np.ndarray, int, list[Event]]:
    config = load_config(overrides=["trajectory.pd_init_s=0.5", *overrides])
    encoder, torque_rows, events = [], 0, []
    for block in trial_blocks(config, 1.0, block_ticks=97):  # blocks cut across the stop
        if block.encoder is not None:
            encoder.append(block.encoder)
            torque_rows += len(block.torque)
        events += [s for _, s in block.irregular if isinstance(s, Event)]
    return np.concatenate(encoder), torque_rows, events


@pytest.mark.parametrize("qd_max, joint", [((3.0, 0.2), 1), ((0.15, 3.0), 0)])
def test_the_first_tick_beyond_a_joints_speed_limit_ends_the_trial(qd_max, joint):
    free, _, _ = _run([])
    first = int(np.argmax(np.abs(free[:, 2 + joint]) > qd_max[joint]))
    assert first > 0 and np.all(np.abs(free[:first, 2:4]) <= qd_max)
    encoder, torque_rows, events = _run([f"robot.qd_max=[{qd_max[0]}, {qd_max[1]}]"])
    # every tick before the stop is the free trial's; the stop tick has its encoder row only
    np.testing.assert_array_equal(encoder, free[:first + 1])
    assert torque_rows == first
    stop = [e for e in events if e.code == "joint-limit"]
    assert len(stop) == 1 and stop[0].t == pytest.approx(first / 1000.0)
    assert stop[0].level == "error" and "joint speed limit" in stop[0].text
    assert stop[0].data == {"q": free[first, :2].tolist(), "qd": free[first, 2:4].tolist(),
                            "qd_max": list(qd_max)}
    end = events[-1]
    assert end.code == "trial-end" and "speed limits" in end.text
    assert end.data == {"ticks": first, "planned_ticks": 1000}


def test_a_trial_within_its_speed_limits_runs_to_the_end():
    encoder, torque_rows, events = _run([])
    assert torque_rows == 1000 and not any(e.code == "joint-limit" for e in events)
    assert np.abs(encoder[:, 2:4]).max() < 3.0
