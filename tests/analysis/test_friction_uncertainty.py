"""The friction fits' uncertainty: the formulas against independent computations, and the
static map's ±2σ coverage over random rigs at a size that tells 45 %-too-small errors apart.

* :func:`covariance` against the covariance of a linear least-squares fit computed here from a
  QR decomposition (s²R⁻¹R⁻ᵀ), and by Monte-Carlo coverage of linear fits;
* :func:`jackknife_cov` of leave-one-out means, whose jackknife variance is exactly s²/n;
* :func:`one_sided_margin` at known normal quantiles, and its Bonferroni guarantee by simulation;
* :func:`fs_lower_bound` on a solution whose bound is known by hand, and by simulation;
* :func:`solve_static` (robust fit, covariance widened by the speed-group jackknife) on
  synthetic plateaus of random rigs drawn over the benchmark's ranges — torques exactly the
  static map plus white noise, so the truth is known. This checks the statistical part of the
  standard errors; the model-error allowance for what the simulated rig adds (cogging, bristle
  transients) is measured by ``benchmarks/friction_identification.py``.

How many rigs: with honest errors the ±2σ coverage measured here is p ≈ 0.97 (the jackknife
is conservative); with errors 45 % too small the same intervals are ±1.1σ of the reported
errors, covering p ≈ 0.80. Requiring ≥ 0.90 at 3 binomial standard deviations from both needs
N ≥ 9·0.8·0.2/0.1² = 144 and N ≥ 9·0.97·0.03/0.07² = 54 intervals; 60 rigs × 4 parameters
(240, margin for the correlation of a fit's four errors) take ≈ 6 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal, stats

from vsctl.analysis.friction.result import PlateauResult
from vsctl.analysis.friction.static_fit import (
    FS,
    StaticSolution,
    fs_lower_bound,
    solve_static,
    static_model,
)
from vsctl.analysis.friction.uncertainty import (
    MODEL_ERROR,
    correlation_length,
    covariance,
    jackknife_cov,
    jacobian,
    one_sided_margin,
    speed_groups,
    stderrs,
    widen,
    with_model_error,
)

# --- the formulas ---------------------------------------------------------------------------


def test_covariance_is_the_linear_least_squares_covariance_from_a_qr_decomposition():
    rng = np.random.default_rng(3)
    n, p = 40, 3
    x = np.column_stack([np.ones(n), rng.uniform(-1, 1, n), rng.uniform(0, 2, n) ** 2])
    y = x @ np.array([0.3, -1.2, 0.7]) + rng.normal(0, 0.05, n)
    beta = np.linalg.lstsq(x, y, rcond=None)[0]
    resid = y - x @ beta
    _, r = np.linalg.qr(x)
    r_inv = np.linalg.solve(r, np.eye(p))
    expected = float(resid @ resid) / (n - p) * (r_inv @ r_inv.T)
    np.testing.assert_allclose(covariance(x, resid), expected, rtol=1e-10)
    np.testing.assert_allclose(covariance(x, resid, inflate=2.5), 2.5 * expected, rtol=1e-10)
    # a parameter the data do not move (a zero column, as at a bound) gets zero variance and
    # leaves the others' covariance as it was
    wide = covariance(np.column_stack([x[:, :2], np.zeros(n), x[:, 2]]), resid)
    assert np.all(wide[2] == 0) and np.all(wide[:, 2] == 0)
    np.testing.assert_allclose(wide[np.ix_([0, 1, 3], [0, 1, 3])],
                               expected * (n - p) / (n - p - 1), rtol=1e-10)


def test_covariance_of_a_fit_with_no_spare_residual_and_of_a_broken_jacobian():
    """n = p: s² is Σr² over one degree of freedom; a Jacobian pinv cannot take gives NaN."""
    jac = np.array([[1.0, 0.0], [0.0, 2.0]])
    np.testing.assert_allclose(covariance(jac, np.array([0.3, 0.4])),
                               0.25 * np.diag([1.0, 0.25]), rtol=1e-12)
    assert np.isnan(covariance(np.full((3, 2), np.nan), np.ones(3))).all()


def fun(x: np.ndarray) -> np.ndarray:
    return np.array([x[0] ** 2 + 3 * x[1], math.sin(x[0]) * x[1], math.exp(x[1])])


def analytic(x: np.ndarray) -> np.ndarray:
    return np.array([[2 * x[0], 3.0], [math.cos(x[0]) * x[1], math.sin(x[0])],
                     [0.0, math.exp(x[1])]])


def test_the_jacobian_is_the_derivative_central_or_one_sided_at_a_bound():
    x = np.array([0.7, -1.3])
    wide = np.array([-10.0, -10.0]), np.array([10.0, 10.0])
    np.testing.assert_allclose(jacobian(fun, x, *wide), analytic(x), rtol=1e-7, atol=1e-9)
    # x0 on its upper bound, x1 on its lower: one-sided differences, still the derivative
    at_bounds = np.array([-10.0, -1.3]), np.array([0.7, 10.0])
    np.testing.assert_allclose(jacobian(fun, x, *at_bounds), analytic(x), rtol=1e-5, atol=1e-6)
    # a parameter at exactly 0 (an offset's start, a bound at 0) still gets a step of 1e-12
    zero = np.array([0.0, -1.3])
    np.testing.assert_allclose(jacobian(fun, zero, *wide), analytic(zero), rtol=1e-6,
                               atol=1e-9)
    # a parameter pinned (lower = upper bound) has a zero column, and the columns after it
    # are still computed (a shape not used before: np.empty must not hand back old values)
    x3 = np.array([0.7, -1.3, 0.4])

    def fun3(z: np.ndarray) -> np.ndarray:
        return np.append(fun(z[:2]) * z[2], z[2] ** 3)

    pinned = jacobian(fun3, x3, np.array([0.7, -10.0, -10.0]), np.array([0.7, 10.0, 10.0]))
    assert pinned.shape == (4, 3) and np.all(pinned[:, 0] == 0.0)
    np.testing.assert_allclose(pinned[:3, 1], analytic(x)[:, 1] * 0.4, rtol=1e-7)
    np.testing.assert_allclose(pinned[:, 2], [*fun(x), 3 * 0.4**2], rtol=1e-7)
    # the step is 1e-6 of max(|x|, 1e-6): at x ≈ 3e-9 a step of 1e-12, small against the
    # 1e-8 scale on which this function bends (a step of 1e-6/|x| would be 1)
    tiny = np.array([3e-9, 2e-9])
    np.testing.assert_allclose(
        jacobian(lambda z: np.array([math.sin(1e8 * z[0]) + 1e8 * z[1]]), tiny, *wide),
        [[1e8 * math.cos(0.3), 1e8]], rtol=1e-6)


def test_the_correlation_length_of_an_ar1_series_is_where_phi_to_the_k_falls_below_1_over_e():
    rng = np.random.default_rng(8)
    for phi, expected in ((0.8, 5), (0.95, 20)):  # ⌈−1/ln φ⌉: 4.48 → 5, 19.5 → 20
        r = signal.lfilter([1.0], [1.0, -phi], rng.normal(size=100_000))
        assert correlation_length(r + 7.0) == expected  # the mean removed first
    assert correlation_length(rng.normal(size=5000)) == 1.0
    assert correlation_length(np.full(100, 3.0)) == 1.0 and correlation_length(np.ones(3)) == 1.0
    assert correlation_length(np.array([1.0, 2.0, 3.0])) == 1.0  # fewer than 4 samples


def test_the_correlation_length_is_the_non_circular_autocorrelation_s():
    """On short random walks (whose circular autocorrelation would differ at small lags) it
    is the first lag where Σ r_i r_(i+k) / Σ r_i² (mean removed, no wrap-around) < 1/e."""
    rng = np.random.default_rng(4)
    for n in (12, 20, 35, 60, 90):
        r = np.cumsum(rng.normal(size=n))
        d = r - r.mean()
        ac = np.array([d[: n - k] @ d[k:] for k in range(n)])
        below = np.nonzero(ac / ac[0] < math.exp(-1.0))[0]
        assert correlation_length(r) == (float(below[0]) if len(below) else float(n))


def test_the_model_error_is_added_in_quadrature_relative_to_the_value():
    assert with_model_error(0.003, 2.0, "vs") == pytest.approx(
        math.sqrt(0.003**2 + (MODEL_ERROR["vs"] * 2.0) ** 2), rel=1e-12)
    assert with_model_error(0.003, 2.0, "not-a-parameter") == 0.003


def test_linear_fits_cover_their_truth_at_the_normal_rate():
    """±2σ from :func:`covariance` covers the truth 95 % of the time (Monte-Carlo, 2000
    intervals: 3 binomial σ is ±1.4 %); ±1.1σ (errors 45 % too small) only 72 %."""
    rng = np.random.default_rng(11)
    n, truth = 30, np.array([0.5, 2.0])
    z = []
    for _ in range(1000):
        x = np.column_stack([np.ones(n), rng.uniform(-1, 1, n)])
        y = x @ truth + rng.normal(0, 0.1, n)
        beta = np.linalg.lstsq(x, y, rcond=None)[0]
        z.append((beta - truth) / stderrs(covariance(x, y - x @ beta)))
    za = np.abs(np.array(z))
    t2 = stats.t.cdf(2, n - 2) - stats.t.cdf(-2, n - 2)  # 0.945: s² is estimated
    assert abs(np.mean(za < 2) - t2) < 0.015
    assert np.mean(za < 1.1) < 0.8


def test_the_jackknife_of_leave_one_out_means_is_the_variance_of_the_mean():
    rng = np.random.default_rng(5)
    data = rng.normal(size=(25, 2)) * [1.0, 3.0] + rng.normal(size=(25, 1))
    loo = [np.delete(data, i, axis=0).mean(axis=0) for i in range(len(data))]
    np.testing.assert_allclose(jackknife_cov(loo), np.cov(data.T, ddof=1) / len(data),
                               rtol=1e-12)


def test_widen_raises_each_error_to_its_floor_and_keeps_the_correlations():
    cov = np.array([[4.0, 1.2, 0.0], [1.2, 1.0, 0.0], [0.0, 0.0, 0.0]])
    out = widen(cov, np.array([1.5, 3.0, 5.0]))
    np.testing.assert_allclose(stderrs(out), [2.0, 3.0, 0.0])  # 2 > 1.5 kept; 1 → 3; 0 stays
    corr = cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1])
    assert out[0, 1] / math.sqrt(out[0, 0] * out[1, 1]) == pytest.approx(corr, rel=1e-12)


def test_a_variance_rounded_below_zero_is_a_zero_standard_error_not_nan():
    """pinv of a near-singular JᵀJ can leave a diagonal entry at −1e-20."""
    cov = np.diag([4.0, -1e-20, 0.25])
    np.testing.assert_array_equal(stderrs(cov), [2.0, 0.0, 0.5])


def test_speed_groups_pair_each_speed_with_its_reverse():
    v = np.array([0.1, -0.1, 0.2, -0.21, 0.5, -0.5, 0.105])
    groups = sorted(sorted(g.tolist()) for g in speed_groups(v))
    assert groups == [[0, 1, 6], [2, 3], [4, 5]]
    # the ratio's edge belongs to the group: 1.0 · 1.1 == 1.1 exactly
    assert [g.tolist() for g in speed_groups(np.array([1.0, -1.1]))] == [[0, 1]]
    assert [g.tolist() for g in speed_groups(np.array([1.0, -1.1000001]))] == [[0], [1]]


def test_the_one_sided_margin_is_the_bonferroni_normal_quantile():
    assert one_sided_margin(1) == pytest.approx(2.3263478740408408, rel=1e-12)
    assert one_sided_margin(10, 0.01) == pytest.approx(3.090232306167813, rel=1e-12)
    assert one_sided_margin(0) == one_sided_margin(1)
    # the largest of 8 unit normals minus the margin is positive in ≤ 1 % of 20000 draws
    rng = np.random.default_rng(2)
    exceed = np.mean(rng.normal(size=(20000, 8)).max(axis=1) > one_sided_margin(8, 0.01))
    assert 0.005 < exceed < 0.0125


def test_the_fs_lower_bound_is_the_best_plateau_less_its_margin():
    """A solution whose bound is known: y = sign(v)(τ − J a − c) − σ2|v| per plateau; the
    variance of each y is the residual scatter Σr²/(n − 6) plus σ2's variance times v²."""
    v = np.array([0.02, -0.02, 0.05, -0.05, 0.2, -0.2, 0.5, -0.5])
    a = np.array([0.0, 0.0, 0.1, -0.1, 0.0, 0.0, 0.0, 0.0])
    x = np.array([0.3, 0.45, 0.05, 0.1, 0.2, 0.004, ])  # Fc, Fs, vs, σ2, J, c
    y = np.array([0.43, 0.42, 0.40, 0.41, 0.31, 0.30, 0.30, 0.30])
    s = np.sign(v)
    tau = s * (y + x[3] * np.abs(v)) + x[4] * a + x[5]
    resid = np.array([0.01, -0.01] * 4)
    cov = np.zeros((6, 6))
    cov[3, 3] = 0.0004  # σ2's variance; J and c exact
    bound = fs_lower_bound(StaticSolution(x, cov, resid, v, tau, a), risk=0.01)
    assert bound is not None
    k = stats.norm.isf(0.01 / 8)  # 3.0233
    scatter = 8 * 0.01**2 / (8 - 6)
    expected = y - k * np.sqrt(scatter + 0.0004 * v**2)
    assert bound == (pytest.approx(float(expected.max()), rel=1e-12), 0.02)
    assert bound[0] == pytest.approx(0.43 - 3.0233 * 0.0200, abs=1e-4)


