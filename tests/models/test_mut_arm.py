"""The arm's parameters from a configuration, each field from its own entry (docs/testing.md,
"Mutation testing": with the shipped lc the same on both links, reading lc[1] for lc[0]
survived the arm's tests)."""

from __future__ import annotations

from vsctl.config import load_config
from vsctl.models.arm import ArmParams, arm_params_from_config

UNEQUAL = ["robot.m=[2.1,1.3]", "robot.l=[0.41,0.37]", "robot.lc=[0.19,0.16]",
           "robot.inertia=[0.071,0.023]", "robot.gravity=9.79"]


def test_the_arm_parameters_take_each_link_s_own_entry() -> None:
    arm = arm_params_from_config(load_config(overrides=UNEQUAL).robot)
    assert arm == ArmParams(m1=2.1, m2=1.3, l1=0.41, l2=0.37, lc1=0.19, lc2=0.16, i1=0.071,
                            i2=0.023, vertical=False, gravity=9.79)
    vertical = load_config(overrides=[*UNEQUAL, 'robot.plane="vertical"']).robot
    assert arm_params_from_config(vertical) == arm._replace(vertical=True)
