"""The joint-space experiments' plans (control/experiments.py) against references written out
here: the velocity segments against their formula and a numerical integral, the table lookup
at each edge, the transition acceleration from [robot] by hand, the move's speed refusal at
its edge per joint, the sweep's speeds, blends, holds and plateaus, the presliding ramps, the
bristle design and the joint PID — every per-joint value unequal, so that a joint read for the
other shows. Fast (no trial is run): the tests cosmic-ray runs this module with."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from vsctl.config import load_config
from vsctl.control import experiments as ex
from vsctl.errors import ConfigError

# unequal joints everywhere the plans read a pair
ASYM = ["robot.qd_max=[2.5, 3.5]", "robot.tau_max=[6.0, 3.0]", "friction.vs=[0.04, 0.06]",
        "friction.fs=[0.5, 0.3]", "experiments.friction_sweep.pose=[0.3, -0.4]",
        "experiments.friction_sweep.speeds=3", "experiments.move_s=2.0"]


def v_ref(T: float, v0: float, v1: float, span: float, tau: float) -> float:
    return v0 + (v1 - v0) * (1 - math.cos(math.pi * tau / T)) / 2 \
        + span / T * (1 - math.cos(2 * math.pi * tau / T))


@pytest.mark.parametrize("tau", [0.0, 0.13, 0.5, 0.77, 1.3])
def test_a_segment_is_its_raised_cosine_and_its_displacement_the_integral(tau):
    seg = ex.Segment(0.4, 1.3, 0.7, -0.2, 0.45)
    assert ex.segment_velocity(*seg, tau) == pytest.approx(v_ref(1.3, 0.7, -0.2, 0.45, tau),
                                                           abs=1e-14)
    want, _ = quad(lambda s: v_ref(1.3, 0.7, -0.2, 0.45, s), 0.0, tau, epsabs=1e-13)
    assert seg.displacement(tau) == pytest.approx(want, abs=1e-12)
    # the whole segment: v0·T + (v1 − v0)·T/2 + span
    assert seg.displacement(1.3) == pytest.approx(0.7 * 1.3 - 0.9 * 1.3 / 2 + 0.45, abs=1e-14)


def test_the_reference_holds_before_runs_through_and_holds_after_its_segments():
    segs = [ex.Segment(1.0, 2.0, 0.0, 0.0, 0.6), ex.Segment(3.0, 1.5, 0.0, 0.4, 0.0)]
    ref = ex.JointReference.build(0.25, segs)
    assert ref.q_at == (0.25, 0.85) and ref.end == 4.5
    assert ref.table.shape == (2, 6)
    assert ref.table.tolist() == [[1.0, 2.0, 0.0, 0.0, 0.6, 0.25], [3.0, 1.5, 0.0, 0.4, 0.0, 0.85]]
    assert ref.at(0.0) == (0.25, 0.0) and ref.at(0.999) == (0.25, 0.0)
    assert ref.at(1.0) == (0.25, 0.0)  # a segment's own start: its first tick
    q, qd = ref.at(2.0)  # the move's middle: half way, at its peak 2·span/T
    assert q == pytest.approx(0.55, abs=1e-14) and qd == pytest.approx(0.6, abs=1e-14)
    q, qd = ref.at(3.0)
    assert q == pytest.approx(0.85, abs=1e-14) and qd == pytest.approx(0.0, abs=1e-14)
    end_q = 0.85 + 0.4 * 1.5 / 2
    for t in (4.5, 4.6, 100.0):  # after the last segment: its end, at its end speed
        q, qd = ref.at(t)
        assert q == pytest.approx(end_q, abs=1e-14) and qd == pytest.approx(0.4, abs=1e-14)
    # inside the second segment, against the integral
    q, qd = ref.at(3.7)
    assert q == pytest.approx(0.85 + quad(lambda s: v_ref(1.5, 0.0, 0.4, 0.0, s), 0, 0.7)[0],
                              abs=1e-12)
    assert qd == pytest.approx(v_ref(1.5, 0.0, 0.4, 0.0, 0.7), abs=1e-14)


def test_a_references_extremes_are_the_lowest_and_highest_it_reaches():
    segs = [ex.Segment(0.0, 2.0, 0.0, 0.0, -0.6), ex.Segment(2.0, 2.0, 0.0, 0.0, 1.0)]
    ref = ex.JointReference.build(0.1, segs)
    lo, hi = ref.extremes()
    assert lo == pytest.approx(-0.5, abs=1e-6) and hi == pytest.approx(0.5, abs=1e-6)
    # a reference whose only excursion lies inside: the start bounds it
    up = ex.JointReference.build(-0.2, [ex.Segment(0.0, 1.0, 0.0, 0.0, 0.3)])
    assert up.extremes(0.25) == (-0.2, pytest.approx(0.1, abs=1e-12))


def test_the_transition_acceleration_is_a_share_of_each_limit_over_its_largest_inertia():
    config = load_config(overrides=[*ASYM, "experiments.transition_torque_share=0.4"])
    m1, m2, l1, lc1, lc2, i1, i2 = 6.72, 2.03, 0.4, 0.151, 0.12, 0.296, 0.0153
    h11 = i1 + i2 + m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2) + 2 * m2 * l1 * lc2  # stretched
    h22 = i2 + m2 * lc2 ** 2
    a1, a2 = ex.transition_accel(config)
    assert a1 == pytest.approx(0.4 * 6.0 / h11, rel=1e-12)
    assert a2 == pytest.approx(0.4 * 3.0 / h22, rel=1e-12)


@pytest.mark.parametrize("joint", [0, 1])
def test_a_move_is_refused_only_past_its_joints_speed_limit(joint):
    config = load_config(overrides=ASYM)
    qd_max = (2.5, 3.5)[joint]
    # the bump peaks at 2·|span|/move_s = |span| here: exactly at the limit is planned
    seg = ex.move_to(config, 1.5, 0.2, 0.2 - qd_max, joint)
    assert seg == ex.Segment(1.5, 2.0, 0.0, 0.0, -qd_max)
    peak = max(abs(ex.segment_velocity(*seg, t)) for t in np.linspace(0, 2, 201))
    assert peak == pytest.approx(qd_max)
    over = qd_max * (1 + 1e-9)
    with pytest.raises(ConfigError) as err:
        ex.move_to(config, 0.0, 0.0, over, joint)
    assert str(err.value) == (
        f"experiments.move_s = 2 s: joint {joint + 1}'s move of {over:.3g} rad would reach "
        f"{over:.3g} rad/s, above robot.qd_max = {qd_max:g} rad/s (the rig's speed stop would "
        f"end the trial); lengthen experiments.move_s to at least {2 * over / qd_max:.2f} s")
    with pytest.raises(ConfigError):
        ex.move_to(config, 0.0, over, 0.0, joint)  # either direction


def test_both_moves_start_at_zero_and_each_joint_reaches_its_pose_under_its_own_limit():
    config = load_config(overrides=ASYM)
    refs = ex.moves_to(config, (-0.1, 0.5), (0.3, -0.4))
    assert refs[0].segments == (ex.Segment(0.0, 2.0, 0.0, 0.0, pytest.approx(0.4)),)
    assert refs[1].segments == (ex.Segment(0.0, 2.0, 0.0, 0.0, pytest.approx(-0.9)),)
    assert refs[0].at(5.0)[0] == pytest.approx(0.3) and refs[1].at(5.0)[0] == pytest.approx(-0.4)
    assert refs[0].q_start == -0.1 and refs[1].q_start == 0.5
    # joint 2's move of 3 rad is within its 3.5 rad/s, joint 1's of 3 rad beyond its 2.5
    ex.moves_to(config, (0.0, 0.0), (0.0, 3.0))
    with pytest.raises(ConfigError, match="joint 1's move"):
        ex.moves_to(config, (0.0, 0.0), (3.0, 0.0))


@pytest.mark.parametrize("joint", [0, 1])
def test_the_sweep_speeds_are_log_spaced_from_a_share_of_vs_to_a_share_of_qd_max(joint):
    config = load_config(overrides=[*ASYM, "experiments.friction_sweep.speeds=4"])
    lo = 0.2 * (0.04, 0.06)[joint]
    hi = 0.4 * (2.5, 3.5)[joint]
    speeds = ex.sweep_speeds(config, joint)
    want = np.geomspace(lo, hi, 4)
    assert speeds == pytest.approx(want, rel=1e-12)
    assert speeds[0] == pytest.approx(lo, rel=1e-15) and speeds[-1] == pytest.approx(hi)


def test_a_sweep_whose_lowest_speed_is_not_below_its_highest_is_refused():
    # joint 2: v_lo = 0.5·0.06 = 0.03 = 0.01·3.0 = v_hi exactly — refused; a shade above: planned
    base = ["friction.vs=[0.04, 0.06]", "experiments.friction_sweep.v_min_factor=0.5",
            "experiments.friction_sweep.v_max_fraction=0.01"]
    with pytest.raises(ConfigError, match=r"lowest speed 0\.03 rad/s is not below the highest "
                                          r"0\.03 rad/s for joint 2"):
        ex.sweep_speeds(load_config(overrides=[*base, "robot.qd_max=[3.0, 3.0]"]), 1)
    ex.sweep_speeds(load_config(overrides=[*base, "robot.qd_max=[3.0, 3.0000001]"]), 1)


def test_the_sweep_plans_each_joints_plateaus_blends_and_return_in_turn():
    config = load_config(overrides=ASYM)
    q0 = (-0.2, 0.1)
    plan = ex.friction_sweep_plan(config, q0)
    fs = config.experiments.friction_sweep
    delta = 2 * math.pi / 8192
    a_max = ex.transition_accel(config)
    assert len(plan.plateaus) == 12
    assert [p.joint for p in plan.plateaus] == [1] * 6 + [2] * 6
    for j in (0, 1):  # the first move: from q0 at 0 s to each joint's own pose at move_s
        assert plan.refs[j].segments[0] == ex.Segment(0.0, 2.0, 0.0, 0.0,
                                                      pytest.approx(fs.pose[j] - q0[j]))
        q, qd = plan.refs[j].at(2.0)
        assert q == pytest.approx(fs.pose[j], abs=1e-12) and qd == pytest.approx(0.0, abs=1e-12)
    t = 2.0 + 0.5  # the first move and its settle
    for j in (0, 1):
        ref, other = plan.refs[j], plan.refs[1 - j]
        speeds = ex.sweep_speeds(config, j)
        mine = [p for p in plan.plateaus if p.joint == j + 1]
        assert [p.velocity for p in mine] == [s for v in speeds for s in (v, -v)]
        v_prev = 0.0
        for p in mine:
            blend = max(0.6, math.pi / 2 * abs(p.velocity - v_prev) / a_max[j])
            assert p.t_start == pytest.approx(t + blend, rel=1e-12)
            hold = max(0.8, 150 * delta / abs(p.velocity))
            assert p.t_end - p.t_start == pytest.approx(hold, rel=1e-12)
            # the blend's peak acceleration π/2·|Δv|/T stays within a_max
            assert math.pi / 2 * abs(p.velocity - v_prev) / blend <= a_max[j] * (1 + 1e-12)
            for s in np.linspace(p.t_start, p.t_end, 7):
                assert ref.at(s)[1] == pytest.approx(p.velocity, abs=1e-12)
                # the other joint is held: at its pose, not moving
                q_o, qd_o = other.at(s)
                assert q_o == pytest.approx(fs.pose[1 - j], abs=1e-12) and qd_o == 0.0
            t, v_prev = p.t_end, p.velocity
        t += max(0.6, math.pi / 2 * abs(v_prev) / a_max[j]) + 0.5
        assert ref.at(t)[1] == pytest.approx(0.0, abs=1e-12)  # stopped before its return
        t += 2.0 + 0.5
        q, qd = ref.at(t)
        assert q == pytest.approx(fs.pose[j], abs=1e-12) and qd == pytest.approx(0.0, abs=1e-12)
    assert plan.duration == pytest.approx(t, rel=1e-12)
    assert plan.refs[0].q_start == -0.2 and plan.refs[1].q_start == 0.1
    assert plan.record() == {"plateaus": [p._asdict() for p in plan.plateaus]}


def test_a_sweep_of_one_joint_leaves_the_other_at_its_pose():
    config = load_config(overrides=ASYM)
    plan = ex.friction_sweep_plan(config, (0.0, 0.0), joints=(1,))
    assert {p.joint for p in plan.plateaus} == {2}
    assert len(plan.refs[0].segments) == 1  # joint 1: its first move only


@pytest.mark.parametrize(("joint", "side"), [(0, "q_max"), (0, "q_min"), (1, "q_max"),
                                             (1, "q_min")])
def test_a_sweep_travelling_past_a_joint_limit_is_refused_and_one_reaching_it_planned(joint, side):
    # from below (the start below the pose is the lowest point) or above (the sweep's peak)
    q0 = (0.0, 0.0) if side == "q_max" else ((-1.0, 0.0) if joint == 0 else (0.0, -1.0))
    plan = ex.friction_sweep_plan(load_config(overrides=ASYM), q0)
    lo, hi = plan.refs[joint].extremes()
    assert side == "q_max" or lo == -1.0
    edge = hi if side == "q_max" else lo
    limits = {"q_max": [2.6, 2.6], "q_min": [-2.6, -2.6]}

    def with_limit(value: float) -> list[str]:
        pair = list(limits[side])
        pair[joint] = value
        return [*ASYM, f"robot.{side}={pair}"]

    ex.friction_sweep_plan(load_config(overrides=with_limit(edge)), q0)  # at the limit: planned
    inside = edge - 1e-6 if side == "q_max" else edge + 1e-6
    with pytest.raises(ConfigError, match=rf"friction_sweep: joint {joint + 1} would travel "
                                          r"\[.*\] rad, outside its limits"):
        ex.friction_sweep_plan(load_config(overrides=with_limit(inside)), q0)


def test_the_presliding_ramps_follow_each_other_with_their_peaks_from_fs():
    config = load_config(overrides=[*ASYM, "experiments.presliding.settle_s=0.7",
                                    "experiments.presliding.ramp_s=3.0",
                                    "experiments.presliding.cycles=3"])
    plan = ex.presliding_plan(config, (0.1, -0.1))
    t1 = 2.0 + 0.5 + 0.7
    t2 = t1 + 9.0 + 0.7
    assert plan.ramps == (ex.Ramp(1, pytest.approx(t1), pytest.approx(t1 + 9.0),
                                  pytest.approx(0.6 * 0.5)),
                          ex.Ramp(2, pytest.approx(t2), pytest.approx(t2 + 9.0),
                                  pytest.approx(0.6 * 0.3)))
    assert plan.ramp_s == 3.0 and plan.duration == pytest.approx(t2 + 9.0 + 0.7)
    assert plan.refs[0].at(10.0)[0] == pytest.approx(0.3)
    assert plan.refs[1].at(10.0)[0] == pytest.approx(-0.4)
    assert plan.record() == {"ramps": [r._asdict() for r in plan.ramps], "ramp_s": 3.0}
    assert plan.table.tolist() == [[0, *plan.ramps[0][1:]], [1, *plan.ramps[1][1:]]]

    def torque(t: float) -> tuple[int, float]:
        return ex.ramp_torque(plan.table, plan.ramp_s, t)

    assert torque(t1 - 1e-9) == (-1, 0.0) and torque(t2 + 9.0) == (-1, 0.0)
    assert torque(t1 + 0.75) == (0, pytest.approx(0.3))  # a quarter ramp: +P
    assert torque(t2 + 3.0 * 0.75) == (1, pytest.approx(-0.18))  # three quarters: −P


@pytest.mark.parametrize(("phase", "tri"), [(0.0, 0.0), (0.125, 0.5), (0.25, 1.0), (0.5, 0.0),
                                            (0.75, -1.0), (0.875, -0.5), (0.999, -0.004)])
def test_a_ramp_is_the_triangle_0_to_p_to_0_to_minus_p_to_0(phase, tri):
    table = np.array([[1.0, 2.0, 10.0, 0.4]])
    joint, tau = ex.ramp_torque(table, 2.0, 2.0 + 2.0 * (1 + phase))  # the second cycle
    assert joint == 1 and tau == pytest.approx(0.4 * tri, abs=1e-12)
    assert ex.ramp_torque(table, 2.0, 2.0 + 2.0 * phase)[1] == pytest.approx(0.4 * tri, abs=1e-12)


def test_a_sine_row_of_zero_frequency_is_a_triangle():
    table = np.array([[0.0, 0.0, 4.0, 0.5, 0.0]])
    assert ex.ramp_torque(table, 4.0, 1.0) == (0, pytest.approx(0.5))


def test_the_bristle_pose_decouples_the_joints_with_the_sweeps_sign():
    m2, l1, lc2, i2 = 2.03, 0.4, 0.12, 0.0153
    th2, th3 = m2 * l1 * lc2, i2 + m2 * lc2 ** 2
    for sweep, sign in (("[0.3, -0.4]", -1.0), ("[0.3, 0.4]", 1.0), ("[0.3, 0.0]", 1.0)):
        config = load_config(overrides=[f"experiments.friction_sweep.pose={sweep}"])
        q1, q2 = ex.bristle_pose(config)
        assert q1 == 0.3
        assert q2 == pytest.approx(sign * math.acos(-th3 / th2), rel=1e-14)
        assert th3 + th2 * math.cos(q2) == pytest.approx(0.0, abs=1e-15)  # H12 = 0


def test_an_arm_that_no_pose_decouples_takes_q2_at_pi():
    config = load_config(overrides=["robot.inertia=[0.296, 0.5]",
                                    "experiments.friction_sweep.pose=[0.0, -0.4]",
                                    "robot.q_min=[-2.6, -3.2]", "robot.q_max=[2.6, 3.2]"])
    assert ex.bristle_pose(config) == (0.0, -math.pi)


def test_the_bristle_targets_are_each_joints_friction_and_inertia_at_the_pose():
    config = load_config(overrides=["friction.sigma2=[0.3, 0.1]", "friction.fc=[0.35, 0.15]",
                                    "friction.sigma0=[100.0, 40.0]"])
    m1, m2, l1, lc1, lc2, i1, i2 = 6.72, 2.03, 0.4, 0.151, 0.12, 0.296, 0.0153
    q2 = ex.bristle_pose(config)[1]
    h11 = i1 + i2 + m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2 + 2 * l1 * lc2 * math.cos(q2))
    h22 = i2 + m2 * lc2 ** 2
    t1, t2 = ex.bristle_targets(config)
    assert t1 == (0.35, 100.0, 0.3, pytest.approx(h11, rel=1e-12))
    assert t2 == (0.15, 40.0, 0.1, pytest.approx(h22, rel=1e-12))
    assert t1.omega_n == pytest.approx(math.sqrt(100.0 / h11))
    assert t2.zeta_min == pytest.approx(0.1 / (2 * math.sqrt(40.0 * h22)))


def test_the_bristle_steps_sweep_the_band_with_the_designed_peaks_and_whole_cycles():
    config = load_config(overrides=["experiments.bristle.steps=3", "experiments.bristle.cycles=5",
                                    "experiments.bristle.min_step_s=0.9",
                                    "experiments.bristle.settle_s=0.7"])
    targets = (ex.BristleTarget(0.3, 90.0, 0.2, 0.4), ex.BristleTarget(0.12, 30.0, 0.05, 0.02))
    plan = ex.bristle_plan(config, (0.1, 0.2), targets)
    assert plan.targets == targets and plan.pose == ex.bristle_pose(config)
    assert len(plan.steps) == 6
    t = 2.0 + 0.5
    for j, tg in enumerate(targets):
        t += 0.7
        wn = math.sqrt(tg.sigma0 / tg.inertia)
        zeta = tg.sigma2 / (2 * math.sqrt(tg.sigma0 * tg.inertia))
        for i, r in enumerate((0.6, 1.05, 1.5)):
            s = plan.steps[3 * j + i]
            f = r * wn / (2 * math.pi)
            gain = math.sqrt((1 - r * r) ** 2 + (2 * zeta * r) ** 2)
            n = max(5, math.ceil(0.9 * f))
            assert s.joint == j + 1
            assert s.freq_hz == pytest.approx(f, rel=1e-12)
            assert s.peak_nm == pytest.approx(min(0.8 * tg.fc * gain, 0.8 * tg.fc), rel=1e-12)
            assert s.t_start == pytest.approx(t, rel=1e-12)
            assert s.t_end - s.t_start == pytest.approx(n / f, rel=1e-12)
            t = s.t_end
    assert plan.duration == pytest.approx(t + 1.0 * 0.7, rel=1e-12)
    assert plan.table.shape == (6, 5)
    assert plan.table[4].tolist() == [1.0, *plan.steps[4][1:]]
    rec = plan.record()
    assert rec["pose"] == list(plan.pose) and len(rec["bristle_steps"]) == 6
    assert rec["bristle_targets"][1] == targets[1]._asdict()
    # one of the slow joint's steps runs more than `cycles` cycles (min_step_s governs)
    assert any(round((s.t_end - s.t_start) * s.freq_hz) > 5 for s in plan.steps)


def test_a_resonance_too_fast_for_the_control_rate_is_refused_only_past_the_edge():
    config = load_config()
    base = ex.BristleTarget(0.3, 90.0, 0.2, 0.4)
    # f_top = 1.5·ω_n/2π; the edge: f_top · 20 ticks = 1000 Hz, f_top = 50 Hz
    wn = 50.0 * 2 * math.pi / 1.5
    edge = base._replace(sigma0=wn * wn * 0.4)
    top = 1.5 * edge.omega_n / (2 * math.pi)
    fast = edge._replace(sigma0=edge.sigma0 * 1.001)
    f_n = fast.omega_n / (2 * math.pi)
    with pytest.raises(ConfigError, match=rf"joint 2: the resonance √\(σ0/J\) = {f_n:.3g} Hz "
                                          rf"needs sines up to {1.5 * f_n:.3g} Hz, more than "
                                          r"rates\.control_hz / "
                                          r"experiments\.bristle\.min_cycle_ticks = 1000/20 = "
                                          r"50 Hz"):
        ex.bristle_plan(config, (0.0, 1.0), (base, fast))
    assert top * 20 == pytest.approx(1000.0, rel=1e-12)
    slow = edge._replace(sigma0=edge.sigma0 * (1 - 1e-9))  # a shade under the edge: planned
    ex.bristle_plan(config, (0.0, 1.0), (slow, base))


def test_a_bristle_target_with_zero_viscosity_is_planned():
    config = load_config()
    tg = ex.BristleTarget(0.3, 90.0, 0.0, 0.4)
    plan = ex.bristle_plan(config, (0.0, 1.0), (tg, tg))
    assert len(plan.steps) == 2 * config.experiments.bristle.steps


def test_the_pid_is_kp_e_plus_ki_integral_plus_kv_ed_with_its_integral_clamped():
    tau, integral = ex.pid_joint(3.0, 2.0, 0.5, 0.1, 0.001, 0.4, 0.2, 0.1, -0.3, 0.01)
    assert integral == pytest.approx(0.01 + 0.3 * 0.001, rel=1e-14)
    assert tau == pytest.approx(3.0 * 0.3 + 2.0 * integral + 0.5 * 0.5, rel=1e-14)
    # clamped at i_limit/ki = 0.05 either side
    assert ex.pid_joint(3.0, 2.0, 0.5, 0.1, 1.0, 0.4, 0.2, 0.1, -0.3, 0.0)[1] == 0.05
    assert ex.pid_joint(3.0, 2.0, 0.5, 0.1, 1.0, -0.4, 0.2, 0.1, -0.3, 0.0)[1] == -0.05
    # without ki the integral is left as it was (and adds nothing)
    assert ex.pid_joint(3.0, 0.0, 0.5, 0.1, 1.0, 0.4, 0.2, 0.1, -0.3, 7.0) == (
        pytest.approx(3.0 * 0.3 + 0.5 * 0.5), 7.0)
