"""LuGre friction per joint (paper eq. 35): the one implementation of the Stribeck map and the
bristle update, used by the model, the simulated plant and the friction identification.

    F = σ0 z + σ1 ż + σ2 v,   ż = v − σ0 |v| z / g(v),   g(v) = Fc + (Fs − Fc)·exp(−(v/vs)²)

(g is the paper's α0 + α1 exp(−(q̇/q̇s)²) with Fc = α0, Fs = α0 + α1; it is *not* divided by
σ0.) The z update is exact for a velocity frozen over the step, so it is stable at any step
(``facts.md``: forward Euler needs h < 2g/(σ0|v|)).

The kernels take flat float arguments so that compiled loops call them directly; the
``*_array`` forms apply the same kernel element by element to numpy arrays of any shape (numpy's
own ``exp`` differs from the C library's in the last bit for some arguments); the
:class:`LugreParams` functions wrap them for scalar code.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vsctl.jit import kernel

Array = NDArray[np.float64]


# Below this, exp(x) is +0.0 in IEEE double: the C library's underflow path, several times
# slower than a normal exp, is skipped for the same result (|v| ≫ vs in eq. 35 all the time).
EXP_ZERO_BELOW = -745.2


@kernel
def exp_or_zero(x: float) -> float:
    """math.exp(x), bit for bit, without calling it where the result underflows to 0."""
    return 0.0 if x < EXP_ZERO_BELOW else math.exp(x)


@kernel
def stribeck(fc: float, fs: float, vs: float, v: float) -> float:
    """g(v) = Fc + (Fs − Fc)·exp(−(v/vs)²), N·m (eq. 35's α0 + α1 exp(−(q̇/q̇s)²))."""
    r = v / vs
    return fc + (fs - fc) * exp_or_zero(-r * r)


@kernel
def stribeck_with_slope(fc: float, fs: float, vs: float, v: float) -> tuple[float, float]:
    """(g(v), dg/dv) from one exponential: :func:`stribeck`'s g bit for bit, and its slope
    −2 (Fs − Fc)·(v/vs²)·exp(−(v/vs)²), N·m·s/rad (for sensitivities)."""
    r = v / vs
    e = exp_or_zero(-r * r)
    return fc + (fs - fc) * e, -2.0 * (fs - fc) * (r / vs) * e


@kernel
def z_rate_at(sigma0: float, g: float, z: float, v: float) -> float:
    """ż = v − σ0 |v| z / g, rad/s (eq. 35), with g = g(v) already computed."""
    return v - sigma0 * abs(v) * z / g


@kernel
def friction_at(sigma0: float, sigma1: float, sigma2: float, g: float, z: float,
                v: float) -> float:
    """:func:`friction` with g = g(v) already computed (a loop that needs g(v) twice at one
    velocity computes it once), N·m."""
    return sigma0 * z + sigma1 * z_rate_at(sigma0, g, z, v) + sigma2 * v


@kernel
def friction(sigma0: float, sigma1: float, sigma2: float, fc: float, fs: float, vs: float,
             z: float, v: float) -> float:
    """F = σ0 z + σ1 ż + σ2 v, N·m (eq. 35), at bristle deflection z (rad) and velocity v."""
    return friction_at(sigma0, sigma1, sigma2, stribeck(fc, fs, vs, v), z, v)


@kernel
def bristle_step_at(sigma0: float, g: float, z: float, v: float, h: float) -> float:
    """:func:`bristle_step` with g = g(v) already computed, rad."""
    if v == 0.0:
        return z
    zs = g / sigma0 if v > 0.0 else -g / sigma0
    return zs + (z - zs) * exp_or_zero(-h * sigma0 * abs(v) / g)


@kernel
def bristle_step(sigma0: float, fc: float, fs: float, vs: float, z: float, v: float,
                 h: float) -> float:
    """The bristle state ``h`` seconds on with v frozen, exactly (rad).

    ż = −λ (z − z_ss) with λ = σ0|v|/g(v) and z_ss = g(v)·sign(v)/σ0, so
    z⁺ = z_ss + (z − z_ss)·exp(−h σ0 |v| / g); at v = 0, ż = 0 and z stays.
    """
    if v == 0.0:
        return z
    return bristle_step_at(sigma0, stribeck(fc, fs, vs, v), z, v, h)


@kernel
def steady_friction(sigma2: float, fc: float, fs: float, vs: float, v: float) -> float:
    """The static map: F at constant velocity v, g(v)·sign(v) + σ2 v, N·m (0 at rest)."""
    if v == 0.0:
        return 0.0
    g = stribeck(fc, fs, vs, v)
    return (g if v > 0.0 else -g) + sigma2 * v


@kernel
def _stribeck_flat(fc: float, fs: float, vs: float, v: Array, out: Array) -> None:
    for i in range(v.size):
        out[i] = stribeck(fc, fs, vs, v[i])


@kernel
def _steady_flat(sigma2: float, fc: float, fs: float, vs: float, v: Array, out: Array) -> None:
    for i in range(v.size):
        out[i] = steady_friction(sigma2, fc, fs, vs, v[i])


def _flat(v: ArrayLike) -> tuple[Array, Array, tuple[int, ...]]:
    a = np.asarray(v, dtype=np.float64)
    flat = np.ascontiguousarray(a).reshape(-1)
    return flat, np.empty_like(flat), a.shape


def stribeck_array(fc: float, fs: float, vs: float, v: ArrayLike) -> Array:
    """:func:`stribeck` at every element of ``v`` (any shape), N·m."""
    flat, out, shape = _flat(v)
    _stribeck_flat(float(fc), float(fs), float(vs), flat, out)
    return out.reshape(shape)


def steady_friction_array(sigma2: float, fc: float, fs: float, vs: float, v: ArrayLike
                          ) -> Array:
    """:func:`steady_friction` at every element of ``v`` (any shape), N·m."""
    flat, out, shape = _flat(v)
    _steady_flat(float(sigma2), float(fc), float(fs), float(vs), flat, out)
    return out.reshape(shape)


class LugreParams(NamedTuple):
    """LuGre parameters of one joint: N·m/rad, N·m·s/rad, N·m·s/rad, N·m, N·m, rad/s."""

    sigma0: float
    sigma1: float
    sigma2: float
    fc: float
    fs: float
    vs: float


def stribeck_g(p: LugreParams, v: float) -> float:
    """g(v) of :func:`stribeck` for one joint's parameters, N·m."""
    return float(stribeck(p.fc, p.fs, p.vs, v))


def friction_force(p: LugreParams, z: float, v: float) -> float:
    """F of :func:`friction` for one joint's parameters, N·m."""
    return float(friction(p.sigma0, p.sigma1, p.sigma2, p.fc, p.fs, p.vs, z, v))


def step_z(p: LugreParams, z: float, v: float, h: float) -> float:
    """:func:`bristle_step` for one joint's parameters, rad."""
    return float(bristle_step(p.sigma0, p.fc, p.fs, p.vs, z, v, h))


def passivity_warning(p: LugreParams, joint: int) -> str | None:
    """Barabanov & Ortega (2000): with constant σ1 the map v → F is passive iff
    σ2 > σ1 (Fs − Fc)/Fc. Returns a warning text when it is violated, else None."""
    bound = p.sigma1 * (p.fs - p.fc) / p.fc
    if p.sigma2 > bound:
        return None
    return (f"joint {joint}: LuGre parameters are not passive: σ2 = {p.sigma2:.4g} ≤ "
            f"σ1 (Fs − Fc)/Fc = {bound:.4g} N·m·s/rad (Barabanov & Ortega 2000)")
