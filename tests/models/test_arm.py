import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vsctl.config import load_config
from vsctl.config.params import arm_params_from_config
from vsctl.models.arm import (
    ArmParams,
    base_parameters,
    cartesian_velocity_array,
    coriolis_matrix,
    end_effector,
    forward_dynamics,
    forward_kinematics_array,
    gravity_vector,
    inertia_matrix,
    inverse_kinematics,
    jacobian,
)

angle = st.floats(-math.pi, math.pi)
speed = st.floats(-5.0, 5.0)
positive = st.floats(0.05, 10.0)


def arms(vertical: bool):  # type: ignore[no-untyped-def]
    return st.builds(lambda m1, m2, l1, l2, f1, f2, i1, i2: ArmParams(
        m1, m2, l1, l2, f1 * l1, f2 * l2, i1, i2, vertical, 9.81),
        positive, positive, st.floats(0.1, 1.0), st.floats(0.1, 1.0), st.floats(0.05, 1.0),
        st.floats(0.05, 1.0), st.floats(0.001, 1.0), st.floats(0.001, 1.0))


def _h(p, q):  # type: ignore[no-untyped-def]
    return np.array(inertia_matrix(p, q))


def regressor(q, qd, v, a, vertical=False, gravity=9.81):  # type: ignore[no-untyped-def]
    """The paper's Yr(q, q̇, v, a) (eq. 4; rows are joints): the reference H, C and g are
    checked against."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    row1 = (a[0], c2 * (2.0 * a[0] + a[1]) - s2 * (qd[1] * v[0] + (qd[0] + qd[1]) * v[1]), a[1])
    row2 = (0.0, c2 * a[0] + s2 * qd[0] * v[0], a[0] + a[1])
    if not vertical:
        return row1, row2
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    return (*row1, gravity * c1, gravity * c12), (*row2, 0.0, gravity * c12)


@settings(max_examples=200)
@given(st.booleans().flatmap(arms), angle, angle, speed, speed, speed, speed, speed, speed)
def test_regressor_times_theta_equals_h_qdd_plus_c_qd_plus_g(p, q1, q2, w1, w2, v1, v2, a1, a2):
    q, qd, v, a = (q1, q2), (w1, w2), (v1, v2), (a1, a2)
    y = np.array(regressor(q, qd, v, a, p.vertical, p.gravity))
    lhs = y @ np.array(base_parameters(p))
    rhs = _h(p, q) @ a + np.array(coriolis_matrix(p, q, qd)) @ v + np.array(gravity_vector(p, q))
    assert np.allclose(lhs, rhs, rtol=1e-9, atol=1e-9)


@settings(max_examples=200)
@given(arms(False), angle, angle, speed, speed, st.floats(-3, 3), st.floats(-3, 3))
def test_hdot_minus_2c_is_skew_symmetric(p, q1, q2, w1, w2, x1, x2):
    q, qd = (q1, q2), (w1, w2)
    eps = 1e-6
    q_next = (q1 + eps * w1, q2 + eps * w2)
    q_prev = (q1 - eps * w1, q2 - eps * w2)
    hdot = (_h(p, q_next) - _h(p, q_prev)) / (2 * eps)
    n = hdot - 2 * np.array(coriolis_matrix(p, q, qd))
    x = np.array([x1, x2])
    assert abs(x @ n @ x) < 1e-6 * (1 + x @ x)
    assert np.allclose(n, -n.T, atol=1e-6)


def test_paper_check_value_regressor():
    p = arm_params_from_config(load_config().robot)
    q, qd, qdd = (0.3, 0.8), (0.5, -0.2), (1.0, 2.0)
    y = np.array(regressor(q, qd, qd, qdd))
    th = np.array(base_parameters(p))
    expected = _h(p, q) @ qdd + np.array(coriolis_matrix(p, q, qd)) @ qd
    assert np.allclose(y @ th, expected, rtol=1e-12)


def test_inertia_is_positive_definite_and_forward_dynamics_inverts_it():
    p = arm_params_from_config(load_config().robot)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = tuple(rng.uniform(-3, 3, 2))
        qd = tuple(rng.uniform(-2, 2, 2))
        tau = tuple(rng.uniform(-5, 5, 2))
        assert np.all(np.linalg.eigvalsh(_h(p, q)) > 0)
        acc = np.array(forward_dynamics(p, q, qd, tau))
        back = _h(p, q) @ acc + np.array(coriolis_matrix(p, q, qd)) @ qd
        assert np.allclose(back, tau, atol=1e-9)


def test_kinematics_jacobian_and_inverse_kinematics_agree():
    l1, l2 = 0.4, 0.3
    rng = np.random.default_rng(2)
    for _ in range(50):
        q = (float(rng.uniform(-2, 2)), float(rng.uniform(0.2, 2.8)))
        qd = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)))
        x = end_effector(l1, l2, *q)
        assert np.allclose(inverse_kinematics(l1, l2, x, elbow=1.0), q, atol=1e-9)
        eps = 1e-6
        xp = end_effector(l1, l2, q[0] + eps * qd[0], q[1] + eps * qd[1])
        xm = end_effector(l1, l2, q[0] - eps * qd[0], q[1] - eps * qd[1])
        numeric = (np.array(xp) - np.array(xm)) / (2 * eps)
        assert np.allclose(np.array(jacobian(l1, l2, q)) @ qd, numeric, atol=1e-7)


def test_the_array_forms_match_the_scalar_kinematics():
    rng = np.random.default_rng(3)
    q = rng.uniform(-math.pi, math.pi, (50, 2))
    qd = rng.uniform(-3.0, 3.0, (50, 2))
    xb = forward_kinematics_array(0.4, 0.3, q)
    xb_dot = cartesian_velocity_array(0.4, 0.3, q, qd)
    for k in range(50):
        qk, qdk = (q[k, 0], q[k, 1]), (qd[k, 0], qd[k, 1])
        assert np.allclose(xb[k], end_effector(0.4, 0.3, *qk), atol=1e-12)
        j = jacobian(0.4, 0.3, qk)
        expected = (j[0][0] * qdk[0] + j[0][1] * qdk[1], j[1][0] * qdk[0] + j[1][1] * qdk[1])
        assert np.allclose(xb_dot[k], expected, atol=1e-12)
