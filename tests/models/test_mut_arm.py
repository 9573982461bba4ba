"""The arm's parameters from a configuration, each field from its own entry (docs/testing.md,
"Mutation testing": reading lc[1] for lc[0] survived the arm's tests, which use the
configuration only in identities that hold for any parameters)."""

from __future__ import annotations

import pytest

from vsctl.config import load_config
from vsctl.config.params import arm_params_from_config
from vsctl.models.arm import ArmParams, base_parameters

UNEQUAL = ["robot.m=[2.1,1.3]", "robot.l=[0.41,0.37]", "robot.lc=[0.19,0.16]",
           "robot.inertia=[0.071,0.023]", "robot.gravity=9.79"]


def test_the_arm_parameters_take_each_link_s_own_entry() -> None:
    arm = arm_params_from_config(load_config(overrides=UNEQUAL).robot)
    assert arm == ArmParams(m1=2.1, m2=1.3, l1=0.41, l2=0.37, lc1=0.19, lc2=0.16, i1=0.071,
                            i2=0.023, vertical=False, gravity=9.79)
    vertical = load_config(overrides=[*UNEQUAL, 'robot.plane="vertical"']).robot
    assert arm_params_from_config(vertical) == arm._replace(vertical=True)


def test_the_base_parameters_are_those_of_paper_notes() -> None:
    """θ1 = I1 + I2 + m1 lc1² + m2 (l1² + lc2²), θ2 = m2 l1 lc2, θ3 = I2 + m2 lc2²,
    θ4 = m1 lc1 + m2 l1, θ5 = m2 lc2, with the numbers of :data:`UNEQUAL` worked out by hand."""
    arm = arm_params_from_config(load_config(overrides=UNEQUAL).robot)
    # 0.071 + 0.023 + 2.1·0.0361 + 1.3·(0.1681 + 0.0256) = 0.42162; 1.3·0.41·0.16 = 0.08528;
    # 0.023 + 1.3·0.0256 = 0.05628; 2.1·0.19 + 1.3·0.41 = 0.932; 1.3·0.16 = 0.208
    expected = (0.42162, 0.08528, 0.05628)
    assert base_parameters(arm) == pytest.approx(expected, rel=1e-14)
    assert base_parameters(arm._replace(vertical=True)) == pytest.approx(
        (*expected, 0.932, 0.208), rel=1e-14)
