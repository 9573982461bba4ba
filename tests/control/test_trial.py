"""What each experiment hands the torque loop (``vsctl.control.trial``), without running a
trial: the measured start, which controller an experiment gets and what it records, the joint
PID's gains and tables, and the events raised on blocks of ticks — checked against the
configuration and the plans read directly, with unequal per-joint values (torque limits,
poses, start angles) so that a joint mixed up shows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control import experiments as ex
from vsctl.control import sosm
from vsctl.control import trial as tr
from vsctl.samples import Event

# unequal everywhere a joint could be swapped; an integral-limit share that is not ½
OVERRIDES = ["experiments.integral_limit_share=0.3", "experiments.friction_sweep.kp=[40.0,25.0]",
             "experiments.friction_sweep.ki=[2.0,1.5]", "experiments.friction_sweep.kv=[3.0,1.2]",
             "experiments.pd_hold.pose=[-0.35,1.2]", "experiments.pd_hold.duration_s=4.5",
             "rates.control_hz=800.0"]
Q0 = (-0.15, 0.9)


@pytest.fixture(scope="module")
def config():
    return load_config(overrides=OVERRIDES)


def test_the_measured_start_is_the_true_start_floored_to_encoder_counts() -> None:
    config = load_config(overrides=["sim.q0=[-0.2,1.0]", "encoder.cpr=8192"])
    delta = 2 * math.pi / 8192
    # −0.2 rad is −260.8 counts, 1.0 rad is 1303.8: floor, not round (−261, 1303)
    assert tr.measured_start(config) == pytest.approx((-261 * delta, 1303 * delta), abs=1e-15)


@pytest.mark.parametrize(("name", "cls", "control"), [
    ("visual-servo", tr.VisualServo, tr.CONTROL_SOSM),
    ("friction-sweep", tr.FrictionSweep, tr.CONTROL_PID),
    ("presliding", tr.PreslidingRamps, tr.CONTROL_PRESLIDING),
    ("bristle", tr.BristleSines, tr.CONTROL_PRESLIDING),
    ("pd-hold", tr.PdHold, tr.CONTROL_PID),
])
def test_each_experiment_gets_its_controller(config, name, cls, control) -> None:
    c = tr.make_controller(config, name, Q0)
    assert type(c) is cls and c.experiment == name and c.control == control
    assert c.publishes_state == (name == "visual-servo")
    assert name in tr.EXPERIMENTS


def test_without_a_start_the_controller_starts_where_the_simulated_rig_reads(config) -> None:
    c = tr.make_controller(config, "pd-hold")
    assert isinstance(c, tr.PdHold)
    start = tr.measured_start(config)
    assert (c.refs[0].q_start, c.refs[1].q_start) == start
    assert start != tuple(config.sim.q0)  # quantised: the start is not the true angle


def test_the_visual_servo_runs_the_controller_of_the_configuration(config) -> None:
    c = tr.make_controller(config, "visual-servo", Q0)
    assert isinstance(c, tr.VisualServo)
    assert c.params == sosm.controller_params(config)
    assert c.duration == config.trajectory.duration_s
    t = config.trajectory
    assert c.params_record() == {
        "trajectory": {"kind": t.kind, "center": list(t.center), "radius": t.radius,
                       "omega": t.omega, "pd_init_s": t.pd_init_s},
        "controller": config.controller.kind}
    # no joint reference and no torque rows (the loop runs no PID under the visual servo, so
    # the tables' gains and start are placeholders, not checked)
    tables = c.tables()
    assert tables.refs[0].shape == (0, 6) and tables.refs[1].shape == (0, 6)
    assert tables.ramps.shape == (0, 4)


def test_the_joint_pid_has_the_sweeps_gains_and_its_integral_clamped_to_a_share_of_each_limit(
        config) -> None:
    tau_max = config.robot.tau_max
    assert tau_max[0] != tau_max[1]
    for name in ("friction-sweep", "presliding", "bristle"):
        gains = tr.make_controller(config, name, Q0).tables().gains
        assert gains == ex.PidGains((40.0, 25.0), (2.0, 1.5), (3.0, 1.2),
                                    (0.3 * tau_max[0], 0.3 * tau_max[1])), name


def test_the_sweep_hands_over_its_references_and_records_its_plateaus_and_pose(config) -> None:
    c = tr.make_controller(config, "friction-sweep", Q0)
    assert isinstance(c, tr.FrictionSweep)
    plan = ex.friction_sweep_plan(config, Q0)
    assert c.duration == plan.duration
    assert c.params_record() == {**plan.record(),
                                 "pose": list(config.experiments.friction_sweep.pose)}
    tables = c.tables()
    for j in (0, 1):
        np.testing.assert_array_equal(tables.refs[j], plan.refs[j].table)
    assert tables.q0 == Q0 and tables.ramps.shape == (0, 4)


@pytest.mark.parametrize(("name", "planner"), [("presliding", ex.presliding_plan),
                                               ("bristle", ex.bristle_plan)])
def test_the_torque_rows_hand_over_their_plan(config, name, planner) -> None:
    c = tr.make_controller(config, name, Q0)
    plan = planner(config, Q0)
    assert c.duration == plan.duration and c.params_record() == plan.record()
    tables = c.tables()
    np.testing.assert_array_equal(tables.ramps, plan.table)
    assert tables.ramps.shape[0] > 0
    if name == "presliding":  # (the sines' rows have a frequency: no rise time is read)
        assert tables.ramp_s == plan.ramp_s
    for j in (0, 1):
        np.testing.assert_array_equal(tables.refs[j], plan.refs[j].table)
    assert tables.q0 == Q0


def test_pd_hold_moves_each_joint_to_its_pose_with_the_controllers_pd(config) -> None:
    c = tr.make_controller(config, "pd-hold", Q0)
    assert isinstance(c, tr.PdHold)
    assert c.duration == 4.5 and c.params_record() == {"pose": [-0.35, 1.2]}
    cc = config.controller
    assert c.tables().gains == ex.PidGains(cc.pd_kp, (0.0, 0.0), cc.pd_kv, (0.0, 0.0))
    move = config.experiments.move_s
    for j, pose in enumerate((-0.35, 1.2)):
        assert c.refs[j].at(0.0) == pytest.approx((Q0[j], 0.0), abs=1e-15)
        assert c.refs[j].at(move + 0.1) == pytest.approx((pose, 0.0), abs=1e-12)
    tables = c.tables()
    assert tables.q0 == Q0 and tables.ramps.shape == (0, 4)
    np.testing.assert_array_equal(tables.refs[1], c.refs[1].table)


def _blocks(n: int, sizes: list[int]) -> list[slice]:
    out, i, k = [], 0, 0
    while i < n:
        out.append(slice(i, min(n, i + sizes[k % len(sizes)])))
        i, k = out[-1].stop, k + 1
    return out


def test_a_plateau_start_event_marks_the_first_tick_of_each_steady_part(config) -> None:
    c = tr.make_controller(config, "friction-sweep", Q0)
    assert isinstance(c, tr.FrictionSweep)
    plateaus = c.plan.plateaus
    t = np.arange(int(c.duration * 800.0) + 1) / 800.0
    got: list[tuple[int, Event]] = []
    for block in _blocks(len(t), [997, 1, 4000, 13]):  # uneven blocks, one of a single tick
        got += [(block.start + row, e) for row, e in c.events(t[block], np.zeros(0, np.int64))]
    assert len(got) == len(plateaus)
    for index, ((row, event), p) in enumerate(zip(got, plateaus, strict=True)):
        first = int(np.argmax(t >= p.t_start - 1e-12))  # the first tick not before it
        assert row == first and event.t == t[first]
        assert event == Event(t[first], "info", "plateau-start",
                              f"joint {p.joint} plateau at {p.velocity:+.4g} rad/s",
                              {"index": index, **p._asdict()})


def test_a_plateau_start_on_a_tick_is_raised_at_that_tick() -> None:
    config = load_config()
    c = tr.make_controller(config, "friction-sweep", Q0)
    assert isinstance(c, tr.FrictionSweep)
    start = c.plan.plateaus[0].t_start
    # a block ending just before the start raises nothing; the next, from the start, at row 0
    assert c.events(np.array([start - 2e-3, start - 1e-3]), np.zeros(0, np.int64)) == []
    (row, event), = c.events(np.array([start, start + 1e-3]), np.zeros(0, np.int64))
    assert row == 0 and event.data is not None and event.data["index"] == 0


@pytest.mark.parametrize(("name", "code", "what"), [("presliding", "ramp-start", "torque ramps"),
                                                    ("bristle", "bristle-start", "bristle sines")])
def test_a_start_event_marks_each_row_where_a_joints_torque_rows_begin(config, name, code,
                                                                        what) -> None:
    c = tr.make_controller(config, name, Q0)
    joints = np.array([-1, -1, 0, 0, 0, 0, -1, 1, 1, 1, 0, 0, 1, 1, -1, -1], dtype=np.int64)
    t = np.arange(len(joints)) * 0.5
    got = []
    # blocks: [−1 −1 0] [0 0] [0 −1 1 1] [] [1] [0 0 1 1 −1 −1]: a joint running on across a
    # block's edge is no new start, one starting at a block's first row is
    for block in (slice(0, 3), slice(3, 5), slice(5, 9), slice(9, 9), slice(9, 10),
                  slice(10, 16)):
        got += [(block.start + row, e) for row, e in c.events(t[block], joints[block])]
    expected = [2, 7, 10, 12]
    assert [row for row, _ in got] == expected
    for row, event in got:
        j = int(joints[row]) + 1
        assert event == Event(t[row], "info", code, f"joint {j} {what}", {"joint": j})


def test_a_joint_running_on_into_a_new_block_is_not_started_again(config) -> None:
    c = tr.make_controller(config, "presliding", Q0)
    assert c.events(np.array([0.0, 1.0]), np.array([-1, 1])) == [
        (1, Event(1.0, "info", "ramp-start", "joint 2 torque ramps", {"joint": 2}))]
    assert c.events(np.array([2.0, 3.0]), np.array([1, 1])) == []
    assert c.events(np.array([4.0]), np.array([0])) == [
        (0, Event(4.0, "info", "ramp-start", "joint 1 torque ramps", {"joint": 1}))]


def test_the_base_controller_is_abstract_and_raises_no_events(config) -> None:
    base = tr.TrialController(config)
    with pytest.raises(NotImplementedError):
        base.tables()
    base.plan = ex.presliding_plan(config, (0.0, 0.0))  # its duration and record: its plan's
    assert base.duration == base.plan.duration and base.params_record() == base.plan.record()
    assert base.events(np.array([0.0]), np.array([0])) == []
