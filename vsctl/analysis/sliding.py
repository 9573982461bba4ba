"""The sliding condition from a log (Theorems 1 and 2, eq. 33–34; docs/sliding.md).

With Svs = Ssδ + γs1∫Ssδ + γs2∫sign(Ssδ) = ẋs − ẋr (the visual manifold), eq. 34 reads
Ṡsδ + γs1 Ssδ = −γs2 sign(Ssδ) + ε4 with ε4 = d/dt Svs. Differentiating the logged signals
naively gives ε4 with γs2·sign(Ssδ) inside. So split ẋr = ẋr⁰ − γs2∫sign(Ssδ): ẋr⁰ (the part
without the sign term) is rebuilt from the logged ẋr and the logged Ssδ exactly as the
controller integrated it, and

    ε4 = d/dt(ẋs − ẋr⁰) + γs2 · u_eq,

where ẋs is the *true* visual flow α R(θ) J(q) q̇ (camera fitted from the log, offline velocity:
no 30 Hz pixel differentiation) and u_eq the equivalent value of sign(Ssδ) (zero-phase low-pass
of the switching). Inside a sliding mode the first term vanishes and ε4 = γs2·u_eq with
|u_eq| ≤ 1; outside, sign(Ssδ) is stuck at ±1 and the first term is what γs2 failed to
dominate. The condition holds when γs2 exceeds the 99th percentile of |ε4| on each axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from vsctl.analysis.camera_fit import CameraFit, fit_camera
from vsctl.errors import AnalysisError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import cartesian_velocity_array, forward_kinematics_array
from vsctl.models.camera import project_array
from vsctl.velocity import offline

Array = NDArray[np.float64]

EQUIVALENT_CUTOFF_HZ = 10.0  # low-pass that turns sign(Ssδ) into its equivalent value
DERIVATIVE_WINDOW_S = 0.051  # Savitzky–Golay differentiator (zero lag)
MARGIN = 1.5  # suggested γs2 = MARGIN × ε4 p99
REACH_SEARCH_S = 2.0  # the reaching phase starts at the largest |Ssδ| in this window


@dataclass(frozen=True)
class SlidingCheck:
    gamma_s2: tuple[float, float]
    gamma_s2_trial: tuple[float, float]
    eps4_max: tuple[float, float]
    eps4_p99: tuple[float, float]
    eps4_norm_max: float
    holds: bool
    margin: tuple[float, float]
    reach_predicted_s: float | None
    reach_observed_s: float | None
    reach_bound_s: float | None  # eq. 34 with the worst case ε4,p99: an upper bound
    eps4_reaching: tuple[float, float] | None  # mean ε4 against sign(Ssδ) while reaching
    sliding_fraction: float
    boundary_layer: tuple[float, float]  # px/s
    camera: CameraFit
    suggestion: float
    t: Array
    eps4: Array  # (T, 2)
    s_sdelta: Array  # (T, 2)

    def as_dict(self) -> dict[str, Any]:
        return {"gamma_s2": list(self.gamma_s2), "gamma_s2_trial": list(self.gamma_s2_trial),
                "epsilon4": {"max": list(self.eps4_max), "p99": list(self.eps4_p99),
                             "norm_max": self.eps4_norm_max},
                "holds": self.holds, "margin": list(self.margin),
                "reach_time_s": {"predicted": self.reach_predicted_s,
                                 "observed": self.reach_observed_s,
                                 "bound": self.reach_bound_s},
                "epsilon4_reaching": (list(self.eps4_reaching) if self.eps4_reaching
                                      else None),
                "sliding_fraction": self.sliding_fraction,
                "boundary_layer_px_s": list(self.boundary_layer),
                "camera_fit": self.camera.as_dict(),
                "suggested_gamma_s2": self.suggestion}


def check_sliding(log: TrialLog, gamma_s2: tuple[float, float] | None = None) -> SlidingCheck:
    if not log.has(S.TOPIC_STATE):
        raise LogError(f"{log.path}: the log has no /controller/state channel, which the "
                       "sliding check needs (Ssδ and ẋr as the controller computed them)")
    cfg = log.config
    st = log.channel(S.TOPIC_STATE)
    enc = log.channel(S.TOPIC_ENCODER, "the sliding check")
    if len(st) != len(enc):
        raise LogError(f"{log.path}: /controller/state and /rig/encoder differ in length")
    servo = np.asarray(st["mode"]) == "visual-servo"
    if servo.sum() < 500:
        raise AnalysisError(f"{log.path}: less than 0.5 s of visual servoing in the log")
    fs = cfg.rates.control_hz
    dt = 1.0 / fs
    cam = fit_camera(log)
    # true visual flow at the control rate: fitted camera, configured kinematics, offline q̇
    q = np.asarray(enc["counts"], dtype=np.float64) * (2 * math.pi / cfg.encoder.cpr)
    qd = offline.kalman_rts(q, fs, offline.KalmanParams(quantum_rad=2 * math.pi /
                                                        cfg.encoder.cpr))
    l1, l2 = cfg.robot.l
    flow = project_array(cam.alpha, cam.theta, (0.0, 0.0),
                         cartesian_velocity_array(l1, l2, q, qd))

    idx = np.nonzero(servo)[0]
    t = np.asarray(st["t"], dtype=np.float64)[idx]
    sd = np.asarray(st["s_sdelta"], dtype=np.float64)[idx]
    xr = np.asarray(st["xr_dot"], dtype=np.float64)[idx]
    g_trial = cfg.controller.gamma_s2
    g = np.asarray(g_trial if gamma_s2 is None else gamma_s2, dtype=np.float64)
    g_run = np.asarray(g_trial, dtype=np.float64)
    # the sign integral as the controller summed it, and ẋr without it
    i_sign = np.cumsum(np.sign(sd), axis=0) * dt
    xr0 = xr + g_run * i_sign
    # and with the true image position in −αΔxs instead of the controller's frame-anchored
    # estimate (which jumps by up to a rounding pixel at every new frame)
    xs_hat = np.asarray(st["xs_hat"], dtype=np.float64)[idx]
    xs_true = project_array(cam.alpha, cam.theta, cam.beta,
                            forward_kinematics_array(l1, l2, q[idx]))
    alpha_gain = np.asarray(cfg.controller.alpha)
    if np.isfinite(xs_hat).all():
        xr0 = xr0 + alpha_gain * (xs_hat - xs_true)
    # resolved at the frame rate: each new frame re-anchors x̂s (an impulse in d/dt); both
    # the differentiator and the equivalent-value filter average over two frame periods
    frame_s = 1.0 / cfg.rates.camera_hz
    window = round(max(DERIVATIVE_WINDOW_S, 2 * frame_s) * fs) | 1
    w = signal.savgol_filter(flow[idx] - xr0, window, 2, deriv=1, delta=dt, axis=0)
    b, a = signal.butter(2, min(EQUIVALENT_CUTOFF_HZ, cfg.rates.camera_hz / 4), fs=fs)
    u_eq = signal.filtfilt(b, a, np.sign(sd), axis=0)
    eps4 = w + g_run * u_eq
    edge = window  # the differentiator's start-up at the servo start
    body = np.abs(eps4[edge:]) if len(eps4) > 2 * edge else np.abs(eps4)
    e_max = body.max(axis=0)
    e_p99 = np.percentile(body, 99, axis=0)
    margin = g - e_p99
    holds = bool(np.all(margin > 0))
    # boundary layer: one tick of switching plus the measurement noise of Ssδ
    smooth = signal.savgol_filter(sd, window, 3, axis=0)
    noise = np.std(sd - smooth, axis=0)
    layer = g_run * dt + 3.0 * noise
    inside = np.all(np.abs(sd) <= layer, axis=1)
    search = t - t[0] <= REACH_SEARCH_S
    k0 = int(np.argmax(np.max(np.abs(sd[search]) / np.maximum(layer, 1e-12), axis=1)))
    after = np.nonzero(inside[k0:])[0]
    observed = float(t[k0 + after[0]] - t[k0]) if len(after) else None
    start = k0 + (after[0] if len(after) else len(inside))
    fraction = float(inside[start:].mean()) if start < len(inside) else 0.0
    predicted, bound, adverse = _reaching(sd, eps4, g, margin, layer, holds, k0, start)
    return SlidingCheck(
        (float(g[0]), float(g[1])), (float(g_trial[0]), float(g_trial[1])),
        (float(e_max[0]), float(e_max[1])), (float(e_p99[0]), float(e_p99[1])),
        float(np.max(np.hypot(body[:, 0], body[:, 1]))), holds,
        (float(margin[0]), float(margin[1])), predicted, observed, bound, adverse, fraction,
        (float(layer[0]), float(layer[1])), cam, float(MARGIN * np.max(e_p99)), t, eps4, sd)


def _reaching(sd: Array, eps4: Array, g: Array, margin: Array, layer: Array, holds: bool,
              k0: int, end: int) -> tuple[float | None, float | None, tuple[float, float]]:
    """Reaching times of eq. 34, t = (|Ssδ(t0)| − layer) / (γs2 − ε4), from the tick k0 of
    the largest excursion: ``predicted`` with ε4 as it acted during the reaching phase (its
    mean component along sign(Ssδ) from k0 until the layer is entered, or to the end when it
    never is: what opposed the sign term then), ``bound`` with the worst case ε4,p99. Both only
    when the condition holds: otherwise the return to the layer is the disturbance's doing and
    eq. 34 predicts nothing. Per axis; the slower axis counts."""
    end = max(end, k0 + 1)
    distance = np.maximum(np.abs(sd[k0]) - layer, 0.0)
    adverse = np.mean(eps4[k0:end] * np.sign(sd[k0:end]), axis=0)
    mu = g - adverse
    predicted = float(np.max(distance / mu)) if holds and np.all(mu > 0) else None
    bound = float(np.max(distance / margin)) if holds else None
    return predicted, bound, (float(adverse[0]), float(adverse[1]))
