"""The simulated plant: rigid two-link arm with LuGre friction at each joint (paper eq. 1, 35).

Integrated with ``substeps`` semi-implicit Euler steps per control tick (velocity first, then
position with the new velocity), the bristle state advanced by the exact frozen-velocity update,
so the friction mode is stable at any step. With the default 100 µs step the z mode (rate
σ0|v|/g(v) ≤ 1.5e4 /s at the default σ0 and the speed limit) and the stick oscillation
(√(σ0/J) ≈ 10–30 rad/s) are resolved; ``tests/sim/test_plant.py`` checks convergence against a
4× finer step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from vsctl.jit import kernel
from vsctl.models.arm import ArmParams, base_parameters, forward_dynamics
from vsctl.models.lugre import LugreParams, bristle_step, friction, friction_force, step_z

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
    """Advance the plant by h seconds under motor torque tau (N·m) plus a disturbance torque.

    The reference implementation, written with the model kernels; :func:`substeps` runs the
    same arithmetic fused for speed and is tested against it."""
    f1, f2 = friction_torques(plant, s)
    acc = forward_dynamics(plant.arm, s.q, s.qd,
                           (tau[0] + disturbance[0] - f1, tau[1] + disturbance[1] - f2))
    v1 = s.qd[0] + h * acc[0]
    v2 = s.qd[1] + h * acc[1]
    return PlantState((s.q[0] + h * v1, s.q[1] + h * v2), (v1, v2),
                      (step_z(plant.friction[0], s.z[0], v1, h),
                       step_z(plant.friction[1], s.z[1], v2, h)))


class ArmConstants(NamedTuple):
    """What the plant's dynamics need of the arm (eq. 1): θ1–θ3 of H and C; gravity g and
    θ4, θ5 of the gravity vector, used only in the vertical plane."""

    th1: float
    th2: float
    th3: float
    vertical: bool
    gravity: float
    th4: float
    th5: float


def arm_constants(arm: ArmParams) -> ArmConstants:
    th1, th2, th3 = base_parameters(arm)[:3]
    return ArmConstants(th1, th2, th3, arm.vertical, arm.gravity,
                        arm.m1 * arm.lc1 + arm.m2 * arm.l1, arm.m2 * arm.lc2)


@kernel
def substeps_kernel(a: ArmConstants, p1: LugreParams, p2: LugreParams,
                    q1: float, q2: float, w1: float, w2: float, z1: float, z2: float,
                    u1: float, u2: float, h: float, n: int
                    ) -> tuple[float, float, float, float, float, float]:
    """``n`` semi-implicit Euler sub-steps of h seconds under the joint torques (u1, u2), N·m
    (motor plus disturbance); returns (q1, q2, q̇1, q̇2, z1, z2) in rad, rad/s, rad."""
    th1, th2, th3 = a.th1, a.th2, a.th3
    for _ in range(n):
        # LuGre (eq. 35) at each joint
        f1 = friction(p1.sigma0, p1.sigma1, p1.sigma2, p1.fc, p1.fs, p1.vs, z1, w1)
        f2 = friction(p2.sigma0, p2.sigma1, p2.sigma2, p2.fc, p2.fs, p2.vs, z2, w2)
        # H q̈ = τ − F − C q̇ − g (eq. 1)
        c2 = math.cos(q2)
        hs = th2 * math.sin(q2)
        h11 = th1 + 2.0 * th2 * c2
        h12 = th3 + th2 * c2
        r1 = u1 - f1 + hs * w2 * w1 + hs * (w1 + w2) * w2
        r2 = u2 - f2 - hs * w1 * w1
        if a.vertical:
            c12 = math.cos(q1 + q2)
            r1 -= a.gravity * (a.th4 * math.cos(q1) + a.th5 * c12)
            r2 -= a.gravity * a.th5 * c12
        det = h11 * th3 - h12 * h12
        w1 += h * (th3 * r1 - h12 * r2) / det
        w2 += h * (h11 * r2 - h12 * r1) / det
        q1 += h * w1
        q2 += h * w2
        # exact bristle update for the new, frozen velocity
        z1 = bristle_step(p1.sigma0, p1.fc, p1.fs, p1.vs, z1, w1, h)
        z2 = bristle_step(p2.sigma0, p2.fc, p2.fs, p2.vs, z2, w2, h)
    return q1, q2, w1, w2, z1, z2


def substeps(plant: Plant, s: PlantState, tau: Vec2, h: float, n: int,
             disturbance: Vec2 = (0.0, 0.0)) -> PlantState:
    """``n`` calls of :func:`plant_substep` with the same torque, fused into one compiled loop
    (the simulated rig's hot path: 10 000 sub-steps per simulated second)."""
    q1, q2, w1, w2, z1, z2 = substeps_kernel(
        arm_constants(plant.arm), plant.friction[0], plant.friction[1],
        s.q[0], s.q[1], s.qd[0], s.qd[1], s.z[0], s.z[1],
        tau[0] + disturbance[0], tau[1] + disturbance[1], h, n)
    return PlantState((q1, q2), (w1, w2), (z1, z2))
