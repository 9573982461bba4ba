"""The controller's parts that one servo tick without a frame does not reach, against the
formulas written out here (docs/testing.md, "Mutation testing": cosmic-ray's survivors in
``sosm_kernel.py``): a frame reaching the loop — its frame-difference flow and the online
flow calibration's recursive least squares — and the normalized and σ-modification laws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.control.test_sosm_equations import (
    CONFIGS,
    TICK,
    Point,
    _fk,
    _rot,
    close,
    paper_tick,
    points,
    state_at,
)
from vsctl.config import load_config
from vsctl.control import sosm
from vsctl.control import sosm_kernel as K

Array = np.ndarray


def _image(config, q: Array) -> Array:  # type: ignore[no-untyped-def]
    """α̂R̂(θ̂)f̂(q) with the estimates (eqs. 7, 9)."""
    est = config.estimates
    return np.asarray(est.alpha * _rot(est.theta) @ _fk(est.l[0], est.l[1], q))


def _rls(m: Array, p: Array, r: Array, d: Array, lam: float) -> tuple[Array, Array]:
    """Recursive least squares with forgetting λ for d ≈ M r, both rows sharing P (a textbook
    form: k = P r / (λ + rᵀ P r), M ← M + (d − M r) kᵀ, P ← (P − k rᵀ P) / λ)."""
    k = p @ r / (lam + r @ p @ r)
    return m + np.outer(d - m @ r, k), (p - np.outer(k, r @ p)) / lam


FRAME = st.tuples(st.floats(100.0, 540.0), st.floats(100.0, 540.0))
Q = st.tuples(st.floats(-2.0, 2.0), st.one_of(st.floats(0.3, 2.6), st.floats(-2.6, -0.3)))


def _state_with_frame(config, params, prev_xs, prev_q, cal_m, cal_p):  # type: ignore[no-untyped-def]
    pn = _image(config, np.array(prev_q))
    return sosm.initial_state(params)._replace(
        q_init=(0.0, 0.0), frame_xs=prev_xs, frame_t=0.6, frame_p=(float(pn[0]), float(pn[1])),
        cal_m=cal_m, cal_p=cal_p)


@pytest.mark.parametrize("flow", ["calibrated", "frame-difference", "jacobian"])
@given(prev_xs=FRAME, xs=FRAME, prev_q=Q, dq=st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
       dt_frame=st.floats(0.01, 0.1),
       cal=st.tuples(st.floats(0.7, 1.3), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3),
                     st.floats(0.7, 1.3)),
       cov=st.tuples(st.floats(0.5, 3.0), st.floats(-0.4, 0.4), st.floats(0.5, 3.0)))
@TICK
def test_a_frame_updates_the_flow_and_the_calibration_by_recursive_least_squares(
        flow: str, prev_xs: tuple[float, float], xs: tuple[float, float],
        prev_q: tuple[float, float], dq: tuple[float, float], dt_frame: float,
        cal: tuple[float, float, float, float], cov: tuple[float, float, float]) -> None:
    config = load_config(overrides=[*CONFIGS["shipped-choices"],
                                    f"controller.visual_flow={flow}",
                                    "controller.calibration_min_px=2.0"])
    params = sosm.controller_params(config)
    # P scaled so that rᵀPr is of the order of λ: the update is neither nil nor total
    cal_p = (cov[0] * 1e-3, cov[1] * 1e-3, cov[2] * 1e-3)
    state = _state_with_frame(config, params, prev_xs, prev_q, cal, cal_p)
    qc = (prev_q[0] + dq[0], prev_q[1] + dq[1])
    t_cap = 0.6 + dt_frame
    frame = sosm.FrameInput(xs, True, t_cap, qc)
    _, new = sosm.step(params, state, t_cap + 0.035, qc, (0.1, -0.2), frame)

    pn_prev, pn = _image(config, np.array(prev_q)), _image(config, np.array(qc))
    d, r = np.array(xs) - np.array(prev_xs), pn - pn_prev
    assert new.frame_xs == xs and new.frame_t == t_cap
    close(new.frame_p, pn)
    close(new.frame_flow, d / dt_frame)  # the frame-difference flow, px/s
    m, p = np.array(cal).reshape(2, 2), np.array([[cal_p[0], cal_p[1]], [cal_p[1], cal_p[2]]])
    if flow == "calibrated" and np.hypot(*r) >= 2.0:
        m, p = _rls(m, p, r, d, params.cal_forget)
    close(new.cal_m, m.reshape(-1))
    close(new.cal_p, np.array([p[0, 0], p[0, 1], p[1, 1]]), scale=1e-6)


def test_the_calibration_learns_a_constant_image_gain_from_frame_pairs() -> None:
    """Noise-free frames d = M r of a fixed gain M: M̂ converges to M from the identity."""
    config = load_config(overrides=["controller.visual_flow=calibrated"])
    params = sosm.controller_params(config)
    m_true = np.array([[1.12, -0.07], [0.05, 0.91]])
    rng = np.random.default_rng(4)
    q = np.array([0.2, 1.3])
    state = _state_with_frame(config, params, (300.0, 250.0), tuple(q), (1.0, 0.0, 0.0, 1.0),
                              sosm.initial_state(params).cal_p)
    xs, t = np.array([300.0, 250.0]), 0.6
    for _ in range(300):
        q_next = q + rng.uniform(-0.05, 0.05, 2)
        xs = xs + m_true @ (_image(config, q_next) - _image(config, q))
        q, t = q_next, t + 1 / 30
        frame = sosm.FrameInput((float(xs[0]), float(xs[1])), True, t, (float(q[0]), float(q[1])))
        _, state = sosm.step(params, state, t + 0.035, tuple(q), (0.0, 0.0), frame)
    # from 0.12 off at the start to within 1e-3 (the prior P0 and the forgetting slow the rest)
    np.testing.assert_allclose(np.array(state.cal_m).reshape(2, 2), m_true, atol=1e-3)


def test_an_invalid_or_stale_frame_changes_nothing_but_a_first_frame_has_no_flow() -> None:
    config = load_config(overrides=["controller.visual_flow=calibrated"])
    params = sosm.controller_params(config)
    state = _state_with_frame(config, params, (300.0, 250.0), (0.2, 1.3), (1.1, 0.1, -0.1, 0.9),
                              (2e-3, 1e-4, 1e-3))
    q = (0.25, 1.35)
    _, same = sosm.step(params, state, 0.7, q, (0.0, 0.0),
                        sosm.FrameInput((-1.0, -1.0), False, 0.65, q))
    assert same.frame_xs == state.frame_xs and same.cal_m == state.cal_m
    assert same.frame_t == state.frame_t and same.frame_p == state.frame_p
    # captured no later than the frame held: kept as the new frame, but no flow, no update
    _, stale = sosm.step(params, state, 0.7, q, (0.0, 0.0),
                         sosm.FrameInput((320.0, 240.0), True, 0.6, q))
    assert stale.frame_xs == (320.0, 240.0) and stale.frame_flow == (0.0, 0.0)
    assert stale.cal_m == state.cal_m and stale.cal_p == state.cal_p
    first = sosm.initial_state(params)._replace(q_init=(0.0, 0.0))
    _, new = sosm.step(params, first, 0.7, q, (0.0, 0.0),
                       sosm.FrameInput((320.0, 240.0), True, 0.65, q))
    assert new.frame_xs == (320.0, 240.0) and new.frame_flow == (0.0, 0.0)
    assert new.cal_m == first.cal_m and new.cal_p == first.cal_p
    close(new.frame_p, _image(config, np.array(q)))


@pytest.mark.parametrize("law", ["normalized", "sigma-modification"])
@given(p=points)
@TICK
def test_the_robust_adaptation_laws_are_the_gradient_law_normalized_or_with_leakage(
        law: str, p: Point) -> None:
    """Θ̂⁺ = Θ̂ − dt Γ YᵀŜq / (1 + ν‖Y‖²) (‖Y‖ Frobenius) or Θ̂ − dt (Γ YᵀŜq + σΘ̂)."""
    config = load_config(overrides=[*CONFIGS["friction-viscous"],
                                    f"controller.adaptation_law={law}",
                                    "controller.adaptation_nu=0.7",
                                    "controller.adaptation_sigma=0.3"])
    params = sosm.controller_params(config)
    state, t, q, qd = state_at(config, params, p)
    _, new = sosm.step(params, state, t, q, qd, None)
    ref = paper_tick(config, state, t, np.array(q), np.array(qd))
    theta, dt = np.array(state.theta), params.dt
    gamma = np.array(params.gamma)
    grad = ref.y.T @ ref.sq
    if law == "normalized":
        expected = theta - dt * gamma * grad / (1.0 + 0.7 * float(np.sum(ref.y**2)))
    else:
        expected = theta - dt * (gamma * grad + 0.3 * theta)
    close(new.theta, expected, scale=p.theta_scale)


def test_the_pd_initialisation_runs_until_t0_and_then_until_the_first_frame() -> None:
    """§IX: the servo starts at t0 and needs a frame; before t0 a frame already held does not
    start it, and after t0 the PD keeps the arm until a frame has arrived."""
    config = load_config(overrides=CONFIGS["shipped-choices"])
    params = sosm.controller_params(config)
    t0 = config.trajectory.pd_init_s
    q, qd = (0.3, 1.2), (0.05, -0.1)
    held = _state_with_frame(config, params, (300.0, 250.0), q, (1.0, 0.0, 0.0, 1.0),
                             sosm.initial_state(params).cal_p)
    empty = sosm.initial_state(params)._replace(q_init=(0.0, 0.0))
    for state, t, mode in ((held, t0 - 0.01, "pd-init"), (empty, t0 + 0.01, "pd-init"),
                           (held, t0 + 0.01, "visual-servo")):
        out, new = sosm.step(params, state, t, q, qd, None)
        assert out.mode == mode, (t - t0, state.frame_xs)
        assert new.servo is (mode == "visual-servo")


@pytest.mark.parametrize("name", CONFIGS)
@pytest.mark.parametrize("servo", [False, True])
def test_the_kernel_writes_every_output_slot_whatever_the_buffer_held(name: str,
                                                                     servo: bool) -> None:
    """``tick`` writes the tick's whole output: a buffer full of NaN (a caller reusing its
    rows) gives the outputs of a zeroed one, in PD initialisation and in the servo."""
    config = load_config(overrides=CONFIGS[name])
    params = sosm.controller_params(config)
    t0 = config.trajectory.pd_init_s
    state = _state_with_frame(config, params, (300.0, 250.0), (0.3, 1.2),
                              (1.05, 0.02, -0.03, 0.97), (2e-3, 1e-4, 1e-3))
    theta = tuple(0.1 * (i + 1) for i in range(len(state.theta)))
    state = state._replace(servo=servo, theta=theta)
    p, n = sosm.controller_vector(params), len(params.gamma)
    outs = []
    for fill in (0.0, math.nan):
        x, out = sosm.state_vector(state), np.full(K.O_SIZE, fill)
        K.tick(p, x, out, np.full((2, K.MAX_THETA), fill), t0 + 0.2 if servo else t0 - 0.2,
               0.31, 1.18, 0.05, -0.1, False, 0.0, 0.0, False, 0.0, 0.0, 0.0)
        outs.append(out[:K.O_THETA + n])
    assert outs[1][K.O_MODE] == (1.0 if servo else 0.0)
    np.testing.assert_array_equal(outs[1], outs[0])


@pytest.mark.parametrize(("r", "updated"), [
    ((0.5, 3.0), True), ((3.0, 0.5), True), ((1.5, 1.5), True),  # |r| = 3.04, 3.04, 2.12 px
    ((1.2, 1.5), False), ((1.9, 0.0), False), ((0.0, -1.9), False),  # |r| < 2 px
])
def test_the_calibration_updates_only_when_the_predicted_motion_reaches_its_threshold(
        r: tuple[float, float], updated: bool) -> None:
    """M̂ is updated on a frame pair whose encoder-predicted image motion ‖r‖ (both axes) is at
    least ``calibration_min_px``."""
    config = load_config(overrides=["controller.visual_flow=calibrated",
                                    "controller.calibration_min_px=2.0"])
    params = sosm.controller_params(config)
    qc = (0.3, 1.2)
    pn = _image(config, np.array(qc))
    state = sosm.initial_state(params)._replace(
        q_init=(0.0, 0.0), frame_xs=(300.0, 250.0), frame_t=0.6,
        frame_p=(float(pn[0] - r[0]), float(pn[1] - r[1])))
    _, new = sosm.step(params, state, 0.7, qc, (0.0, 0.0),
                       sosm.FrameInput((303.0, 248.0), True, 0.65, qc))
    assert (new.cal_m != state.cal_m) is updated
    assert (new.cal_p != state.cal_p) is updated


def test_a_pd_ramp_of_zero_holds_the_start_from_the_first_tick() -> None:
    """pd_ramp_fraction = 0 (allowed): no path, τ = Kp(q_start − q) − Kv q̇ at once."""
    config = load_config(overrides=[*CONFIGS["shipped-choices"], "controller.pd_ramp_fraction=0"])
    params = sosm.controller_params(config)
    assert params.pd_ramp_s == 0.0
    q, qd = (0.1, 0.9), (0.3, -0.2)
    state = sosm.initial_state(params)._replace(q_init=(0.4, 1.5))
    for t in (0.0, 0.1):
        out, _ = sosm.step(params, state, t, q, qd, None)
        expected = (np.array(config.controller.pd_kp) * (np.array(params.q_start) - np.array(q))
                    - np.array(config.controller.pd_kv) * np.array(qd))
        close(out.tau, expected)
