"""Branches of control/, models/ and sim/ that no other test of those packages reached under
branch coverage (docs/testing.md, "Branch coverage"): each error path and edge on its own."""

from __future__ import annotations

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control.experiments import friction_sweep_plan, reference_at, sweep_speeds
from vsctl.control.trial import make_controller
from vsctl.errors import ConfigError
from vsctl.models.arm import inverse_kinematics


def test_a_reference_before_its_first_segment_holds_the_start() -> None:
    plan = friction_sweep_plan(load_config(), (-0.2, 1.0))
    table = plan.refs[0].table
    assert reference_at(table, -0.2, float(table[0, 0]) - 1.0) == (-0.2, 0.0)


def test_a_sweep_whose_lowest_speed_is_not_below_its_highest_is_refused() -> None:
    config = load_config(overrides=["friction.vs=[2.0,0.05]",
                                    "experiments.friction_sweep.v_min_factor=1.0"])
    with pytest.raises(ConfigError, match=r"lowest speed 2 rad/s is not below the highest "
                                          r"1\.2 rad/s for joint 1"):
        sweep_speeds(config, 0)
    assert len(sweep_speeds(config, 1)) == config.experiments.friction_sweep.speeds


def test_a_sweep_that_would_leave_the_joint_limits_is_refused() -> None:
    config = load_config(overrides=["experiments.friction_sweep.pose=[0.0,2.4]"])
    with pytest.raises(ConfigError, match=r"joint 2 would travel .* outside its limits"):
        friction_sweep_plan(config, config.sim.q0)


def test_an_unknown_experiment_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"experiment 'spin': expected one of"):
        make_controller(load_config(), "spin")


def test_a_point_out_of_reach_has_no_inverse_kinematics() -> None:
    with pytest.raises(ValueError, match="out of the arm's reach"):
        inverse_kinematics(0.4, 0.3, (0.7, 0.2))
    q = inverse_kinematics(0.4, 0.3, (0.5, 0.1))
    assert np.all(np.isfinite(q))
