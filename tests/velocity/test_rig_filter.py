import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from vsctl.errors import ConfigError
from vsctl.velocity.rig import butterworth, df2t_sample, rig_filter, rig_velocity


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


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5, 8])
@pytest.mark.parametrize(("cutoff", "fs"), [(20.0, 1000.0), (3.7, 1000.0), (150.0, 500.0),
                                            (49.0, 100.0), (0.01, 1000.0), (1.0, 2000.0)])
def test_the_butterworth_design_is_scipys_to_the_last_bit(order, cutoff, fs):
    b, a = butterworth(order, cutoff, fs)
    b_ref, a_ref = signal.butter(order, cutoff, fs=fs)
    assert np.array_equal(b, b_ref) and np.array_equal(a, a_ref)
    assert b.dtype == a.dtype == np.float64


@pytest.mark.parametrize(("order", "cutoff"), [(0, 20.0), (2, 0.0), (2, 500.0), (2, -1.0)])
def test_an_impossible_filter_is_a_configuration_error(order, cutoff):
    with pytest.raises(ConfigError, match="expected order"):
        butterworth(order, cutoff, 1000.0)


@pytest.mark.parametrize("order", [1, 2, 4])
def test_the_per_tick_kernel_equals_the_chunk_filter_and_lfilter_of_euler_difference(order):
    f = rig_filter(order, 20.0, 1000.0)
    q = np.cumsum(np.random.default_rng(3).normal(size=(2000, 2)) * 1e-3, axis=0)
    v = np.vstack([np.zeros((1, 2)), np.diff(q, axis=0) * 1000.0])
    b, a, z = np.array(f.b), np.array(f.a), np.zeros((2, order))
    out = np.array([[df2t_sample(b, a, z[j], float(row[j])) for j in range(2)] for row in v])
    assert np.array_equal(out, rig_velocity(f, q)[0])  # bit for bit, as the rig loop runs it
    ref = signal.lfilter(f.b, f.a, v, axis=0)
    assert np.max(np.abs(out - ref)) < 1e-12
