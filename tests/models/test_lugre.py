import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsctl.models.lugre import (
    LugreParams,
    bristle_step,
    friction,
    friction_force,
    passivity_warning,
    steady_friction,
    steady_friction_array,
    step_z,
    stribeck,
    stribeck_array,
    stribeck_g,
    z_rate_at,
)

params = st.builds(
    lambda s0, s1, s2, fc, dfs, vs: LugreParams(s0, s1, s2, fc, fc + dfs, vs),
    st.floats(10, 1e5), st.floats(0, 50), st.floats(0, 2), st.floats(0.01, 5),
    st.floats(0, 3), st.floats(1e-3, 0.5))
velocity = st.floats(-5, 5).filter(lambda v: abs(v) > 1e-4)

# Published parameter sets (shared/reference/facts.md)
WANG_2016 = LugreParams(2750, 45.2, 1.819, 6.975, 8.558, 0.0611)  # direct-drive torque motor
OLSSON_1998 = LugreParams(260, 0.6, 0.0176, 0.28, 0.33, 0.01)  # DC servo
CANUDAS_1995 = LugreParams(1e5, 316, 0.4, 1.0, 1.5, 0.001)  # classic simulation set


@pytest.mark.parametrize(("v", "expected"), [
    # g(v) = Fc + (Fs − Fc) e^{−(v/vs)²} of the direct-drive motor, worked out with bc -l
    (0.0, 8.558),
    (0.0611, 7.55735315537439),  # 6.975 + 1.583 e^{−1}
    (-0.0611, 7.55735315537439),
    (0.03055, 8.20784163960203),  # e^{−1/4}: an exponent |v/vs| would give e^{−1/2}
    (0.1222, 7.00399365636087),  # e^{−4}: |v/vs| would give e^{−2}
    (10.0, 6.975),  # far above vs only Coulomb friction is left
])
def test_the_stribeck_map_at_known_points_of_a_published_set(v, expected):
    p = WANG_2016
    assert math.isclose(stribeck(p.fc, p.fs, p.vs, v), expected, rel_tol=1e-13)


def test_the_static_map_adds_viscous_friction_with_the_sign_of_velocity():
    p = WANG_2016
    # g(2 vs) + σ2·2 vs = 7.00399365636087 + 1.819 · 0.1222
    assert math.isclose(steady_friction(p.sigma2, p.fc, p.fs, p.vs, 0.1222),
                        7.22627545636087, rel_tol=1e-13)
    assert math.isclose(steady_friction(p.sigma2, p.fc, p.fs, p.vs, -0.1222),
                        -7.22627545636087, rel_tol=1e-13)
    assert steady_friction(p.sigma2, p.fc, p.fs, p.vs, 0.0) == 0.0


def test_undeflected_bristles_give_the_damping_terms_only():
    """At z = 0, ż = v, so F = (σ1 + σ2) v: 316.4 · 1e-3 for the classic simulation set."""
    p = CANUDAS_1995
    assert math.isclose(friction(*p, 0.0, 1e-3), 0.3164, rel_tol=1e-13)
    assert z_rate_at(p.sigma0, stribeck(p.fc, p.fs, p.vs, 1e-3), 0.0, 1e-3) == 1e-3


def test_bristles_at_their_steady_deflection_do_not_move():
    p = OLSSON_1998
    v = 0.004
    g = stribeck(p.fc, p.fs, p.vs, v)
    assert math.isclose(z_rate_at(p.sigma0, g, g / p.sigma0, v), 0.0, abs_tol=1e-18)


def test_the_bristle_update_relaxes_exponentially_towards_the_steady_deflection():
    """From z = 0 at v = vs, after one time constant g/(σ0 v) the deflection is (1 − 1/e) of
    z_ss = g/σ0; DC servo set: g = 0.28 + 0.05/e = 0.298393972058572, so z = 7.25465247572068e-4."""
    p = OLSSON_1998
    g = 0.298393972058572
    z = bristle_step(p.sigma0, p.fc, p.fs, p.vs, 0.0, p.vs, g / (p.sigma0 * p.vs))
    assert math.isclose(z, 7.25465247572068e-4, rel_tol=1e-12)
    z = bristle_step(p.sigma0, p.fc, p.fs, p.vs, 0.0, -p.vs, g / (p.sigma0 * p.vs))
    assert math.isclose(z, -7.25465247572068e-4, rel_tol=1e-12)
    assert bristle_step(p.sigma0, p.fc, p.fs, p.vs, 1e-3, 0.0, 10.0) == 1e-3  # at rest z stays


def test_the_array_forms_are_the_scalar_kernels_element_by_element():
    p = WANG_2016
    v = np.random.default_rng(3).normal(0.0, 0.1, (7, 3))
    g = stribeck_array(p.fc, p.fs, p.vs, v)
    f = steady_friction_array(p.sigma2, p.fc, p.fs, p.vs, v)
    assert g.shape == f.shape == (7, 3)
    for i, x in np.ndenumerate(v):
        assert g[i] == stribeck(p.fc, p.fs, p.vs, float(x))
        assert f[i] == steady_friction(p.sigma2, p.fc, p.fs, p.vs, float(x))


@given(params, velocity, st.floats(-1e-2, 1e-2), st.floats(1e-6, 1e-2))
@settings(deadline=None)
def test_compiled_kernels_give_the_numbers_of_their_python_source(p, v, z, h):
    """Bit for bit: the kernels use the C library's exp, as compiled code does."""
    for fn, args in ((stribeck, (p.fc, p.fs, p.vs, v)),
                     (friction, (*p, z, v)),
                     (bristle_step, (p.sigma0, p.fc, p.fs, p.vs, z, v, h))):
        assert fn(*args) == getattr(fn, "py_func", fn)(*args)


# no deadline: the first call may compile the kernels (a cold JIT cache, as in CI)
@given(params, velocity)
@settings(deadline=None)
def test_steady_state_equals_the_stribeck_curve(p, v):
    z = 0.0
    for _ in range(50):  # long steps (50 time constants each): the exact update reaches z_ss
        z = step_z(p, z, v, 50.0 * stribeck_g(p, v) / (p.sigma0 * abs(v)))
    assert math.isclose(friction_force(p, z, v), steady_friction(p.sigma2, p.fc, p.fs, p.vs, v),
                        rel_tol=1e-9, abs_tol=1e-9)


@given(params, velocity)
@settings(deadline=None)
def test_friction_is_odd_in_velocity(p, v):
    f = steady_friction(p.sigma2, p.fc, p.fs, p.vs, v)
    assert math.isclose(steady_friction(p.sigma2, p.fc, p.fs, p.vs, -v), -f,
                        rel_tol=1e-12, abs_tol=1e-15)


@given(params, velocity, st.floats(1e-6, 1e3), st.floats(-1, 1))
@settings(deadline=None)
def test_z_update_stays_bounded_at_any_step(p, v, h, z0_frac):
    bound = p.fs / p.sigma0
    z = z0_frac * bound
    for _ in range(20):
        z = step_z(p, z, v, h)
        assert math.isfinite(z)
        assert abs(z) <= bound * (1 + 1e-12)


def test_passivity_warning_follows_barabanov_ortega():
    passive = LugreParams(100, 0.5, 0.3, 0.35, 0.5, 0.02)
    assert passivity_warning(passive, 1) is None
    warning = passivity_warning(WANG_2016, 1)
    assert warning is not None and "not passive" in warning
