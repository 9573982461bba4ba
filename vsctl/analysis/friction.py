"""LuGre friction identification from logs (paper eq. 35), with honest uncertainty.

Static map from constant-velocity plateaus. Each plateau gives a velocity from its position
change (encoder counts, not the rig's lagged ``qd``), a torque mean weighted so that its inertial
part is J times the mean acceleration measured from the offline velocity at its ends, and the
distance from the joint's last turning point; the fit

    τ̄ = sign(v)·g(v)·(1 − d) + σ2·v + J·ā + c,   g(v) = Fc + (Fs − Fc)·exp(−(v/vs)²)

by bounded robust least squares (``scipy.optimize.least_squares``, trf, soft-L1, x_scale="jac")
gives Fc, Fs, vs, σ2 — with J absorbing plateaus not quite at steady speed, c a torque offset
common to both directions, and d the share of the bristle transient after a reversal left in the
mean (:class:`Transient`, once σ0 is known). Plateaus are rejected, each with its reason: too
few encoder counts, stick-slip (the velocity stops or reverses), not at steady speed, saturated
torque.

σ0 from pre-sliding ramps by an output-error fit: a one-joint model (inertia and LuGre with the
static map) driven by the logged torque predicts the encoder angle; σ0 minimises the error.
Identified only when the pre-sliding spans enough counts (default 5) and the model follows the
angle; otherwise the bound the data support is reported. σ1 is not identifiable from these
experiments: it is set from a stated damping ratio of the stick dynamics,
σ1 = 2ζ√(σ0 J) − σ2 (ζ = 1), status ``assumed``.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from vsctl.errors import AnalysisError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import arm_params_from_config, inertia_matrix
from vsctl.models.lugre import LugreParams, passivity_warning
from vsctl.velocity import offline

Array = NDArray[np.float64]

MIN_PLATEAU_COUNTS = 10
SETTLE_COUNTS = 24  # ≈ 4 bristle distance constants Fs/σ0 of ~6 counts (docs/friction.md)
SETTLE_LENGTHS = 5.0  # with σ0 identified: skip five bristle lengths Fs/σ0 of each plateau
MIN_PRESLIDING_COUNTS = 5
# residual RMS of the pre-sliding fit beyond which the joint did not stay in pre-sliding
# (quantisation alone gives 0.29 counts; slow ramps that stay stuck fit within ~0.8)
MAX_PRESLIDING_MISFIT = 1.5
STICK_FRACTION = 0.05  # share of a plateau stopped or reversed that makes it stick-slip
MAX_REL_STD = 0.25  # velocity std / mean beyond which a plateau is not at steady speed
DAMPING_RATIO = 1.0  # stated ζ for σ1


@dataclass(frozen=True)
class Estimate:
    value: float
    stderr: float | None
    status: str  # identified | bound | assumed

    def as_dict(self) -> dict[str, Any]:
        return {"value": self.value, "stderr": self.stderr, "status": self.status}


@dataclass(frozen=True)
class PlateauResult:
    joint: int
    t_start: float
    t_end: float
    velocity: float  # from position change, rad/s
    torque: float  # mean, N·m
    accel: float  # mean, rad/s²
    counts: float
    rejected: str | None  # reason, or None if used
    source: str  # path of the log
    # distance (rad) from the last velocity reversal to the start of the measured stretch, or
    # None when the data show none before it (the bristles are then taken as settled)
    from_reversal: float | None = None


@dataclass
class JointFit:
    joint: int
    params: dict[str, Estimate] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    plateaus: list[PlateauResult] = field(default_factory=list)
    inertia: float | None = None
    torque_offset: Estimate | None = None  # N·m, common to both directions
    presliding_x: tuple[float, ...] | None = None  # last output-error solution (a start)
    direction: str = "both"

    @property
    def used(self) -> list[PlateauResult]:
        return [p for p in self.plateaus if p.rejected is None]

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"joint": self.joint}
        for name in ("fc", "fs", "vs", "sigma0", "sigma1", "sigma2"):
            est = self.params.get(name)
            out[name] = est.as_dict() if est else None
        out["warnings"] = list(self.warnings)
        out["plateaus_used"] = len(self.used)
        out["plateaus_rejected"] = len(self.plateaus) - len(self.used)
        out["rejections"] = [{"t_start": p.t_start, "velocity": p.velocity,
                              "reason": p.rejected} for p in self.plateaus if p.rejected]
        out["inertia"] = self.inertia
        out["torque_offset"] = self.torque_offset.as_dict() if self.torque_offset else None
        if self.direction != "both":
            out["direction"] = self.direction
        return out


@dataclass(frozen=True)
class JointData:
    t: Array
    q: Array  # (T, 2) from counts
    v: Array  # (T, 2) offline velocity
    tau: Array  # (T, 2) sent
    saturated: NDArray[np.bool_]  # (T, 2)
    delta: float
    fs: float
    source: str
    log: TrialLog

    @cached_property
    def v_avg(self) -> Array:
        """The offline velocity's 0.1 s moving average (T, 2): steady enough to tell a plateau
        and a reversal from quantisation dither."""
        n = max(3, int(0.1 * self.fs))
        kernel = np.ones(n) / n
        return np.column_stack([np.convolve(self.v[:, j], kernel, mode="same")
                                for j in range(self.v.shape[1])])


def joint_data(log: TrialLog) -> JointData:
    enc = log.channel(S.TOPIC_ENCODER, "friction identification")
    tq = log.channel(S.TOPIC_TORQUE, "friction identification")
    table = log.rig_config_table
    try:
        cpr = int(table["encoder"]["cpr"])
        fs = float(table["rates"]["control_hz"])
        tau_max = np.asarray(table["robot"]["tau_max"], dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        raise LogError(f"{log.path}: rig_config lacks encoder.cpr, rates.control_hz or "
                       "robot.tau_max, which friction identification needs") from None
    if len(enc) != len(tq):
        raise LogError(f"{log.path}: /rig/encoder ({len(enc)}) and /rig/torque ({len(tq)}) "
                       "have different sample counts")
    counts = np.asarray(enc["counts"], dtype=np.float64)
    tau = np.asarray(tq["tau"], dtype=np.float64)
    demand = np.asarray(tq["tau_demand"], dtype=np.float64)
    if not (np.isfinite(counts).all() and np.isfinite(tau).all()):
        raise LogError(f"{log.path}: NaN samples in /rig/encoder or /rig/torque")
    delta = 2 * math.pi / cpr
    q = counts * delta
    v = offline.zero_phase(q, fs)
    return JointData(np.asarray(enc["t"], dtype=np.float64), q, v, tau,
                     np.abs(demand) >= tau_max * (1 - 1e-9), delta, fs, str(log.path), log)


def listed_plateaus(log: TrialLog) -> list[tuple[int, float, float]] | None:
    raw = log.experiment_params.get("plateaus")
    if not isinstance(raw, list):
        return None
    out = []
    for p in raw:
        try:
            out.append((int(p["joint"]) - 1, float(p["t_start"]), float(p["t_end"])))
        except (KeyError, TypeError, ValueError):
            raise LogError(f"{log.path}: experiment_params.plateaus entries need joint, "
                           "t_start and t_end") from None
    return out


def detect_plateaus(d: JointData, joint: int, min_s: float = 0.4,
                    rel_tol: float = 0.08) -> list[tuple[int, float, float]]:
    """Constant-speed stretches found in the data: the offline velocity stays within
    ±rel_tol of its running median for at least min_s, while moving."""
    v = d.v[:, joint]
    vm = d.v_avg[:, joint]
    moving = np.abs(vm) > 2 * d.delta  # more than 2 counts a second
    out: list[tuple[int, float, float]] = []
    i = 0
    T = len(v)
    step = max(1, int(0.05 * d.fs))
    while i < T:
        if not moving[i]:
            i += step
            continue
        j = i
        ref = vm[i]
        while j + step < T and moving[j + step] and abs(vm[j + step] - ref) <= rel_tol * abs(
                ref) and math.copysign(1, vm[j + step]) == math.copysign(1, ref):
            j += step
        if d.t[j] - d.t[i] >= min_s:
            out.append((joint, float(d.t[i]), float(d.t[j])))
            i = j + step
        else:
            i += step
    return out


def measure_plateau(d: JointData, joint: int, t0: float, t1: float,
                    settle_counts: float = SETTLE_COUNTS) -> PlateauResult:
    """Velocity, torque and acceleration of one plateau, and whether to use it.

    Its start is skipped: 20 % of its time, and at least until the joint has travelled
    SETTLE_COUNTS — LuGre bristles settle over a distance (≈ Fs/σ0, a few counts), not a time,
    so a slow plateau entered from the opposite direction still has its friction building up
    long after the velocity is steady."""
    t_skip = t0 + 0.2 * (t1 - t0)
    span = (d.t >= t0) & (d.t <= t1)
    if span.any():
        q = d.q[span, joint]
        moved = np.abs(q - q[0]) >= settle_counts * d.delta
        if moved.any():
            t_skip = max(t_skip, float(d.t[span][int(np.argmax(moved))]))
        else:
            t_skip = t1
    t0 = t_skip
    m = (d.t >= t0) & (d.t <= t1)
    idx = np.nonzero(m)[0]
    if len(idx) < 10:
        return PlateauResult(joint + 1, t0, t1, 0.0, 0.0, 0.0, 0.0, "shorter than 10 ticks",
                             d.source)
    q = d.q[idx, joint]
    T = d.t[idx[-1]] - d.t[idx[0]]
    dq = q[-1] - q[0]
    vel = dq / T
    counts = abs(dq) / d.delta
    # velocity averaged over each end's 10 %; the torque averaged with the trapezoid those two
    # averages imply, so that its inertial part is exactly J times this mean acceleration
    edge = max(5, len(idx) // 10)
    weights = trapezoid(len(idx), edge)
    tau = float(np.average(d.tau[idx, joint], weights=weights))
    acc = float((d.v[idx[-edge:], joint].mean() - d.v[idx[:edge], joint].mean())
                / (d.t[idx[-edge:]].mean() - d.t[idx[:edge]].mean()))
    vv = d.v[idx, joint]
    reason = None
    if counts < MIN_PLATEAU_COUNTS:
        reason = f"travels {counts:.1f} encoder counts (< {MIN_PLATEAU_COUNTS})"
    elif d.saturated[idx, joint].any():
        reason = "torque saturated"
    elif np.mean(vv * math.copysign(1.0, vel) < 0.2 * abs(vel)) > STICK_FRACTION:
        reason = "stick-slip: the joint stops or reverses within the plateau"
    elif np.std(vv) > MAX_REL_STD * abs(vel):
        reason = (f"not at steady speed (velocity std {100 * np.std(vv) / abs(vel):.0f} % "
                  "of the mean)")
    return PlateauResult(joint + 1, t0, t1, float(vel), tau, acc, float(counts), reason,
                         d.source, _distance_from_reversal(d, joint, idx[0], vel))


def trapezoid(n: int, edge: int) -> Array:
    """Weights w, rising over the first ``edge`` ticks, flat, falling over the last, with
    Σ w·a·dt = (trapezoidal mean of the velocity over the last ``edge`` ticks) − (the same over
    the first): the torque mean weighted by w holds J times the end-averaged acceleration."""
    ramp = (np.arange(edge) + 0.5) / edge
    w = np.ones(n)
    w[:edge] = ramp
    w[n - edge:] = ramp[::-1]
    return w


def _distance_from_reversal(d: JointData, joint: int, k: int, vel: float) -> float | None:
    """How far the joint is at tick k past its last turning point: the extreme position since
    it last moved the other way (faster than a quarter of |vel|). None when it never did."""
    sign = math.copysign(1.0, vel)
    before = np.nonzero(d.v_avg[:k, joint] * sign < -0.25 * abs(vel))[0]
    if not len(before):
        return None
    turn = float(np.min(d.q[before[-1]:k + 1, joint] * sign))
    return float(d.q[k, joint] * sign - turn)


def _static(x: Array, v: Array, a: Array, transient: Transient | None = None) -> Array:
    fc, fs, vs, s2, inertia, offset = x
    g = fc + (fs - fc) * np.exp(-((v / vs) ** 2))
    if transient is not None:
        g = g * (1.0 - transient.deficit(g))
    out: Array = np.sign(v) * g + s2 * v + inertia * a + offset
    return out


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


def fit_static_map(plateaus: list[PlateauResult], fit: JointFit, prior_vs: float,
                   sigma0: float | None = None, delta: float = 0.0) -> None:
    """Fit Fc, Fs, vs, σ2 (and J) to the used plateaus; fills ``fit.params``. Given σ0, the
    bristle transient after each reversal is part of the model (:class:`Transient`)."""
    used = fit.used
    if len(used) < 4:
        raise AnalysisError(f"joint {fit.joint}: {len(used)} usable plateaus "
                            f"({len(plateaus) - len(used)} rejected); at least 4 are needed "
                            "for the static friction map")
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

    transient = None
    if sigma0 is not None and math.isfinite(sigma0) and sigma0 > 0:
        start = np.array([math.inf if p.from_reversal is None else p.from_reversal
                          for p in used])
        length = np.array([max(p.counts, 1.0) * delta for p in used])
        transient = Transient(sigma0, start, length)

    def residual(x: Array) -> Array:
        r = _static(x, v, a, transient) - tau
        return np.where(np.isfinite(r), r, 1e3 * scale)

    try:
        sol = optimize.least_squares(residual, x0, bounds=(lo, hi), method="trf",
                                     loss="soft_l1", f_scale=0.02 * scale, x_scale="jac",
                                     max_nfev=2000)
    except (ValueError, np.linalg.LinAlgError) as failure:
        raise AnalysisError(f"joint {fit.joint}: the static-map fit failed ({failure})"
                            ) from None
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise AnalysisError(f"joint {fit.joint}: the static-map fit did not converge "
                            f"({sol.message})")
    fc, fs, vs, s2, inertia, offset = (float(x) for x in sol.x)
    dof = max(1, len(v) - 6)
    s2_res = float(np.sum(sol.fun**2) / dof)
    jac = sol.jac
    try:
        cov = np.linalg.pinv(jac.T @ jac) * s2_res
        err = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        err = np.full(6, np.nan)
    fit.inertia = inertia
    fit.torque_offset = Estimate(offset, float(err[5]), "identified" if both else "assumed")
    fit.params["fc"] = Estimate(fc, float(err[0]), "identified")
    fit.params["sigma2"] = Estimate(s2, float(err[3]), "identified")
    # Stribeck part: identifiable only if plateaus reach into it
    slow_enough = speed.min() <= 1.5 * vs
    rel_fs = err[1] / max(fs - fc, 1e-12)
    if fs - fc > 0.02 * fc and slow_enough and rel_fs < 0.5:
        fit.params["fs"] = Estimate(fs, float(err[1]), "identified")
        fit.params["vs"] = Estimate(vs, float(err[2]), "identified")
    else:
        why = (f"the slowest usable plateau ({speed.min():.3g} rad/s) does not reach the "
               f"Stribeck region" if not slow_enough else
               "the Stribeck drop is not resolved by the data")
        fit.params["fs"] = Estimate(max(fs, fc), float(err[1]), "bound")
        fit.params["vs"] = Estimate(vs, float(err[2]), "assumed")
        fit.warnings.append(f"Fs and vs not identified: {why}; Fs is reported as the lower "
                            "bound the data support, vs as fitted but unsupported")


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
               inertia: float | None = None) -> None:
    """σ0 by an output-error fit of the encoder angle on the pre-sliding ramps, or the lower
    bound the data support when the motion spans too few counts or does not follow the model.
    Needs the static map in ``fit.params``.

    A first estimate comes from the quasi-static model (:func:`presliding_displacement`,
    x = x0 + X(τ)/σ0, linear least squares). Then :func:`simulate_joint` — one joint with the
    inertia J, LuGre with the static map just fitted, driven by the logged torque from the
    bristle deflection the holding torque left — predicts the angle, and σ0 (with σ1, and J when
    the log has no robot model, as nuisance parameters) minimises its error: the pre-sliding
    spring rings against the inertia (lightly damped: passivity keeps σ1 small) where the torque
    changes fast — at the release from the holding PD above all — which the quasi-static model
    misreads as a softer spring."""
    windows = [np.nonzero((d.t >= t0) & (d.t < t1))[0] for t0, t1 in ramps]
    windows = [w for w in windows if len(w) > 100]
    if not windows:
        fit.params["sigma0"] = Estimate(math.nan, None, "assumed")
        fit.warnings.append("σ0 not identified: no pre-sliding data (record a presliding "
                            "experiment)")
        return
    span = max(float(np.ptp(d.q[w, joint])) / d.delta for w in windows)
    peak = max(float(np.max(np.abs(d.tau[w, joint]))) for w in windows)
    # the joint stayed stuck under the ramps, so Fs exceeds their peak: a bound the data give
    # even when the sweep's Fs is biased low (the model diverges as τ → Fs)
    fs_nm = max(fit.params["fs"].value, peak / 0.95)
    def report_bound(why: str) -> None:
        """σ0 ≥ the peak torque over one count more than the joint moved."""
        bound = peak / ((span + 1.0) * d.delta)
        fit.params["sigma0"] = Estimate(bound, None, "bound")
        fit.warnings.append(f"σ0 not identified: {why}; the data support σ0 ≥ {bound:.4g} "
                            f"N·m/rad (a torque of {peak:.3g} N·m moved the joint less than "
                            f"{span + 1:.0f} counts)")

    if span < MIN_PRESLIDING_COUNTS:
        report_bound(f"pre-sliding spans {span:.1f} encoder counts (< "
                     f"{MIN_PRESLIDING_COUNTS})")
        return
    rows_x, rows_a, rows_y = [], [], []
    for i, w in enumerate(windows):
        x = presliding_displacement(d.tau[w, joint], fs_nm)
        onehot = np.zeros((len(w), len(windows)))
        onehot[:, i] = 1.0
        rows_x.append(x)
        rows_a.append(onehot)
        # the encoder truncates: the angle is on average half a count above its reading
        rows_y.append(d.q[w, joint] + 0.5 * d.delta)
    design = np.column_stack([np.concatenate(rows_x), np.vstack(rows_a)])
    y = np.concatenate(rows_y)
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    inv_s0 = float(coef[0])
    resid = y - design @ coef
    dof = max(len(y) - design.shape[1], 1)
    cov = np.linalg.pinv(design.T @ design) * float(resid @ resid) / dof
    if not inv_s0 > 0:
        raise AnalysisError(f"joint {fit.joint}: the pre-sliding fit did not converge (the "
                            "angle does not follow the torque ramps)")
    s0 = 1.0 / inv_s0
    stderr = math.sqrt(max(float(cov[0, 0]), 0.0)) * s0**2
    misfit = math.sqrt(float(resid @ resid) / len(resid)) / d.delta
    dynamic = _fit_dynamic(d, joint, fit, windows, s0, inertia)
    if dynamic is not None:
        # σ1 is fitted too, as the ringing's damping, but not reported: the torque noise and
        # cogging that also excite the ringing bias it by up to 20× in the benchmark
        s0, stderr, misfit = dynamic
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
    fit.params["sigma0"] = Estimate(s0, stderr, "identified")


def simulate_joint(p: LugreParams, inertia: float, tau: Array, dt: float, z0: float,
                   substeps: int = 4, v0: float = 0.0) -> Array:
    """The angle (from 0) of one joint of inertia J under LuGre friction, driven by a torque
    held over each tick; bristle state from z0, velocity from v0. Semi-implicit Euler, exact
    bristle update with the velocity frozen over a sub-step (as the simulated rig's plant):
    models.lugre's ``friction_force`` and ``step_z`` fused into one loop, the pre-sliding fit's
    hot path, and tested against them."""
    h = dt / substeps
    s0, s1, s2, fc, fs, vs = p.sigma0, p.sigma1, p.sigma2, p.fc, p.fs, p.vs
    x = 0.0
    v = v0
    z = z0
    out = np.empty(len(tau))
    exp = math.exp
    for k, u in enumerate(tau.tolist()):
        out[k] = x
        for _ in range(substeps):
            r = v / vs
            g = fc + (fs - fc) * exp(-r * r)
            zdot = v - s0 * abs(v) * z / g
            v += h * (u - s0 * z - s1 * zdot - s2 * v) / inertia
            if v != 0.0:
                g = fc + (fs - fc) * exp(-(v / vs) ** 2)
                z_ss = g / s0 if v > 0 else -g / s0
                z = z_ss + (z - z_ss) * exp(-s0 * abs(v) / g * h)
            x += h * v
    return out


def _fit_dynamic(d: JointData, joint: int, fit: JointFit, windows: list[NDArray[np.int64]],
                 s0_guess: float, inertia: float | None
                 ) -> tuple[float, float, float] | None:
    """(σ0, its stderr, residual RMS in counts) of the output-error fit, or None when it does
    not converge."""
    est = fit.params
    fc, fs, vs, s2 = (est[k].value for k in ("fc", "fs", "vs", "sigma2"))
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

    def residual(x: Array) -> Array:
        s0, s1 = x[0], x[1]
        jj = x[2] if fit_j else j0
        p = LugreParams(s0, s1, s2, fc, f_max, vs)
        parts = []
        for w, y, zf, v0, k in zip(windows, ys, z_force, v_start, firsts, strict=True):
            z0 = float(np.clip(zf, -f_max, f_max)) / s0
            pred = simulate_joint(p, jj, d.tau[w, joint], dt, z0, substeps=2, v0=v0)
            r = (y - pred)[k:]
            parts.append(r - r.mean())  # the offset within a count is free
        return np.concatenate(parts) / d.delta

    crit = 2.0 * math.sqrt(s0_guess * j0)  # critical damping of the pre-sliding spring
    x0 = [s0_guess, 0.1 * crit] + ([j0] if fit_j else [])
    lo = [0.2 * s0_guess, 0.0] + ([1e-4] if fit_j else [])
    hi = [5.0 * s0_guess, 10.0 * crit] + ([100.0] if fit_j else [])
    if fit.presliding_x is not None and len(fit.presliding_x) == len(x0):
        x0 = list(fit.presliding_x)  # the previous pass's solution
    x0 = list(np.clip(x0, np.array(lo) * (1 + 1e-9), np.array(hi) * (1 - 1e-9)))
    try:
        sol = optimize.least_squares(residual, np.array(x0), bounds=(lo, hi),
                                     x_scale="jac", max_nfev=100)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not sol.success or not np.all(np.isfinite(sol.x)):
        return None
    fit.presliding_x = tuple(float(x) for x in sol.x)
    dof = max(len(sol.fun) - len(sol.x), 1)
    # the residuals are correlated over many ticks (ringing, quantisation steps): count one
    # independent sample per correlation length
    corr = _correlation_length(sol.fun)
    var = float(sol.fun @ sol.fun) / dof * corr
    try:
        cov = np.linalg.pinv(sol.jac.T @ sol.jac) * var
        err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        err = np.full(len(sol.x), np.nan)
    misfit = math.sqrt(float(sol.fun @ sol.fun) / len(sol.fun))
    return float(sol.x[0]), float(err[0]), misfit


def _measure(spans: list[tuple[JointData, list[tuple[float, float]]]], joint: int,
             direction: str, settle_counts: float) -> list[PlateauResult]:
    out = []
    for d, windows in spans:
        for p in (measure_plateau(d, joint, a, b, settle_counts) for a, b in windows):
            if (direction == "positive" and p.velocity < 0) or (
                    direction == "negative" and p.velocity > 0):
                continue
            out.append(p)
    return out


def _correlation_length(r: Array) -> float:
    """Samples until the autocorrelation of r first falls below 1/e (at least 1)."""
    r = r - r.mean()
    n = len(r)
    if n < 4 or not np.any(r):
        return 1.0
    spec = np.fft.rfft(r, 2 * n)
    ac = np.fft.irfft(spec * np.conj(spec))[:n]
    below = np.nonzero(ac / ac[0] < math.exp(-1.0))[0]
    return float(below[0]) if len(below) else float(n)


def assume_sigma1(fit: JointFit, inertia: float) -> None:
    s0 = fit.params["sigma0"].value
    s2 = fit.params["sigma2"].value
    if not math.isfinite(s0):
        fit.params["sigma1"] = Estimate(math.nan, None, "assumed")
        return
    s1 = max(2 * DAMPING_RATIO * math.sqrt(s0 * inertia) - s2, 0.0)
    fit.params["sigma1"] = Estimate(s1, None, "assumed")
    fit.warnings.append(f"σ1 is not identifiable from these experiments: set from a stated "
                        f"damping ratio ζ = {DAMPING_RATIO:g} of the stick dynamics, "
                        f"σ1 = 2ζ√(σ0 J) − σ2 with J = {inertia:.4g} kg·m²")


def configured_inertia(log: TrialLog, joint: int) -> float | None:
    """H_jj of the configured robot at the sweep pose (kg·m²), or None without a robot model."""
    try:
        cfg = log.config
    except LogError:
        return None
    pose = log.experiment_params.get("pose", list(cfg.experiments.friction_sweep.pose))
    h = inertia_matrix(arm_params_from_config(cfg.robot), (float(pose[0]), float(pose[1])))
    return float(h[joint][joint])


@dataclass(frozen=True)
class FrictionResult:
    joints: list[JointFit]

    def as_dict(self) -> dict[str, Any]:
        return {"joints": [j.as_dict() for j in self.joints]}


def identify(logs: list[TrialLog], joints: tuple[int, ...] = (0, 1),
             direction: str = "both") -> FrictionResult:
    """Identify LuGre parameters of ``joints`` (0-based) from one or more logs."""
    data = [joint_data(log) for log in logs]
    out = []
    for j in joints:
        fit = JointFit(j + 1, direction=direction)
        ramps: list[tuple[JointData, list[tuple[float, float]]]] = []
        plateau_spans: list[tuple[JointData, list[tuple[float, float]]]] = []
        prior_vs = 0.02
        for d in data:
            table = d.log.rig_config_table
            with contextlib.suppress(KeyError, TypeError, IndexError, ValueError):
                prior_vs = float(table["friction"]["vs"][j])
            listed = listed_plateaus(d.log)
            if listed is not None:
                spans = [(jj, a, b) for jj, a, b in listed if jj == j]
            elif d.log.experiment == "presliding":
                spans = []  # ramps below breakaway: no sliding plateaus by design
            else:
                spans = detect_plateaus(d, j)
            plateau_spans.append((d, [(a, b) for _, a, b in spans]))
            r = d.log.experiment_params.get("ramps")
            if isinstance(r, list):
                ramps.append((d, [(float(x["t_start"]), float(x["t_end"])) for x in r
                                  if int(x.get("joint", 0)) == j + 1]))
        fit.plateaus = _measure(plateau_spans, j, direction, SETTLE_COUNTS)
        if all(abs(float(np.ptp(d.q[:, j]))) < 2 * d.delta for d in data):
            raise AnalysisError(f"joint {j + 1} never moves in the data (less than 2 encoder "
                                "counts): nothing to identify")
        if not fit.plateaus:
            raise AnalysisError(f"joint {j + 1}: no constant-speed plateau in the data; "
                                "record a friction-sweep experiment")
        before = list(fit.warnings)
        fit_static_map(fit.plateaus, fit, prior_vs)
        known_inertia = configured_inertia(data[0].log, j)
        if ramps:
            d, windows = ramps[0]
            fit_sigma0(d, j, fit, windows, known_inertia)
            if fit.params["sigma0"].status == "identified":
                # again: skip each plateau's start over five bristle lengths Fs/σ0 (24 counts
                # at least), model what is left of the transient in the means, then σ0 with
                # the map that gives
                s0 = fit.params["sigma0"].value
                length = fit.params["fs"].value / s0 / data[0].delta
                settle = max(float(SETTLE_COUNTS), SETTLE_LENGTHS * length)
                if settle > SETTLE_COUNTS:
                    fit.plateaus = _measure(plateau_spans, j, direction, settle)
                fit.warnings[:] = before
                fit_static_map(fit.plateaus, fit, prior_vs, s0, data[0].delta)
                fit_sigma0(d, j, fit, windows, known_inertia)
        else:
            fit.params["sigma0"] = Estimate(math.nan, None, "assumed")
            fit.warnings.append("σ0 not identified: no pre-sliding data (record a presliding "
                                "experiment)")
        inertia = known_inertia
        if inertia is None:
            inertia = fit.inertia if fit.inertia and fit.inertia > 1e-4 else 0.05
            fit.warnings.append(f"the log's configuration has no robot model: J = "
                                f"{inertia:.3g} kg·m² (fitted from the plateaus) is used for σ1")
        assume_sigma1(fit, inertia)
        est = fit.params
        if all(math.isfinite(est[k].value) for k in ("sigma0", "sigma1", "sigma2", "fc", "fs",
                                                      "vs")):
            w = passivity_warning(LugreParams(est["sigma0"].value, est["sigma1"].value,
                                              est["sigma2"].value, est["fc"].value,
                                              max(est["fs"].value, est["fc"].value),
                                              est["vs"].value), j + 1)
            if w:
                fit.warnings.append(w)
        out.append(fit)
    return FrictionResult(out)
