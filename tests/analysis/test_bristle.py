"""The bristle experiment and σ1 from it: the plan stays in pre-sliding, σ1 is recovered on a
simulated rig and on the analytic second-order response, and a wrong model is caught."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from tests.helpers import run
from vsctl.analysis.friction.bristle import fit_bristle, sigma1_estimate
from vsctl.analysis.friction.logdata import JointData, joint_data, listed_bristle
from vsctl.analysis.friction.result import IDENTIFIED, NOT_DETERMINED, Estimate
from vsctl.config import load_config
from vsctl.config.load import config_from_table, default_table, merge
from vsctl.config.params import arm_params_from_config
from vsctl.control import experiments as ex
from vsctl.control.trial import measured_start
from vsctl.errors import ConfigError
from vsctl.logio.reader import read_log
from vsctl.models.arm import inertia_matrix
from vsctl.sim.trial import simulate_to_file


def plan_torque(plan: ex.BristlePlan, joint: int, fs: float) -> tuple[np.ndarray, list[float]]:
    """The plan's open-loop torque of ``joint`` (0-based) at the control ticks of its sines,
    and the step edges relative to the first."""
    steps = [s for s in plan.steps if s.joint == joint + 1]
    t = np.arange(steps[0].t_start, steps[-1].t_end, 1.0 / fs)
    tau = np.array([ex.ramp_torque(plan.table, 1.0, float(x))[1] for x in t])
    edges = [s.t_start - steps[0].t_start for s in steps] + [steps[-1].t_end - steps[0].t_start]
    return tau, edges


def test_the_plan_stays_inside_presliding_and_the_limits() -> None:
    config = load_config()
    design = config.experiments.bristle
    plan = ex.bristle_plan(config, measured_start(config))
    pose = plan.pose
    h = inertia_matrix(arm_params_from_config(config.robot), pose)
    assert abs(h[0][1]) < 1e-9  # the pose decouples the joints
    for j in range(2):
        assert config.robot.q_min[j] < pose[j] < config.robot.q_max[j]
    for s in plan.steps:
        tg = plan.targets[s.joint - 1]
        assert 0 < s.peak_nm <= design.torque_fraction * tg.fc < config.robot.tau_max[s.joint - 1]
        # linear pre-sliding model with σ1 = 0 (the least damping): the bristle deflection
        # at this frequency stays within the design's share of Fc/σ0
        r = 2 * math.pi * s.freq_hz / tg.omega_n
        deflection = s.peak_nm / (tg.sigma0 * abs(complex(1 - r * r, 2 * tg.zeta_min * r)))
        assert deflection <= design.deflection * tg.fc / tg.sigma0 * (1 + 1e-9)
        cycles = (s.t_end - s.t_start) * s.freq_hz
        assert abs(cycles - round(cycles)) < 1e-9  # starts and ends at zero torque
        assert s.freq_hz * design.min_cycle_ticks <= config.rates.control_hz
    # the sines of both joints bracket their resonance
    for j, tg in enumerate(plan.targets):
        f = [s.freq_hz for s in plan.steps if s.joint == j + 1]
        assert min(f) < tg.omega_n / (2 * math.pi) < max(f)


def test_the_plan_follows_the_identified_friction_not_the_nominal() -> None:
    base = default_table()
    stiffer = merge(base, {"friction": {"sigma0": [400.0, 160.0]}})
    a = ex.bristle_plan(config_from_table(base), (0.0, 1.0))
    b = ex.bristle_plan(config_from_table(stiffer), (0.0, 1.0))
    for sa, sb in zip(a.steps, b.steps, strict=True):
        assert sb.freq_hz == pytest.approx(2 * sa.freq_hz)  # √(4σ0/J)


def test_the_bristle_table_shapes_the_plan() -> None:
    config = load_config(overrides=["experiments.bristle.steps=4",
                                    "experiments.bristle.band=[0.8, 1.2]",
                                    "experiments.bristle.cycles=3",
                                    "experiments.bristle.min_step_s=0.5",
                                    "experiments.bristle.deflection=0.4",
                                    "experiments.bristle.torque_fraction=0.3",
                                    "experiments.bristle.settle_s=2.0"])
    plan = ex.bristle_plan(config, (0.0, 1.0))
    start = config.experiments.move_s + config.experiments.settle_after_move_s
    for j, tg in enumerate(plan.targets):
        steps = [s for s in plan.steps if s.joint == j + 1]
        ratios = [2 * math.pi * s.freq_hz / tg.omega_n for s in steps]
        assert ratios == pytest.approx([0.8, 0.8 + 0.4 / 3, 1.2 - 0.4 / 3, 1.2])
        for s in steps:
            r = 2 * math.pi * s.freq_hz / tg.omega_n
            gain = abs(complex(1 - r * r, 2 * tg.zeta_min * r))
            assert s.peak_nm == pytest.approx(min(0.4 * tg.fc * gain, 0.3 * tg.fc))
            cycles = (s.t_end - s.t_start) * s.freq_hz
            assert round(cycles) == max(3, math.ceil(0.5 * s.freq_hz))
        # each joint's sines start after its own 2 s hold
        assert steps[0].t_start == pytest.approx(
            start + 2.0 if j == 0 else plan.steps[3].t_end + 2.0)
    assert plan.duration == pytest.approx(plan.steps[-1].t_end + 2.0)


@pytest.mark.parametrize(("setting", "line"), [
    ("experiments.bristle.band=[1.5, 0.6]",
     "config key experiments.bristle.band[0]: got 1.5, expected below "
     "experiments.bristle.band[1] = 0.6"),
    ("experiments.bristle.deflection=1.0",
     "config key experiments.bristle.deflection: got 1.0, expected a number in [0.05, 0.95]"),
    ("experiments.bristle.steps=1",
     "config key experiments.bristle.steps: got 1, expected an integer in [2, 200]"),
])
def test_a_bad_bristle_setting_is_one_line_and_exit_2(setting: str, line: str,
                                                      tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    out = tmp_path / "bristle.mcap"
    code, _, err = run(["simulate", "--experiment", "bristle", "--set", setting, "-o",
                        str(out)], capsys)
    assert (code, err) == (2, f"vsctl: error: {line}\n")
    assert not out.exists()


def test_a_configuration_written_before_the_bristle_table_reads_with_its_constants() -> None:
    table = default_table()
    del table["experiments"]["bristle"]
    assert config_from_table(table).experiments.bristle == ex_defaults()


def ex_defaults() -> object:
    """The design the bristle experiment used as constants before it was a table."""
    from vsctl.config.schema import Bristle

    return Bristle(deflection=0.8, torque_fraction=0.8, band=(0.6, 1.5), steps=10, cycles=6,
                   min_step_s=1.5, settle_s=1.0, min_cycle_ticks=20)


def test_a_resonance_the_loop_cannot_resolve_is_refused() -> None:
    table = merge(default_table(), {"friction": {"sigma0": [1e7, 40.0]}})
    with pytest.raises(ConfigError, match="resonance"):
        ex.bristle_plan(config_from_table(table), (0.0, 1.0))


def linear_response(tau: np.ndarray, fs: float, inertia: float, damping: float,
                    sigma0: float) -> np.ndarray:
    """J θ̈ + c θ̇ + σ0 θ = τ (zero-order-hold torque), from rest: scipy's exact
    discretisation, independent of vsctl's LuGre kernel."""
    sys = signal.cont2discrete(([1.0], [inertia, damping, sigma0]), 1.0 / fs, method="zoh")
    _, y = signal.dlsim(sys, tau)
    return np.asarray(y).ravel()


