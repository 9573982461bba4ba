"""Desired trajectories: the paper's circle, given in Cartesian space and mapped into the image
through the firmware's camera model of the task, ``[task_camera]`` (paper §IX) — never through
the plant's ``[camera]``, which the firmware of a real rig cannot know."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.config.params import camera_params_from_config
from vsctl.config.schema import RigConfig
from vsctl.models.camera import CameraParams, image_velocity, project, project_array

Vec2 = tuple[float, float]


class Circle(NamedTuple):
    cx: float  # m
    cy: float  # m
    radius: float  # m
    omega: float  # rad/s
    t0: float  # s, trial time at which the circle starts (end of PD initialisation)
    camera: CameraParams  # the firmware's task camera


def circle_from_config(config: RigConfig) -> Circle:
    t = config.trajectory
    return Circle(t.center[0], t.center[1], t.radius, t.omega, t.pd_init_s,
                  camera_params_from_config(config.task_camera))


def cartesian(c: Circle, tt: float) -> tuple[Vec2, Vec2, Vec2]:
    """Position (m), velocity (m/s), acceleration (m/s²) on the circle, tt s after its start."""
    ph = c.omega * tt
    co, si = math.cos(ph), math.sin(ph)
    r, w = c.radius, c.omega
    return ((c.cx + r * co, c.cy + r * si), (-r * w * si, r * w * co),
            (-r * w * w * co, -r * w * w * si))


def desired_image(c: Circle, t: float) -> tuple[Vec2, Vec2, Vec2]:
    """xsd (px), ẋsd (px/s), ẍsd (px/s²) at trial time t; held at the start before t0."""
    if t < c.t0:
        x, _, _ = cartesian(c, 0.0)
        return project(c.camera, x), (0.0, 0.0), (0.0, 0.0)
    x, xd, xdd = cartesian(c, t - c.t0)
    return project(c.camera, x), image_velocity(c.camera, xd), image_velocity(c.camera, xdd)


def desired_image_array(c: Circle, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """xsd (px) at many trial times, shape (T, 2); before t0 the start point."""
    tt = np.maximum(np.asarray(t, dtype=np.float64) - c.t0, 0.0)
    xb = np.column_stack([c.cx + c.radius * np.cos(c.omega * tt),
                          c.cy + c.radius * np.sin(c.omega * tt)])
    return project_array(c.camera.alpha, c.camera.theta, (c.camera.beta_u, c.camera.beta_v), xb)
