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

from vsctl.models.arm import ArmParams, base_parameters, forward_dynamics, gravity_vector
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


def substeps(plant: Plant, s: PlantState, tau: Vec2, h: float, n: int,
             disturbance: Vec2 = (0.0, 0.0)) -> PlantState:
    """``n`` calls of :func:`plant_substep` with the same torque, fused into one loop (the
    simulated rig's hot path: 10 000 sub-steps per simulated second)."""
    th1, th2, th3 = base_parameters(plant.arm)[:3]
    gvec = plant.arm.vertical
    p1, p2 = plant.friction
    u1 = tau[0] + disturbance[0]
    u2 = tau[1] + disturbance[1]
    (q1, q2), (w1, w2), (z1, z2) = s
    exp, cos, sin = math.exp, math.cos, math.sin
    d1 = p1.fs - p1.fc
    d2 = p2.fs - p2.fc
    for _ in range(n):
        # LuGre (eq. 35) at each joint
        r = w1 / p1.vs
        g1 = p1.fc + d1 * exp(-r * r)
        zd1 = w1 - p1.sigma0 * abs(w1) * z1 / g1
        f1 = p1.sigma0 * z1 + p1.sigma1 * zd1 + p1.sigma2 * w1
        r = w2 / p2.vs
        g2 = p2.fc + d2 * exp(-r * r)
        zd2 = w2 - p2.sigma0 * abs(w2) * z2 / g2
        f2 = p2.sigma0 * z2 + p2.sigma1 * zd2 + p2.sigma2 * w2
        # H q̈ = τ − F − C q̇ − g (eq. 1)
        c2 = cos(q2)
        hs = th2 * sin(q2)
        h11 = th1 + 2.0 * th2 * c2
        h12 = th3 + th2 * c2
        r1 = u1 - f1 + hs * w2 * w1 + hs * (w1 + w2) * w2
        r2 = u2 - f2 - hs * w1 * w1
        if gvec:
            gg = gravity_vector(plant.arm, (q1, q2))
            r1 -= gg[0]
            r2 -= gg[1]
        det = h11 * th3 - h12 * h12
        w1 += h * (th3 * r1 - h12 * r2) / det
        w2 += h * (h11 * r2 - h12 * r1) / det
        q1 += h * w1
        q2 += h * w2
        # exact bristle update for the new, frozen velocity
        if w1 != 0.0:
            r = w1 / p1.vs
            g1 = p1.fc + d1 * exp(-r * r)
            zs = g1 / p1.sigma0 if w1 > 0.0 else -g1 / p1.sigma0
            z1 = zs + (z1 - zs) * exp(-h * p1.sigma0 * abs(w1) / g1)
        if w2 != 0.0:
            r = w2 / p2.vs
            g2 = p2.fc + d2 * exp(-r * r)
            zs = g2 / p2.sigma0 if w2 > 0.0 else -g2 / p2.sigma0
            z2 = zs + (z2 - zs) * exp(-h * p2.sigma0 * abs(w2) / g2)
    return PlantState((q1, q2), (w1, w2), (z1, z2))