# --- the static map over random rigs ---------------------------------------------------------

NOISE_NM = 0.004  # white noise of a plateau's mean torque


def draw(rng: np.random.Generator) -> np.ndarray:
    """Fc, Fs, vs, σ2, J, c over the ranges of benchmarks/friction_identification.py (joint 1)."""
    fc = rng.uniform(0.15, 0.5)
    return np.array([fc, fc * rng.uniform(1.15, 1.6), rng.uniform(0.03, 0.1),
                     rng.uniform(0.05, 0.5), 0.0, rng.uniform(-0.01, 0.01)])


def sweep(truth: np.ndarray, rng: np.random.Generator) -> list[PlateauResult]:
    """14 speeds a direction, log-spaced from vs/5 to 1.2 rad/s, +v then −v (the sweep's)."""
    lo = truth[2] / 5
    speeds = lo * (1.2 / lo) ** (np.arange(14) / 13)
    v = np.ravel(np.column_stack([speeds, -speeds]))
    a = rng.normal(0.0, 0.002, len(v))
    tau = static_model(truth, v, a) + rng.normal(0.0, NOISE_NM, len(v))
    return [PlateauResult(1, 0.0, 1.0, float(v[i]), float(tau[i]), float(a[i]), 200.0, None,
                          "synthetic") for i in range(len(v))]


