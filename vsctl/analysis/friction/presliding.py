"""σ0 from pre-sliding torque ramps (docs/friction.md, "σ0"): the quasi-static model's estimate
(:func:`presliding_displacement`), then an output-error fit of the encoder angle
(:func:`fit_dynamic`); identified, or the lower bound the data guarantee.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from vsctl.analysis.friction.joint_sim import simulate_joint_sens
from vsctl.analysis.friction.logdata import Array, JointData
from vsctl.analysis.friction.result import (
    BOUND,
    IDENTIFIED,
    Estimate,
    JointFit,
    not_determined,
)
from vsctl.analysis.friction.uncertainty import (
    correlation_length,
    covariance,
    jackknife_widened,
    stderrs,
    with_model_error,
)
from vsctl.errors import AnalysisError
from vsctl.models.lugre import LugreParams

MIN_PRESLIDING_COUNTS = 5
# residual RMS of the pre-sliding fit (counts) beyond which the joint did not stay in pre-sliding
MAX_PRESLIDING_MISFIT = 1.5
# share of the ramps' rise time (0 to peak) from which on the fitted relaxation time
# (σ1 + σ2)/σ0 makes the response a creep, not a bristle spring (fit_dynamic; docs/friction.md)
MAX_RELAXATION_SHARE = 0.4
EDGE_TOLERANCE = 1e-6  # share of σ0's search range within which a solution is on its edge
JACKKNIFE_BLOCKS = 8  # time blocks of the pre-sliding residuals for the σ0 jackknife
RESIDUALS_KEPT = 32  # simulated residuals and Jacobians kept for reuse
StaticMap = tuple[float, float, float, float]  # Fc, Fs, vs, σ2 as fitted


def presliding_displacement(tau: Array, fs_nm: float) -> Array:
    """Quasi-static LuGre pre-sliding: the displacement times σ0 produced by a torque history.

    Stuck and slow, F ≈ σ0 z = τ, and ż = ẋ(1 − sign(ẋ)·σ0 z / Fs) (g(v) → Fs at v → 0), so
    dx = dτ / (σ0 (1 − sign(dτ)·τ/Fs)): σ0·x is a function of the torque alone — the loading
    branch −Fs·ln(1 − τ/Fs), the unloading branch Fs·ln(1 + τ/Fs), and the creep between them.
    """
    dtau = np.diff(tau, prepend=tau[0])
    ratio = np.clip(np.sign(dtau) * tau / fs_nm, -0.999, 0.999)
    return np.asarray(np.cumsum(dtau / (1.0 - ratio)))


def fit_sigma0(d: JointData, joint: int, fit: JointFit, ramps: list[tuple[float, float]],
               static: StaticMap, inertia: float | None = None) -> None:
    """σ0 by an output-error fit of the encoder angle on the pre-sliding ramps (``static``:
    the fitted Fc, Fs, vs, σ2, used as they are whatever their status), or the lower bound the
    data guarantee when the motion spans too few counts or does not follow the model. Fills
    ``fit.params["sigma0"]``."""
    windows = [d.ticks(t0, t1, closed=False) for t0, t1 in ramps]
    windows = [w for w in windows if len(w) > 100]
    if not windows:
        fit.params["sigma0"] = not_determined("no pre-sliding data (record a presliding "
                                              "experiment)")
        fit.warnings.append("σ0 not determined: no pre-sliding data (record a presliding "
                            "experiment)")
        return
    span = max(float(np.ptp(d.q[w, joint])) / d.delta for w in windows)
    peak = max(float(np.max(np.abs(d.tau[w, joint]))) for w in windows)
    # the joint stayed stuck under the ramps, so Fs exceeds their peak: a bound the data give
    # even when the sweep's Fs is biased low (the model diverges as τ → Fs)
    fs_nm = max(static[1], peak / 0.95)

    def report_bound(why: str) -> None:
        """σ0 ≥ the peak torque over one count more than the joint moved: under a ramp to the
        peak the bristles deflect at least peak/σ0 (the loading branch lies above τ/σ0), and
        the encoder shows the angle's range to within one count."""
        bound = peak / ((span + 1.0) * d.delta)
        fit.params["sigma0"] = Estimate(bound, None, BOUND, side="lower", note=(
            f"a torque of {peak:.3g} N·m moved the joint less than {span + 1:.0f} counts"))
        fit.warnings.append(f"σ0 not identified: {why}; the data give the lower bound "
                            f"σ0 ≥ {bound:.4g} N·m/rad (a torque of {peak:.3g} N·m moved the "
                            f"joint less than {span + 1:.0f} counts)")

    if span < MIN_PRESLIDING_COUNTS:
        report_bound(f"pre-sliding spans {span:.1f} encoder counts (< "
                     f"{MIN_PRESLIDING_COUNTS})")
        return
    # x = x0 + X(τ)/σ0 with one offset x0 a window
    onehot = np.repeat(np.eye(len(windows)), [len(w) for w in windows], axis=0)
    design = np.column_stack([np.concatenate([presliding_displacement(d.tau[w, joint], fs_nm)
                                              for w in windows]), onehot])
    # the encoder truncates: the angle is on average half a count above its reading
    y = np.concatenate([d.q[w, joint] + 0.5 * d.delta for w in windows])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    inv_s0 = float(coef[0])
    resid = y - design @ coef
    if not inv_s0 > 0:
        raise AnalysisError(f"joint {fit.joint}: the pre-sliding fit did not converge (the "
                            "angle does not follow the torque ramps)")
    s0 = 1.0 / inv_s0
    cov = covariance(design, resid, correlation_length(resid))
    stderr = with_model_error(float(stderrs(cov)[0]) * s0**2, s0, "sigma0")
    misfit = math.sqrt(float(resid @ resid) / len(resid)) / d.delta
    method = "quasi-static pre-sliding model"
    dynamic = fit_dynamic(d, joint, fit, windows, static, s0, inertia)
    if dynamic is not None:
        # σ1 is fitted too, as the ringing's damping, but not reported (docs/friction.md)
        s0, stderr, misfit, unresolved = dynamic
        if unresolved:
            report_bound(unresolved)
            return
        method = "output-error fit of the joint's dynamics"
    if misfit > MAX_PRESLIDING_MISFIT:
        report_bound(f"the angle does not follow the pre-sliding model (residual "
                     f"{misfit:.1f} counts RMS, > {MAX_PRESLIDING_MISFIT:g}): the joint slipped "
                     "or vibrated under the ramps; lower experiments.presliding.peak_fraction")
        return
    deflection = fs_nm / s0 / d.delta  # pre-sliding span Fs/σ0 in counts
    if deflection < MIN_PRESLIDING_COUNTS:
        report_bound(f"the fitted pre-sliding span Fs/σ0 is {deflection:.1f} encoder counts "
                     f"(< {MIN_PRESLIDING_COUNTS}; the rest of the motion was creep)")
        return
    if not stderr < s0:
        report_bound(f"the fit leaves it uncertain ({s0:.3g} ± {stderr:.2g} N·m/rad)")
        return
    fit.params["sigma0"] = Estimate(s0, stderr, IDENTIFIED, note=(
        f"{method} on {len(windows)} pre-sliding ramp windows spanning {span:.0f} counts "
        f"(residual {misfit:.2f} counts RMS)"))


