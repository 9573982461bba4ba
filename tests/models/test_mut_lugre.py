"""LuGre kernels at the points cosmic-ray's surviving mutants showed untested (docs/testing.md,
"Mutation testing"): the underflow shortcut of exp, the Stribeck slope, the passivity bound's
edge."""

from __future__ import annotations

import math

import pytest

from vsctl.models.lugre import (
    EXP_ZERO_BELOW,
    LugreParams,
    bristle_step,
    bristle_step_at,
    exp_or_zero,
    passivity_warning,
    stribeck,
    stribeck_with_slope,
)


@pytest.mark.parametrize("x", [0.0, -1.0, -700.0, -744.0, -744.4, -745.0, -745.1, -745.13,
                               -745.2, -745.3, -746.0, -800.0])
def test_exp_or_zero_is_the_c_library_exp_bit_for_bit_around_the_underflow(x: float) -> None:
    # exp(−745.0) is the smallest subnormal, 2^−1074: the shortcut must not start above it
    assert exp_or_zero(x) == math.exp(x)
    assert math.copysign(1.0, exp_or_zero(x)) == 1.0


def test_the_shortcut_starts_where_exp_is_already_zero() -> None:
    assert math.exp(-745.0) == 2.0 ** -1074
    assert math.exp(EXP_ZERO_BELOW) == 0.0
    assert exp_or_zero(-745.0) == 2.0 ** -1074


# A joint with Fs ≠ Fc ≠ vs so that a swapped or dropped factor shows (Wang 2016's motor)
FC, FS, VS = 6.975, 8.558, 0.0611


@pytest.mark.parametrize("v", [0.0, 0.01, -0.02, 0.0611, -0.09, 0.1222, 0.3, -2.0])
def test_the_stribeck_slope_is_the_derivative_of_g(v: float) -> None:
    g, slope = stribeck_with_slope(FC, FS, VS, v)
    assert g == stribeck(FC, FS, VS, v)  # the same exponential, bit for bit
    # d/dv [Fc + (Fs − Fc) e^{−(v/vs)²}] = −2 v (Fs − Fc) e^{−(v/vs)²} / vs², written out
    expected = -2.0 * v * (FS - FC) * math.exp(-((v / VS) ** 2)) / VS**2
    assert math.isclose(slope, expected, rel_tol=1e-12, abs_tol=1e-300)
    # and against g itself by a central difference, an independent check of the formula
    h = 1e-7
    numeric = (stribeck(FC, FS, VS, v + h) - stribeck(FC, FS, VS, v - h)) / (2 * h)
    assert math.isclose(slope, numeric, rel_tol=1e-5, abs_tol=1e-6)


def test_the_stribeck_slope_at_a_worked_point() -> None:
    """At v = vs: −2·1.583·e^{−1}/0.0611 = −19.0622964116004 N·m·s/rad (bc -l)."""
    _, slope = stribeck_with_slope(FC, FS, VS, VS)
    assert math.isclose(slope, -2.0 * 1.583 * math.exp(-1.0) / 0.0611, rel_tol=1e-13)
    assert math.isclose(slope, -19.0622964116004, rel_tol=1e-13)


def test_the_passivity_bound_is_strict_at_its_edge() -> None:
    """σ2 > σ1 (Fs − Fc)/Fc is passive; equality is not (Barabanov & Ortega 2000). With
    σ1 = 0.5, Fs = 0.75, Fc = 0.5 the bound is 0.25 exactly."""
    at_edge = LugreParams(100.0, 0.5, 0.25, 0.5, 0.75, 0.02)
    warning = passivity_warning(at_edge, 2)
    assert warning == ("joint 2: LuGre parameters are not passive: σ2 = 0.25 ≤ σ1 (Fs − Fc)/Fc "
                       "= 0.25 N·m·s/rad (Barabanov & Ortega 2000)")
    assert passivity_warning(at_edge._replace(sigma2=0.2500001), 2) is None
    # the bound scales with σ1 and (Fs − Fc)/Fc, not with either alone
    assert passivity_warning(at_edge._replace(sigma2=0.3, sigma1=0.7), 1) is not None  # 0.35
    assert passivity_warning(at_edge._replace(sigma2=0.3, fs=0.85), 1) is not None  # 0.35
    assert passivity_warning(at_edge._replace(sigma2=0.3, fc=0.45, fs=0.75), 1) is not None


@pytest.mark.parametrize("v", [1.0, -1.0, 0.5, -2.0])
def test_the_bristle_update_with_g_given_relaxes_at_any_nonzero_speed(v: float) -> None:
    """z⁺ = z_ss + (z − z_ss) e^{−h σ0 |v| / g}, z_ss = sign(v) g/σ0 (eq. 35, v frozen)."""
    sigma0, z, h = 260.0, 2.0e-4, 1.0e-3
    g = stribeck(FC, FS, VS, v)
    z_ss = math.copysign(g / sigma0, v)
    expected = z_ss + (z - z_ss) * math.exp(-h * sigma0 * abs(v) / g)
    assert math.isclose(bristle_step_at(sigma0, g, z, v, h), expected, rel_tol=1e-13)
    assert math.isclose(bristle_step(sigma0, FC, FS, VS, z, v, h), expected, rel_tol=1e-13)
    assert bristle_step_at(sigma0, g, z, 0.0, h) == z  # at rest z stays, bit for bit
