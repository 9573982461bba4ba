"""The simulated plant: rigid two-link arm with LuGre friction at each joint (paper eq. 1, 35).

Integrated with ``substeps`` semi-implicit Euler steps per control tick (velocity first, then
position with the new velocity), the bristle state advanced by the exact frozen-velocity update,
so the friction mode is stable at any step (docs/controller.md, "The simulated rig").
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.jit import kernel
from vsctl.models.arm import ArmParams, base_parameters
from vsctl.models.lugre import LugreParams, bristle_step, friction

Vec2 = tuple[float, float]


class PlantState(NamedTuple):
    q: Vec2  # rad
    qd: Vec2  # rad/s
    z: Vec2  # rad, LuGre bristle deflection per joint


class Plant(NamedTuple):
    arm: ArmParams
    friction: tuple[LugreParams, LugreParams]


PLANT_VECTOR = ("th1 th2 th3 vertical gravity th4 th5 sigma0_1 sigma1_1 sigma2_1 fc_1 fs_1 vs_1 "
                "sigma0_2 sigma1_2 sigma2_2 fc_2 fs_2 vs_2")


@functools.lru_cache(maxsize=64)
def plant_vector(plant: Plant) -> NDArray[np.float64]:
    """The plant's constants as the compiled kernels take them (names in :data:`PLANT_VECTOR`):
    θ1–θ3 of H and C (eq. 1); the vertical flag (1.0 or 0.0), g and θ4, θ5 of the gravity vector;
    each joint's LuGre parameters (eq. 35). Read-only, computed once per plant."""
    arm = plant.arm
    th1, th2, th3, th4, th5 = base_parameters(arm._replace(vertical=True))  # θ4, θ5 of g
    v = np.array([th1, th2, th3, 1.0 if arm.vertical else 0.0, arm.gravity, th4, th5,
                  *plant.friction[0], *plant.friction[1]], dtype=np.float64)
    v.setflags(write=False)
    return v


@kernel
def substeps_kernel(p: NDArray[np.float64], q1: float, q2: float, w1: float, w2: float,
                    z1: float, z2: float, u1: float, u2: float, h: float, n: int
                    ) -> tuple[float, float, float, float, float, float]:
    """``n`` semi-implicit Euler sub-steps of h seconds of the plant ``p`` (:func:`plant_vector`)
    under the joint torques (u1, u2), N·m (motor plus disturbance); returns
    (q1, q2, q̇1, q̇2, z1, z2) in rad, rad/s, rad."""
    th1, th2, th3, vertical, gravity, th4, th5 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    a0, a1, a2, afc, afs, avs = p[7], p[8], p[9], p[10], p[11], p[12]  # joint 1: σ0 σ1 σ2 Fc Fs vs
    b0, b1, b2, bfc, bfs, bvs = p[13], p[14], p[15], p[16], p[17], p[18]  # joint 2
    for _ in range(n):
        # LuGre (eq. 35) at each joint
        f1 = friction(a0, a1, a2, afc, afs, avs, z1, w1)
        f2 = friction(b0, b1, b2, bfc, bfs, bvs, z2, w2)
        # H q̈ = τ − F − C q̇ − g (eq. 1)
        c2 = math.cos(q2)
        hs = th2 * math.sin(q2)
        h11 = th1 + 2.0 * th2 * c2
        h12 = th3 + th2 * c2
        r1 = u1 - f1 + hs * w2 * w1 + hs * (w1 + w2) * w2
        r2 = u2 - f2 - hs * w1 * w1
        if vertical != 0.0:
            c12 = math.cos(q1 + q2)
            r1 -= gravity * (th4 * math.cos(q1) + th5 * c12)
            r2 -= gravity * th5 * c12
        det = h11 * th3 - h12 * h12
        w1 += h * (th3 * r1 - h12 * r2) / det
        w2 += h * (h11 * r2 - h12 * r1) / det
        q1 += h * w1
        q2 += h * w2
        # exact bristle update for the new, frozen velocity
        z1 = bristle_step(a0, afc, afs, avs, z1, w1, h)
        z2 = bristle_step(b0, bfc, bfs, bvs, z2, w2, h)
    return q1, q2, w1, w2, z1, z2


def substeps(plant: Plant, s: PlantState, tau: Vec2, h: float, n: int) -> PlantState:
    """``n`` semi-implicit Euler sub-steps of h seconds under the same torque tau (N·m), in
    one compiled loop (:func:`substeps_kernel`, the simulated rig's hot path)."""
    q1, q2, w1, w2, z1, z2 = substeps_kernel(plant_vector(plant), s.q[0], s.q[1], s.qd[0],
                                             s.qd[1], s.z[0], s.z[1], tau[0], tau[1], h, n)
    return PlantState((q1, q2), (w1, w2), (z1, z2))
