"""The pre-sliding fit's joint simulator and its sensitivities, against the scheme written out.

The reference here is one joint of inertia J under eq. 35's friction F = σ0 z + σ1 ż + σ2 v,
ż = v − σ0|v|z/g(v), g(v) = Fc + (Fs − Fc)e^{−(v/vs)²}, stepped in plain Python as
:func:`simulate_joint` says it steps it: semi-implicit Euler per sub-step (v first, then the
bristles' exact update z⁺ = zs + (z − zs)e^{−hσ0|v|/g} for that v, then x), written from
the formulas, not from models.lugre. The sensitivities are checked against central differences
of that reference (the scheme's derivative, as documented), and ∂z0/∂σ0 through a start state
that depends on σ0. The torque starts at zero (the joint at rest, v exactly 0), then rises
through pre-sliding into sliding in both directions, so every branch of the step runs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsctl.analysis.friction.joint_sim import (
    SENSITIVITIES,
    simulate_joint,
    simulate_joint_sens,
)
from vsctl.models.lugre import LugreParams

P = LugreParams(sigma0=900.0, sigma1=1.5, sigma2=0.2, fc=0.3, fs=0.45, vs=0.05)
J = 0.012
DT = 1e-3


def torque() -> np.ndarray:
    """Zero for 20 ticks, a ramp to 0.6 N·m (past breakaway), held, then down to −0.6."""
    return np.r_[np.zeros(20), np.linspace(0.0, 0.6, 150), np.full(60, 0.6),
                 np.linspace(0.6, -0.6, 200), np.full(60, -0.6)]


def reference(p: LugreParams, inertia: float, tau: np.ndarray, dt: float, z0: float,
              substeps: int = 4, v0: float = 0.0) -> np.ndarray:
    h = dt / substeps

    def g(v: float) -> float:
        return p.fc + (p.fs - p.fc) * math.exp(-((v / p.vs) ** 2))

    x, v, z = 0.0, v0, z0
    out = []
    for u in tau:
        out.append(x)
        for _ in range(substeps):
            zdot = v - p.sigma0 * abs(v) * z / g(v)
            f = p.sigma0 * z + p.sigma1 * zdot + p.sigma2 * v
            v = v + h * (u - f) / inertia
            if v != 0.0:
                zs = math.copysign(g(v) / p.sigma0, v)
                z = zs + (z - zs) * math.exp(-h * p.sigma0 * abs(v) / g(v))
            x = x + h * v
    return np.array(out)


@pytest.mark.parametrize(("z0", "substeps", "v0"), [(0.0, 4, 0.0), (2e-4, 3, 0.0),
                                                    (-1e-4, 1, 0.02), (0.0, 6, -0.03)])
def test_the_angle_is_the_scheme_written_out(z0, substeps, v0):
    tau = torque()
    got = simulate_joint(P, J, tau, DT, z0, substeps, v0)
    want = reference(P, J, tau, DT, z0, substeps, v0)
    assert got.shape == tau.shape
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-13)
    assert np.ptp(want) > 0.05  # it slid (well past the 3.3e-4 rad of the bristles' reach)


def test_at_rest_under_no_torque_nothing_moves():
    x = simulate_joint(P, J, np.zeros(30), DT, 0.0)
    assert not x.any()


def test_the_defaults_are_four_substeps_from_rest():
    tau = torque()
    np.testing.assert_array_equal(simulate_joint(P, J, tau, DT, 1e-4),
                                  simulate_joint(P, J, tau, DT, 1e-4, 4, 0.0))
    assert not np.array_equal(simulate_joint(P, J, tau, DT, 1e-4),
                              simulate_joint(P, J, tau, DT, 1e-4, 3, 0.0))


@pytest.mark.parametrize(("z0", "substeps", "v0"), [(0.0, 4, 0.0), (2e-4, 3, 0.01),
                                                    (-1e-4, 2, -0.02)])
def test_the_sensitive_simulation_gives_the_same_angle_bit_for_bit(z0, substeps, v0):
    tau = torque()
    x, dx = simulate_joint_sens(P, J, tau, DT, z0, 0.0, substeps, v0)
    np.testing.assert_array_equal(x, simulate_joint(P, J, tau, DT, z0, substeps, v0))
    assert dx.shape == (len(tau), 3)


def central(f, h: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    return (f(h) - f(-h)) / (2 * h)


@pytest.mark.parametrize(("z0", "v0", "substeps"), [(0.0, 0.0, 4), (1.5e-4, 0.01, 3),
                                                    (-2e-4, -0.015, 2)])
def test_the_sensitivities_are_central_differences_of_the_written_out_scheme(z0, v0, substeps):
    tau = torque()
    # the start deflection holds a fixed torque T0 = σ0·z0: z0 = T0/σ0, ∂z0/∂σ0 = −z0/σ0
    t0 = P.sigma0 * z0
    _, dx = simulate_joint_sens(P, J, tau, DT, z0, -z0 / P.sigma0, substeps, v0)
    assert SENSITIVITIES == ("sigma0", "sigma1", "inertia")

    def by_sigma0(e: float) -> np.ndarray:
        s0 = P.sigma0 * (1 + e)
        p = LugreParams(s0, P.sigma1, P.sigma2, P.fc, P.fs, P.vs)
        return reference(p, J, tau, DT, t0 / s0, substeps, v0)

    def by_sigma1(e: float) -> np.ndarray:
        p = LugreParams(P.sigma0, P.sigma1 * (1 + e), P.sigma2, P.fc, P.fs, P.vs)
        return reference(p, J, tau, DT, z0, substeps, v0)

    def by_inertia(e: float) -> np.ndarray:
        return reference(P, J * (1 + e), tau, DT, z0, substeps, v0)

    for col, (f, scale) in enumerate(((by_sigma0, P.sigma0), (by_sigma1, P.sigma1),
                                      (by_inertia, J))):
        fd = central(f, 1e-6) / scale
        err = np.abs(dx[:, col] - fd)
        assert err.max() <= 2e-6 * np.abs(fd).max() + 1e-12, (SENSITIVITIES[col], err.max())
        assert np.abs(fd).max() > 0


def test_without_dz0_the_start_state_is_held_fixed():
    tau = torque()
    z0 = 1.5e-4
    _, dx = simulate_joint_sens(P, J, tau, DT, z0)

    def f(e: float) -> np.ndarray:
        p = LugreParams(P.sigma0 * (1 + e), P.sigma1, P.sigma2, P.fc, P.fs, P.vs)
        return reference(p, J, tau, DT, z0)

    fd = central(f, 1e-6) / P.sigma0
    assert np.abs(dx[:, 0] - fd).max() <= 2e-6 * np.abs(fd).max()


def test_held_at_rest_by_a_balanced_torque_the_bristles_stay_and_the_angle_is_the_same():
    """u = σ0·z0 exactly: F = u and v stays exactly 0 with the bristles deflected. At v = 0
    the bristles do not move (their update is skipped, not run with E = 1, which rounds z);
    the sensitive simulation's angle stays simulate_joint's, bit for bit, through the hold
    and the ramp after it."""
    tau = np.r_[np.full(40, 0.0), np.linspace(0.0, 0.6, 100)]
    for z0 in (1.5e-4, -2.7e-4, 3.1e-4, 1e-5):
        tau[:40] = P.sigma0 * z0
        tau[40:] = np.linspace(P.sigma0 * z0, 0.6, 100)
        x, _ = simulate_joint_sens(P, J, tau, DT, z0, -z0 / P.sigma0)
        assert not x[:41].any()  # at rest, exactly
        np.testing.assert_array_equal(x, simulate_joint(P, J, tau, DT, z0))
        np.testing.assert_array_equal(x, simulate_joint_sens(P, J, tau, DT, z0)[0])
