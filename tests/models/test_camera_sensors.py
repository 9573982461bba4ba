import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from tests.models.test_dac import dac_code, dac_torque
from vsctl.config import load_config
from vsctl.config.params import dac_params_from_config
from vsctl.models.camera import (
    CameraParams,
    arrival_tick,
    image_velocity,
    measure_frame,
    project,
)
from vsctl.models.sensors import counts_to_angle, encoder_counts, saturate

cams = st.builds(CameraParams, st.floats(100, 2000), st.floats(-math.pi, math.pi),
                 st.floats(-500, 500), st.floats(-500, 500))
coord = st.floats(-1, 1)


@given(cams, coord, coord)
def test_image_velocity_is_the_derivative_of_projection(cam, x, y):
    eps = 1e-6
    a = np.array(project(cam, (x + eps, y + eps)))
    b = np.array(project(cam, (x - eps, y - eps)))
    assert np.allclose((a - b) / (2 * eps), image_velocity(cam, (1.0, 1.0)), rtol=1e-5)


def test_frames_are_rounded_and_out_of_view_is_invalid():
    xs, valid = measure_frame((100.4, 200.6), (0.0, 0.0), 640, 480)
    assert valid and xs == (100.0, 201.0)
    xs, valid = measure_frame((700.0, 200.0), (0.0, 0.0), 640, 480)
    assert not valid and xs == (-1.0, -1.0)


def test_frame_arrives_latency_after_capture():
    assert arrival_tick(1.0 / 30, 0.035, 1000.0) == 69
    assert arrival_tick(0.0, 0.0, 1000.0) == 0


def test_encoder_quantizes_to_counts():
    cpr = 8192
    delta = 2 * math.pi / cpr
    assert encoder_counts(0.5 * delta, cpr) == 0
    assert encoder_counts(-0.5 * delta, cpr) == -1
    assert counts_to_angle(encoder_counts(1.0, cpr), cpr) <= 1.0 < counts_to_angle(
        encoder_counts(1.0, cpr) + 1, cpr)


def test_dac_is_14_bit_and_saturation_clips():
    dac = dac_params_from_config(load_config())
    assert (dac.code_min, dac.code_max) == (-8192, 8191)
    lsb_nm = dac.lsb_v / dac.volts_per_nm[0]
    assert abs(dac_torque(dac, 0, dac_code(dac, 0, 1.0)) - 1.0) <= lsb_nm / 2
    assert dac_code(dac, 0, 100.0) == 8191
    assert saturate(9.0, 7.16) == 7.16 and saturate(-9.0, 7.16) == -7.16
