"""Branches of the analyses' numpy filters and 1-D searches that no other test reached under
branch coverage (docs/testing.md, "Branch coverage"): bad coefficients refused, a filter without
feedback, a root at the bracket's end. scipy is the reference."""

import numpy as np
import pytest
from scipy import signal

from vsctl.analysis import filters as F
from vsctl.analysis.search1d import bracketed_root


@pytest.mark.parametrize(("b", "a"), [
    ([1.0, 2.0], [0.0, 1.0]),  # a[0] = 0: no filter
    ([[1.0, 2.0]], [1.0]),  # 2-D coefficients
    ([1.0], []),  # no denominator
])
def test_coefficients_without_a_leading_denominator_term_are_refused(b, a):
    with pytest.raises(ValueError, match=r"expected 1-D b and a with a\[0\] ≠ 0"):
        F.lfilter(np.asarray(b), np.asarray(a), np.ones(5), np.zeros(1))


def test_a_filter_without_feedback_is_scipys_and_has_no_delay_line():
    x = np.random.default_rng(3).normal(size=200)
    assert F.lfilter_zi(np.array([2.0]), np.array([4.0])).shape == (0,)
    got = F.lfilter(np.array([2.0]), np.array([4.0]), x, np.zeros(0))
    np.testing.assert_array_equal(got, signal.lfilter([2.0], [4.0], x))
    np.testing.assert_array_equal(got, 0.5 * x)


@pytest.mark.parametrize(("window", "polyorder"), [(8, 2), (5, 5), (5, -1)])
def test_a_savgol_window_that_is_even_or_not_longer_than_the_order_is_refused(window,
                                                                             polyorder):
    with pytest.raises(ValueError, match=f"window {window}, order {polyorder}: expected an odd"):
        F.savgol_coeffs(window, polyorder)


def test_convolution_with_an_even_number_of_weights_is_refused():
    with pytest.raises(ValueError, match="expected an odd number of weights"):
        F.convolve_centred(np.ones((10, 1)), np.ones(4))


def test_a_root_at_either_end_of_the_bracket_is_that_end():
    calls: list[float] = []

    def f(x: float) -> float:
        calls.append(x)
        return (x - 0.75) * (x + 2.0)

    assert bracketed_root(f, 0.0, 0.75) == 0.75
    assert bracketed_root(f, -2.0, 0.0) == -2.0
    assert calls == [0.0, 0.75, -2.0, 0.0]  # found at once: no iteration
