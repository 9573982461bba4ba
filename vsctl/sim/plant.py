"""The simulated plant: rigid two-link arm with LuGre friction at each joint (paper eq. 1, 35).

Integrated with ``substeps`` semi-implicit Euler steps per control tick (velocity first, then
position with the new velocity), the bristle state advanced by the exact frozen-velocity update,
so the friction mode is stable at any step. With the default 100 µs step the z mode (rate
σ0|v|/g(v) ≤ 1.5e4 /s at the default σ0 and the speed limit) and the stick oscillation
(√(σ0/J) ≈ 10–30 rad/s) are resolved; ``tests/sim/test_plant.py`` checks convergence against a
4× finer step.
"""

from __future__ import annotations

from typing import NamedTuple

from vsctl.models.arm import ArmParams, forward_dynamics
from vsctl.models.lugre import LugreParams, friction_force, step_z

Vec2 = tuple[float, float]


class PlantState(NamedTuple):
    q: Vec2  # rad
    qd: Vec2  # rad/s
    z: Vec2  # rad, LuGre bristle deflection per joint


class Plant(NamedTuple):
    arm: ArmParams
    friction: tuple[LugreParams, LugreParams]


def friction_torques(plant: Plant, s: PlantState) -> Vec2:
    return (friction_force(plant.friction[0], s.z[0], s.qd[0]),
            friction_force(plant.friction[1], s.z[1], s.qd[1]))


def plant_substep(plant: Plant, s: PlantState, tau: Vec2, h: float,
                  disturbance: Vec2 = (0.0, 0.0)) -> PlantState:
    """Advance the plant by h seconds under motor torque tau (N·m) plus a disturbance torque."""
    f1, f2 = friction_torques(plant, s)
    acc = forward_dynamics(plant.arm, s.q, s.qd,
                           (tau[0] + disturbance[0] - f1, tau[1] + disturbance[1] - f2))
    v1 = s.qd[0] + h * acc[0]
    v2 = s.qd[1] + h * acc[1]
    return PlantState((s.q[0] + h * v1, s.q[1] + h * v2), (v1, v2),
                      (step_z(plant.friction[0], s.z[0], v1, h),
                       step_z(plant.friction[1], s.z[1], v2, h)))
