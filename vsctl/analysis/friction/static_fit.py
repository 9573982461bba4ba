"""The static friction map from the plateaus (paper eq. 35 at steady velocity; docs/friction.md).

    τ̄ = sign(v)·g(v)·(1 − d) + σ2·v + J·ā + c,   g(v) = Fc + (Fs − Fc)·exp(−(v/vs)²)

by bounded robust least squares with the analytic Jacobian :func:`static_jacobian`: Fc, Fs, vs,
σ2, with J for plateaus not quite at steady speed, c a torque offset common to both directions
and d the bristle transient after a reversal (:class:`Transient`, once σ0 is known). Without
plateaus that resolve the Stribeck drop, Fs gets a lower bound (:func:`fs_lower_bound`) and vs
is not determined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from vsctl.analysis.friction.logdata import Array
from vsctl.analysis.friction.result import (
    ASSUMED,
    BOUND,
    IDENTIFIED,
    Estimate,
    JointFit,
    PlateauResult,
    not_determined,
)
from vsctl.analysis.friction.uncertainty import (
    covariance,
    jackknife_widened,
    jacobian,
    one_sided_margin,
    speed_groups,
    stderrs,
    with_model_error,
)
from vsctl.errors import AnalysisError
from vsctl.models.lugre import stribeck_array

FC, FS, VS, S2, J, C = range(6)  # parameter order of the static fit


@dataclass(frozen=True)
class Transient:
    """The LuGre bristle transient left in each plateau's mean torque after a reversal.

    At a steady speed v the bristle state relaxes over distance: z(x) = z∞ + (z0 − z∞)e^{−x/xc}
    with z∞ = g(v)/σ0 and xc = g(v)/σ0 (rad). Entered from the other direction, z0 ≈ −z∞, so
    the mean friction over a stretch from S to S + L after the reversal falls short of the
    steady g(v) by the factor 2(xc/L)(e^{−S/xc} − e^{−(S+L)/xc}). Where the bristles are long
    (Fs/σ0 of ten counts or more) and the plateaus short, that is a few per cent of Fs at the
    slowest plateaus — a bias of Fs and vs the static map would absorb otherwise."""

    sigma0: float
    start: Array  # S per plateau, rad; inf where no reversal precedes it
    length: Array  # L per plateau, rad

    def deficit(self, g: Array) -> Array:
        xc = g / self.sigma0
        out: Array = 2.0 * xc / self.length * (np.exp(-self.start / xc)
                                               - np.exp(-(self.start + self.length) / xc))
        return out

    def deficit_slope(self, g: Array) -> Array:
        """d(deficit)/dg, 1/N·m: (2/(σ0 L))·[(e1 − e2) + (S e1 − (S + L) e2)/xc] with
        e1 = e^{−S/xc}, e2 = e^{−(S+L)/xc}; 0 where no reversal precedes the plateau."""
        xc = g / self.sigma0
        finite = np.isfinite(self.start)
        start = np.where(finite, self.start, 0.0)
        e1 = np.where(finite, np.exp(-start / xc), 0.0)
        e2 = np.where(finite, np.exp(-(start + self.length) / xc), 0.0)
        out: Array = 2.0 / (self.sigma0 * self.length) * (
            (e1 - e2) + (start * e1 - (start + self.length) * e2) / xc)
        return out


def static_model(x: Array, v: Array, a: Array, transient: Transient | None = None) -> Array:
    """Mean plateau torque predicted by x = (Fc, Fs, vs, σ2, J, c), N·m."""
    fc, fs, vs, s2, inertia, offset = x
    g = stribeck_array(fc, fs, vs, v)
    if transient is not None:
        g = g * (1.0 - transient.deficit(g))
    out: Array = np.sign(v) * g + s2 * v + inertia * a + offset
    return out


def static_jacobian(x: Array, v: Array, a: Array, transient: Transient | None = None
                    ) -> Array:
    """∂(static_model)/∂x (n, 6), analytically: g's derivatives by Fc, Fs and vs, through the
    transient's factor 1 − d(g) when there is one, and v, ā and 1 for σ2, J and c."""
    fc, fs, vs, _, _, _ = x
    e = np.exp(-((v / vs) ** 2))
    dg = np.column_stack([1.0 - e, e, (fs - fc) * e * 2.0 * v**2 / vs**3])
    if transient is not None:
        g = stribeck_array(fc, fs, vs, v)
        dg = dg * (1.0 - transient.deficit(g) - g * transient.deficit_slope(g))[:, None]
    out: Array = np.column_stack([np.sign(v)[:, None] * dg, v, a, np.ones_like(v)])
    return out


