"""σ1 from the bristle experiment: an output-error fit of the encoder angle through the
bristle resonance.

Below breakaway a joint is a mass on the bristle spring: J θ̈ + (σ1 + σ2) θ̇ + σ0 θ = τ
(eq. 35 linearised at z, v → 0; facts.md), resonant at ω_n = √(σ0/J) with the damping
(σ1 + σ2)/J. The ``bristle`` experiment (:func:`vsctl.control.experiments.bristle_plan`) drives
it with open-loop sines stepped through ω_n; :func:`.joint_sim.simulate_joint_sens` — the full
LuGre joint, so the bristles' hysteresis near Fs is in the model, not in σ1 — predicts the
angle from the logged torque, and σ0, σ1 (and J when no inertia is given) minimise its error
in counts, with the static map (Fc, Fs, vs, σ2) from the sweep held as fitted. The damping the
data measure is σ1 + σ2, so σ1's standard error carries σ2's as well as the fit's.

Identified only when the data resolve it: the response spans enough encoder counts, the model
follows the angle (the joint stayed in pre-sliding), the fitted resonance lies among the sines
the logged torque played (σ1 sets the resonance's width, which only sines near it show: fitted
from sines that all lie to one side, σ1 is an extrapolation), well below the loop's Nyquist
frequency, and the standard error is below half the value. Otherwise "not determined", with
the reason and what excitation or encoder would resolve it.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from vsctl.analysis.friction.joint_sim import simulate_joint, simulate_joint_sens
from vsctl.analysis.friction.logdata import Array, JointData
from vsctl.analysis.friction.result import IDENTIFIED, Estimate, not_determined
from vsctl.analysis.friction.uncertainty import (
    correlation_length,
    covariance,
    jackknife_widened,
    stderrs,
)
from vsctl.config.schema import Bristle
from vsctl.errors import LogError
from vsctl.models.lugre import LugreParams

MIN_RESPONSE_COUNTS = 5  # peak-to-peak response of the joint over the sines, at least
MAX_MISFIT = 1.0  # residual RMS in counts beyond which the joint did not stay in pre-sliding
MAX_RELATIVE_SE = 0.5  # σ1 is identified only with se < half its value
MIN_CYCLE_TICKS = 10  # control ticks per cycle of the fitted resonance, at least
# the fitted resonance may lie beyond the lowest or highest sine played by this share of the
# widest gap between two adjacent ones: then it is no farther from a sine than it could be
# between two of them
BAND_MARGIN = 0.5
JACKKNIFE_BLOCKS = 8
# relative model error of σ1 added to the fit's: what the single-joint model leaves out (the
# held joint's residual coupling where the arm is not exactly the one the pose was designed
# from, drive noise, the DAC). Set from benchmarks/bristle_sigma1.py: seed 1 run without it
# left 4 of 10 identified joints outside ±2σ, seed 2 with 10 % 2 of 11; seed 3, run with
# 20 % after it was set, had 11 of 11 inside
MODEL_ERROR = 0.20
StaticMap = tuple[float, float, float, float]  # Fc, Fs, vs, σ2 as fitted


@dataclass(frozen=True)
class BristleFit:
    """What the fit found, whatever σ1's status (for reports and the benchmark)."""

    sigma0: float  # N·m/rad
    sigma1: float  # N·m·s/rad
    inertia: float  # kg·m², fitted or as given
    se_sigma1: float  # the fit's alone, without σ2's
    misfit_counts: float  # residual RMS
    span_counts: float  # peak-to-peak response
    resonance_hz: float  # √(σ0/J)/2π of the fit
    static: StaticMap  # the sweep's Fc, Fs, vs, σ2 the fit held


