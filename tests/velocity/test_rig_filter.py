import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from vsctl.velocity.rig import initial_state, rig_filter, rig_velocity, rig_velocity_step


def test_coefficients_match_the_format_contract():
    f = rig_filter(2, 20.0, 1000.0)
    assert np.allclose(f.b, [0.003622, 0.007243, 0.003622], atol=1e-6)
    assert np.allclose(f.a, [1, -1.822695, 0.837182], atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 499), st.integers(0, 2**31))
def test_filtering_in_chunks_equals_filtering_whole(split, seed):
    f = rig_filter(2, 20.0, 1000.0)
    q = np.cumsum(np.random.default_rng(seed).normal(size=(500, 2)) * 1e-3, axis=0)
    whole, _ = rig_velocity(f, q)
    a, state = rig_velocity(f, q[:split])
    b, _ = rig_velocity(f, q[split:], state)
    assert np.array_equal(np.vstack([a, b]), whole)


def test_streaming_kernel_equals_lfilter_of_euler_difference():
    f = rig_filter(2, 20.0, 1000.0)
    q = np.cumsum(np.random.default_rng(3).normal(size=(2000, 2)) * 1e-3, axis=0)
    state = initial_state(f)
    out = []
    for row in q:
        y, state = rig_velocity_step(f, state, (float(row[0]), float(row[1])))
        out.append(y)
    v = np.vstack([np.zeros((1, 2)), np.diff(q, axis=0) * 1000.0])
    ref = signal.lfilter(f.b, f.a, v, axis=0)
    assert np.max(np.abs(np.array(out) - ref)) < 1e-12
