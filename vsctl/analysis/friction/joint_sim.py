"""One joint of inertia J under LuGre friction (paper eq. 35): the pre-sliding fit's model."""

from __future__ import annotations

import numpy as np

from vsctl.analysis.friction.logdata import Array
from vsctl.jit import kernel
from vsctl.models.lugre import LugreParams, bristle_step_at, friction_at, stribeck


@kernel
def _simulate(sigma0: float, sigma1: float, sigma2: float, fc: float, fs: float, vs: float,
              inertia: float, tau: Array, h: float, substeps: int, z0: float, v0: float,
              out: Array) -> None:
    x = 0.0
    v = v0
    z = z0
    g = stribeck(fc, fs, vs, v)  # g(v) at the current v: friction's now, the bristles' next
    for k in range(tau.size):
        out[k] = x
        u = tau[k]
        for _ in range(substeps):
            v += h * (u - friction_at(sigma0, sigma1, sigma2, g, z, v)) / inertia
            g = stribeck(fc, fs, vs, v)
            z = bristle_step_at(sigma0, g, z, v, h)
            x += h * v


def simulate_joint(p: LugreParams, inertia: float, tau: Array, dt: float, z0: float,
                   substeps: int = 4, v0: float = 0.0) -> Array:
    """The angle (rad, from 0) of one joint of inertia J (kg·m²) under LuGre friction, driven
    by a torque (N·m) held over each tick of ``dt`` s; bristle state from z0, velocity from v0.
    Semi-implicit Euler with the exact bristle update for the velocity frozen over a sub-step,
    as the simulated rig's plant: a compiled loop over models.lugre's ``friction`` and
    ``bristle_step`` (g(v) computed once per sub-step: the friction of one sub-step and the
    bristle update of the one before share their velocity)."""
    t = np.ascontiguousarray(tau, dtype=np.float64)
    out = np.empty(len(t))
    _simulate(float(p.sigma0), float(p.sigma1), float(p.sigma2), float(p.fc), float(p.fs),
              float(p.vs), float(inertia), t, dt / substeps, int(substeps), float(z0),
              float(v0), out)
    return out
