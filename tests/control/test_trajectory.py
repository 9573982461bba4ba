"""The desired trajectory (``vsctl.control.trajectory``) against the §IX circle written out
again here: x(τ) = c + r(cos ωτ, sin ωτ) in the base frame from τ = t − t0, its derivatives by
hand and by central differences, and the image through the firmware's task camera,
xsd = α R(θ) x + β — with unequal components everywhere (centre, offsets), a task camera
rotated and apart from the plant's camera, and a rate that is not the shipped one, so that an
axis, a sign or a field read from the wrong place shows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control import trajectory as tr

OVERRIDES = ["trajectory.center=[0.52,0.03]", "trajectory.radius=0.07",
             "trajectory.omega=-0.9", "trajectory.pd_init_s=1.5",
             "task_camera.alpha=730.0", "task_camera.theta=0.35",
             "task_camera.beta=[-95.0,171.0]",
             "camera.alpha=810.0", "camera.theta=-0.2", "camera.beta=[-130.0,205.0]"]
CX, CY, R, W, T0 = 0.52, 0.03, 0.07, -0.9, 1.5
ALPHA, THETA, BU, BV = 730.0, 0.35, -95.0, 171.0


def _image(x: np.ndarray) -> np.ndarray:
    c, s = math.cos(THETA), math.sin(THETA)
    return np.asarray(ALPHA * np.array([[c, -s], [s, c]]) @ x + np.array([BU, BV]))


def _circle(tau: float) -> np.ndarray:
    return np.array([CX + R * math.cos(W * tau), CY + R * math.sin(W * tau)])


@pytest.fixture(scope="module")
def circle() -> tr.Circle:
    return tr.circle_from_config(load_config(overrides=OVERRIDES))


def test_the_circle_reads_the_trajectory_and_the_task_camera_not_the_plants(circle) -> None:
    assert circle[:5] == (CX, CY, R, W, T0)
    assert tuple(circle.camera) == (ALPHA, THETA, BU, BV)


@pytest.mark.parametrize("tau", [0.0, 0.4, 1.7, 3.1, 5.9])
def test_position_velocity_and_acceleration_are_the_circles_and_its_derivatives(
        circle, tau) -> None:
    x, xd, xdd = tr.cartesian(circle, tau)
    np.testing.assert_allclose(x, _circle(tau), rtol=0, atol=1e-15)
    ph = W * tau
    np.testing.assert_allclose(xd, [-R * W * math.sin(ph), R * W * math.cos(ph)],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(xdd, [-R * W * W * math.cos(ph), -R * W * W * math.sin(ph)],
                               rtol=0, atol=1e-15)
    # and they are derivatives of each other (central differences, h = 1e-5 s)
    h = 1e-5
    ahead, behind = tr.cartesian(circle, tau + h), tr.cartesian(circle, tau - h)
    for k in (0, 1):
        np.testing.assert_allclose((np.array(ahead[k]) - np.array(behind[k])) / (2 * h),
                                   (xd, xdd)[k], rtol=0, atol=1e-9)


@pytest.mark.parametrize("t", [T0, T0 + 0.3, T0 + 2.2, T0 + 7.0])
def test_from_t0_the_desired_image_is_the_circle_through_the_task_camera(circle, t) -> None:
    xsd, xsd_dot, xsd_ddot = tr.desired_image(circle, t)
    tau = t - T0
    np.testing.assert_allclose(xsd, _image(_circle(tau)), rtol=0, atol=1e-10)
    # image velocity and acceleration: α R(θ) times the base-frame ones (β drops out)
    rot = ALPHA * np.array([[math.cos(THETA), -math.sin(THETA)],
                            [math.sin(THETA), math.cos(THETA)]])
    ph = W * tau
    np.testing.assert_allclose(xsd_dot, rot @ [-R * W * math.sin(ph), R * W * math.cos(ph)],
                               rtol=0, atol=1e-10)
    np.testing.assert_allclose(xsd_ddot,
                               rot @ [-R * W * W * math.cos(ph), -R * W * W * math.sin(ph)],
                               rtol=0, atol=1e-10)
    if t > T0:  # and the image path's central difference (at t0 the hold ends: one-sided)
        h = 1e-5
        ahead, behind = tr.desired_image(circle, t + h)[0], tr.desired_image(circle, t - h)[0]
        np.testing.assert_allclose((np.array(ahead) - np.array(behind)) / (2 * h), xsd_dot,
                                   rtol=0, atol=1e-6)


@pytest.mark.parametrize("t", [0.0, 0.7, T0 - 1e-9])
def test_before_t0_the_desired_image_holds_the_circles_start_at_rest(circle, t) -> None:
    xsd, xsd_dot, xsd_ddot = tr.desired_image(circle, t)
    np.testing.assert_allclose(xsd, _image(np.array([CX + R, CY])), rtol=0, atol=1e-10)
    assert xsd_dot == (0.0, 0.0) and xsd_ddot == (0.0, 0.0)


def test_at_t0_the_circle_is_already_moving(circle) -> None:
    _, xsd_dot, _ = tr.desired_image(circle, T0)
    assert np.hypot(*xsd_dot) == pytest.approx(ALPHA * R * abs(W), rel=1e-12)


def test_the_image_path_at_many_times_is_the_desired_image_at_each(circle) -> None:
    t = np.array([0.0, 0.9, T0 - 1e-9, T0, T0 + 0.01, T0 + 1.3, T0 + 4.4, T0 + 12.0])
    path = tr.desired_image_array(circle, t)
    assert path.shape == (len(t), 2)
    expected = np.array([_image(_circle(max(ti - T0, 0.0))) for ti in t])
    np.testing.assert_allclose(path, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(path, [tr.desired_image(circle, float(ti))[0] for ti in t],
                               rtol=0, atol=1e-10)
