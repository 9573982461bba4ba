"""Branches of the analyses' numpy filters and 1-D searches that no other test reached under
branch coverage (docs/testing.md, "Branch coverage"): bad windows and weights refused, a root at
the bracket's end."""

import numpy as np
import pytest

from vsctl.analysis.search1d import bracketed_root
from vsctl.velocity import filters as F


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
