"""Planar two-link arm: kinematics, dynamics H, C, g and base parameters θb (paper eqs. 1–4, 7–8).

Scalar kernels on floats and tuples (no numpy), so the 1 kHz loops stay fast. Joint order
[1, 2]; angles in rad, velocities in rad/s, torques in N·m, lengths in m.
Slotine–Li form of ``shared/reference/paper-notes.md``:

    H = [[θ1 + 2θ2 c2, θ3 + θ2 c2], [θ3 + θ2 c2, θ3]],   C = θ2 s2 [[−q̇2, −(q̇1+q̇2)], [q̇1, 0]],
    θ1 = I1 + I2 + m1 lc1² + m2 (l1² + lc2²),  θ2 = m2 l1 lc2,  θ3 = I2 + m2 lc2²,
    vertical plane: θ4 = m1 lc1 + m2 l1, θ5 = m2 lc2, g = (θ4 g c1 + θ5 g c12, θ5 g c12).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.jit import kernel

Vec2 = tuple[float, float]
Mat2 = tuple[tuple[float, float], tuple[float, float]]


class ArmParams(NamedTuple):
    """True (or estimated) physical parameters of the arm."""

    m1: float
    m2: float
    l1: float
    l2: float
    lc1: float
    lc2: float
    i1: float
    i2: float
    vertical: bool
    gravity: float


def base_parameters(p: ArmParams) -> tuple[float, ...]:
    """θb, the parameters the regressor multiplies (3 horizontal, 5 vertical)."""
    th1 = p.i1 + p.i2 + p.m1 * p.lc1**2 + p.m2 * (p.l1**2 + p.lc2**2)
    th2 = p.m2 * p.l1 * p.lc2
    th3 = p.i2 + p.m2 * p.lc2**2
    if not p.vertical:
        return (th1, th2, th3)
    return (th1, th2, th3, p.m1 * p.lc1 + p.m2 * p.l1, p.m2 * p.lc2)


def inertia_matrix(p: ArmParams, q: Vec2) -> Mat2:
    """H(q), symmetric positive definite (eq. 1)."""
    th1, th2, th3 = base_parameters(p)[:3]
    c2 = math.cos(q[1])
    h12 = th3 + th2 * c2
    return ((th1 + 2.0 * th2 * c2, h12), (h12, th3))


def coriolis_matrix(p: ArmParams, q: Vec2, qd: Vec2) -> Mat2:
    """C(q, q̇) in the form that makes Ḣ − 2C skew-symmetric (eq. 2)."""
    h = base_parameters(p)[1] * math.sin(q[1])
    return ((-h * qd[1], -h * (qd[0] + qd[1])), (h * qd[0], 0.0))


def gravity_vector(p: ArmParams, q: Vec2) -> Vec2:
    """g(q): zero in the horizontal plane, gravity along −y of the base frame otherwise."""
    if not p.vertical:
        return (0.0, 0.0)
    th4, th5 = base_parameters(p)[3:]
    c1 = math.cos(q[0])
    c12 = math.cos(q[0] + q[1])
    return (p.gravity * (th4 * c1 + th5 * c12), p.gravity * th5 * c12)


def forward_dynamics(p: ArmParams, q: Vec2, qd: Vec2, tau: Vec2) -> Vec2:
    """q̈ = H⁻¹(τ − C q̇ − g), τ the net joint torque (friction already subtracted)."""
    (h11, h12), (_, h22) = inertia_matrix(p, q)
    (c11, c12), (c21, _) = coriolis_matrix(p, q, qd)
    g1, g2 = gravity_vector(p, q)
    r1 = tau[0] - c11 * qd[0] - c12 * qd[1] - g1
    r2 = tau[1] - c21 * qd[0] - g2
    det = h11 * h22 - h12 * h12
    return ((h22 * r1 - h12 * r2) / det, (h11 * r2 - h12 * r1) / det)


@kernel
def end_effector(l1: float, l2: float, q1: float, q2: float) -> tuple[float, float]:
    """End-effector position xb = f(q) in the base frame (eq. 7), m."""
    q12 = q1 + q2
    return l1 * math.cos(q1) + l2 * math.cos(q12), l1 * math.sin(q1) + l2 * math.sin(q12)


def forward_kinematics_array(l1: float, l2: float, q: NDArray[np.float64]
                             ) -> NDArray[np.float64]:
    """xb = f(q) for many joint angles q (N, 2), m."""
    q12 = q[:, 0] + q[:, 1]
    return np.column_stack([l1 * np.cos(q[:, 0]) + l2 * np.cos(q12),
                            l1 * np.sin(q[:, 0]) + l2 * np.sin(q12)])


def cartesian_velocity_array(l1: float, l2: float, q: NDArray[np.float64],
                             qd: NDArray[np.float64]) -> NDArray[np.float64]:
    """ẋb = J(q)q̇ for many joint states q, q̇ (N, 2), m/s."""
    s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s12, c12 = np.sin(q[:, 0] + q[:, 1]), np.cos(q[:, 0] + q[:, 1])
    return np.column_stack([(-l1 * s1 - l2 * s12) * qd[:, 0] - l2 * s12 * qd[:, 1],
                            (l1 * c1 + l2 * c12) * qd[:, 0] + l2 * c12 * qd[:, 1]])


def jacobian(l1: float, l2: float, q: Vec2) -> Mat2:
    """Analytical Jacobian J(q), ẋb = J(q) q̇ (eq. 8)."""
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    return ((-l1 * s1 - l2 * s12, -l2 * s12), (l1 * c1 + l2 * c12, l2 * c12))


def inverse_kinematics(l1: float, l2: float, x: Vec2, elbow: float = 1.0) -> Vec2:
    """Joint angles reaching ``x``; ``elbow`` = +1 picks q2 > 0. ValueError if out of reach."""
    r2 = x[0] ** 2 + x[1] ** 2
    c2 = (r2 - l1**2 - l2**2) / (2.0 * l1 * l2)
    if not -1.0 <= c2 <= 1.0:
        raise ValueError(f"point ({x[0]:.3f}, {x[1]:.3f}) m is out of the arm's reach")
    q2 = math.copysign(math.acos(c2), elbow)
    q1 = math.atan2(x[1], x[0]) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return (q1, q2)