@dataclass(frozen=True)
class StaticSolution:
    x: Array  # (Fc, Fs, vs, σ2, J, c)
    cov: Array  # 6×6
    resid: Array  # τ̄ − model per used plateau, N·m
    v: Array
    tau: Array
    a: Array


def solve_static(used: list[PlateauResult], joint: int, prior_vs: float,
                 transient: Transient | None) -> StaticSolution:
    v = np.array([p.velocity for p in used])
    tau = np.array([p.torque for p in used])
    a = np.array([p.accel for p in used])
    speed = np.abs(v)
    mag = np.abs(tau)
    # initial guesses: linear fit of the fast half for Fc and σ2, slowest torque for Fs
    fast = speed >= np.median(speed)
    if fast.sum() >= 2 and np.ptp(speed[fast]) > 0:
        s2_0, fc_0 = np.polyfit(speed[fast], mag[fast], 1)
    else:
        s2_0, fc_0 = 0.0, float(np.median(mag))
    fc_0 = max(float(fc_0), 1e-6)
    s2_0 = max(float(s2_0), 0.0)
    fs_0 = max(float(mag[np.argmin(speed)]), fc_0 * 1.01)
    vs_0 = min(max(prior_vs, speed.min()), speed.max())
    scale = max(float(mag.max()), 1e-6)
    # a torque offset common to both directions (a drive offset, a slight tilt, the mean of
    # the cogging over the poses the sweep passes); one direction alone cannot tell it from Fc
    both = bool((v > 0).any() and (v < 0).any())
    off = scale if both else 1e-12
    x0 = np.array([fc_0, fs_0, vs_0, s2_0, 0.0, 0.0])
    lo = np.array([0.0, 0.0, speed.min() / 20, 0.0, 0.0, -off])
    hi = np.array([10 * scale, 20 * scale, 10 * speed.max(), 100 * scale / speed.max(), 100.0,
                   off])
    x0 = np.clip(x0, lo + 1e-12, hi - 1e-12)

    def residual(x: Array) -> Array:
        r = static_model(x, v, a, transient) - tau
        return np.where(np.isfinite(r), r, 1e3 * scale)

    def residual_jac(x: Array) -> Array:
        """∂residual/∂x: the model's (0 on rows the residual replaces)."""
        out = static_jacobian(x, v, a, transient)
        finite = np.isfinite(static_model(x, v, a, transient)) & np.isfinite(out).all(axis=1)
        return np.where(finite[:, None], out, 0.0)

    try:
        sol = optimize.least_squares(residual, x0, jac=residual_jac, bounds=(lo, hi), method="trf",
                                     loss="soft_l1", f_scale=0.02 * scale, x_scale="jac",
                                     max_nfev=2000)
    except (ValueError, np.linalg.LinAlgError) as failure:
        raise AnalysisError(f"joint {joint}: the static-map fit failed ({failure})") from None
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise AnalysisError(f"joint {joint}: the static-map fit did not converge "
                            f"({sol.message})")
    x = np.asarray(sol.x, dtype=np.float64)
    jac = jacobian(residual, x, lo, hi)
    if not both:
        jac[:, C] = 0.0  # the offset is pinned at 0 for one direction
    resid = -residual(x)
    cov = covariance(jac, resid)
    groups = speed_groups(v)
    if len(groups) >= 5:
        cov = jackknife_widened(cov, residual, residual_jac, x, (lo, hi), groups, len(v),
                                method="trf", loss="soft_l1", f_scale=0.02 * scale,
                                x_scale="jac", max_nfev=200)
    return StaticSolution(x, cov, resid, v, tau, a)


