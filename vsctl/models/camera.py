"""Fixed camera (paper eqs. 9–11): xs = α·R(θ)·xb + β, ẋs = α·R(θ)·J(q)·q̇.

Image order [u, v] in px; base-frame positions in m. The frame model (pixel noise, rounding,
out of view, latency) is :func:`measure_frame` and :func:`arrival_tick`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.jit import kernel

Vec2 = tuple[float, float]


class CameraParams(NamedTuple):
    alpha: float  # px/m
    theta: float  # rad
    beta_u: float  # px
    beta_v: float  # px


@kernel
def image_point(alpha: float, cos_theta: float, sin_theta: float, beta_u: float,
                beta_v: float, x: float, y: float) -> tuple[float, float]:
    """xs = α·R(θ)·xb + β (eq. 9) of the base-frame point (x, y) m, with R given by cos θ,
    sin θ; px. The one projection: the simulated camera and :func:`project` use it."""
    return (alpha * (cos_theta * x - sin_theta * y) + beta_u,
            alpha * (sin_theta * x + cos_theta * y) + beta_v)


def project(cam: CameraParams, xb: Vec2) -> Vec2:
    """Image position xs of a base-frame point xb (eq. 9), px."""
    u, v = image_point(cam.alpha, math.cos(cam.theta), math.sin(cam.theta), cam.beta_u,
                       cam.beta_v, float(xb[0]), float(xb[1]))
    return (float(u), float(v))


def image_velocity(cam: CameraParams, xb_dot: Vec2) -> Vec2:
    """Visual flow ẋs = α·R(θ)·ẋb (eq. 10), px/s."""
    c, s = math.cos(cam.theta), math.sin(cam.theta)
    return (cam.alpha * (c * xb_dot[0] - s * xb_dot[1]),
            cam.alpha * (s * xb_dot[0] + c * xb_dot[1]))


def project_array(alpha: float, theta: float, beta: Vec2, xb: NDArray[np.float64]
                  ) -> NDArray[np.float64]:
    """xs = α·R(θ)·xb + β for many points xb (N, 2), px; β = (0, 0) maps velocities (eq. 10)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.column_stack([alpha * (c * xb[:, 0] - s * xb[:, 1]) + beta[0],
                            alpha * (s * xb[:, 0] + c * xb[:, 1]) + beta[1]])


@kernel
def measure_frame(xs_true: Vec2, noise: Vec2, width: int, height: int,
                  round_px: bool = True) -> tuple[Vec2, bool]:
    """What the vision process reports: centroid plus noise, rounded to whole pixels (unless
    ``round_px`` is false: a what-if camera), and whether the landmark was found. ``noise`` is
    the centroid noise sample, px. An invalid frame reports xs = (−1, −1)."""
    xs = (xs_true[0] + noise[0], xs_true[1] + noise[1])
    if round_px:
        xs = (float(round(xs[0])), float(round(xs[1])))
    if not (0.0 <= xs[0] <= width - 1 and 0.0 <= xs[1] <= height - 1):
        return (-1.0, -1.0), False
    return xs, True


@kernel
def arrival_tick(t_capture: float, latency_s: float, control_hz: float) -> int:
    """The first control tick at or after capture + latency: when the frame reaches the
    torque loop through shared memory."""
    return math.ceil((t_capture + latency_s) * control_hz - 1e-9)


@kernel
def capture_tick(t_capture: float, control_hz: float) -> int:
    """The control tick nearest to a frame's capture time (encoder latch for prediction)."""
    return round(t_capture * control_hz)
