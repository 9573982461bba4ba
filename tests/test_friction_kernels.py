"""The pieces of friction identification that correct plateau means and fit pre-sliding."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsctl.analysis.friction.joint_sim import simulate_joint, simulate_joint_sens
from vsctl.analysis.friction.logdata import JointData
from vsctl.analysis.friction.plateaus import last_below, trapezoid
from vsctl.analysis.friction.static_fit import Transient, static_jacobian, static_model
from vsctl.models.lugre import LugreParams, friction_force, step_z


@given(st.floats(2.0, 15.0), st.floats(0.0, 60.0), st.floats(20.0, 400.0))
@settings(max_examples=40, deadline=None)
def test_the_bristle_deficit_matches_the_relaxation_it_models(xc, start, length):
    """Mean of z/z∞ over [S, S+L] after a reversal from −z∞, against a direct sum of
    z(x) = z∞(1 − 2e^{−x/xc})."""
    sigma0, g = 1.0, xc  # xc = g/σ0
    x = np.linspace(start, start + length, 200001)
    direct = 1.0 - float(np.mean(1.0 - 2.0 * np.exp(-x / xc)))
    model = Transient(sigma0, np.array([start]), np.array([length])).deficit(np.array([g]))
    assert math.isclose(float(model[0]), direct, rel_tol=1e-3, abs_tol=1e-7)


def test_no_reversal_leaves_no_deficit():
    t = Transient(50.0, np.array([math.inf]), np.array([0.05]))
    assert t.deficit(np.array([0.3]))[0] == 0.0


@given(st.integers(60, 600), st.integers(5, 29), st.integers(0, 2**31 - 1))
@settings(max_examples=30, deadline=None)
def test_the_trapezoid_turns_the_end_velocities_into_the_weighted_acceleration(n, edge, seed):
    """Σ w·a·dt over the stretch equals the difference of the end-window velocity means, so a
    torque mean weighted by w holds exactly J times that mean acceleration."""
    rng = np.random.default_rng(seed)
    dt = 1e-3
    a = rng.normal(0.0, 1.0, n)  # acceleration over each tick, held
    v = np.concatenate([[0.0], np.cumsum(a) * dt])  # velocity at the tick boundaries
    w = trapezoid(n, edge)

    def mean(u: np.ndarray) -> float:  # trapezoidal mean over `edge` ticks
        return float((0.5 * u[0] + u[1:-1].sum() + 0.5 * u[-1]) / edge)

    lhs = float(np.sum(w * a) * dt)
    rhs = mean(v[n - edge:]) - mean(v[:edge + 1])
    assert math.isclose(lhs, rhs, rel_tol=1e-9, abs_tol=1e-12)
    assert np.all(w > 0) and np.all(w <= 1)


def test_the_joint_simulator_holds_the_pre_sliding_deflection():
    """A slow ramp to 0.6·Fs and hold, well damped: the angle settles on the quasi-static
    loading branch x = −(Fs/σ0)·ln(1 − τ/Fs); lightly damped, it rings at √(σ0/J) when the
    torque steps (and ratchets beyond that branch)."""
    p = LugreParams(sigma0=80.0, sigma1=20.0, sigma2=0.2, fc=0.3, fs=0.45, vs=0.05)
    dt = 1e-3
    tau = np.concatenate([np.linspace(0.0, 0.27, 4000), np.full(2000, 0.27)])
    x = simulate_joint(p, 0.5, tau, dt, z0=0.0)
    expected = -(p.fs / p.sigma0) * math.log(1.0 - 0.27 / p.fs)
    assert math.isclose(float(x[-1]), expected, rel_tol=0.02)
    # a small torque step (τ ≪ Fs: the branch's stiffness is σ0) excites the bristle spring
    p_light = p._replace(sigma1=0.05)
    step = np.concatenate([np.zeros(100), np.full(4000, 0.002)])
    y = simulate_joint(p_light, 0.5, step, dt, z0=0.0)[100:] - 0.002 / p.sigma0
    crossings = np.nonzero(np.diff(np.sign(y[:3000])))[0]
    period = 2.0 * float(np.mean(np.diff(crossings))) * dt
    assert math.isclose(period, 2 * math.pi / math.sqrt(p.sigma0 / 0.5), rel_tol=0.02)


def test_the_joint_simulator_is_the_lugre_kernels_fused():
    """simulate_joint inlines models.lugre for speed (the pre-sliding fit's hot loop); stepped
    with the kernels themselves it gives the same angle."""
    p = LugreParams(sigma0=60.0, sigma1=0.3, sigma2=0.1, fc=0.15, fs=0.22, vs=0.05)
    dt, n, inertia = 1e-3, 2, 0.05
    tau = 0.18 * np.sin(np.linspace(0.0, 4 * math.pi, 3000))
    fused = simulate_joint(p, inertia, tau, dt, z0=0.001, substeps=n, v0=0.01)
    h = dt / n
    x, v, z = 0.0, 0.01, 0.001
    ref = np.empty(len(tau))
    for k, u in enumerate(tau):
        ref[k] = x
        for _ in range(n):
            v += h * (u - friction_force(p, z, v)) / inertia
            z = step_z(p, z, v, h)
            x += h * v
    assert np.array_equal(fused, ref)  # bit for bit


@pytest.mark.parametrize("peak", [0.15, 0.3])  # stuck throughout; slipping past Fs = 0.22
def test_the_joint_simulator_s_sensitivities_are_its_own_derivatives(peak):
    """simulate_joint_sens gives simulate_joint's angle bit for bit, and ∂x/∂(σ0, σ1, J) equal
    to central differences of simulate_joint (the start deflection z0 = τ_hold/σ0 moving with
    σ0), within the differences' own error."""
    p = LugreParams(sigma0=60.0, sigma1=0.3, sigma2=0.1, fc=0.15, fs=0.22, vs=0.05)
    rng = np.random.default_rng(4)
    n, dt, inertia, hold = 3000, 1e-3, 0.05, 0.02
    tau = peak * np.sin(np.linspace(0.0, 3 * math.pi, n)) ** 2 + rng.normal(0.0, 0.002, n)

    def angle(s0: float, s1: float, j: float) -> np.ndarray:
        return simulate_joint(p._replace(sigma0=s0, sigma1=s1), j, tau, dt, hold / s0,
                              substeps=2, v0=0.001)

    x, dx = simulate_joint_sens(p, inertia, tau, dt, hold / p.sigma0, -hold / p.sigma0**2,
                                substeps=2, v0=0.001)
    assert np.array_equal(x, angle(p.sigma0, p.sigma1, inertia))
    theta = np.array([p.sigma0, p.sigma1, inertia])
    for i in range(3):
        step = 1e-6 * theta[i]
        up, down = theta.copy(), theta.copy()
        up[i] += step
        down[i] -= step
        fd = (angle(*up) - angle(*down)) / (2 * step)
        assert np.max(np.abs(dx[:, i] - fd)) <= 1e-5 * np.max(np.abs(fd)), i


@pytest.mark.parametrize("with_transient", [False, True])
def test_the_static_map_s_jacobian_is_its_derivative(with_transient):
    """static_jacobian against central differences of static_model at plateaus of both signs
    from the Stribeck region to fast sliding, with the bristle transient after reversals (one
    plateau without a reversal before it)."""
    rng = np.random.default_rng(11)
    v = np.concatenate([s * np.geomspace(0.01, 1.0, 9) for s in (1.0, -1.0)])
    a = rng.normal(0.0, 0.01, len(v))
    transient = None
    if with_transient:
        start = rng.uniform(0.0, 0.02, len(v))
        start[3] = math.inf
        transient = Transient(80.0, start, rng.uniform(0.005, 0.05, len(v)))
    x = np.array([0.3, 0.45, 0.05, 0.2, 0.4, 0.003])
    jac = static_jacobian(x, v, a, transient)
    for i in range(6):
        step = 1e-6 * max(abs(x[i]), 1e-3)
        up, down = x.copy(), x.copy()
        up[i] += step
        down[i] -= step
        fd = (static_model(up, v, a, transient) - static_model(down, v, a, transient)) / (
            2 * step)
        assert np.allclose(jac[:, i], fd, rtol=1e-6, atol=1e-9), i


def _joint_data(t: np.ndarray) -> JointData:
    zeros = np.zeros((len(t), 2))
    return JointData(t, zeros, zeros, zeros, zeros.astype(bool), 1e-3, 1000.0, "test", None)  # type: ignore[arg-type]


@given(st.integers(0, 2**31 - 1), st.booleans(), st.booleans())
@settings(max_examples=60, deadline=None)
def test_a_window_s_ticks_are_the_ones_its_mask_selects(seed, closed, shuffled):
    """JointData.ticks (bisection on sorted times) gives np.nonzero of t0 ≤ t ≤ t1 (or < t1),
    repeated times, windows past either end and unsorted times included."""
    rng = np.random.default_rng(seed)
    t = np.round(np.sort(rng.uniform(0.0, 10.0, int(rng.integers(0, 300)))), 2)
    if shuffled:
        rng.shuffle(t)
    d = _joint_data(t)
    for _ in range(10):
        t0, t1 = np.sort(np.round(rng.uniform(-1.0, 11.0, 2), 2))
        upper = t <= t1 if closed else t < t1
        assert np.array_equal(d.ticks(float(t0), float(t1), closed),
                              np.nonzero((t >= t0) & upper)[0])


@given(st.integers(0, 2**31 - 1), st.floats(-0.9, 0.9), st.sampled_from([1.0, -1.0]))
@settings(max_examples=60, deadline=None)
def test_the_last_turning_point_search_finds_the_mask_s_last_index(seed, limit, sign):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.0, 1.0, int(rng.integers(0, 20000)))
    k = int(rng.integers(0, len(x) + 1))
    hits = np.nonzero(x[:k] * sign < limit)[0]
    expected = int(hits[-1]) if len(hits) else None
    assert last_below(x, sign, limit, k, block=int(rng.integers(1, 5000))) == expected
