"""Brent's bounded minimisation and root finding give scipy.optimize's answers, to the last bit
on the tested functions (docs/report.md states it so)."""

import math

import pytest
from scipy import optimize

from vsctl.analysis.search1d import bracketed_root, minimize_bounded
from vsctl.errors import AnalysisError

MINIMA = {
    "parabola": (lambda x: (x - 0.3) ** 2, 0.0, 1.0),
    "cosine": (math.cos, 2.0, 4.5),
    "cusp with a slope": (lambda x: abs(x - 0.0123) ** 1.5 + 1e-3 * x, 0.0, 0.2),
    "quartic, two minima": (lambda x: x**4 - 3 * x**2 + x, -2.5, 0.5),
    "narrow well": (lambda x: -math.exp(-((x - 0.05) ** 2) / 1e-6), 0.0, 0.1),
    "minimum at the bound": (lambda x: x, 1.0, 2.0),
}


@pytest.mark.parametrize("name", MINIMA)
@pytest.mark.parametrize("xatol", [1e-5, 1e-7])
def test_the_bounded_minimum_is_scipys_to_the_last_bit(name, xatol):
    f, lo, hi = MINIMA[name]
    ref = optimize.minimize_scalar(f, bounds=(lo, hi), method="bounded",
                                   options={"xatol": xatol})
    assert minimize_bounded(f, lo, hi, xatol) == (ref.x, ref.fun)


def test_an_empty_interval_is_refused():
    with pytest.raises(ValueError, match="empty interval"):
        minimize_bounded(math.cos, 1.0, 1.0)


ROOTS = {
    "cube root of 2": (lambda x: x**3 - 2.0, 0.0, 3.0),
    "cos x = x": (lambda x: math.cos(x) - x, 0.0, 1.0),
    "steep step": (lambda x: math.tanh(50 * (x - 0.0123)), -1.0, 1.0),
    "root at an end": (lambda x: x - 1.0, 1.0, 2.0),
    "a profile crossing a threshold": (lambda x: (x - 0.035) ** 2 * 1e6 - 3.84, 0.035, 0.2),
}


@pytest.mark.parametrize("name", ROOTS)
def test_the_bracketed_root_is_scipys_to_the_last_bit(name):
    f, a, b = ROOTS[name]
    x = bracketed_root(f, a, b, xtol=2e-12)
    assert x == optimize.brentq(f, a, b, xtol=2e-12)
    assert abs(f(x)) <= abs(f(x + 1e-9)) + abs(f(x - 1e-9))


def test_no_sign_change_is_refused():
    with pytest.raises(ValueError, match="one sign"):
        bracketed_root(lambda x: x * x + 1.0, -1.0, 1.0)


def test_searches_that_run_out_of_iterations_are_analysis_errors_not_answers():
    with pytest.raises(AnalysisError, match="not converged in 3 iterations"):
        minimize_bounded(math.cos, 2.0, 4.5, 1e-7, maxiter=3)
    with pytest.raises(AnalysisError, match="not converged in 3 iterations"):
        bracketed_root(lambda x: x**3 - 2.0, 0.0, 3.0, maxiter=3)
