"""The simulated rig's set-up (vsctl.sim.rig): the truth record, the rig vector slot by slot
against the configuration written out, the limit on frames in flight at its edge, the blocks of
a trial (their ticks, rows and the frames still in flight at the end) and the trial's events
with their exact words. Per-joint values differ between the joints. Short trials: they run in
seconds with the JIT off (the mutation runs, docs/testing.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control import experiments as ex
from vsctl.control.trial import (
    CONTROL_PID,
    CONTROL_PRESLIDING,
    CONTROL_SOSM,
    PdHold,
    VisualServo,
    make_controller,
)
from vsctl.errors import ConfigError
from vsctl.samples import Event, PixelSample
from vsctl.sim import loop as L
from vsctl.sim.rig import (
    invalid_frame_event,
    joint_limit_event,
    rig_vector,
    saturation_event,
    simulate,
    trial_end_event,
    trial_start_event,
    true_plant,
)
from vsctl.velocity.rig import rig_filter

UNEQUAL = ["friction.vs=[0.05, 0.07]", "sim.cogging_cycles=[72, 50]",
           "camera.pixel_noise_px=0.3", "camera.latency_s=0.05", "experiments.move_s=0.15",
           "experiments.pd_hold.pose=[-0.1, 1.12]"]


def _pid_hold(config: object) -> PdHold:
    ctrl = make_controller(config, "pd-hold")  # type: ignore[arg-type]
    assert isinstance(ctrl, PdHold)
    ctrl.gains = ex.PidGains((300.0, 40.0), (900.0, 150.0), (9.0, 0.8), (0.3, 0.04))
    return ctrl


def _measured(q: tuple[float, float]) -> tuple[float, float]:
    """The encoder angles of a true angle (the references start from the measured start)."""
    step = 2 * math.pi / 8192
    return (math.floor(q[0] / step) * step, math.floor(q[1] / step) * step)


def test_the_truth_record_holds_each_joints_own_plant():
    config = load_config(overrides=UNEQUAL)
    r, f, cam = config.robot, config.friction, config.camera
    assert true_plant(config) == {
        "robot": {"m": [r.m[0], r.m[1]], "l": [r.l[0], r.l[1]], "lc": [r.lc[0], r.lc[1]],
                  "inertia": [r.inertia[0], r.inertia[1]], "plane": "horizontal"},
        "camera": {"alpha": 800.0, "theta": 0.1, "beta": [-117.8, 196.07],
                   "latency_s": 0.05},
        "friction": [
            {"joint": 1, "sigma0": 100.0, "sigma1": 0.5, "sigma2": 0.3, "fc": 0.35, "fs": 0.5,
             "vs": 0.05},
            {"joint": 2, "sigma0": 40.0, "sigma1": 0.15, "sigma2": 0.1, "fc": 0.15,
             "fs": 0.22, "vs": 0.07}],
    }
    assert f.sigma0 == (100.0, 40.0) and cam.beta == (-117.8, 196.07)  # the shipped values


@pytest.mark.parametrize("round_pixels", [True, False])
def test_the_rig_vector_holds_the_configuration_in_its_named_slots(round_pixels: bool):
    config = load_config(overrides=[*UNEQUAL, "velocity_filter.order=3",
                                    "robot.qd_max=[3.0, 4.5]"])
    ctrl = _pid_hold(config)
    tables = ctrl.tables()
    r = rig_vector(config, ctrl, tables, round_pixels)
    fs, n_sub = 1000.0, 10
    lsb = 20.0 / 2 ** 14
    want = {L.R_DT: 1 / fs, L.R_NSUB: n_sub, L.R_H: 1 / fs / n_sub, L.R_CPR: 8192, L.R_FS: fs,
            L.R_CAM_ALPHA: 800.0, L.R_CAM_COS: math.cos(0.1), L.R_CAM_SIN: math.sin(0.1),
            L.R_CAM_BU: -117.8, L.R_CAM_BV: 196.07, L.R_WIDTH: 640, L.R_HEIGHT: 480,
            L.R_NOISE_PX: 0.3, L.R_LATENCY: 0.05, L.R_FRAME_PERIOD: 1 / 30.0, L.R_L1: 0.4,
            L.R_L2: 0.3, L.R_DAC_LSB: lsb, L.R_DAC_MIN: -8192, L.R_DAC_MAX: 8191,
            L.R_CONTROL: CONTROL_PID, L.R_RAMP_S: tables.ramp_s,
            L.R_ROUND_PX: 1.0 if round_pixels else 0.0, L.R_FORDER: 3}
    pairs = {L.R_TAU_MAX: (7.16, 3.82), L.R_Q_MIN: (-2.6, -2.6), L.R_Q_MAX: (2.6, 2.6),
             L.R_QD_MAX: (3.0, 4.5),
             L.R_VPN: (1.2552, 2.3622), L.R_COG_A: (0.01, 0.005), L.R_COG_N: (72, 50),
             L.R_NOISE_NM: (0.002, 0.001), L.R_PID_KP: (300.0, 40.0),
             L.R_PID_KI: (900.0, 150.0), L.R_PID_KV: (9.0, 0.8), L.R_PID_ILIM: (0.3, 0.04),
             L.R_REF_Q0: _measured((-0.2, 1.0))}
    for slot, pair in pairs.items():
        want[slot], want[slot + 1] = pair
    f = rig_filter(3, 20.0, fs)
    for i in range(4):
        want[L.R_FB + i], want[L.R_FA + i] = f.b[i], f.a[i]
    assert len(r) == L.R_SIZE
    for slot, value in want.items():
        assert r[slot] == pytest.approx(value, rel=1e-15, abs=0), f"slot {slot}"
    rest = [i for i in range(L.R_SIZE) if i not in want and i != L.R_HIST]
    np.testing.assert_array_equal(r[rest], 0.0)  # the filter's unused slots, the gaps
    assert rig_vector(config, ctrl, tables)[L.R_ROUND_PX] == 1.0  # rounding by default
    # the encoder history reaches back over a frame's whole way to the controller
    assert r[L.R_HIST] >= math.ceil(0.05 * fs) + 2


def test_the_rig_vector_holds_the_kind_of_control_and_the_ramps_period():
    config = load_config(overrides=[*UNEQUAL, "experiments.move_s=1.0"])
    servo, ramps = VisualServo(config), make_controller(config, "presliding")
    assert rig_vector(config, servo, servo.tables())[L.R_CONTROL] == CONTROL_SOSM
    r = rig_vector(config, ramps, ramps.tables())
    assert r[L.R_CONTROL] == CONTROL_PRESLIDING and r[L.R_RAMP_S] == 4.0


def test_the_velocity_filter_of_the_largest_order_fits_the_loop():
    config = load_config(overrides=["velocity_filter.order=8"])
    ctrl = _pid_hold(config)
    r = rig_vector(config, ctrl, ctrl.tables())
    f = rig_filter(8, 20.0, 1000.0)
    assert r[L.R_FORDER] == 8 == L.MAX_ORDER
    np.testing.assert_array_equal(r[L.R_FA:L.R_FA + 9], f.a)
    # the schema, at the configuration's edge, keeps the order within what the loop holds
    with pytest.raises(ConfigError, match=r"velocity_filter\.order: got 9"):
        load_config(overrides=["velocity_filter.order=9"])


def test_frames_in_flight_up_to_what_the_loop_holds_are_accepted_one_more_is_not():
    """At 64 Hz (a frame every 1/64 s, exact in binary) a latency of 62 periods keeps
    62 + 2 = 64 frames in flight, the loop's capacity: the frames arrive in order, each
    after its latency; a little more latency is one frame too many."""
    latency = 62 / 64
    config = load_config(overrides=["rates.camera_hz=64", f"camera.latency_s={latency}"])
    ctrl = _pid_hold(config)
    blocks = list(simulate(config, 1.1, ctrl, block_ticks=550))
    frames = np.concatenate([b.frames for b in blocks])
    assert len(frames) == 9  # captured up to 1.1 − 0.96875 s
    np.testing.assert_array_equal(frames[:, 0], np.arange(9))
    np.testing.assert_array_equal(frames[:, 1], np.arange(9) / 64)
    np.testing.assert_array_equal(frames[:, 6], np.ceil((np.arange(9) + 62) / 64 * 1000))
    assert [p.frame for p in blocks[-1].undelivered] == list(range(9, 71))
    over = load_config(overrides=["rates.camera_hz=64", f"camera.latency_s={latency + 1e-6}"])
    with pytest.raises(ConfigError, match=r"camera.latency_s = 0.968751 s keeps 65 frames in "
                                          r"flight at 64 Hz; the simulated rig holds up to 64"):
        rig_vector(over, ctrl, ctrl.tables())


def test_a_trials_blocks_cover_its_ticks_and_the_last_holds_the_frames_still_in_flight():
    config = load_config(overrides=UNEQUAL)
    ctrl = _pid_hold(config)
    blocks = list(simulate(config, 0.3, ctrl, block_ticks=120))
    assert [(b.k0, b.ticks, b.limit) for b in blocks] == [(0, 120, False), (120, 120, False),
                                                           (240, 60, False)]
    for b in blocks:
        assert len(b.t) == len(b.truth) == len(b.encoder) == len(b.torque) == len(b.dac) \
            == len(b.counts) == b.ticks
        np.testing.assert_array_equal(b.t, np.arange(b.k0, b.k0 + b.ticks) * (1 / 1000.0))
        assert b.controller is None and b.n_theta == 0
    assert blocks[0].undelivered == blocks[1].undelivered == []
    # captures at 0, 1/30, …, 8/30 s; the last arrives at ceil((8/30 + 0.05)·1000) = 317
    delivered = np.concatenate([b.frames for b in blocks])
    np.testing.assert_array_equal(delivered[:, 0], np.arange(8))
    (last,) = blocks[-1].undelivered
    assert isinstance(last, PixelSample)
    assert (last.frame, last.t, last.tick, last.valid) == (8, 8 / 30.0, 317, True)
    assert isinstance(last.xs[0], float) and last.xs == (round(last.xs[0]), round(last.xs[1]))
    assert 0 < last.xs[0] < 640 and 0 < last.xs[1] < 480 and last.xs[0] != last.xs[1]
    # the default duration is the experiment's: the PD hold's 5 s, 5000 ticks
    assert round(ctrl.duration * 1000.0) == 5000


def test_the_servos_blocks_carry_its_outputs_and_the_number_of_its_parameters():
    config = load_config(overrides=["trajectory.pd_init_s=0.05"])
    (block,) = simulate(config, 0.06)  # the default controller: the visual servo
    assert block.controller is not None and block.controller.shape == (60, L.K.O_SIZE)
    assert block.n_theta == len(VisualServo(config).params.gamma) == 7
    assert block.controller[-1, L.K.O_MODE] == 1.0


def test_a_trial_ended_at_the_joint_limits_has_one_more_row_of_truth_and_no_block_after():
    config = load_config(overrides=["trajectory.pd_init_s=0.1", "robot.q_min=[-2.6, 0.95]",
                                    "experiments.friction_sweep.pose=[0.0, 1.0]",
                                    "experiments.pd_hold.pose=[-0.2, 1.0]",
                                    "camera.latency_s=0.05"])
    blocks = list(simulate(config, 0.3, block_ticks=20))
    last = blocks[-1]
    assert last.limit and all(not b.limit for b in blocks[:-1])
    assert len(last.t) == len(last.truth) == len(last.encoder) == last.ticks + 1
    assert len(last.torque) == len(last.dac) == len(last.counts) == last.ticks
    assert 1 / 30.0 < last.t[-1] == (last.k0 + last.ticks) * (1 / 1000.0) < 0.05
    assert [b.undelivered for b in blocks[:-1]] == [[]] * (len(blocks) - 1)
    # captured at 0 and 33 ms, arriving at 50 and 84 ms: both still in flight
    assert [p.frame for p in last.undelivered] == [0, 1]


def test_the_trials_events_have_their_times_levels_codes_and_words():
    config = load_config()
    servo, hold = VisualServo(config), _pid_hold(config)
    assert trial_start_event(config, servo, 2.5, 2500) == Event(
        0.0, "info", "trial-start", "simulated trial of 2.5 s, controller sosm-friction",
        {"ticks": 2500, "experiment": "visual-servo"})
    assert trial_start_event(config, hold, 5.0, 5000) == Event(
        0.0, "info", "trial-start", "simulated trial of 5 s, pd-hold",
        {"ticks": 5000, "experiment": "pd-hold"})
    assert trial_end_event(None, 3000, 1000.0) == Event(3.0, "info", "trial-end",
                                                        "trial complete", {"ticks": 3000})
    end = trial_end_event(1234, 3000, 500.0)
    assert end == Event(2.468, "info", "trial-end",
                        "trial ended at the joint limits after 1234 of 3000 ticks",
                        {"ticks": 1234, "planned_ticks": 3000})
    assert trial_end_event(0, 3000, 1000.0).text.endswith("after 0 of 3000 ticks")
    assert invalid_frame_event(1.5, 45) == Event(1.5, "warning", "invalid-frame",
                                                 "landmark not found in frame 45",
                                                 {"frame": 45})
    assert joint_limit_event(0.7, [0.1, 2.7]) == Event(
        0.7, "error", "joint-limit", "joint limit reached: torque zeroed, trial ended",
        {"q": [0.1, 2.7]})
    assert saturation_event(0.2, [8.0, -1.0], (7.16, 3.82)) == Event(
        0.2, "warning", "saturation", "torque demand beyond the limit",
        {"tau_demand": [8.0, -1.0], "tau_max": [7.16, 3.82]})


def test_a_trial_runs_in_blocks_of_a_second_by_default_and_a_block_is_frozen():
    """1000 ticks a block (what the progress reports and a live view receives at a time)."""
    import dataclasses

    config = load_config(overrides=UNEQUAL)
    blocks = list(simulate(config, 1.1, _pid_hold(config)))
    assert [(b.k0, b.ticks) for b in blocks] == [(0, 1000), (1000, 100)]
    with pytest.raises(dataclasses.FrozenInstanceError):
        blocks[0].ticks = 0  # type: ignore[misc]