def fit_bristle(d: JointData, joint: int, step_edges: list[float], static: StaticMap,
                inertia: float | None, s0_start: float) -> BristleFit | None:
    """The output-error fit over the back-to-back sines of ``joint`` (0-based) whose start
    and end times (trial time, s) are ``step_edges`` (the first start, each start after it,
    the last end), or None when it does not converge."""
    fc, fs, vs, s2 = static
    got = _window(d, joint, step_edges)
    if got is None:
        return None
    w, y, tau, z_force, v0, skip = got
    dt = 1.0 / d.fs
    fit_j = inertia is None or not inertia > 0
    j0 = float(inertia) if inertia is not None and inertia > 0 else 0.05
    f_max = max(fs, fc)
    cols = 3 if fit_j else 2

    # an offset and a slope per step are free: a constant torque the model lacks (cogging at
    # the pose, a DAC offset) makes the bristles creep slowly under the sines, which says
    # nothing about the resonance; what is left is the response at the sines' frequencies
    detrended = _detrender(d.t[w][skip:], step_edges)

    def simulated(x: Array) -> tuple[Array, Array]:
        s0, s1 = float(x[0]), float(x[1])
        jj = float(x[2]) if fit_j else j0
        p = LugreParams(s0, s1, s2, fc, f_max, vs)
        z0 = _z0(z_force, f_max, s0)
        pred, dpred = simulate_joint_sens(p, jj, tau, dt, z0, -z0 / s0, substeps=2, v0=v0)
        r = detrended((y - pred)[skip:])
        dr = -detrended(dpred[skip:, :cols])
        return r / d.delta, dr / d.delta

    cache: dict[bytes, tuple[Array, Array]] = {}

    def evaluated(x: Array) -> tuple[Array, Array]:
        key = np.asarray(x, dtype=np.float64).tobytes()
        if key not in cache:
            if len(cache) > 64:
                cache.clear()
            cache[key] = simulated(x)
        return cache[key]

    crit = 2.0 * math.sqrt(s0_start * j0)
    x0 = np.array([s0_start, 0.2 * crit] + ([j0] if fit_j else []))
    lo = np.array([0.2 * s0_start, 0.0] + ([1e-4] if fit_j else []))
    hi = np.array([5.0 * s0_start, 5.0 * crit] + ([100.0] if fit_j else []))
    try:
        sol = optimize.least_squares(lambda x: evaluated(x)[0].copy(), x0,
                                     jac=lambda x: evaluated(x)[1].copy(), bounds=(lo, hi),
                                     x_scale="jac", max_nfev=100)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not sol.success or not np.all(np.isfinite(sol.x)):
        return None
    cov = covariance(sol.jac, sol.fun, correlation_length(sol.fun))
    # and at least the spread over time blocks (leave one out; the whole window is simulated)
    n = len(sol.fun)
    cov = jackknife_widened(cov, lambda x: evaluated(x)[0], lambda x: evaluated(x)[1], sol.x,
                            (lo, hi), np.array_split(np.arange(n), JACKKNIFE_BLOCKS), n,
                            x_scale="jac", max_nfev=10)
    se = stderrs(cov)
    jj = float(sol.x[2]) if fit_j else j0
    return BristleFit(float(sol.x[0]), float(sol.x[1]), jj, float(se[1]),
                      math.sqrt(float(sol.fun @ sol.fun) / n), float(round(np.ptp(y) / d.delta)),
                      math.sqrt(float(sol.x[0]) / jj) / (2 * math.pi), static)


def _window(d: JointData, joint: int, step_edges: list[float]
            ) -> tuple[NDArray[np.intp], Array, Array, float, float, int] | None:
    """The sines' ticks of ``joint``, the angle from their start (rad), the torque sent, the
    state the holding PID left (its mean torque on the bristles, N·m, and the offline
    velocity, rad/s) and the ticks skipped at the release; None when too short to fit."""
    w = d.ticks(step_edges[0], step_edges[-1], closed=False)
    if len(w) < 200:
        return None
    hold = max(1, int(0.05 * d.fs))
    z_force = float(np.mean(d.tau[max(0, w[0] - hold):w[0], joint])) if w[0] > 0 else 0.0
    v0 = float(d.v[w[0], joint])
    skip = max(1, int(0.02 * d.fs))  # the release tick's quantised start
    return w, d.q[w, joint] - d.q[w[0], joint], d.tau[w, joint], z_force, v0, skip


def _z0(z_force: float, f_max: float, sigma0: float) -> float:
    """The bristle deflection that carries the holding torque, rad (within breakaway)."""
    return float(np.clip(z_force, -0.99 * f_max, 0.99 * f_max)) / sigma0


def _detrender(t: Array, step_edges: list[float]) -> Callable[[Array], Array]:
    """``a`` less its own offset and slope over each step (times ``t``, s, from the sines'
    start after the release skip): an offset and a slope per step are free in the fit."""
    t_rel = t - t[0]
    edges = [int(np.searchsorted(t_rel, b - t[0])) for b in step_edges[1:-1]]
    bases = []
    for idx in np.split(np.arange(len(t_rel)), edges):
        tt = t_rel[idx] - t_rel[idx].mean() if len(idx) else t_rel[idx]
        b = np.column_stack([np.ones(len(idx)), tt])
        bases.append((idx, b, np.linalg.pinv(b)))

    def detrended(a: Array) -> Array:
        out = np.empty_like(a)
        for idx, b, bp in bases:
            out[idx] = a[idx] - b @ (bp @ a[idx])
        return out

    return detrended