@pytest.fixture(scope="module")
def random_rigs() -> list[tuple[np.ndarray, StaticSolution]]:
    rng = np.random.default_rng(20261223)
    out = []
    for _ in range(60):
        truth = draw(rng)
        out.append((truth, solve_static(sweep(truth, rng), 1, 0.05, None)))
    return out


def test_the_static_maps_2_sigma_intervals_cover_the_truth_of_random_rigs(random_rigs):
    z = np.abs(np.array([(sol.x[:4] - truth[:4]) / stderrs(sol.cov)[:4]
                         for truth, sol in random_rigs]))  # Fc, Fs, vs, σ2
    assert z.size == 240
    assert np.mean(z < 2) >= 0.90, np.mean(z < 2, axis=0)
    # the power of that requirement: errors 45 % too small (±2σ would be ±1.1 of these) fail it
    assert np.mean(z < 2 * 0.55) < 0.90
    # and the errors are not inflated beyond use: ±1σ covers less than 90 %
    assert np.mean(z < 1) < 0.90


def test_the_fs_lower_bound_holds_and_is_tight_on_random_rigs(random_rigs):
    """Fs − bound is the slowest plateau's Stribeck shortfall plus k·σ: positive (it holds, in
    all but ≤ 1 % of cases by construction) and a few noise levels, not a far-away floor."""
    gaps = []
    for truth, sol in random_rigs:
        bound = fs_lower_bound(sol)
        assert bound is not None
        gaps.append((truth[FS] - bound[0]) / NOISE_NM)
    gaps_a = np.array(gaps)
    assert np.mean(gaps_a < 0) <= 2 / 60  # holds (risk 1 % each)
    assert 2.0 < np.median(gaps_a) < 8.0, np.median(gaps_a)


def test_the_model_error_allowances_are_the_ones_docs_friction_md_quotes():
    """docs/friction.md states them (and how they were measured); a change of either must
    be made in both."""
    import re
    from pathlib import Path

    text = " ".join((Path(__file__).resolve().parents[2] / "docs" / "friction.md")
                    .read_text("utf-8").split())
    quoted = re.search(r"`uncertainty\.MODEL_ERROR`: ([^)]*)\)", text)
    assert quoted, "docs/friction.md no longer quotes uncertainty.MODEL_ERROR"
    names = {"Fc": "fc", "Fs": "fs", "vs": "vs", "σ2": "sigma2", "σ0": "sigma0"}
    stated = {names[n]: float(v) / 100 for n, v in
              re.findall(r"(Fc|Fs|vs|σ2|σ0) ([\d.]+) %", quoted.group(1))}
    assert stated == pytest.approx(MODEL_ERROR, rel=1e-12)
