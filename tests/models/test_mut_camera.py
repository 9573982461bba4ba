"""The camera model (eqs. 9–10) and its frame timing against numbers written out here
(docs/testing.md, "Mutation testing"): every pair unequal, so that a swapped axis shows, and
each edge of the view and of the tick rounding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.config.params import camera_params_from_config
from vsctl.models.camera import (
    CameraParams,
    arrival_tick,
    capture_tick,
    image_velocity,
    measure_frame,
    project,
    project_array,
)

CAM = CameraParams(alpha=812.0, theta=0.3, beta_u=317.0, beta_v=-41.0)


def _r(theta: float) -> np.ndarray:
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def test_projection_is_alpha_r_x_plus_beta_on_both_axes() -> None:
    xb = np.array([0.43, -0.17])
    expected = 812.0 * _r(0.3) @ xb + np.array([317.0, -41.0])
    assert project(CAM, (0.43, -0.17)) == pytest.approx(tuple(expected), rel=1e-14)
    many = np.array([[0.43, -0.17], [-0.2, 0.61], [0.0, 0.0]])
    assert np.allclose(project_array(812.0, 0.3, (317.0, -41.0), many),
                       (812.0 * many @ _r(0.3).T) + np.array([317.0, -41.0]), rtol=1e-14)


def test_the_image_velocity_rotates_and_scales_each_component() -> None:
    """ẋs = α R(θ) ẋb (eq. 10), with unequal components (a swap would pass (1, 1))."""
    v = np.array([0.25, -0.9])
    assert image_velocity(CAM, (0.25, -0.9)) == pytest.approx(tuple(812.0 * _r(0.3) @ v),
                                                              rel=1e-14)


@pytest.mark.parametrize(("xs", "inside"), [
    ((0.0, 0.0), True), ((639.0, 479.0), True), ((639.0, 0.0), True), ((0.0, 479.0), True),
    ((-0.5, 10.0), False), ((10.0, -0.5), False), ((639.5, 10.0), False), ((10.0, 479.5), False),
    ((479.5, 10.0), True),  # the width bounds u, the height v: a swap shows here
])
def test_in_view_is_the_closed_pixel_rectangle(xs: tuple[float, float], inside: bool) -> None:
    got, valid = measure_frame(xs, (0.0, 0.0), 640, 480, False)
    assert valid is inside
    assert got == (xs if inside else (-1.0, -1.0))


def test_a_frame_adds_each_axis_its_own_noise_before_rounding() -> None:
    assert measure_frame((100.2, 200.7), (0.4, -0.4), 640, 480) == ((101.0, 200.0), True)
    assert measure_frame((100.2, 200.7), (0.4, -0.4), 640, 480, False) == (
        (pytest.approx(100.6), pytest.approx(200.3)), True)


def test_a_frame_reaches_the_loop_at_the_first_tick_at_or_after_capture_plus_latency() -> None:
    # 0.07 s + 0.035 s = 105.00000000000001 ticks in floating point: still tick 105
    assert (0.07 + 0.035) * 1000.0 > 105.0
    assert arrival_tick(0.07, 0.035, 1000.0) == 105
    assert arrival_tick(0.07, 0.0351, 1000.0) == 106
    assert arrival_tick(0.3, 0.035, 1000.0) == 335  # 334.99999999999994
    assert arrival_tick(0.1, 0.035, 1000.0) == 135
    assert arrival_tick(0.1, 0.035, 500.0) == 68  # 67.5 ticks at 500 Hz


def test_the_capture_tick_is_the_nearest_tick() -> None:
    assert capture_tick(0.0334, 1000.0) == 33
    assert capture_tick(0.0336, 1000.0) == 34
    assert capture_tick(0.0336, 500.0) == 17
    assert capture_tick(0.0, 1000.0) == 0


def test_the_camera_parameters_take_each_axis_own_offset() -> None:
    config = load_config(overrides=["camera.alpha=790.0", "camera.theta=0.12",
                                    "camera.beta=[312.0,-27.0]", "task_camera.alpha=805.0",
                                    "task_camera.theta=0.09", "task_camera.beta=[305.0,-20.0]"])
    assert camera_params_from_config(config.camera) == CameraParams(790.0, 0.12, 312.0, -27.0)
    assert camera_params_from_config(config.task_camera) == CameraParams(805.0, 0.09, 305.0,
                                                                         -20.0)