@dataclass(frozen=True)
class BristleCurve:
    """The fitted model's angle over a joint's sines beside the encoder's, as the fit compares
    them (for the report): each step's offset and slope, free in the fit, matched."""

    t: Array  # trial time, s, from the sines' first tick after the release skip
    counts: Array  # the encoder angle from the sines' start, counts
    model: Array | None  # the fitted model's, counts (None: no fit)


def bristle_curve(d: JointData, joint: int, step_edges: list[float], fit: BristleFit | None
                  ) -> BristleCurve | None:
    """The encoder over ``joint``'s sines and the model of ``fit`` driven by the logged torque
    (as :func:`fit_bristle` simulates it; None: the data alone), or None when the window is
    too short."""
    got = _window(d, joint, step_edges)
    if got is None:
        return None
    w, y, tau, z_force, v0, skip = got
    t, data = d.t[w][skip:], y[skip:]
    if fit is None:
        return BristleCurve(t, data / d.delta, None)
    fc, fs, vs, s2 = fit.static
    f_max = max(fs, fc)
    p = LugreParams(fit.sigma0, fit.sigma1, s2, fc, f_max, vs)
    z0 = _z0(z_force, f_max, fit.sigma0)
    model = simulate_joint(p, fit.inertia, tau, 1.0 / d.fs, z0, substeps=2, v0=v0)[skip:]
    # the model with the trend the fit leaves free: data − (data − model) detrended
    matched = data - _detrender(t, step_edges)(data - model)
    return BristleCurve(t, data / d.delta, matched / d.delta)


def sigma1_estimate(d: JointData, joint: int, step_edges: list[float] | None,
                    static: StaticMap, sigma2: Estimate, inertia: float | None,
                    s0_start: float) -> tuple[Estimate, BristleFit | None]:
    """σ1 of ``joint`` (0-based) with its status, and the fit, from the bristle sines at
    ``step_edges`` (as :func:`fit_bristle` takes them; None: no bristle data). ``sigma2`` is
    the sweep's estimate (its standard error adds to σ1's); ``s0_start`` where the σ0 search
    starts (the identified σ0, or the configuration's); ``inertia`` J at the pose, or None to
    fit it."""
    if step_edges is None:
        return not_determined("no bristle data (record a bristle experiment: small-amplitude "
                              "sines through the resonance √(σ0/J))"), None
    bf = fit_bristle(d, joint, step_edges, static, inertia, s0_start)
    if bf is None:
        return not_determined("the output-error fit of the bristle sines did not "
                              "converge"), None
    se2 = sigma2.stderr if sigma2.stderr is not None else 0.0
    se = math.sqrt(bf.se_sigma1**2 + se2**2 + (MODEL_ERROR * max(bf.sigma1, 0.0))**2)
    if bf.span_counts < MIN_RESPONSE_COUNTS:
        why = (f"the bristle sines moved the joint {bf.span_counts:.0f} encoder counts peak to "
               f"peak (< {MIN_RESPONSE_COUNTS}): quantisation hides the resonance")
    elif bf.misfit_counts > MAX_MISFIT:
        why = (f"the angle does not follow the pre-sliding model (residual "
               f"{bf.misfit_counts:.2f} counts RMS, > {MAX_MISFIT:g}): the bristles broke "
               "away or the joint vibrated; lower the sines' deflection")
    elif (missed := resonance_missed(d, joint, step_edges, bf.resonance_hz)) is not None:
        why = missed
    elif bf.resonance_hz * MIN_CYCLE_TICKS > d.fs:
        why = (f"the fitted resonance {bf.resonance_hz:.3g} Hz is not resolved by the "
               f"{d.fs:g} Hz loop (< {MIN_CYCLE_TICKS} ticks a cycle)")
    elif not (bf.sigma1 > 0 and se < MAX_RELATIVE_SE * bf.sigma1):
        # the fit's error is set by the quantised response: k× more counts of response (a
        # larger deflection, up to Fs/σ0, or an encoder of k× the counts) shrinks it ≈ k×
        k = bf.se_sigma1 / (MAX_RELATIVE_SE * max(bf.sigma1, 1e-12))
        limit = (" σ2's own error alone exceeds that: a sweep resolving σ2 better is needed"
                 if se2 >= MAX_RELATIVE_SE * max(bf.sigma1, 0.0) else
                 f" about {k:.2g}× more counts of response (a larger deflection within "
                 "Fs/σ0, or a finer encoder) would resolve it")
        why = (f"the data leave it uncertain (σ1 = {bf.sigma1:.3g} ± {se:.2g} N·m·s/rad, "
               f"σ2's error included; > {MAX_RELATIVE_SE:.0%} of the value);{limit}")
    else:
        return Estimate(bf.sigma1, se, IDENTIFIED, note=(
            f"output-error fit of the bristle sines: resonance {bf.resonance_hz:.3g} Hz, "
            f"response {bf.span_counts:.0f} counts peak to peak, residual "
            f"{bf.misfit_counts:.2f} counts RMS; σ1 = fitted damping − σ2")), bf
    return not_determined(why), bf


