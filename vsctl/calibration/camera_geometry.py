"""Link lengths and camera together from a visual-servo log: the frames against the encoder
angles (paper eqs. 7, 9).

Each valid frame k was captured at its logged time t_k (``/rig/camera`` ``t``, the rig clock)
and shows xs_k = α R(θ) f(q(t_k); l1, l2) + β + noise, rounded to whole pixels, with q the
encoder angles (half a count above the truncated reading, smoothed with zero phase)
interpolated at t_k. In it α and l appear only as the
products a_i = α·l_i: scaling α up and both lengths down by one factor gives the same pixels,
so the frames identify (a1, a2, θ, βu, βv) and not α and l apart. The fit is Gauss–Newton
(``scipy.optimize.least_squares``) from the closed-form fit of the six-parameter linear model
(each link with its own rotation); its standard errors come from the Jacobian with the
residuals' integrated autocorrelation counted (correlated residuals are not independent).

The latency is read from the log's times, not fitted: a frame captured at t_k reached the
torque loop at tick n_k, the first tick at or after t_k + L, so L ∈ (n_k/f − t_k − 1/f,
n_k/f − t_k] for every frame; the intersection over the frames is the interval L lies in,
reported as its midpoint with the standard error of a uniform distribution over it. A log
whose delays do not intersect (a jittering link) gets the mean delay less half a tick, with
the spread of the delays as its standard error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from vsctl.analysis.camera_fit import integrated_autocorrelation, smooth_encoder
from vsctl.errors import AnalysisError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog

Array = NDArray[np.float64]
MIN_FRAMES = 50
NAMES = ("a1", "a2", "theta", "beta_u", "beta_v")  # a_i = α·l_i, px


@dataclass(frozen=True)
class CameraGeometry:
    """(α·l1, α·l2) px, θ rad, β px and the latency s, each with one standard error."""

    alpha_l: tuple[float, float]
    alpha_l_se: tuple[float, float]
    theta: float
    theta_se: float
    beta: tuple[float, float]
    beta_se: tuple[float, float]
    latency_s: float
    latency_se: float
    latency_interval_s: tuple[float, float]
    residual_rms_px: float
    residual_tau: float
    frames: int


def image_of(x: Array, q: Array) -> Array:
    """xs (N, 2) of the joint angles q (N, 2) for x = (a1, a2, θ, βu, βv)."""
    a1, a2, th, bu, bv = x
    q12 = q[:, 0] + q[:, 1]
    px = a1 * np.cos(q[:, 0]) + a2 * np.cos(q12)
    py = a1 * np.sin(q[:, 0]) + a2 * np.sin(q12)
    c, s = math.cos(th), math.sin(th)
    return np.column_stack([c * px - s * py + bu, s * px + c * py + bv])


def _jacobian(x: Array, q: Array) -> Array:
    a1, a2, th, _, _ = x
    q12 = q[:, 0] + q[:, 1]
    c, s = math.cos(th), math.sin(th)
    c1, s1, c12, s12 = np.cos(q[:, 0]), np.sin(q[:, 0]), np.cos(q12), np.sin(q12)
    px, py = a1 * c1 + a2 * c12, a1 * s1 + a2 * s12
    n = len(q)
    jac = np.zeros((2 * n, 5))
    jac[:n, 0], jac[n:, 0] = c * c1 - s * s1, s * c1 + c * s1
    jac[:n, 1], jac[n:, 1] = c * c12 - s * s12, s * c12 + c * s12
    jac[:n, 2], jac[n:, 2] = -s * px - c * py, c * px - s * py
    jac[:n, 3] = 1.0
    jac[n:, 4] = 1.0
    return jac


def _linear_start(q: Array, xs: Array) -> Array:
    """(a1, a2, θ, βu, βv) from the linear model with one rotation per link."""
    q12 = q[:, 0] + q[:, 1]
    c1, s1, c12, s12 = np.cos(q[:, 0]), np.sin(q[:, 0]), np.cos(q12), np.sin(q12)
    n = len(q)
    one, zero = np.ones(n), np.zeros(n)
    # unknowns: a1 cos θ, a1 sin θ, a2 cos θ, a2 sin θ, βu, βv
    top = np.column_stack([c1, -s1, c12, -s12, one, zero])
    bottom = np.column_stack([s1, c1, s12, c12, zero, one])
    coef, *_ = np.linalg.lstsq(np.vstack([top, bottom]), np.concatenate([xs[:, 0], xs[:, 1]]),
                               rcond=None)
    a1, a2 = math.hypot(coef[0], coef[1]), math.hypot(coef[2], coef[3])
    theta = math.atan2(coef[1] + coef[3], coef[0] + coef[2])
    return np.array([a1, a2, theta, coef[4], coef[5]])


def latency_from_times(t_capture: Array, arrival_tick: Array, fs: float
                       ) -> tuple[float, float, tuple[float, float]]:
    """(L, its standard error, the interval L lies in), s, from capture times and arrival
    ticks (see the module's docstring)."""
    delay = arrival_tick / fs - t_capture
    lo, hi = float(np.max(delay)) - 1.0 / fs, float(np.min(delay))
    if hi >= lo:
        return 0.5 * (lo + hi), (hi - lo) / math.sqrt(12.0), (lo, hi)
    mean = float(np.mean(delay)) - 0.5 / fs
    spread = math.hypot(float(np.std(delay)), 1.0 / fs / math.sqrt(12.0))
    return mean, spread, (float(np.min(delay)) - 1.0 / fs, float(np.max(delay)))


def fit_camera_geometry(log: TrialLog) -> CameraGeometry:
    """Fit (α·l1, α·l2, θ, β) and read the latency from a log with camera and encoder data."""
    cam = log.channel(S.TOPIC_CAMERA, "the camera calibration")
    enc = log.channel(S.TOPIC_ENCODER, "the camera calibration")
    table = log.rig_config_table
    try:
        fs = float(table["rates"]["control_hz"])
        cpr = int(table["encoder"]["cpr"])
    except (KeyError, TypeError, ValueError):
        raise AnalysisError(f"{log.path}: rig_config lacks rates.control_hz or encoder.cpr, "
                            "which the camera calibration needs") from None
    valid = np.asarray(cam["valid"], dtype=bool)
    xs = np.asarray(cam["xs"], dtype=np.float64)[valid]
    t_cap = np.asarray(cam["t"], dtype=np.float64)[valid]
    tick = np.asarray(cam["tick"], dtype=np.float64)[valid]
    t_enc = np.asarray(enc["t"], dtype=np.float64)
    # the encoder truncates (floor): the angle is on average half a count above its reading
    q_enc = (np.asarray(enc["counts"], dtype=np.float64) + 0.5) * (2 * math.pi / cpr)
    keep = (t_cap >= t_enc[0]) & (t_cap <= t_enc[-1])
    xs, t_cap, tick = xs[keep], t_cap[keep], tick[keep]
    if len(xs) < MIN_FRAMES:
        raise AnalysisError(f"{log.path}: {len(xs)} usable camera frames; the camera "
                            f"calibration needs at least {MIN_FRAMES}")
    q_s = smooth_encoder(t_enc, q_enc, fs)
    q = np.column_stack([np.interp(t_cap, t_enc, q_s[:, j]) for j in range(2)])
    if np.ptp(q[:, 0]) < 0.02 and np.ptp(q[:, 1]) < 0.02:
        raise AnalysisError(f"{log.path}: the arm barely moves while the camera sees it; the "
                            "camera cannot be calibrated")
    x0 = _linear_start(q, xs)

    def residual(x: Array) -> Array:
        r = image_of(x, q) - xs
        return np.concatenate([r[:, 0], r[:, 1]])

    sol = optimize.least_squares(residual, x0, jac=lambda x: _jacobian(x, q), method="lm")
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise AnalysisError(f"{log.path}: the camera calibration did not converge")
    x = np.asarray(sol.x, dtype=np.float64)
    if x[0] < 0 or x[1] < 0:  # the same image with θ + π: keep the lengths positive
        raise AnalysisError(f"{log.path}: the camera fit gave a negative link scale")
    r = sol.fun
    n = len(xs)
    tau = max(integrated_autocorrelation(r[:n]), integrated_autocorrelation(r[n:]))
    var = float(r @ r) / max(2 * n - 5, 1)
    jac = _jacobian(x, q)
    cov = np.linalg.pinv(jac.T @ jac) * var * tau
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    lat, lat_se, interval = latency_from_times(t_cap, tick, fs)
    return CameraGeometry((float(x[0]), float(x[1])), (float(se[0]), float(se[1])),
                          float(x[2]), float(se[2]), (float(x[3]), float(x[4])),
                          (float(se[3]), float(se[4])), lat, lat_se, interval,
                          math.sqrt(var), tau, n)
