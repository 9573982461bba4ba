"""One joint of inertia J under LuGre friction (paper eq. 35): the pre-sliding fit's model."""

from __future__ import annotations

import math

import numpy as np

from vsctl.analysis.friction.logdata import Array
from vsctl.models.lugre import LugreParams


def simulate_joint(p: LugreParams, inertia: float, tau: Array, dt: float, z0: float,
                   substeps: int = 4, v0: float = 0.0) -> Array:
    """The angle (from 0) of one joint of inertia J under LuGre friction, driven by a torque
    held over each tick; bristle state from z0, velocity from v0. Semi-implicit Euler, exact
    bristle update with the velocity frozen over a sub-step (as the simulated rig's plant):
    models.lugre's ``friction_force`` and ``step_z`` fused into one loop, the pre-sliding fit's
    hot path, and tested against them."""
    h = dt / substeps
    s0, s1, s2, fc, fs, vs = p.sigma0, p.sigma1, p.sigma2, p.fc, p.fs, p.vs
    x = 0.0
    v = v0
    z = z0
    out = np.empty(len(tau))
    exp = math.exp
    for k, u in enumerate(tau.tolist()):
        out[k] = x
        for _ in range(substeps):
            r = v / vs
            g = fc + (fs - fc) * exp(-r * r)
            zdot = v - s0 * abs(v) * z / g
            v += h * (u - s0 * z - s1 * zdot - s2 * v) / inertia
            if v != 0.0:
                g = fc + (fs - fc) * exp(-(v / vs) ** 2)
                z_ss = g / s0 if v > 0 else -g / s0
                z = z_ss + (z - z_ss) * exp(-s0 * abs(v) / g * h)
            x += h * v
    return out