def fit_dynamic(d: JointData, joint: int, fit: JointFit, windows: list[NDArray[np.int64]],
                static: StaticMap, s0_guess: float, inertia: float | None
                ) -> tuple[float, float, float, str] | None:
    """(σ0, its stderr, residual RMS in counts, why the solution does not resolve σ0
    (:func:`unresolved`) or "") of the output-error fit, or None when it does not converge."""
    fc, fs, vs, s2 = static
    dt = 1.0 / d.fs
    hold = max(1, int(0.05 * d.fs))
    # the state the holding controller left: the bristles carry its mean torque, the joint
    # moves at the offline velocity
    z_force = [float(np.mean(d.tau[max(0, w[0] - hold):w[0], joint])) if w[0] > 0 else 0.0
               for w in windows]
    v_start = [float(d.v[w[0], joint]) for w in windows]
    ys = [d.q[w, joint] - d.q[w[0], joint] for w in windows]
    # compare from each window's first torque peak on: by then the loading has wiped out most
    # of the start state's memory (the holding PD may have left the joint chattering)
    firsts = [int(np.argmax(np.abs(d.tau[w, joint]) >= 0.95 * np.max(np.abs(d.tau[w, joint]))))
              for w in windows]
    fit_j = inertia is None or not inertia > 0
    j0 = inertia if inertia is not None and inertia > 0 else max(fit.inertia or 0.0, 0.01)
    f_max = max(fs, fc)

    cols = 3 if fit_j else 2  # the first columns of simulate_joint_sens's ∂x/∂(σ0, σ1, J)
    # the last residuals and Jacobians by parameter vector: least_squares asks for the
    # Jacobian where it just asked for the residual, and every jackknife refit starts from
    # the fit's solution (a pure function of x: a hit gives the same numbers, only sooner)
    seen: dict[bytes, tuple[Array, Array]] = {}

    def evaluated(x: Array) -> tuple[Array, Array]:
        key = np.asarray(x, dtype=np.float64).tobytes()
        got = seen.pop(key, None)
        if got is None:
            got = simulated(x)
            if len(seen) >= RESIDUALS_KEPT:
                del seen[next(iter(seen))]  # the least recently used
        seen[key] = got
        return got

    def simulated(x: Array) -> tuple[Array, Array]:
        """The residual (counts) and its Jacobian by x, from one sensitivity simulation per
        window: the residual is y − x_sim, less its mean, so its Jacobian is −∂x_sim/∂θ less
        the column means."""
        s0, s1 = x[0], x[1]
        jj = x[2] if fit_j else j0
        p = LugreParams(s0, s1, s2, fc, f_max, vs)
        parts, jacs = [], []
        for w, y, zf, v0, k in zip(windows, ys, z_force, v_start, firsts, strict=True):
            z0 = float(np.clip(zf, -f_max, f_max)) / s0  # ∂z0/∂σ0 = −z0/σ0
            pred, dpred = simulate_joint_sens(p, jj, d.tau[w, joint], dt, z0, -z0 / s0,
                                              substeps=2, v0=v0)
            r = (y - pred)[k:]
            parts.append(r - r.mean())  # the offset within a count is free
            dr = dpred[k:, :cols]
            jacs.append(dr.mean(axis=0) - dr)
        return np.concatenate(parts) / d.delta, np.vstack(jacs) / d.delta

    crit = 2.0 * math.sqrt(s0_guess * j0)  # critical damping of the pre-sliding spring
    x0 = [s0_guess, 0.1 * crit] + ([j0] if fit_j else [])
    lo = [0.2 * s0_guess, 0.0] + ([1e-4] if fit_j else [])
    hi = [5.0 * s0_guess, 10.0 * crit] + ([100.0] if fit_j else [])
    if fit.presliding_x is not None and len(fit.presliding_x) == len(x0):
        x0 = list(fit.presliding_x)  # the previous pass's solution
    x0 = list(np.clip(x0, np.array(lo) * (1 + 1e-9), np.array(hi) * (1 - 1e-9)))
    try:
        sol = optimize.least_squares(lambda x: evaluated(x)[0].copy(), np.array(x0),
                                     jac=lambda x: evaluated(x)[1].copy(), bounds=(lo, hi),
                                     x_scale="jac", max_nfev=100)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not sol.success or not np.all(np.isfinite(sol.x)):
        return None
    fit.presliding_x = tuple(float(x) for x in sol.x)
    # the residuals are correlated over many ticks (ringing, quantisation steps): count one
    # independent sample per correlation length
    cov = covariance(sol.jac, sol.fun, correlation_length(sol.fun))
    # and at least the spread of the fit over time blocks: leave one block of the residuals
    # out at a time (the whole window is still simulated, so the state stays continuous)
    n = len(sol.fun)
    cov = jackknife_widened(cov, lambda x: evaluated(x)[0], lambda x: evaluated(x)[1], sol.x,
                            (lo, hi), np.array_split(np.arange(n), JACKKNIFE_BLOCKS), n,
                            x_scale="jac", max_nfev=50)
    err = stderrs(cov)
    misfit = math.sqrt(float(sol.fun @ sol.fun) / len(sol.fun))
    s0 = float(sol.x[0])
    rise_s = min(firsts) / d.fs  # each window's start to its first torque peak
    return s0, with_model_error(float(err[0]), s0, "sigma0"), misfit, unresolved(
        sol.x, lo, hi, s2, rise_s)


