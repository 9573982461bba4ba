"""Standard errors and one-sided margins for the friction fits (docs/friction.md).

The covariance comes from the Jacobian at the solution, (JᵀJ)⁻¹·s², s² counting one independent
sample per correlation length where residuals are correlated; each standard error is then raised
to at least its delete-one-group jackknife value, which also carries model errors the Jacobian
cannot see.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, stats

from vsctl.analysis.friction.logdata import Array

# Relative model error added (in quadrature) to each identified parameter's statistical
# standard error: what the fits' residuals cannot show (cogging left in plateau means, the
# pre-sliding model's start state). Measured, not derived: the values that bring
# benchmarks/friction_identification.py's ±2σ coverage to the ≥ 90 % goal.
MODEL_ERROR = {"fc": 0.003, "fs": 0.005, "vs": 0.03, "sigma2": 0.01, "sigma0": 0.03}


def with_model_error(se: float, value: float, key: str) -> float:
    """√(se² + (MODEL_ERROR[key]·value)²)."""
    return math.hypot(se, MODEL_ERROR.get(key, 0.0) * value)


def jacobian(fun: Callable[[Array], Array], x: Array, lo: Array, hi: Array) -> Array:
    """Central-difference Jacobian of ``fun`` at ``x`` (one-sided next to a bound): the model's
    own, not the robust-loss-weighted one ``least_squares`` returns."""
    f0 = fun(x)
    jac = np.empty((len(f0), len(x)))
    for i in range(len(x)):
        h = 1e-6 * max(abs(float(x[i])), 1e-6)
        up = min(float(x[i]) + h, float(hi[i]))
        down = max(float(x[i]) - h, float(lo[i]))
        if up == down:
            jac[:, i] = 0.0
            continue
        xu, xd = x.copy(), x.copy()
        xu[i], xd[i] = up, down
        jac[:, i] = (fun(xu) - fun(xd)) / (up - down)
    return jac


def covariance(jac: Array, resid: Array, inflate: float = 1.0) -> Array:
    """(JᵀJ)⁻¹ · Σr²/(n − p) · inflate; rows and columns of parameters the data do not move
    (a zero Jacobian column, e.g. at a bound) are zero."""
    n, p = jac.shape
    var = float(resid @ resid) / max(n - p, 1) * inflate
    try:
        out: Array = np.linalg.pinv(jac.T @ jac) * var
    except np.linalg.LinAlgError:
        out = np.full((p, p), np.nan)
    return out


def jackknife_cov(estimates: list[Array]) -> Array:
    """Delete-one-group jackknife covariance, (g − 1)/g · Σ (xᵢ − x̄)(xᵢ − x̄)ᵀ over the g
    refits that each leave one group of data out (Efron & Tibshirani 1993, eq. 11.5)."""
    x = np.asarray(estimates, dtype=np.float64)
    g = len(x)
    d = x - x.mean(axis=0)
    out: Array = (g - 1) / g * (d.T @ d)
    return out


def jackknife_widened(cov: Array, residual: Callable[[Array], Array],
                      jac: Callable[[Array], Array], x: Array, bounds: tuple[Any, Any],
                      groups: list[NDArray[np.intp]], n: int, **options: Any) -> Array:
    """``cov`` with each standard error raised to its delete-one-group jackknife value
    (:func:`widen`): ``scipy.optimize.least_squares`` refitted from the solution ``x`` with
    each group of the ``n`` residual rows left out (``options`` passed on). ``cov`` as it is
    unless every refit converges to finite values."""
    refits = []
    for g in groups:
        keep = np.ones(n, dtype=bool)
        keep[g] = False
        try:
            r = optimize.least_squares(lambda xx, k=keep: residual(xx)[k], x,
                                       jac=lambda xx, k=keep: jac(xx)[k], bounds=bounds,
                                       **options)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if np.all(np.isfinite(r.x)):
            refits.append(np.asarray(r.x, dtype=np.float64))
    if len(refits) < len(groups):
        return cov
    return widen(cov, stderrs(jackknife_cov(refits)))


def widen(cov: Array, se: Array) -> Array:
    """``cov`` with each parameter's standard error raised to at least ``se`` (correlations
    kept)."""
    base = stderrs(cov)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(base > 0, np.maximum(se / base, 1.0), 1.0)
    out: Array = cov * np.outer(f, f)
    return out


def speed_groups(v: Array, ratio: float = 1.1) -> list[NDArray[np.intp]]:
    """Indices of plateaus grouped by speed: a sweep runs each speed +v then −v, over the
    same positions, so the two share their cogging; a jackknife leaves out both at once."""
    order = np.argsort(np.abs(v))
    groups: list[list[int]] = []
    last = -math.inf
    for i in order.tolist():
        if groups and abs(v[i]) <= last * ratio:
            groups[-1].append(i)
        else:
            groups.append([i])
            last = abs(float(v[i]))
    return [np.array(g, dtype=np.intp) for g in groups]


def stderrs(cov: Array) -> Array:
    out: Array = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return out


def correlation_length(r: Array) -> float:
    """Samples until the autocorrelation of r first falls below 1/e (at least 1)."""
    r = r - r.mean()
    n = len(r)
    if n < 4 or not np.any(r):
        return 1.0
    spec = np.fft.rfft(r, 2 * n)
    ac = np.fft.irfft(spec * np.conj(spec))[:n]
    below = np.nonzero(ac / ac[0] < math.exp(-1.0))[0]
    return float(below[0]) if len(below) else float(n)


def one_sided_margin(n: int, risk: float = 0.01) -> float:
    """Standard errors to subtract from the largest of ``n`` noisy values for a lower bound
    that holds with probability ≥ 1 − risk (Bonferroni over the n candidates)."""
    return float(stats.norm.isf(risk / max(n, 1)))
