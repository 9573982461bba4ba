import math

from hypothesis import given
from hypothesis import strategies as st

from vsctl.models.lugre import (
    LugreParams,
    friction_force,
    passivity_warning,
    steady_state_friction,
    step_z,
    stribeck_g,
)

params = st.builds(
    lambda s0, s1, s2, fc, dfs, vs: LugreParams(s0, s1, s2, fc, fc + dfs, vs),
    st.floats(10, 1e5), st.floats(0, 50), st.floats(0, 2), st.floats(0.01, 5),
    st.floats(0, 3), st.floats(1e-3, 0.5))
velocity = st.floats(-5, 5).filter(lambda v: abs(v) > 1e-4)


@given(params, velocity)
def test_steady_state_equals_the_stribeck_curve(p, v):
    z = 0.0
    for _ in range(50):  # long steps (50 time constants each): the exact update reaches z_ss
        z = step_z(p, z, v, 50.0 * stribeck_g(p, v) / (p.sigma0 * abs(v)))
    assert math.isclose(friction_force(p, z, v), steady_state_friction(p, v),
                        rel_tol=1e-9, abs_tol=1e-9)


@given(params, velocity)
def test_friction_is_odd_in_velocity(p, v):
    assert math.isclose(steady_state_friction(p, -v), -steady_state_friction(p, v),
                        rel_tol=1e-12, abs_tol=1e-15)


@given(params, velocity, st.floats(1e-6, 1e3), st.floats(-1, 1))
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
    published = LugreParams(2750, 45.2, 1.819, 6.975, 8.558, 0.0611)  # Wang, Lin & Wang 2016
    warning = passivity_warning(published, 1)
    assert warning is not None and "not passive" in warning