def fit_static_map(plateaus: list[PlateauResult], fit: JointFit, prior_vs: float,
                   sigma0: float | None = None, delta: float = 0.0) -> StaticSolution:
    """Fit Fc, Fs, vs, σ2 (and J, c) to the used plateaus; fills ``fit.params`` with fc, fs,
    vs, sigma2 and their status. Given σ0, the bristle transient after each reversal is part of
    the model (:class:`Transient`)."""
    used = fit.used
    if len(used) < 4:
        raise AnalysisError(f"joint {fit.joint}: {len(used)} usable plateaus "
                            f"({len(plateaus) - len(used)} rejected); at least 4 are needed "
                            "for the static friction map")
    transient = None
    if sigma0 is not None and math.isfinite(sigma0) and sigma0 > 0:
        start = np.array([math.inf if p.from_reversal is None else p.from_reversal
                          for p in used])
        length = np.array([max(p.counts, 1.0) * delta for p in used])
        transient = Transient(sigma0, start, length)
    sol = solve_static(used, fit.joint, prior_vs, transient)
    fc, fs, vs, s2, inertia, offset = (float(x) for x in sol.x)
    err = stderrs(sol.cov)
    for key, i in (("fc", FC), ("fs", FS), ("vs", VS), ("sigma2", S2)):
        err[i] = with_model_error(float(err[i]), float(sol.x[i]), key)
    speed = np.abs(sol.v)
    both = bool((sol.v > 0).any() and (sol.v < 0).any())
    fit.inertia = inertia
    if both:
        fit.torque_offset = Estimate(offset, float(err[C]), IDENTIFIED,
                                     note="common to both directions")
    else:
        fit.torque_offset = Estimate(0.0, None, ASSUMED, note="one direction only: taken as 0")
    src = f"static map from {len(used)} plateaus"
    for key, i, value in (("fc", FC, fc), ("sigma2", S2, s2)):
        if err[i] < value:
            fit.params[key] = Estimate(value, float(err[i]), IDENTIFIED, note=src)
        else:
            fit.params[key] = not_determined(f"the fit leaves it uncertain ({value:.3g} ± "
                                             f"{err[i]:.2g})")
    # the Stribeck part: identifiable only if plateaus reach into it and resolve the drop
    slow_enough = speed.min() <= 1.5 * vs
    resolved = (fs - fc > 0.02 * fc and err[FS] < 0.5 * (fs - fc) and err[VS] < 0.5 * vs)
    if slow_enough and resolved:
        fit.params["fs"] = Estimate(fs, float(err[FS]), IDENTIFIED, note=src)
        fit.params["vs"] = Estimate(vs, float(err[VS]), IDENTIFIED, note=src)
        return sol
    why = (f"the slowest usable plateau ({speed.min():.3g} rad/s) does not reach the Stribeck "
           f"region (fitted vs {vs:.3g} rad/s)" if not slow_enough else
           "the plateaus do not resolve the Stribeck drop")
    fit.params["vs"] = not_determined(why)
    bound = fs_lower_bound(sol)
    if bound is None:
        fit.params["fs"] = not_determined(why)
        fit.warnings.append(f"Fs and vs not determined: {why}")
    else:
        fs_min, at = bound
        fit.params["fs"] = Estimate(fs_min, None, BOUND, side="lower", note=(
            f"Fs ≥ g(v) − σ2·v at the plateau at {at:+.3g} rad/s, less "
            f"{one_sided_margin(len(used)):.2g} of its standard errors"))
        fit.warnings.append(f"Fs and vs not identified: {why}; the data give the lower bound "
                            f"Fs ≥ {fs_min:.4g} N·m (from the plateau at {at:+.3g} rad/s), vs "
                            "is not determined")
    return sol


def fs_lower_bound(sol: StaticSolution, risk: float = 0.01) -> tuple[float, float] | None:
    """(Fs_min, the velocity it comes from): a lower bound of Fs that every steady plateau
    guarantees, or None when none gives a positive one.

    At a plateau of mean velocity v, the friction left after the viscous part, the inertial
    part and the common offset, y = sign(v)(τ̄ − J ā − c) − σ2|v|, is the mean of σ0 z over the
    plateau — at most g(v) ≤ Fs (LuGre keeps |σ0 z| ≤ Fs, and Fs ≥ Fc), and short of it by the
    bristle transient. Each y less k of its standard errors (the plateaus' torque scatter about
    the fit, and σ2, J and c through their covariance) is a lower bound of Fs; k makes the
    largest of them hold with probability 1 − risk (:func:`one_sided_margin`)."""
    n = len(sol.v)
    s = np.sign(sol.v)
    _, _, _, s2, inertia, offset = sol.x
    y = s * (sol.tau - inertia * sol.a - offset) - s2 * np.abs(sol.v)
    scatter = float(sol.resid @ sol.resid) / max(n - 6, 1)
    sub = sol.cov[np.ix_([S2, J, C], [S2, J, C])]
    grad = np.column_stack([-np.abs(sol.v), -s * sol.a, -s])  # ∂y/∂(σ2, J, c)
    var = scatter + np.einsum("ij,jk,ik->i", grad, sub, grad)
    k = one_sided_margin(n, risk)
    low = y - k * np.sqrt(np.clip(var, 0.0, None))
    if not np.isfinite(low).any() or np.nanmax(low) <= 0:
        return None
    i = int(np.nanargmax(low))
    return float(low[i]), float(sol.v[i])
