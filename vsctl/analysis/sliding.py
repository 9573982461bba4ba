"""The sliding condition of Theorems 1 and 2 judged on one trial (eq. 33–34): ε4 of eq. 34
resolved through one zero-phase low-pass F at camera_hz/4, and the verdict's rules
(docs/sliding.md, "The verdict").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.analysis.camera_fit import CameraFit, fit_camera
from vsctl.config.fields import section_to_dict
from vsctl.errors import AnalysisError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import cartesian_velocity_array, forward_kinematics_array
from vsctl.models.camera import project_array
from vsctl.velocity.filters import filtfilt, savgol_filter
from vsctl.velocity.rig import butterworth

Array = NDArray[np.float64]
Pair = tuple[float, float]

CUTOFF_PER_CAMERA_HZ = 0.25  # F's cutoff as a fraction of the camera rate (7.5 Hz at 30 Hz)
WIDE_FACTOR = 4.0  # the simulated truth is also resolved at 4× F's cutoff (what F leaves out)
REACH_SEARCH_S = 2.0  # the reaching phase starts at the largest |Ssδ| in this window
MIN_SERVO_TICKS = 500


class CameraModel(NamedTuple):
    alpha: float  # px/m
    theta: float  # rad
    beta: Pair  # px


@dataclass(frozen=True)
class TrialSignals:
    """What the verdict needs from one trial, visual-servo ticks only (time on axis 0, (T, 2)
    arrays per joint or image axis). ``q_true``/``qd_true`` only for simulated what-if trials,
    where the estimator's own error is measured against them."""

    t: Array  # s
    q: Array  # encoder angles, rad
    s_sdelta: Array  # px/s, as the controller computed it
    xr_dot: Array  # px/s, as the controller computed it
    xs_hat: Array  # px, the controller's image estimate
    tau_demand: Array | None  # N·m; None: signals built without one (no saturation check)
    gamma_s2: Pair  # the trial's γs2, px/s²
    ctrl_alpha: Pair  # the controller's α (slope of Ss), 1/s
    link_l: Pair  # m, the configured kinematics
    tau_max: Pair  # N·m
    control_hz: float
    camera_hz: float
    left_limits: bool  # the trial ended at a joint limit
    q_true: Array | None = None
    qd_true: Array | None = None


@dataclass(frozen=True)
class EstimatorError:
    """The estimator against the simulated truth (true joint state, no encoder quantisation),
    after reaching: ``error_sup`` = sup |ε4 − ε4,true| (same filter F), ``true_sup`` the truth's
    sup |ε4| through F, ``true_sup_wide`` through a filter WIDE_FACTOR× wider (how much of ε4
    lies above F's band). px/s² per image axis."""

    error_sup: Pair
    true_sup: Pair
    true_sup_wide: Pair
    wide_cutoff_hz: float

    def as_dict(self) -> dict[str, Any]:
        return section_to_dict(self)


