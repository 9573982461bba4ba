"""The bristle experiment's torque and its design's refusals — branches of control/ that no
test reached under branch coverage (docs/testing.md, "Branch coverage"): the sine rows of the
open-loop torque table (run compiled elsewhere, so only a test of their own reaches them with
the JIT off), and each rule the experiment is refused by."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control import experiments as ex
from vsctl.errors import ConfigError


def test_a_sine_row_gives_its_sine_and_a_ramp_row_its_triangle():
    # joint, start, end, peak, Hz: a sine on joint 2, then a ramp row on joint 1 (Hz 0)
    table = np.array([[1.0, 1.0, 2.0, 0.3, 7.5], [0.0, 2.0, 3.0, 0.2, 0.0]])
    for t in np.linspace(1.0, 1.999, 37):
        assert ex.ramp_torque(table, 0.4, t) == (1, 0.3 * math.sin(2 * math.pi * 7.5 * (t - 1.0)))
    for t, tri in ((2.0, 0.0), (2.1, 1.0), (2.2, 0.0), (2.3, -1.0), (2.35, -0.5)):
        joint, tau = ex.ramp_torque(table, 0.4, t)
        assert joint == 0 and tau == pytest.approx(0.2 * tri, abs=1e-12)
    assert ex.ramp_torque(table, 0.4, 3.0) == (-1, 0.0)  # after the last row: none


@pytest.mark.parametrize(("override", "key"), [
    ("experiments.bristle.deflection=1.0", "experiments.bristle.deflection"),
    ("experiments.bristle.torque_fraction=0.0", "experiments.bristle.torque_fraction"),
    ("experiments.bristle.band=[1.5, 0.6]", "experiments.bristle.band[0]"),
    ("experiments.bristle.steps=1", "experiments.bristle.steps"),
    ("experiments.bristle.cycles=0", "experiments.bristle.cycles"),
    ("experiments.bristle.min_cycle_ticks=3", "experiments.bristle.min_cycle_ticks"),
])
def test_a_bristle_design_out_of_its_ranges_is_refused(override, key):
    with pytest.raises(ConfigError, match=rf"config key {re.escape(key)}: got "):
        load_config(overrides=[override])


def test_a_vertical_arm_cannot_run_the_bristle_experiment():
    config = load_config(overrides=['robot.plane="vertical"'])
    with pytest.raises(ConfigError, match=r"needs robot\.plane = \"horizontal\""):
        ex.bristle_plan(config, (0.0, 1.0))


def test_a_decoupled_pose_outside_joint_2s_limits_is_refused():
    # cos q2 = −θ3/θ2 puts the nominal arm's decoupled q2 near 2 rad: beyond a limit of 1.5
    config = load_config(overrides=["robot.q_max=[2.6, 1.5]",
                                    "experiments.friction_sweep.pose=[0.0, 0.5]"])
    with pytest.raises(ConfigError, match=r"the decoupled pose q2 = .* rad lies outside joint "
                                          r"2's limits \[-2\.6, 1\.5\]"):
        ex.bristle_plan(config, (0.0, 0.5))


def test_a_target_without_friction_or_inertia_is_refused():
    config = load_config()
    good = ex.bristle_targets(config)
    for broken in (good[0]._replace(fc=0.0), good[0]._replace(inertia=-1.0),
                   good[0]._replace(sigma2=-0.1)):
        with pytest.raises(ConfigError, match="bristle experiment, joint 1: Fc, σ0 and J must"):
            ex.bristle_plan(config, (0.0, 1.0), targets=(broken, good[1]))


def test_a_sine_peak_at_the_torque_limit_is_refused():
    config = load_config()
    targets = ex.bristle_targets(config)
    top = config.experiments.bristle.torque_fraction * targets[1].fc  # no peak exceeds this
    low = load_config(overrides=[f"robot.tau_max=[7.16, {top * 0.99}]"])
    with pytest.raises(ConfigError, match=r"joint 2: a peak of .* N·m reaches robot.tau_max"):
        ex.bristle_plan(low, (0.0, 1.0), targets)
    ex.bristle_plan(load_config(overrides=[f"robot.tau_max=[7.16, {top * 1.01}]"]), (0.0, 1.0),
                    targets)  # above every peak: planned
