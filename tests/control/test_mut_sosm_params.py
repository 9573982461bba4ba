"""The controller's parameters and the kernel's vectors (``vsctl.control.sosm``) against the
configuration read directly and the slots written out (docs/testing.md, "Mutation testing":
cosmic-ray's survivors in ``sosm.py``). The equation tests take their parameters from
``controller_params`` itself and give every gain list in full, so a parameter read from the
wrong key, a single gain repeated the wrong number of times, or a value written to a
neighbouring slot that no tick of theirs reads would pass them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control import sosm
from vsctl.control import sosm_kernel as K

# every controller value apart from its default and from each other
DISTINCT = ["controller.kd=[21.0,1.7]", "controller.gamma_s1=[11.0,12.5]",
            "controller.gamma_s2=[22.0,26.0]", "controller.alpha=[5.5,6.1]",
            "controller.kappa_s=[9.0,7.5]", "controller.adaptation_law=sigma-modification",
            "controller.adaptation_nu=0.7", "controller.adaptation_sigma=0.03",
            "controller.tanh_slope=0.45", "controller.xi_f=90.0",
            "controller.visual_flow=frame-difference", "controller.image_position=hold",
            "controller.calibration_memory_s=12.0", "controller.calibration_p0=0.04",
            "controller.calibration_min_px=0.6", "controller.pd_kp=[95.0,11.0]",
            "controller.pd_kv=[14.0,1.4]", "controller.pd_ramp_fraction=0.6",
            "controller.gamma=[0.001,0.0015,0.0008]", "controller.gamma_f=[0.05,0.04,0.06,0.03]",
            "estimates.l=[0.41,0.29]", "estimates.alpha=780.0", "estimates.theta=0.06",
            "trajectory.center=[0.53,0.02]", "trajectory.radius=0.08", "trajectory.omega=0.7",
            "trajectory.pd_init_s=2.5", "task_camera.alpha=790.0", "task_camera.theta=0.12",
            "task_camera.beta=[-110.0,190.0]", "rates.control_hz=800.0", "rates.camera_hz=25.0",
            "robot.gravity=9.8"]


@pytest.fixture(scope="module")
def config():
    return load_config(overrides=DISTINCT)


@pytest.mark.parametrize(("plane", "kind", "viscous", "blocks"), [
    ("horizontal", "sosm", "false", (3, 0, 0)),
    ("horizontal", "sosm", "true", (3, 0, 0)),  # Theorem 1 has no viscous columns
    ("vertical", "sosm", "false", (5, 0, 0)),
    ("horizontal", "sosm-friction", "false", (3, 4, 0)),
    ("horizontal", "sosm-friction", "true", (3, 4, 2)),
    ("vertical", "sosm-friction", "true", (5, 4, 2)),
])
def test_a_single_gain_is_repeated_once_for_each_parameter_of_its_block(plane, kind, viscous,
                                                                        blocks) -> None:
    config = load_config(overrides=[f"robot.plane={plane}", f"controller.kind={kind}",
                                    f"controller.viscous_regressor={viscous}",
                                    "controller.gamma=[0.002]", "controller.gamma_f=[0.07]",
                                    "controller.gamma_v=[0.4]"])
    params = sosm.controller_params(config)
    nr, nf, nv = blocks
    assert params.gamma == (0.002,) * nr + (0.07,) * nf + (0.4,) * nv
    assert params.n_rigid == nr
    assert params.friction == (nf > 0) and params.viscous == (nv > 0)
    assert params.vertical == (plane == "vertical")
    assert len(sosm.initial_state(params).theta) == nr + nf + nv


def test_gain_lists_given_in_full_are_taken_as_they_are() -> None:
    config = load_config(overrides=["controller.viscous_regressor=true",
                                    "controller.gamma=[0.001,0.0015,0.0008]",
                                    "controller.gamma_f=[0.05,0.04,0.06,0.03]",
                                    "controller.gamma_v=[0.5,0.3]"])
    assert sosm.controller_params(config).gamma == (0.001, 0.0015, 0.0008, 0.05, 0.04, 0.06,
                                                    0.03, 0.5, 0.3)


def test_each_parameter_comes_from_its_configuration_key(config) -> None:
    p = sosm.controller_params(config)
    assert (p.friction, p.vertical, p.gravity, p.dt) == (True, False, 9.8, 1.0 / 800.0)
    assert (p.kd, p.gamma_s1, p.gamma_s2, p.alpha, p.kappa_s) == (
        (21.0, 1.7), (11.0, 12.5), (22.0, 26.0), (5.5, 6.1), (9.0, 7.5))
    assert (p.law, p.nu, p.leak, p.tanh_slope, p.xi_f) == (2, 0.7, 0.03, 0.45, 90.0)
    assert (p.flow, p.predict) == ("frame-difference", False)
    # forgetting: a memory of 12 s at 25 frames a second, λ = 1 − 1/(12·25)
    assert p.cal_forget == pytest.approx(1.0 - 1.0 / 300.0, rel=1e-15)
    assert (p.cal_p0, p.cal_min_px) == (0.04, 0.6)
    assert (p.l_hat, p.alpha_hat, p.theta_hat) == ((0.41, 0.29), 780.0, 0.06)
    assert (p.cos_hat, p.sin_hat) == (math.cos(0.06), math.sin(0.06))
    assert (p.pd_kp, p.pd_kv) == ((95.0, 11.0), (14.0, 1.4))
    assert p.pd_ramp_s == pytest.approx(0.6 * 2.5, rel=1e-15)
    assert p.circle[:5] == (0.53, 0.02, 0.08, 0.7, 2.5)
    assert tuple(p.circle.camera) == (790.0, 0.12, -110.0, 190.0)
    # the PD's goal: the elbow-up inverse kinematics of the circle's start (cx + r, cy) with
    # the estimated link lengths
    x, y, l1, l2 = 0.53 + 0.08, 0.02, 0.41, 0.29
    q2 = math.acos((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2))
    q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    assert p.q_start == pytest.approx((q1, q2), abs=1e-12)
    assert q2 > 0.0


@pytest.mark.parametrize(("law", "index"), [("gradient", 0), ("normalized", 1),
                                            ("sigma-modification", 2)])
def test_the_adaptation_law_is_numbered_as_the_kernel_reads_it(law, index) -> None:
    config = load_config(overrides=[f"controller.adaptation_law={law}"])
    assert sosm.controller_params(config).law == index


def test_the_image_position_is_predicted_only_when_asked() -> None:
    assert sosm.controller_params(load_config(
        overrides=["controller.image_position=predict"])).predict is True


def test_the_parameter_vector_holds_each_parameter_in_its_slot(config) -> None:
    p = sosm.controller_params(config)
    v = sosm.controller_vector(p)
    assert v.shape == (K.P_SIZE,) and v.dtype == np.float64 and v.flags.writeable
    slots = {K.P_FRICTION: 1.0, K.P_VERTICAL: 0.0, K.P_GRAVITY: 9.8, K.P_DT: 1.0 / 800.0,
             K.P_NRIGID: 3.0, K.P_VISCOUS: 0.0, K.P_LAW: 2.0, K.P_NU: 0.7, K.P_LEAK: 0.03,
             K.P_TANH: 0.45, K.P_XIF: 90.0, K.P_FLOW: 1.0, K.P_PREDICT: 0.0,
             K.P_CAL_FORGET: p.cal_forget, K.P_CAL_P0: 0.04, K.P_CAL_MIN: 0.6,
             K.P_AHAT: 780.0, K.P_COS: math.cos(0.06), K.P_SIN: math.sin(0.06),
             K.P_CX: 0.53, K.P_CY: 0.02, K.P_RADIUS: 0.08, K.P_OMEGA: 0.7, K.P_T0: 2.5,
             K.P_CAM_ALPHA: 790.0, K.P_CAM_COS: math.cos(0.12), K.P_CAM_SIN: math.sin(0.12),
             K.P_CAM_BU: -110.0, K.P_CAM_BV: 190.0, K.P_PDRAMP: p.pd_ramp_s, K.P_NTHETA: 7.0}
    pairs = {K.P_KD: (21.0, 1.7), K.P_GS1: (11.0, 12.5), K.P_GS2: (22.0, 26.0),
             K.P_ALPHA: (5.5, 6.1), K.P_KAPPA: (9.0, 7.5), K.P_LHAT: (0.41, 0.29),
             K.P_QSTART: p.q_start, K.P_PDKP: (95.0, 11.0), K.P_PDKV: (14.0, 1.4)}
    expected = np.zeros(K.P_SIZE)
    for slot, value in slots.items():
        expected[slot] = value
    for slot, pair in pairs.items():
        expected[slot:slot + 2] = pair
    expected[K.P_GAMMA:K.P_GAMMA + 7] = (0.001, 0.0015, 0.0008, 0.05, 0.04, 0.06, 0.03)
    np.testing.assert_array_equal(v, expected)
    # every slot is named once: the layout has no gaps or overlaps the test would miss
    assert len(slots) + 2 * len(pairs) + K.MAX_THETA == K.P_SIZE


@pytest.mark.parametrize(("flow", "index"), [("jacobian", 0), ("frame-difference", 1),
                                             ("calibrated", 2)])
def test_the_flow_estimator_is_numbered_as_the_kernel_reads_it(flow, index) -> None:
    v = sosm.controller_vector(sosm.controller_params(load_config(
        overrides=[f"controller.visual_flow={flow}"])))
    assert v[K.P_FLOW] == index


def test_the_initial_state_knows_nothing_yet(config) -> None:
    params = sosm.controller_params(config)
    s = sosm.initial_state(params)
    assert s == sosm.ControllerState(None, False, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
                                     (0.0,) * 7, None, 0.0, (0.0, 0.0), (0.0, 0.0),
                                     (1.0, 0.0, 0.0, 1.0), (0.04, 0.0, 0.04))
    x = sosm.state_vector(s)
    assert x[K.X_HAS_QINIT] == 0.0 and x[K.X_HAS_FRAME] == 0.0 and x[K.X_SERVO] == 0.0


STATE = sosm.ControllerState(
    (0.11, -0.12), True, (1.5, -2.5), (3.5, -4.5), (0.25, -0.75), (0.1, 0.2, 0.3, 0.4, 0.5),
    (320.5, 240.25), 7.125, (15.5, -16.5), (17.5, -18.5), (1.1, 0.1, -0.2, 0.9),
    (0.03, 0.002, 0.05))


def test_a_state_goes_into_its_slots_and_comes_back_whole() -> None:
    x = sosm.state_vector(STATE)
    assert x.shape == (K.X_SIZE,)
    expected = np.zeros(K.X_SIZE)
    expected[[K.X_HAS_QINIT, K.X_SERVO, K.X_HAS_FRAME, K.X_FRAME_T]] = 1.0, 1.0, 1.0, 7.125
    for slot, values in ((K.X_QINIT, (0.11, -0.12)), (K.X_SS0, (1.5, -2.5)),
                         (K.X_INT_S, (3.5, -4.5)), (K.X_INT_SIGN, (0.25, -0.75)),
                         (K.X_FRAME_XS, (320.5, 240.25)), (K.X_FRAME_P, (15.5, -16.5)),
                         (K.X_FRAME_FLOW, (17.5, -18.5)), (K.X_CAL_M, (1.1, 0.1, -0.2, 0.9)),
                         (K.X_CAL_P, (0.03, 0.002, 0.05)),
                         (K.X_THETA, (0.1, 0.2, 0.3, 0.4, 0.5))):
        expected[slot:slot + len(values)] = values
    np.testing.assert_array_equal(x, expected)
    assert sosm.state_from_vector(x, 5) == STATE
    # without a start angle or a frame: the flags stay 0 and the values come back as None
    bare = STATE._replace(q_init=None, frame_xs=None, servo=False)
    xb = sosm.state_vector(bare)
    assert (xb[K.X_HAS_QINIT], xb[K.X_HAS_FRAME], xb[K.X_SERVO]) == (0.0, 0.0, 0.0)
    assert sosm.state_from_vector(xb, 5) == bare


def test_an_output_vector_is_read_slot_by_slot() -> None:
    o = np.arange(K.O_SIZE, dtype=np.float64) + 0.5
    o[K.O_MODE] = 1.0
    out = sosm.output_from_vector(o, 4)

    def pair(slot: int) -> tuple[float, float]:
        return (slot + 0.5, slot + 1.5)

    assert out.mode == "visual-servo"
    assert (out.tau, out.xsd, out.xsd_dot, out.xs_hat, out.xs_dot_hat, out.s_sdelta,
            out.sq_hat, out.xr_dot) == tuple(pair(s) for s in (
                K.O_TAU, K.O_XSD, K.O_XSD_DOT, K.O_XS_HAT, K.O_XS_DOT, K.O_SD, K.O_SQ,
                K.O_XR_DOT))
    assert out.terms == sosm.TorqueTerms(pair(K.O_KD), pair(K.O_RIGID), pair(K.O_FRICTION),
                                         pair(K.O_VISCOUS))
    assert out.theta_hat == tuple(K.O_THETA + k + 0.5 for k in range(4))
    o[K.O_MODE] = 0.0
    assert sosm.output_from_vector(o, 4).mode == "pd-init"