@dataclass(frozen=True)
class Verdict:
    """The sliding condition on one trial. px/s² for ε4 and γs2, px/s for the layer, s."""

    gamma_s2: Pair  # the γs2 judged against (the trial's, or a --static-check value)
    gamma_s2_trial: Pair
    static_check: bool  # gamma_s2 is not the trial's: a re-reading, not a prediction
    cutoff_hz: float  # F, the equivalent-value bandwidth
    from_s: float  # sup and p99 from here (after reaching and F's settling) to the end
    eps4_sup: Pair
    eps4_sup_norm: float
    eps4_p99: Pair
    eps4_p99_norm: float
    margin: Pair  # γs2 − sup |ε4|
    holds: bool
    holds_norm: bool  # min γs2 > sup ‖ε4‖ (the paper's norm condition, sufficient)
    reasons: tuple[str, ...]  # why it does not hold (empty when it holds)
    saturated_fraction: float  # share of servo ticks with a torque demand beyond the limit
    left_limits: bool
    sliding_fraction: float  # share of ticks after reaching with Ssδ in its layer
    boundary_layer: Pair
    reach_observed_s: float | None
    reach_predicted_s: float | None  # eq. 34 with ε4 as it acted while reaching
    reach_bound_s: float | None  # eq. 34 with ε4 at its sup all along
    eps4_reaching: Pair  # mean ε4 along sign(Ssδ) while reaching
    estimator: EstimatorError | None  # simulated trials only

    def as_dict(self) -> dict[str, Any]:
        return {"gamma_s2": list(self.gamma_s2), "gamma_s2_trial": list(self.gamma_s2_trial),
                "static_check": self.static_check, "cutoff_hz": self.cutoff_hz,
                "from_s": self.from_s,
                "epsilon4": {"sup": list(self.eps4_sup), "sup_norm": self.eps4_sup_norm,
                             "p99": list(self.eps4_p99), "p99_norm": self.eps4_p99_norm},
                "margin": list(self.margin), "holds": self.holds,
                "holds_norm": self.holds_norm, "reasons": list(self.reasons),
                "saturated_fraction": self.saturated_fraction,
                "left_limits": self.left_limits, "sliding_fraction": self.sliding_fraction,
                "boundary_layer_px_s": list(self.boundary_layer),
                "reach_time_s": {"observed": self.reach_observed_s,
                                 "predicted": self.reach_predicted_s,
                                 "bound": self.reach_bound_s},
                "epsilon4_reaching": list(self.eps4_reaching),
                "estimator_error": (self.estimator.as_dict() if self.estimator is not None
                                    else None)}


@dataclass(frozen=True)
class SlidingCheck:
    """The verdict on a logged trial, with its camera fit and the series the report plots."""

    verdict: Verdict
    camera: CameraFit
    t: Array  # s, servo ticks
    eps4: Array  # (T, 2) px/s²
    s_sdelta: Array  # (T, 2) px/s

    def as_dict(self) -> dict[str, Any]:
        return {**self.verdict.as_dict(), "camera_fit": self.camera.as_dict()}


def _pair(x: Array) -> Pair:
    return float(x[0]), float(x[1])


def signals_from_log(log: TrialLog) -> TrialSignals:
    if not log.has(S.TOPIC_STATE):
        raise LogError(f"{log.path}: the log has no /controller/state channel, which the "
                       "sliding check needs (Ssδ and ẋr as the controller computed them)")
    cfg = log.config
    st = log.channel(S.TOPIC_STATE)
    enc = log.channel(S.TOPIC_ENCODER, "the sliding check")
    if len(st) != len(enc):
        raise LogError(f"{log.path}: /controller/state and /rig/encoder differ in length")
    servo = np.asarray(st["mode"]) == "visual-servo"
    if servo.sum() < MIN_SERVO_TICKS:
        raise AnalysisError(f"{log.path}: less than {MIN_SERVO_TICKS / cfg.rates.control_hz:g}"
                            " s of visual servoing in the log")
    idx = np.nonzero(servo)[0]
    q = np.asarray(enc["counts"], dtype=np.float64) * (2 * math.pi / cfg.encoder.cpr)
    # the torque demand: without it no saturation can be ruled out, so nothing can hold
    tq = log.channel(S.TOPIC_TORQUE, "the sliding check (a torque demand beyond the limits)")
    if len(tq) != len(st):
        raise LogError(f"{log.path}: /rig/torque and /controller/state differ in length")
    demand = np.asarray(tq["tau_demand"], dtype=np.float64)[idx]
    left = any(e.get("code") == "joint-limit" for e in log.events())
    c = cfg.controller
    return TrialSignals(
        np.asarray(st["t"], dtype=np.float64)[idx], q[idx],
        np.asarray(st["s_sdelta"], dtype=np.float64)[idx],
        np.asarray(st["xr_dot"], dtype=np.float64)[idx],
        np.asarray(st["xs_hat"], dtype=np.float64)[idx], demand, c.gamma_s2, c.alpha,
        cfg.robot.l, cfg.robot.tau_max, cfg.rates.control_hz, cfg.rates.camera_hz, left)


