"""LuGre friction per joint (paper eq. 35), scalar kernels.

    F = σ0 z + σ1 ż + σ2 v,   ż = v − σ0 |v| z / g(v),   g(v) = Fc + (Fs − Fc)·exp(−(v/vs)²)

(g is the paper's α0 + α1 exp(−(q̇/q̇s)²) with Fc = α0, Fs = α0 + α1; it is *not* divided by
σ0.) The z update is exact for a velocity frozen over the step, so it is stable at any step
(``facts.md``: forward Euler needs h < 2g/(σ0|v|)).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from vsctl.config.schema import Friction


class LugreParams(NamedTuple):
    """LuGre parameters of one joint: N·m/rad, N·m·s/rad, N·m·s/rad, N·m, N·m, rad/s."""

    sigma0: float
    sigma1: float
    sigma2: float
    fc: float
    fs: float
    vs: float


def lugre_params_from_config(f: Friction) -> tuple[LugreParams, LugreParams]:
    return tuple(  # type: ignore[return-value]
        LugreParams(f.sigma0[j], f.sigma1[j], f.sigma2[j], f.fc[j], f.fs[j], f.vs[j])
        for j in range(2))


def stribeck_g(p: LugreParams, v: float) -> float:
    """g(v) = Fc + (Fs − Fc)·exp(−(v/vs)²), N·m."""
    r = v / p.vs
    return p.fc + (p.fs - p.fc) * math.exp(-r * r)


def z_rate(p: LugreParams, z: float, v: float) -> float:
    """ż = v − σ0 |v| z / g(v), rad/s."""
    return v - p.sigma0 * abs(v) * z / stribeck_g(p, v)


def friction_force(p: LugreParams, z: float, v: float) -> float:
    """F = σ0 z + σ1 ż + σ2 v, N·m."""
    return p.sigma0 * z + p.sigma1 * z_rate(p, z, v) + p.sigma2 * v


def step_z(p: LugreParams, z: float, v: float, h: float) -> float:
    """Advance the bristle state by ``h`` seconds with v frozen, exactly.

    ż = −λ (z − z_ss) with λ = σ0|v|/g(v) and z_ss = g(v)·sign(v)/σ0, so
    z⁺ = z_ss + (z − z_ss)·exp(−λ h); at v = 0, ż = 0.
    """
    if v == 0.0:
        return z
    g = stribeck_g(p, v)
    lam = p.sigma0 * abs(v) / g
    z_ss = math.copysign(g / p.sigma0, v)
    return z_ss + (z - z_ss) * math.exp(-lam * h)


def steady_state_friction(p: LugreParams, v: float) -> float:
    """The static map: F at constant velocity v, g(v)·sign(v) + σ2 v, N·m."""
    if v == 0.0:
        return 0.0
    return math.copysign(stribeck_g(p, v), v) + p.sigma2 * v


def passivity_warning(p: LugreParams, joint: int) -> str | None:
    """Barabanov & Ortega (2000): with constant σ1 the map v → F is passive iff
    σ2 > σ1 (Fs − Fc)/Fc. Returns a warning text when it is violated, else None."""
    bound = p.sigma1 * (p.fs - p.fc) / p.fc
    if p.sigma2 > bound:
        return None
    return (f"joint {joint}: LuGre parameters are not passive: σ2 = {p.sigma2:.4g} ≤ "
            f"σ1 (Fs − Fc)/Fc = {bound:.4g} N·m·s/rad (Barabanov & Ortega 2000)")
