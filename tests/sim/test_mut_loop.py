"""The simulated rig's trial loop (vsctl.sim.loop) tick by tick against the rig written out
again: each short trial's block outputs are recomputed here from the loop's own earlier
outputs with the formulas of docs/simulation.md — encoder counts floor(q·cpr/2π), the angle
counts·2π/cpr, the Euler difference through the rig's Butterworth (scipy's lfilter), the joint
PID, saturation at each joint's own τmax, the DAC's code round(τ·V/N·m / LSB) clamped to the
DAC's range, cogging and torque noise added to the held torque, the plant sub-stepped over the
tick, the camera's capture on the nearest sub-step and its arrival after the latency, the
controller fed what reached it — and the joint-limit stop at each of the four limits, at its
edge. Every per-joint value differs between the joints, so an index mix-up shows. Trials of
0.2–0.4 s: they run in seconds with the JIT off (the mutation runs, docs/testing.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from vsctl.config import load_config
from vsctl.config.params import arm_params_from_config, lugre_params_from_config
from vsctl.config.schema import RigConfig
from vsctl.control import experiments as ex
from vsctl.control import sosm
from vsctl.control import sosm_kernel as K
from vsctl.control.trial import PdHold, VisualServo, make_controller
from vsctl.sim import loop as L
from vsctl.sim import rig
from vsctl.sim.plant import Plant, plant_vector, substeps_kernel
from vsctl.sim.rig import Block, simulate
from vsctl.velocity.rig import rig_filter

# Unequal per-joint values wherever the loop reads a pair; limits far from the arm.
ASYMMETRIC = ["sim.cogging_nm=[0.02, 0.007]", "sim.cogging_cycles=[72, 50]",
              "sim.torque_noise_nm=[0.004, 0.0015]", "robot.tau_max=[0.9, 0.25]",
              "experiments.move_s=0.15", "experiments.pd_hold.pose=[-0.1, 1.12]",
              "camera.pixel_noise_px=0.3", "camera.latency_s=0.021"]
FIELDS = ("t", "truth", "counts", "encoder", "torque", "dac", "frames")
SEED_NOISE = 1  # the torque noise's stream: default_rng([seed, 1]) (vsctl.sim.rig)


def _whole(blocks: list[Block]) -> dict[str, np.ndarray]:
    out = {f: np.concatenate([getattr(b, f) for b in blocks]) for f in FIELDS}
    if blocks[0].controller is not None:
        out["controller"] = np.concatenate([b.controller for b in blocks
                                            if b.controller is not None])
    return out


def _pid_hold(config: RigConfig) -> PdHold:
    """The PD hold with an integral and unequal gains (PdHold's own has ki = 0)."""
    ctrl = make_controller(config, "pd-hold")
    assert isinstance(ctrl, PdHold)
    ctrl.gains = ex.PidGains((300.0, 40.0), (900.0, 150.0), (9.0, 0.8), (0.3, 0.04))
    return ctrl


def _pid_trial(overrides: list[str], seconds: float = 0.3, round_pixels: bool = True,
               block_ticks: int = 1000) -> tuple[RigConfig, PdHold, dict[str, np.ndarray]]:
    config = load_config(overrides=[*ASYMMETRIC, *overrides])
    ctrl = _pid_hold(config)
    blocks = list(simulate(config, seconds, ctrl, round_pixels=round_pixels,
                           block_ticks=block_ticks))
    return config, ctrl, _whole(blocks)


def _dac(config: RigConfig, demand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Codes and torques of demands (n × 2): each joint saturated at its own τmax, then
    code = round(τ·V/N·m / LSB) within the DAC's range, torque = code·LSB / V/N·m."""
    lsb = 2.0 * config.dac.full_scale_v / 2 ** config.dac.bits
    lo, hi = -(2 ** (config.dac.bits - 1)), 2 ** (config.dac.bits - 1) - 1
    vpn, tmax = np.asarray(config.dac.volts_per_nm), np.asarray(config.robot.tau_max)
    codes = np.clip(np.round(np.clip(demand, -tmax, tmax) * vpn / lsb), lo, hi)
    return codes.astype(np.int64), codes * lsb / vpn


def _plant(config: RigConfig) -> np.ndarray:
    return plant_vector(Plant(arm_params_from_config(config.robot),
                              lugre_params_from_config(config.friction)))


def _drive(config: RigConfig, got: dict[str, np.ndarray]) -> np.ndarray:
    """The torque the plant feels over each tick: the DAC's plus cogging at the tick's true
    angle plus the tick's torque-noise draw."""
    n = len(got["torque"])
    noise = np.random.default_rng([config.sim.seed, SEED_NOISE]).normal(0.0, 1.0, (n, 2))
    cog = np.asarray(config.sim.cogging_nm) * np.sin(
        np.asarray(config.sim.cogging_cycles) * got["truth"][:n, 0:2])
    return got["torque"][:, 0:2] + cog + np.asarray(config.sim.torque_noise_nm) * noise


def _project(config: RigConfig, q: np.ndarray) -> np.ndarray:
    """xs = α·R(θ)·f(q) + β of joint angles (n × 2), px (eq. 9 with the true camera)."""
    l1, l2 = config.robot.l
    x = l1 * np.cos(q[:, 0]) + l2 * np.cos(q[:, 0] + q[:, 1])
    y = l1 * np.sin(q[:, 0]) + l2 * np.sin(q[:, 0] + q[:, 1])
    c, s, a = math.cos(config.camera.theta), math.sin(config.camera.theta), config.camera.alpha
    return np.column_stack([a * (c * x - s * y) + config.camera.beta[0],
                            a * (s * x + c * y) + config.camera.beta[1]])


@pytest.mark.parametrize("order", [2, 1])
def test_the_encoders_and_the_rigs_velocity_are_the_true_angle_quantised_and_filtered(
        order: int) -> None:
    config, _, got = _pid_trial([f"velocity_filter.order={order}"])
    cpr = config.encoder.cpr
    q = got["truth"][:, 0:2]
    counts = np.floor(q * cpr / (2 * np.pi)).astype(np.int64)
    np.testing.assert_array_equal(got["counts"], counts)
    angle = counts * (2 * np.pi / cpr)
    np.testing.assert_array_equal(got["encoder"][:, 0:2], angle)
    assert len(np.unique(counts[:, 0])) > 20 and len(np.unique(counts[:, 1])) > 20
    euler = np.vstack([np.zeros(2), np.diff(angle, axis=0) * config.rates.control_hz])
    f = rig_filter(config.velocity_filter.order, config.velocity_filter.cutoff_hz,
                   config.rates.control_hz)
    want = lfilter(f.b, f.a, euler, axis=0)
    np.testing.assert_allclose(got["encoder"][:, 2:4], want, rtol=1e-9, atol=1e-12)
    # and the truth record's image point is the true camera's projection of the true angle
    np.testing.assert_allclose(got["truth"][:, 6:8], _project(config, q), rtol=0, atol=1e-9)


def test_the_pid_demand_is_each_joints_own_pid_on_its_reference_and_saturates_at_its_limit():
    config, ctrl, got = _pid_trial([])
    t, enc, demand = got["t"], got["encoder"], got["torque"][:, 2:4]
    tables, dt = ctrl.tables(), 1.0 / config.rates.control_hz
    kp, ki, kv, ilim = (np.asarray(g) for g in tables.gains)
    integral = np.zeros(2)
    want = np.zeros_like(demand)
    for k in range(len(demand)):
        for j in range(2):
            q_ref, qd_ref = ex.reference_at(tables.refs[j], tables.q0[j], float(t[k]))
            e = q_ref - enc[k, j]
            integral[j] = min(max(integral[j] + e * dt, -ilim[j] / ki[j]), ilim[j] / ki[j])
            want[k, j] = kp[j] * e + ki[j] * integral[j] + kv[j] * (qd_ref - enc[k, 2 + j])
    np.testing.assert_allclose(demand, want, rtol=1e-12, atol=1e-12)
    codes, tau = _dac(config, demand)
    np.testing.assert_array_equal(got["dac"], codes)
    np.testing.assert_array_equal(got["torque"][:, 0:2], tau)
    tau_max = np.asarray(config.robot.tau_max)
    for j in range(2):  # each joint saturates, and only beyond its own limit
        assert np.any(demand[:, j] > tau_max[j]) and np.any(np.abs(demand[:, j]) < tau_max[j])
        assert np.all(np.abs(tau[:, j]) <= tau_max[j] + 1e-3)


def test_the_plant_is_stepped_over_each_tick_under_the_held_torque_and_disturbances():
    config, _, got = _pid_trial([])
    u, truth = _drive(config, got), got["truth"]
    plant, nsub = _plant(config), config.sim.plant_substeps
    h = 1.0 / config.rates.control_hz / nsub
    np.testing.assert_array_equal(truth[0, 0:6], [*config.sim.q0, 0.0, 0.0, 0.0, 0.0])
    for k in range(len(truth) - 1):
        want = substeps_kernel(plant, *truth[k, 0:6], u[k, 0], u[k, 1], h, nsub)
        np.testing.assert_allclose(truth[k + 1, 0:6], want, rtol=1e-13, atol=1e-15,
                                   err_msg=f"tick {k + 1}")


@pytest.mark.parametrize("latency", [0.021, 0.0])
def test_each_frame_is_captured_on_the_nearest_substep_and_arrives_after_the_latency(
        latency: float) -> None:
    """Also with no latency: the pixel noise is added whatever the latency (a loop reading
    the noise's size from the latency's slot adds none)."""
    config, _, got = _pid_trial([f"camera.latency_s={latency}"], round_pixels=False)
    fs, nsub = config.rates.control_hz, config.sim.plant_substeps
    period, h = 1.0 / config.rates.camera_hz, 1.0 / fs / nsub
    u, truth, frames = _drive(config, got), got["truth"], got["frames"]
    n_drawn = int(round(0.3 * fs) / fs / period) + 2
    noise = np.random.default_rng(config.sim.seed).normal(
        0.0, config.camera.pixel_noise_px, (n_drawn, 2))
    plant = _plant(config)
    assert len(frames) == 9  # captures at 0, 33.3, …, 266.7 ms; the one at 300 ms is after
    for row in frames:
        n = int(row[0])
        t_cap = n * period
        assert row[1] == t_cap
        m = round(t_cap / h)  # the nearest sub-step of the whole trial
        k, i = divmod(m, nsub)
        arrival = math.ceil((t_cap + config.camera.latency_s) * fs - 1e-9)
        assert row[2] == arrival
        # delivered at the tick it arrives, and never in the tick it was captured in (the
        # tick's frames are taken before its sub-steps)
        assert row[6] == max(arrival, k + 1)
        state = substeps_kernel(plant, *truth[k, 0:6], u[k, 0], u[k, 1], h, i)
        xs = _project(config, np.array([state[0:2]]))[0] + noise[n]
        np.testing.assert_allclose(row[3:5], xs, rtol=0, atol=1e-9, err_msg=f"frame {n}")
        assert row[5] == 1.0
    assert list(frames[:, 0]) == list(range(9))
    # rounded: the same frames in whole pixels
    _, _, rounded = _pid_trial([f"camera.latency_s={latency}"])
    np.testing.assert_array_equal(rounded["frames"][:, 3:5], np.round(frames[:, 3:5]))
    np.testing.assert_array_equal(rounded["frames"][:, [0, 1, 2, 5, 6]],
                                  frames[:, [0, 1, 2, 5, 6]])


def test_a_frame_out_of_the_view_on_one_axis_only_is_invalid():
    """The image is cut to 300 × 480 (u beyond 299 is out of view, v stays inside); the
    landmark's u near 320 px is out: every frame invalid, reported at (−1, −1)."""
    _, _, got = _pid_trial(["camera.width=300"])
    frames = got["frames"]
    assert len(frames) == 9
    np.testing.assert_array_equal(frames[:, 5], 0.0)
    np.testing.assert_array_equal(frames[:, 3:5], -1.0)
    _, _, tall = _pid_trial(["camera.height=1000", "camera.width=1000"])
    np.testing.assert_array_equal(tall["frames"][:, 5], 1.0)


def test_the_visual_servo_gets_each_frame_at_its_arrival_with_the_angle_at_its_capture():
    """The servo's outputs recomputed tick by tick from the loop's encoder rows and delivered
    frames (the controller's frame inputs as docs/simulation.md gives them), and its torque
    through the DAC; both joints saturate in the PD initialisation."""
    config = load_config(overrides=[*ASYMMETRIC, "trajectory.pd_init_s=0.08",
                                    "robot.tau_max=[0.3, 0.06]"])
    ctrl = VisualServo(config)
    got = _whole(list(simulate(config, 0.25, ctrl, block_ticks=90)))
    fs = config.rates.control_hz
    cp = sosm.controller_vector(ctrl.params)
    cx = sosm.state_vector(sosm.initial_state(ctrl.params))
    cy = np.zeros((2, K.MAX_THETA))
    enc, frames = got["encoder"], got["frames"]
    at = {int(row[6]): row for row in frames}
    assert len(at) == len(frames) >= 7
    out = np.zeros((len(enc) - 0, K.O_SIZE))
    for k in range(len(got["torque"])):
        row = at.get(k)
        fu = fv = t_cap = qc1 = qc2 = 0.0
        valid = False
        if row is not None:
            fu, fv, t_cap, valid = row[3], row[4], row[1], row[5] != 0.0
            qc1, qc2 = enc[round(t_cap * fs), 0:2]
        K.tick(cp, cx, out[k], cy, k * (1.0 / fs), enc[k, 0], enc[k, 1], enc[k, 2], enc[k, 3],
               row is not None, fu, fv, valid, t_cap, qc1, qc2)
    np.testing.assert_array_equal(got["controller"], out[:len(got["controller"])])
    demand = out[:, K.O_TAU:K.O_TAU + 2]
    np.testing.assert_array_equal(got["torque"][:, 2:4], demand)
    codes, tau = _dac(config, demand)
    np.testing.assert_array_equal(got["dac"], codes)
    np.testing.assert_array_equal(got["torque"][:, 0:2], tau)
    for j in range(2):
        assert np.any(np.abs(demand[:, j]) > config.robot.tau_max[j])
    assert np.any(out[:, K.O_MODE] == 1.0)  # the servo ran after the PD initialisation


def test_the_replay_kernel_runs_the_controller_and_dac_of_the_trial_on_its_log():
    """replay_block on the servo trial's own encoder rows and frames (each at its delivery
    tick) gives the trial's controller outputs, torques and codes; the DAC vector is lsb, code
    min, code max, V/N·m (2), τmax (2)."""
    config = load_config(overrides=[*ASYMMETRIC, "trajectory.pd_init_s=0.08",
                                    "robot.tau_max=[0.3, 0.06]"])
    ctrl = VisualServo(config)
    got = _whole(list(simulate(config, 0.25, ctrl)))
    n = len(got["torque"])
    frame = np.zeros(n, dtype=np.bool_)
    xs, valid, t_cap = np.zeros((n, 2)), np.zeros(n, dtype=np.bool_), np.zeros(n)
    for row in got["frames"]:
        k = int(row[6])
        frame[k], xs[k], valid[k], t_cap[k] = True, row[3:5], row[5] != 0.0, row[1]
    d = config.dac
    dac = np.array([2.0 * d.full_scale_v / 2 ** d.bits, -(2 ** (d.bits - 1)),
                    2 ** (d.bits - 1) - 1, *d.volts_per_nm, *config.robot.tau_max])
    out, tau = np.zeros((n, K.O_SIZE)), np.zeros((n, 2))
    codes = np.zeros((n, 2), dtype=np.int64)
    L.replay_block(sosm.controller_vector(ctrl.params),
                   sosm.state_vector(sosm.initial_state(ctrl.params)),
                   np.zeros((2, K.MAX_THETA)), config.rates.control_hz, dac, got["t"][:n],
                   np.ascontiguousarray(got["encoder"][:n, 0:2]),
                   np.ascontiguousarray(got["encoder"][:n, 2:4]), frame, xs, valid, t_cap,
                   out, tau, codes)
    np.testing.assert_array_equal(out, got["controller"])
    np.testing.assert_array_equal(tau, got["torque"][:, 0:2])
    np.testing.assert_array_equal(codes, got["dac"])


def _first_beyond(q: np.ndarray, joint: int, limit: float, above: bool) -> int | None:
    beyond = q[:, joint] > limit if above else q[:, joint] < limit
    hits = np.nonzero(beyond)[0]
    return int(hits[0]) if len(hits) else None


@pytest.mark.parametrize(("joint", "above"), [(0, True), (0, False), (1, True), (1, False)])
def test_the_trial_stops_at_the_first_tick_beyond_each_limit_and_not_on_it(
        monkeypatch: pytest.MonkeyPatch, joint: int, above: bool) -> None:
    """The PD hold moves both joints up (or down); the limit at the extreme encoder angle the
    free trial reaches on one side of one joint is not left (the trial runs to its end); half
    a count inside it, the trial stops at the first tick that reaches the extreme. (The limit
    is set in the rig vector: the configuration requires the experiments' poses within the
    limits, and the pose lies beyond the part of the move a short trial makes.)"""
    q0 = (-0.2, 1.0)
    sign = 1.0 if above else -1.0
    pose = [f"experiments.pd_hold.pose=[{q0[0] + sign * 0.6}, {q0[1] + sign * 0.9}]",
            "experiments.move_s=1.0"]
    config, _, free = _pid_trial(pose, seconds=0.2)
    q = free["encoder"][:, 0:2]
    extreme = float(q[:, joint].max() if above else q[:, joint].min())
    delta = 2 * np.pi / config.encoder.cpr
    other = 1 - joint
    assert abs(q[-1, other] - q0[other]) > 5 * delta  # both joints move
    rig_vector = rig.rig_vector

    def limited(value: float) -> dict[str, np.ndarray]:
        def with_limit(*args: object, **kwargs: object) -> np.ndarray:
            r = rig_vector(*args, **kwargs)  # type: ignore[arg-type]
            r[(L.R_Q_MAX if above else L.R_Q_MIN) + joint] = value
            return r
        monkeypatch.setattr(rig, "rig_vector", with_limit)
        return _whole(list(simulate(config, 0.2, _pid_hold(config))))

    on = limited(extreme)
    assert len(on["torque"]) == len(free["torque"]) == 200
    inside = extreme - delta / 2 if above else extreme + delta / 2
    stop = _first_beyond(q, joint, inside, above)
    assert stop is not None and 20 < stop < 200
    cut = limited(inside)
    assert len(cut["torque"]) == stop and len(cut["truth"]) == stop + 1
    np.testing.assert_array_equal(cut["encoder"], free["encoder"][:stop + 1])
    np.testing.assert_array_equal(cut["torque"], free["torque"][:stop])


def test_a_ramping_joints_pid_rests_and_its_integral_holds_until_its_ramp_ends():
    """The presliding experiment shrunk to 0.75 s (joint 1 ramps over 0.2–0.4 s, joint 2 over
    0.45–0.65 s) with an integral in both joints' PID: each joint's demand is its open-loop
    ramp while it ramps, and its PID elsewhere — with the integral it had when its ramp
    began (the PID does not run under the ramp)."""
    config = load_config(overrides=[
        "experiments.friction_sweep.pose=[-0.2, 1.0]", "experiments.move_s=0.1",
        "experiments.settle_after_move_s=0.05", "experiments.presliding.settle_s=0.05",
        "experiments.presliding.cycles=1", "experiments.presliding.ramp_s=0.2",
        "experiments.friction_sweep.ki=[40.0, 9.0]", "sim.q0=[-0.21, 0.985]"])
    ctrl = make_controller(config, "presliding")
    got = _whole(list(simulate(config, 0.75, ctrl)))
    tables, dt = ctrl.tables(), 1.0 / config.rates.control_hz
    kp, ki, kv, ilim = (np.asarray(g) for g in tables.gains)
    t, enc, demand = got["t"], got["encoder"], got["torque"][:, 2:4]
    integral = np.zeros(2)
    ramps = {0: (0.2, 0.4), 1: (0.45, 0.65)}
    peaks = 0.6 * np.asarray(config.friction.fs)
    for k in range(len(demand)):
        for j in range(2):
            start, end = ramps[j]
            if start - 1e-9 <= t[k] < end - 1e-9:
                phase = (t[k] - start) / 0.2
                want = peaks[j] * np.interp(phase, [0, 0.25, 0.75, 1], [0, 1, -1, 0])
                assert demand[k, j] == pytest.approx(want, abs=1e-12), (k, j)
                continue
            q_ref, qd_ref = ex.reference_at(tables.refs[j], tables.q0[j], float(t[k]))
            e = q_ref - enc[k, j]
            integral[j] = min(max(integral[j] + e * dt, -ilim[j] / ki[j]), ilim[j] / ki[j])
            want = kp[j] * e + ki[j] * integral[j] + kv[j] * (qd_ref - enc[k, 2 + j])
            assert demand[k, j] == pytest.approx(want, rel=1e-12, abs=1e-12), (k, j)
    assert np.all(integral != 0.0)