def epsilon4(sig: TrialSignals, cam: CameraModel, cutoff_hz: float,
             q: Array | None = None, qd: Array | None = None) -> Array:
    """ε4 per tick (T, 2), px/s², through the zero-phase low-pass F at ``cutoff_hz``.

    ``q``, ``qd`` default to the encoder angles and their central difference (F removes the
    quantisation noise above its band); the simulated truth passes the true joint state."""
    fs = sig.control_hz
    dt = 1.0 / fs
    q = sig.q if q is None else q
    qd = np.gradient(q, dt, axis=0) if qd is None else qd
    l1, l2 = sig.link_l
    flow = project_array(cam.alpha, cam.theta, (0.0, 0.0), cartesian_velocity_array(l1, l2, q, qd))
    g_run = np.asarray(sig.gamma_s2)
    sgn = np.sign(sig.s_sdelta)
    # ẋr without the sign integral, and with the true image position in −αΔxs instead of the
    # controller's frame-anchored estimate (which jumps by up to a rounding pixel at frames)
    xr0 = sig.xr_dot + g_run * np.cumsum(sgn, axis=0) * dt
    xs_true = project_array(cam.alpha, cam.theta, cam.beta, forward_kinematics_array(l1, l2, q))
    if np.isfinite(sig.xs_hat).all():
        xr0 = xr0 + np.asarray(sig.ctrl_alpha) * (sig.xs_hat - xs_true)
    b, a = butterworth(2, cutoff_hz, fs)
    y = filtfilt(b, a, flow - xr0)
    u_eq = filtfilt(b, a, sgn)
    return np.asarray(np.gradient(y, dt, axis=0) + g_run * u_eq)


SMOOTHING_MIN_TICKS = 5  # the noise estimate's smallest Savitzky–Golay window (cubic)


def default_cutoff(camera_hz: float) -> float:
    return CUTOFF_PER_CAMERA_HZ * camera_hz