def synthetic(theta: np.ndarray, tau: np.ndarray, fs: float, cpr: int) -> JointData:
    """A joint's data as the encoder shows ``theta``: truncated to counts; the other joint
    still."""
    delta = 2 * math.pi / cpr
    q = np.floor(theta / delta) * delta
    n = len(q)
    zeros = np.zeros(n)
    return JointData(np.arange(n) / fs, np.column_stack([q, zeros]), np.zeros((n, 2)),
                     np.column_stack([tau, zeros]), np.zeros((n, 2), dtype=bool), delta, fs,
                     "synthetic", None)  # type: ignore[arg-type]


# joint 2 of the reference rig: J, σ0, Fc, Fs, vs
J2, S0, FC, FS, VS = 0.0445, 40.0, 0.15, 0.22, 0.05


@pytest.mark.parametrize(("sigma1", "sigma2"), [(0.3, 0.05), (0.05, 0.3)])
def test_sigma1_from_the_analytic_second_order_response_and_not_when_swapped(
        sigma1: float, sigma2: float) -> None:
    config = load_config()
    plan = ex.bristle_plan(config, (0.0, 1.0))
    fs = config.rates.control_hz
    tau, edges = plan_torque(plan, 1, fs)
    # a deflection of ~0.1 % of Fs/σ0, where LuGre's hysteresis (which dissipates ∝ the
    # amplitude more than the viscous terms do) is negligible, on a fine encoder: the linear
    # model is the plant
    small = 1e-3 * tau
    theta = linear_response(small, fs, J2, sigma1 + sigma2, S0)
    d = synthetic(theta, small, fs, 1 << 34)
    bf = fit_bristle(d, 0, edges, (FC, FS, VS, sigma2), None, 0.8 * S0)
    assert bf is not None
    assert abs(bf.sigma1 - sigma1) <= 2 * bf.se_sigma1 + 0.01 * sigma1
    assert abs(bf.sigma1 - sigma2) > 10 * bf.se_sigma1  # σ1 and σ2 swapped is told apart
    assert bf.inertia == pytest.approx(J2, rel=0.02)
    assert bf.sigma0 == pytest.approx(S0, rel=0.02)
    # and the fit of a model with σ2 where σ1 is (the damping split the other way) misses
    wrong = fit_bristle(d, 0, edges, (FC, FS, VS, sigma1), None, 0.8 * S0)
    assert wrong is not None and abs(wrong.sigma1 - sigma1) > 10 * bf.se_sigma1


