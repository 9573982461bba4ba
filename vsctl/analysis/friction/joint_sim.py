"""One joint of inertia J under LuGre friction (paper eq. 35): the pre-sliding fit's model."""

from __future__ import annotations

import numpy as np

from vsctl.analysis.friction.logdata import Array
from vsctl.jit import kernel
from vsctl.models.lugre import (
    LugreParams,
    bristle_step_at,
    exp_or_zero,
    friction_at,
    stribeck,
    stribeck_with_slope,
)

SENSITIVITIES = ("sigma0", "sigma1", "inertia")  # the columns of simulate_joint_sens's ∂x/∂θ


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


@kernel
def _simulate_sens(sigma0: float, sigma1: float, sigma2: float, fc: float, fs: float,
                   vs: float, inertia: float, tau: Array, h: float, substeps: int, z0: float,
                   dz0: float, v0: float, out: Array, dout: Array) -> None:
    """:func:`_simulate` (the same angle, bit for bit: the same expressions in the same order) and
    its forward sensitivities dout[k, i] = ∂x_k/∂θ_i, θ = (σ0, σ1, J), the scheme's own
    derivative (not the ODE's): each sub-step's v⁺, z⁺, x⁺ differentiated by the chain rule
    through eq. 35's F, the exact bristle update and g(v). ``dz0`` = ∂z0/∂σ0."""
    x = 0.0
    v = v0
    z = z0
    g, gv = stribeck_with_slope(fc, fs, vs, v)
    hj = h / inertia  # the derivatives use reciprocals (the angle itself does not)
    inv_s0 = 1.0 / sigma0
    xd0 = xd1 = xd2 = 0.0  # ∂x/∂(σ0, σ1, J)
    vd0 = vd1 = vd2 = 0.0  # ∂v/∂...
    zd0, zd1, zd2 = dz0, 0.0, 0.0  # ∂z/∂...
    for k in range(tau.size):
        out[k] = x
        dout[k, 0] = xd0
        dout[k, 1] = xd1
        dout[k, 2] = xd2
        u = tau[k]
        for _ in range(substeps):
            # F = σ0 z + σ1 (v − σ0 w) + σ2 v with w = |v| z / g(v)
            av = abs(v)
            sv = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
            ig = 1.0 / g
            w = av * z * ig
            wv = (sv * z - w * gv) * ig  # ∂w/∂v
            f = friction_at(sigma0, sigma1, sigma2, g, z, v)
            fv = sigma1 * (1.0 - sigma0 * wv) + sigma2  # ∂F/∂v
            fz = sigma0 - sigma1 * sigma0 * av * ig  # ∂F/∂z
            df0 = fv * vd0 + fz * zd0 + z - sigma1 * w
            df1 = fv * vd1 + fz * zd1 + v - sigma0 * w
            df2 = fv * vd2 + fz * zd2 + (u - f) / inertia  # ∂F/∂J, and J in (u − F)/J
            v += h * (u - f) / inertia
            vd0 -= hj * df0
            vd1 -= hj * df1
            vd2 -= hj * df2
            g, gv = stribeck_with_slope(fc, fs, vs, v)
            if v != 0.0:
                # z⁺ = zs + (z − zs)·E, zs = sign(v) g/σ0, E = exp(−h σ0 |v| / g): the
                # expressions of models.lugre.bristle_step_at, written out for E
                s = 1.0 if v > 0.0 else -1.0
                av = abs(v)
                ig = 1.0 / g
                zs = g / sigma0 if v > 0.0 else -g / sigma0
                e = exp_or_zero(-h * sigma0 * abs(v) / g)
                ev = -e * h * sigma0 * (s - av * gv * ig) * ig  # ∂E/∂v
                e0 = -e * h * av * ig  # ∂E/∂σ0 (explicit)
                zsv = s * gv * inv_s0  # ∂zs/∂v
                # ∂z⁺ = (1 − E)·∂zs + E·∂z + (z − zs)·∂E
                c = 1.0 - e
                d = z - zs
                zd0 = c * (zsv * vd0 - zs * inv_s0) + e * zd0 + d * (ev * vd0 + e0)
                zd1 = c * zsv * vd1 + e * zd1 + d * ev * vd1
                zd2 = c * zsv * vd2 + e * zd2 + d * ev * vd2
                z = zs + (z - zs) * e
            x += h * v
            xd0 += h * vd0
            xd1 += h * vd1
            xd2 += h * vd2


def simulate_joint_sens(p: LugreParams, inertia: float, tau: Array, dt: float, z0: float,
                        dz0: float = 0.0, substeps: int = 4, v0: float = 0.0
                        ) -> tuple[Array, Array]:
    """(x, ∂x/∂θ): :func:`simulate_joint`'s angle, the same numbers, and its derivatives (T, 3)
    by σ0, σ1 and J (:data:`SENSITIVITIES`) — the pre-sliding fit's analytic Jacobian, one
    simulation instead of one per parameter. ``dz0`` = ∂z0/∂σ0 of the start state (−z0/σ0 for
    a start deflection that holds a given torque)."""
    t = np.ascontiguousarray(tau, dtype=np.float64)
    out = np.empty(len(t))
    dout = np.empty((len(t), 3))
    _simulate_sens(float(p.sigma0), float(p.sigma1), float(p.sigma2), float(p.fc),
                   float(p.fs), float(p.vs), float(inertia), t, dt / substeps, int(substeps),
                   float(z0), float(dz0), float(v0), out, dout)
    return out, dout
