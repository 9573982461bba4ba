"""Standard errors and one-sided margins for the friction fits.

Both fits take their covariance from the Jacobian at the solution, (JᵀJ)⁻¹·s², with s² the
residual variance; where residuals are correlated over many samples (the pre-sliding angle)
s² counts one independent sample per correlation length. Whether the result is calibrated —
the truth within ±2σ about 95 % of the time — is measured by
``benchmarks/friction_identification.py`` over simulated rigs (docs/friction.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy import stats

from vsctl.analysis.friction.logdata import Array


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
