"""The camera model from a log: α, θ, β and the latency, fitted from the frames against the
forward kinematics of the encoder angles (paper eq. 9).

Each valid frame k reached the controller at tick n_k; the landmark was exposed L seconds
earlier, so xs_k ≈ α R(θ) f(q(n_k/f_s − L)) + β, with q linearly interpolated between encoder
ticks and f the configured robot's kinematics (``robot.l``). A linear fit of the similarity
transform (α cos θ, α sin θ, β) at the configured latency starts a bounded nonlinear
least-squares fit of all five; standard errors from its Jacobian. ``vsctl.truth`` is never read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from vsctl.errors import AnalysisError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import forward_kinematics_array
from vsctl.models.camera import project_array

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CameraFit:
    alpha: float  # px/m
    theta: float  # rad
    beta: tuple[float, float]  # px
    latency_s: float
    stderr: dict[str, float]
    residual_rms_px: float
    frames: int

    def as_dict(self) -> dict[str, Any]:
        return {"alpha": self.alpha, "theta": self.theta, "beta": list(self.beta),
                "latency_s": self.latency_s, "stderr": self.stderr,
                "residual_rms_px": self.residual_rms_px, "frames": self.frames}


def fit_camera(log: TrialLog) -> CameraFit:
    cam = log.channel(S.TOPIC_CAMERA, "the camera fit")
    enc = log.channel(S.TOPIC_ENCODER, "the camera fit")
    cfg = log.config
    fs = cfg.rates.control_hz
    l1, l2 = cfg.robot.l
    valid = np.asarray(cam["valid"], dtype=bool)
    xs = np.asarray(cam["xs"], dtype=np.float64)[valid]
    arrival = np.asarray(cam["tick"], dtype=np.float64)[valid] / fs
    t_enc = np.asarray(enc["t"], dtype=np.float64)
    q_enc = np.asarray(enc["counts"], dtype=np.float64) * (2 * math.pi / cfg.encoder.cpr)
    keep = (arrival - 0.2 > t_enc[0]) & (arrival < t_enc[-1])
    xs, arrival = xs[keep], arrival[keep]
    if len(xs) < 20:
        raise AnalysisError(f"{log.path}: {len(xs)} usable camera frames; the camera fit "
                            "needs at least 20")

    def base_points(latency: float) -> Array:
        t = arrival - latency
        q = np.column_stack([np.interp(t, t_enc, q_enc[:, j]) for j in range(2)])
        return forward_kinematics_array(l1, l2, q)

    xb = base_points(cfg.camera.latency_s)
    if np.ptp(xb[:, 0]) < 1e-3 and np.ptp(xb[:, 1]) < 1e-3:
        raise AnalysisError(f"{log.path}: the landmark barely moves; the camera cannot be "
                            "fitted")
    # linear similarity fit: u = a x − b y + βu, v = b x + a y + βv
    n = len(xb)
    design = np.zeros((2 * n, 4))
    design[:n] = np.column_stack([xb[:, 0], -xb[:, 1], np.ones(n), np.zeros(n)])
    design[n:] = np.column_stack([xb[:, 1], xb[:, 0], np.zeros(n), np.ones(n)])
    sol, *_ = np.linalg.lstsq(design, np.concatenate([xs[:, 0], xs[:, 1]]), rcond=None)
    a, b, bu, bv = sol
    x0 = np.array([math.hypot(a, b), math.atan2(b, a), bu, bv, cfg.camera.latency_s])

    def residual(x: Array) -> Array:
        alpha, theta, beta_u, beta_v, lat = x
        pred = project_array(alpha, theta, (beta_u, beta_v), base_points(lat))
        return np.concatenate([pred[:, 0] - xs[:, 0], pred[:, 1] - xs[:, 1]])

    lo = [x0[0] * 0.5, x0[1] - 1.0, x0[2] - 1e4, x0[3] - 1e4, 0.0]
    hi = [x0[0] * 2.0, x0[1] + 1.0, x0[2] + 1e4, x0[3] + 1e4, 0.2]
    x0[4] = min(max(x0[4], 1e-4), 0.199)
    res = optimize.least_squares(residual, x0, bounds=(lo, hi), x_scale="jac",
                                 diff_step=1e-6)
    if not res.success:
        raise AnalysisError(f"{log.path}: the camera fit did not converge ({res.message})")
    dof = max(1, 2 * n - 5)
    s2 = float(res.fun @ res.fun) / dof
    cov = np.linalg.pinv(res.jac.T @ res.jac) * s2
    err = np.sqrt(np.clip(np.diag(cov), 0, None))
    names = ("alpha", "theta", "beta_u", "beta_v", "latency_s")
    alpha, theta, beta_u, beta_v, lat = (float(v) for v in res.x)
    rms = float(np.sqrt(np.mean(res.fun**2) * 2))
    return CameraFit(alpha, theta, (beta_u, beta_v), lat,
                     {k: float(e) for k, e in zip(names, err, strict=True)}, rms, n)