def test_quantisation_that_hides_the_resonance_leaves_sigma1_not_determined() -> None:
    config = load_config()
    plan = ex.bristle_plan(config, (0.0, 1.0))
    fs = config.rates.control_hz
    tau, edges = plan_torque(plan, 1, fs)
    small = 0.05 * tau  # a response of about one count on the 8192-count encoder
    d = synthetic(linear_response(small, fs, J2, 0.25, S0), small, fs, 8192)
    est, _ = sigma1_estimate(d, 0, edges, (FC, FS, VS, 0.1), Estimate(0.1, 0.003, IDENTIFIED),
                             None, S0)
    assert est.status == NOT_DETERMINED and est.value is None
    assert "counts" in est.note
    none, _ = sigma1_estimate(d, 0, None, (FC, FS, VS, 0.1), Estimate(0.1, 0.003, IDENTIFIED),
                              None, S0)
    assert none.status == NOT_DETERMINED and "bristle experiment" in none.note


@pytest.fixture(scope="module")
def bristle_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bristle") / "bristle.mcap"
    simulate_to_file(load_config(), out, experiment="bristle", speed=None)
    return out


def test_sigma1_is_recovered_on_the_simulated_rig_within_its_error(bristle_log: Path) -> None:
    """The whole rig: PID on the held joint, DAC, quantised encoder, torque noise, cogging."""
    log = read_log(bristle_log)
    config = log.config
    d = joint_data(log)
    for j in range(2):
        f = config.friction
        q = d.q[:, j]
        pose = log.experiment_params["pose"][j]
        # the joint never leaves pre-sliding: within a few bristle lengths of the pose
        steps = listed_bristle(log, j)
        assert steps is not None
        w = d.ticks(steps[0], steps[-1])
        assert np.max(np.abs(q[w] - pose)) < 3 * f.fs[j] / f.sigma0[j] + 2 * d.delta
        s2 = Estimate(f.sigma2[j], 0.02 * f.sigma2[j], IDENTIFIED)
        est, _ = sigma1_estimate(d, j, steps, (f.fc[j], f.fs[j], f.vs[j], f.sigma2[j]), s2,
                                  None, 0.8 * f.sigma0[j])
        assert est.status == IDENTIFIED, est.note
        assert est.value is not None and est.stderr is not None
        assert abs(est.value - f.sigma1[j]) <= 2 * est.stderr
        assert est.stderr < 0.5 * est.value


def test_identify_friction_takes_sigma1_from_a_bristle_log_and_keeps_it_when_filling(
        bristle_log: Path, tmp_path: Path) -> None:
    from vsctl.analysis.friction import identify

    config = load_config()
    sweep = tmp_path / "sweep.mcap"
    simulate_to_file(config_from_table(merge(default_table(), {
        "experiments": {"friction_sweep": {"speeds": 6}}})), sweep,
        experiment="friction-sweep", speed=None)
    logs = [read_log(sweep), read_log(bristle_log)]
    result = identify(logs, fill_assumed=True)
    for fit in result.joints:
        est = fit.params["sigma1"]
        truth = config.friction.sigma1[fit.joint - 1]
        assert est.status == IDENTIFIED, est.note
        assert est.value is not None and est.stderr is not None
        assert abs(est.value - truth) <= 2 * est.stderr
    without = identify(logs[:1])
    assert all(f.params["sigma1"].status == NOT_DETERMINED and "bristle" in
               f.params["sigma1"].note for f in without.joints)