def judge(sig: TrialSignals, cam: CameraModel, gamma_s2: Pair | None = None,
          cutoff_hz: float | None = None) -> tuple[Verdict, Array]:
    """The verdict on one trial and its ε4 series. ``gamma_s2`` (default: the trial's) is
    what ε4 is compared with; another value is a static re-reading of this trial's ε4, not a
    prediction of a trial run with it."""
    fs = sig.control_hz
    dt = 1.0 / fs
    n = len(sig.t)
    if n < MIN_SERVO_TICKS:
        raise AnalysisError(f"{n} visual-servo ticks; the sliding check needs at least "
                            f"{MIN_SERVO_TICKS}")
    fc = default_cutoff(sig.camera_hz) if cutoff_hz is None else cutoff_hz
    eps4 = epsilon4(sig, cam, fc)
    g_run = np.asarray(sig.gamma_s2)
    g = g_run if gamma_s2 is None else np.asarray(gamma_s2, dtype=np.float64)
    sd = sig.s_sdelta
    # boundary layer: one tick of switching plus the measurement noise of Ssδ (its residual
    # from a cubic over two camera periods; at least 5 ticks, the fewest a cubic leaves a
    # residual on, for a camera at more than two thirds of the control rate)
    window = max(round(2 * fs / sig.camera_hz) | 1, SMOOTHING_MIN_TICKS)
    noise = np.std(sd - savgol_filter(sd, window, 3), axis=0)
    layer = g_run * dt + 3.0 * noise
    inside = np.all(np.abs(sd) <= layer, axis=1)
    search = sig.t - sig.t[0] <= REACH_SEARCH_S
    k0 = int(np.argmax(np.max(np.abs(sd[search]) / np.maximum(layer, 1e-12), axis=1)))
    entered = np.nonzero(inside[k0:])[0]
    reached = len(entered) > 0
    observed = float(sig.t[k0 + entered[0]] - sig.t[k0]) if reached else None
    start = k0 + int(entered[0]) if reached else n
    fraction = float(inside[start:].mean()) if start < n else 0.0
    # sup and p99 after reaching, away from F's start-up and end transients
    edge = min(round(fs / fc), n // 4)
    lo, hi = max(start, edge), n - edge
    if hi - lo < round(0.25 * fs):  # never (or too late) reached: judge what there is
        lo, hi = edge, n - edge
    body = np.abs(eps4[lo:hi])
    norm = np.hypot(body[:, 0], body[:, 1])
    sup = body.max(axis=0)
    p99 = np.percentile(body, 99, axis=0)
    margin = g - sup
    reasons: list[str] = []
    for k, axis in enumerate("uv"):
        if not margin[k] > 0:
            reasons.append(f"sup |ε4,{axis}| {sup[k]:.0f} ≥ γs2 {g[k]:g} px/s²")
    if not reached:
        reasons.append("Ssδ never entered its boundary layer")
    sat = 0.0
    if sig.tau_demand is not None:
        sat = float(np.mean(np.any(np.abs(sig.tau_demand) > np.asarray(sig.tau_max), axis=1)))
        if sat > 0:
            reasons.append(f"torque demand beyond the limits on {100 * sat:.2f} % of the ticks")
    if sig.left_limits:
        reasons.append("the arm reached a joint limit")
    holds = not reasons
    predicted, bound, adverse = _reaching(sd, eps4, g, margin, layer, holds, k0, start)
    estimator = _estimator_error(sig, cam, fc, eps4, lo, hi) if sig.q_true is not None else None
    verdict = Verdict(
        _pair(g), _pair(g_run), gamma_s2 is not None, fc, float(sig.t[lo] - sig.t[0]),
        _pair(sup), float(norm.max()), _pair(p99), float(np.percentile(norm, 99)),
        _pair(margin), holds, holds and float(np.min(g)) > float(norm.max()), tuple(reasons),
        sat, sig.left_limits, fraction, _pair(layer), observed, predicted, bound, adverse,
        estimator)
    return verdict, eps4


def _reaching(sd: Array, eps4: Array, g: Array, margin: Array, layer: Array, holds: bool,
              k0: int, end: int) -> tuple[float | None, float | None, Pair]:
    """Reaching times of eq. 34, t = (|Ssδ(t0)| − layer) / (γs2 − ε4), from the tick k0 of
    the largest excursion: ``predicted`` with ε4 as it acted during the reaching phase (its
    mean component along sign(Ssδ) from k0 until the layer is entered), ``bound`` with ε4 at
    its sup all along. Both only when the condition holds: otherwise the return to the layer
    is the disturbance's doing and eq. 34 predicts nothing. Per axis; the slower counts."""
    end = max(end, k0 + 1)
    distance = np.maximum(np.abs(sd[k0]) - layer, 0.0)
    adverse = np.mean(eps4[k0:end] * np.sign(sd[k0:end]), axis=0)
    mu = g - adverse
    predicted = float(np.max(distance / mu)) if holds and np.all(mu > 0) else None
    bound = float(np.max(distance / margin)) if holds else None
    return predicted, bound, _pair(adverse)


def _estimator_error(sig: TrialSignals, cam: CameraModel, fc: float, eps4: Array, lo: int,
                     hi: int) -> EstimatorError:
    assert sig.q_true is not None and sig.qd_true is not None
    true = epsilon4(sig, cam, fc, sig.q_true, sig.qd_true)
    wide_fc = min(WIDE_FACTOR * fc, 0.45 * sig.control_hz)
    wide = epsilon4(sig, cam, wide_fc, sig.q_true, sig.qd_true)
    return EstimatorError(_pair(np.abs(eps4 - true)[lo:hi].max(axis=0)),
                          _pair(np.abs(true[lo:hi]).max(axis=0)),
                          _pair(np.abs(wide[lo:hi]).max(axis=0)), wide_fc)


def check_sliding(log: TrialLog, static_gamma_s2: Pair | None = None) -> SlidingCheck:
    """The verdict on a logged trial: camera fitted from the log, ε4 after reaching against the
    trial's γs2 (or, as a static re-reading that predicts nothing, against another)."""
    sig = signals_from_log(log)
    fit = fit_camera(log)
    verdict, eps4 = judge(sig, CameraModel(fit.alpha, fit.theta, fit.beta), static_gamma_s2)
    return SlidingCheck(verdict, fit, sig.t, eps4, sig.s_sdelta)
