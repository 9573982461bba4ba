"""One-dimensional searches of the camera fit in plain Python, so that the report and the
sliding check do not import ``scipy.optimize``.

* :func:`minimize_bounded` — Brent's minimisation on an interval without derivatives
  (R. P. Brent, *Algorithms for Minimization without Derivatives*, 1973, ch. 5, ``localmin``):
  the method of ``scipy.optimize.minimize_scalar(method="bounded")``.
* :func:`bracketed_root` — Brent's root finder on a sign change (ch. 4, ``zero``): the steps of
  ``scipy.optimize.brentq``.

Both give scipy's numbers bit for bit on tests/analysis/test_search1d.py. Either raises
:class:`vsctl.errors.AnalysisError` when it has not converged within ``maxiter`` iterations.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from vsctl.errors import AnalysisError

EPS = 2.220446049250313e-16
GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))  # 0.381966…: the golden-section fraction


def minimize_bounded(f: Callable[[float], float], lo: float, hi: float, xatol: float = 1e-5,
                     maxiter: int = 500) -> tuple[float, float]:
    """(x, f(x)) of a local minimum of ``f`` on [lo, hi], x to within about ``xatol``."""
    if not lo < hi:
        raise ValueError(f"minimize_bounded: empty interval [{lo}, {hi}]")
    sqrt_eps = math.sqrt(2.2e-16)  # ε rounded to 2.2e-16 as scipy's bounded search has it
    a, b = lo, hi
    x = w = v = a + GOLDEN * (b - a)
    fx = fw = fv = f(x)
    d = e = 0.0
    for done in range(maxiter + 1):
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(x) + xatol / 3.0
        tol2 = 2.0 * tol1
        if abs(x - xm) <= tol2 - 0.5 * (b - a):
            break
        if done == maxiter:
            raise AnalysisError(f"bounded minimisation on [{lo}, {hi}]: not converged in "
                                f"{maxiter} iterations (bracket [{a}, {b}] around {x})")
        golden = True
        if abs(e) > tol1:  # a parabola through x, w, v
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            e_before, e = e, d
            if abs(p) < abs(0.5 * q * e_before) and q * (a - x) < p < q * (b - x):
                d = p / q  # the parabola's step: inside the bracket, less than half the last
                u = x + d
                if u - a < tol2 or b - u < tol2:  # not too near an end of the bracket
                    d = tol1 if xm >= x else -tol1
                golden = False
        if golden:
            e = (b - x) if x < xm else (a - x)
            d = GOLDEN * e
        u = x + (d if abs(d) >= tol1 else math.copysign(tol1, d))
        fu = f(u)
        if fu <= fx:  # u is the new best: the bracket closes on it
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v in (x, w):
                v, fv = u, fu
    return x, fx


def bracketed_root(f: Callable[[float], float], a: float, b: float, xtol: float = 2e-12,
                   maxiter: int = 100) -> float:
    """A root of ``f`` between ``a`` and ``b``, where ``f`` changes sign, to within
    ``xtol + 4ε·|x|``."""
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if (fa > 0.0) == (fb > 0.0):
        raise ValueError(f"bracketed_root: f({a}) = {fa} and f({b}) = {fb} have one sign")
    c, fc = a, fa
    d = e = b - a
    for done in range(maxiter + 1):
        if (fb > 0.0) == (fc > 0.0):  # keep the root between b and c
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):  # b is the best estimate
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 2.0 * EPS * abs(b) + 0.5 * xtol
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            return b
        if done == maxiter:
            break
        if abs(e) < tol or abs(fa) <= abs(fb):
            d = e = m  # bisection
        else:
            s = fb / fa
            if a == c:  # linear interpolation
                p = 2.0 * m * s
                q = 1.0 - s
            else:  # inverse quadratic interpolation
                q = fa / fc
                r = fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q
            else:
                d = e = m
        a, fa = b, fb
        b += d if abs(d) > tol else math.copysign(tol, m)
        fb = f(b)
    raise AnalysisError(f"root finding between {a} and {c}: not converged in {maxiter} "
                        f"iterations (at {b}, f = {fb})")