def unresolved(x: Array, lo: list[float], hi: list[float], sigma2: float, rise_s: float
               ) -> str:
    """Why the output-error solution ``x`` = (σ0, σ1[, J]) inside the box ``lo``…``hi`` does
    not resolve σ0 ("" when it does): a creep response — the fitted relaxation time
    (σ1 + σ2)/σ0 at least :data:`MAX_RELAXATION_SHARE` of ``rise_s``, the ramps' rise from 0
    to their peak (:func:`fit_dynamic`) — or σ0 on the box's edge."""
    s0, s1 = float(x[0]), float(x[1])
    relax = (s1 + sigma2) / s0
    if relax >= MAX_RELAXATION_SHARE * rise_s:
        return (f"the pre-sliding fit follows the angle as a creep, not a bristle spring: its "
                f"relaxation time (σ1 + σ2)/σ0 = {relax:.3g} s (σ1 + σ2 = {s1 + sigma2:.3g} "
                f"N·m·s/rad at σ0 = {s0:.3g}) is {relax / rise_s:.2g} of the ramps' "
                f"{rise_s:.3g} s rise (at most {MAX_RELAXATION_SHARE:g}), so a softer σ0 with "
                "more damping follows it as well (a joint shaken under the ramps — e.g. by "
                "the other joint's holding controller through the inertial coupling — "
                "creeps)")
    edge = EDGE_TOLERANCE * (hi[0] - lo[0])
    if s0 <= lo[0] + edge or s0 >= hi[0] - edge:
        side = "lower" if s0 <= lo[0] + edge else "upper"
        return (f"the pre-sliding fit ran to the {side} end of its σ0 range ({s0:.4g} in "
                f"{lo[0]:.4g}…{hi[0]:.4g} N·m/rad): the angle does not pin σ0")
    return ""
