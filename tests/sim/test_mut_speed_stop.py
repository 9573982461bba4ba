"""The rig's speed stop (vsctl.sim.loop, vsctl.sim.rig) at its edges, in seconds with the JIT
off: a velocity estimate exactly at a joint's limit does not stop the trial and one
floating-point step above it does, on each joint with the other's limit far away; the limits
keep their own slots of the rig vector beside a velocity filter of the largest order; a block
says which stop ended the trial (the speed stop, the angle stop, none); the events' words."""

from __future__ import annotations

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control import experiments as ex
from vsctl.control.trial import PdHold, make_controller
from vsctl.samples import Event
from vsctl.sim import loop as L
from vsctl.sim.rig import Block, joint_speed_event, rig_vector, simulate, trial_end_event
from vsctl.velocity.rig import rig_filter

SHORT = ["trajectory.pd_init_s=0.5"]
DURATION = 0.3  # s: 300 ticks of the PD initialisation, fastest at ticks 268 and 256


def blocks(overrides: list[str]) -> list[Block]:
    return list(simulate(load_config(overrides=[*SHORT, *overrides]), DURATION,
                         block_ticks=40))


def velocity(bs: list[Block]) -> np.ndarray:
    """The rig's velocity estimate of every tick (the encoder rows' qd), the stop's included."""
    return np.concatenate([b.encoder[:, 2:4] for b in bs])


@pytest.fixture(scope="module")
def free() -> np.ndarray:
    bs = blocks([])
    assert not any(b.limit or b.over_speed for b in bs)
    assert sum(b.ticks for b in bs) == round(DURATION * 1000)
    return velocity(bs)


@pytest.mark.parametrize("joint", [0, 1])
def test_a_velocity_exactly_at_the_limit_runs_on_one_step_above_it_stops(
        free: np.ndarray, joint: int) -> None:
    speed = np.abs(free[:, joint])
    top = float(speed.max())
    first = int(np.argmax(speed))
    assert top > 0 and 0 < first < len(speed) - 1
    other = 50.0  # far beyond the other joint's speed

    def limits(value: float) -> list[str]:
        pair = [other, other]
        pair[joint] = value
        return [f"robot.qd_max=[{pair[0]!r}, {pair[1]!r}]"]

    at = blocks(limits(top))
    assert not any(b.limit for b in at)
    np.testing.assert_array_equal(velocity(at), free)
    below = float(np.nextafter(top, 0.0))
    stopped = blocks(limits(below))
    last = stopped[-1]
    assert last.limit and last.over_speed
    assert not any(b.limit or b.over_speed for b in stopped[:-1])
    assert last.k0 + last.ticks == first  # the stop's tick: its encoder row, no torque
    np.testing.assert_array_equal(velocity(stopped), free[:first + 1])


def test_each_joint_s_limit_is_its_own(free: np.ndarray) -> None:
    """Joint 2's limit just under its top speed, joint 1's far above: the stop comes from
    joint 2 alone (and the other way round with joint 1's)."""
    tops = np.abs(free).max(axis=0)
    for joint in range(2):
        pair = [50.0, 50.0]
        pair[joint] = float(np.nextafter(tops[joint], 0.0))
        bs = blocks([f"robot.qd_max=[{pair[0]!r}, {pair[1]!r}]"])
        last = bs[-1]
        assert last.over_speed
        assert last.k0 + last.ticks == int(np.argmax(np.abs(free[:, joint])))


def test_the_angle_stop_is_not_the_speed_stop() -> None:
    bs = blocks(["robot.q_min=[-2.6, 0.95]", "experiments.friction_sweep.pose=[0.0, 1.0]",
                 "experiments.pd_hold.pose=[-0.2, 1.0]"])
    last = bs[-1]
    assert last.limit and not last.over_speed
    assert not any(b.limit or b.over_speed for b in bs[:-1])


def test_the_speed_limits_keep_their_slots_beside_the_largest_filter() -> None:
    config = load_config(overrides=["velocity_filter.order=8", "robot.qd_max=[3.25, 4.5]"])
    ctrl = make_controller(config, "pd-hold")
    assert isinstance(ctrl, PdHold)
    ctrl.gains = ex.PidGains((300.0, 40.0), (900.0, 150.0), (9.0, 0.8), (0.3, 0.04))
    r = rig_vector(config, ctrl, ctrl.tables())
    f = rig_filter(8, config.velocity_filter.cutoff_hz, 1000.0)
    np.testing.assert_array_equal(r[L.R_FB:L.R_FB + 9], f.b)
    np.testing.assert_array_equal(r[L.R_FA:L.R_FA + 9], f.a)
    assert r[L.R_QD_MAX] == 3.25 and r[L.R_QD_MAX + 1] == 4.5
    assert len(r) == L.R_SIZE


def test_the_speed_stop_s_words() -> None:
    assert trial_end_event(321, 1000, 500.0, over_speed=True) == Event(
        0.642, "info", "trial-end", "trial ended at the joint speed limits after 321 of 1000 "
        "ticks", {"ticks": 321, "planned_ticks": 1000})
    assert trial_end_event(321, 1000, 500.0).text == ("trial ended at the joint limits after "
                                                      "321 of 1000 ticks")
    assert trial_end_event(None, 1000, 500.0, over_speed=True) == Event(
        2.0, "info", "trial-end", "trial complete", {"ticks": 1000})
    assert joint_speed_event(0.5, [0.1, 1.2], [3.5, -0.25], (3.0, 4.5)) == Event(
        0.5, "error", "joint-limit", "joint speed limit reached (the rig's velocity beyond "
        "robot.qd_max): torque zeroed, trial ended",
        {"q": [0.1, 1.2], "qd": [3.5, -0.25], "qd_max": [3.0, 4.5]})