def played_frequencies(d: JointData, joint: int, step_edges: list[float]) -> Array:
    """Each sine's frequency as the logged torque of ``joint`` (0-based) played it, Hz, one per
    step of ``step_edges`` (steps of fewer than 4 ticks, or whose torque is constant, left
    out): k/(step length) for the strongest bin k ≥ 1 of the step's DFT — a step lasts a whole
    number of cycles, so its sine falls on bin k = its cycle count."""
    out = []
    for a, b in itertools.pairwise(step_edges):
        w = d.ticks(a, b, closed=False)
        if len(w) < 4 or not b > a:
            continue
        x = d.tau[w, joint]
        spectrum = np.abs(np.fft.rfft(x - x.mean()))[1:]
        if not np.any(spectrum > 0):
            continue  # no sine played
        out.append((1 + int(np.argmax(spectrum))) / (b - a))
    return np.array(out, dtype=np.float64)


def resonance_missed(d: JointData, joint: int, step_edges: list[float], resonance_hz: float
                     ) -> str | None:
    """Why σ1 is not determined when the fitted resonance ``resonance_hz`` lies outside the
    sines of ``joint`` (0-based) the logged torque played — beyond the lowest or the highest by
    more than :data:`BAND_MARGIN` of the widest gap between two adjacent ones — and what would
    resolve it; None when it lies among them."""
    f = np.sort(played_frequencies(d, joint, step_edges))
    if len(f) == 0:
        return "the logged torque plays no sine over the bristle steps listed in the log"
    margin = BAND_MARGIN * float(np.max(np.diff(f))) if len(f) > 1 else 0.0
    lo, hi = float(f[0]), float(f[-1])
    if lo - margin <= resonance_hz <= hi + margin:
        return None
    return (f"the fitted resonance {resonance_hz:.3g} Hz lies outside the sines played, "
            f"{lo:.3g}–{hi:.3g} Hz, by more than half their widest spacing ({margin:.2g} Hz): "
            "they did not excite the resonance whose width σ1 sets; "
            + _rerun(d, joint, lo, resonance_hz))


def _rerun(d: JointData, joint: int, played_lo: float, resonance_hz: float) -> str:
    """The ``--set`` lines that record the bristle sines of ``joint`` again around
    ``resonance_hz``, from the log's configuration (the one they were designed from: its
    lowest sine, ``played_lo`` Hz, is band[0] × its design's resonance). The band is moved so
    that the fitted resonance sits where the design's did in it (its geometric middle when the
    band left the design's resonance out): every joint's sines by one factor; or the joint's σ0
    so that its design's resonance moves by that factor alone."""
    where = f"record the bristle experiment again with sines around {resonance_hz:.3g} Hz"
    try:
        config = d.log.config
    except LogError as err:
        return f"{where} (the log's configuration gives no design to start from: {err})"
    design = config.experiments.bristle
    lo, hi = design.band
    anchor = 1.0 if lo < 1.0 < hi else math.sqrt(lo * hi)
    scale = resonance_hz / (played_lo / lo) / anchor
    sigma0 = list(config.friction.sigma0)
    sigma0[joint] *= scale**2  # √(σ0/J) × scale at the same J
    options = [f"--set friction.sigma0=[{sigma0[0]:.4g}, {sigma0[1]:.4g}] (joint "
               f"{joint + 1}'s sines alone × {scale:.3g})"]
    band = (lo * scale, hi * scale)
    accepted = next(f for f in dataclasses.fields(Bristle) if f.name == "band").metadata["check"]
    if accepted.lo <= band[0] and band[1] <= accepted.hi:
        options.insert(0, f"--set experiments.bristle.band=[{band[0]:.3g}, {band[1]:.3g}] "
                          f"(every joint's sines × {scale:.3g})")
    text = (f"{where}: from the configuration these sines were designed from, with "
            + " or ".join(options))
    top = hi * scale * played_lo / lo
    if top * design.min_cycle_ticks > config.rates.control_hz:
        text += (f"; but the plan refuses sines up to {top:.3g} Hz at rates.control_hz = "
                 f"{config.rates.control_hz:g} (experiments.bristle.min_cycle_ticks = "
                 f"{design.min_cycle_ticks})")
    return text
