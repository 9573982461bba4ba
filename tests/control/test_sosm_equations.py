"""``sosm.step`` pinned to the paper's equations, one visual-servo tick at a time.

Each test builds a controller state and the tick's inputs at a random point (hypothesis,
derandomised), runs one tick of :func:`vsctl.control.sosm.step`, and compares what it returns
with the paper's formulas written out again here in numpy — not through the kernel's helpers:

* the desired image: the §IX circle through the firmware's task camera, eq. 9 (never the
  plant's camera, which one configuration sets apart);
* the image estimate and flow from the estimates, eq. 11 (α̂R̂Ĵ(q)q̇, with M̂ when calibrated);
* Ss = Δẋs + αΔxs, Ssd = Ss(t0)e^{−κs(t−t0)}, Ssδ = Ss − Ssd (eq. 14's manifold);
* ẋr = ẋsd − αΔxs + Ssd − γs1∫Ssδ − γs2∫sign(Ssδ) (eq. 14);
* ẍr = ẍsd − αΔẋs + Ṡsd − γs1Ssδ − γs2 tanh(vs Ssδ) (eq. 22);
* q̇r = Ĵ⁻¹R̂ᵀẋr/α̂ (eq. 16), q̈r = Ĵ⁻¹R̂ᵀẍr/α̂ + d/dt(Ĵ⁻¹)R̂ᵀẋr/α̂ with dĴ/dt by complex step;
* Ŝq = q̇ − q̇r (eq. 17);
* Y Θ̂ = H(Θ̂b)q̈r + C(Θ̂b, q̇)q̇r + g(Θ̂b) from the dynamics' matrices (eq. 1, 4), not from a
  regressor, plus the friction block Yf per joint [|q̇i| tanh(ξf Ŝq,i), tanh(ξf Ŝq,i)] (eq. 39);
* τ = −Kd Ŝq + Y Θ̂ (eq. 25/43), Θ̂⁺ = Θ̂ − dt Γ Yᵀ Ŝq (eq. 26/44, explicit Euler).

Integrals are rectangle sums including the current tick (the kernel's documented rule).
Parameters come from ``sosm.controller_params`` of the shipped configuration, so adding fields
does not break these tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from vsctl.config import RigConfig, load_config
from vsctl.control import sosm

Array = NDArray[np.float64]

# Configurations the tick is checked under: the shipped choices (Theorem 2, calibrated flow,
# predicted image position), Theorem 1 with the estimated Jacobian, a held frame and a non-zero
# estimated camera rotation θ̂ (the shipped θ̂ = 0 would hide R̂ against R̂ᵀ), the
# frame-difference flow on a vertical-plane arm (gravity columns), and Theorem 2 with the
# viscous σ12·q̇r columns of eqs. 36–38 (off by default). Each runs with asymmetric gains: the
# shipped α, γs1, γs2 and κs are equal on both image axes and Γ, Γf, Γv one value for all
# parameters, which would hide an axis, joint or parameter index mixed up in the kernel.
ASYMMETRIC = ["controller.alpha=[5.0,6.5]", "controller.gamma_s1=[10.0,13.0]",
              "controller.gamma_s2=[20.0,27.0]", "controller.kappa_s=[10.0,7.0]",
              "controller.gamma_f=[0.05,0.04,0.06,0.03]", "controller.gamma_v=[0.5,0.3]",
              "trajectory.center=[0.55,0.02]"]
GAMMA_HORIZONTAL = "controller.gamma=[0.001,0.0015,0.0008]"
GAMMA_VERTICAL = "controller.gamma=[0.001,0.0015,0.0008,0.0012,0.0009]"
CONFIGS = {
    "shipped-choices": [*ASYMMETRIC, GAMMA_HORIZONTAL],
    "sosm-jacobian-hold": [*ASYMMETRIC, GAMMA_HORIZONTAL, "controller.kind=sosm",
                           "controller.visual_flow=jacobian", "controller.image_position=hold",
                           "estimates.theta=0.07", "camera.alpha=760", "camera.theta=0.2"],
    "friction-framediff-vertical": [*ASYMMETRIC, GAMMA_VERTICAL,
                                    "controller.visual_flow=frame-difference",
                                    "robot.plane=vertical"],
    "friction-viscous": [*ASYMMETRIC, GAMMA_HORIZONTAL, "controller.viscous_regressor=true"],
}

# Derandomised (the same examples every run). No shrinking: these are exact comparisons that a
# wrong kernel fails at nearly every example, and shrinking would only slow the mutation check.
TICK = settings(max_examples=30, deadline=None, derandomize=True,
                phases=[Phase.explicit, Phase.reuse, Phase.generate])


def _rot(theta: float) -> Array:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _fk(l1: float, l2: float, q: Array) -> Array:
    return np.array([l1 * np.cos(q[0]) + l2 * np.cos(q[0] + q[1]),
                     l1 * np.sin(q[0]) + l2 * np.sin(q[0] + q[1])])


def _jac(l1: float, l2: float, q: Array) -> Array:
    """J(q) = ∂f/∂q of the planar two-link arm (complex-safe)."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def _jac_dot(l1: float, l2: float, q: Array, qd: Array) -> Array:
    """dĴ/dt = Σ ∂J/∂qi q̇i by complex step: Im J(q + i·h·q̇)/h, exact to rounding."""
    h = 1e-30
    return np.asarray(np.imag(_jac(l1, l2, q + 1j * h * qd)) / h, dtype=np.float64)


def _dynamics_times_theta(th: Array, q: Array, qd: Array, v: Array, a: Array,
                          vertical: bool, g: float) -> Array:
    """H(θ)a + C(θ, q̇)v + g(θ) written from the matrices of paper-notes (eq. 1–4)."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    h = np.array([[th[0] + 2 * th[1] * c2, th[2] + th[1] * c2], [th[2] + th[1] * c2, th[2]]])
    c = th[1] * s2 * np.array([[-qd[1], -(qd[0] + qd[1])], [qd[0], 0.0]])
    out = h @ a + c @ v
    if vertical:
        c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
        out = out + np.array([th[3] * g * c1 + th[4] * g * c12, th[4] * g * c12])
    return np.asarray(out, dtype=np.float64)


@dataclass(frozen=True)
class Tick:
    """The paper's quantities at one visual-servo tick, computed here."""

    xsd: Array
    xsd_dot: Array
    xs_hat: Array
    xs_dot: Array
    s_sdelta: Array
    xr_dot: Array
    qr_dot: Array
    qr_ddot: Array
    sq: Array
    y: Array  # 2 × p regressor
    tau: Array
    theta_new: Array


def paper_tick(config: RigConfig, state: sosm.ControllerState, t: float, q: Array,
               qd: Array) -> Tick:
    """One visual-servo tick from the paper's equations and the configuration alone."""
    c, est, cam, traj = (config.controller, config.estimates, config.task_camera,
                         config.trajectory)
    dt = 1.0 / config.rates.control_hz
    vertical = config.robot.plane == "vertical"
    # desired image: the circle through the firmware's task camera (eq. 9, §IX)
    tt = t - traj.pd_init_s
    ph = traj.omega * tt
    r, w = traj.radius, traj.omega
    rc = _rot(cam.theta)
    xsd = cam.alpha * rc @ (np.array(traj.center) + r * np.array([math.cos(ph), math.sin(ph)]))
    xsd = xsd + np.array(cam.beta)
    xsd_dot = cam.alpha * rc @ (r * w * np.array([-math.sin(ph), math.cos(ph)]))
    xsd_ddot = cam.alpha * rc @ (-r * w * w * np.array([math.cos(ph), math.sin(ph)]))
    # image estimate and flow from the estimates only (eq. 11)
    l1, l2 = est.l
    rh = _rot(est.theta)
    jh = _jac(l1, l2, q)
    m = np.array(state.cal_m).reshape(2, 2) if c.visual_flow == "calibrated" else np.eye(2)
    assert state.frame_xs is not None
    if c.image_position == "predict":
        xs_hat = np.array(state.frame_xs) + m @ (est.alpha * rh @ _fk(l1, l2, q)
                                                 - np.array(state.frame_p))
    else:
        xs_hat = np.array(state.frame_xs)
    if c.visual_flow == "frame-difference":
        xs_dot = np.array(state.frame_flow)
    else:
        xs_dot = m @ (est.alpha * rh @ jh @ qd)
    # sliding surfaces
    alpha = np.diag(c.alpha)
    dx, dxd = xs_hat - xsd, xs_dot - xsd_dot
    ss = dxd + alpha @ dx
    kappa = np.array(c.kappa_s)
    ssd = np.array(state.ss0) * np.exp(-kappa * tt)
    ssd_dot = -kappa * ssd
    sd = ss - ssd
    int_s = np.array(state.int_s) + sd * dt
    int_sign = np.array(state.int_sign) + np.sign(sd) * dt
    g1, g2 = np.diag(c.gamma_s1), np.diag(c.gamma_s2)
    xr_dot = xsd_dot - alpha @ dx + ssd - g1 @ int_s - g2 @ int_sign  # eq. 14
    xr_ddot = xsd_ddot - alpha @ dxd + ssd_dot - g1 @ sd - g2 @ np.tanh(c.tanh_slope * sd)  # 22
    # joint references (eq. 16, 17)
    jinv = np.linalg.inv(jh)
    jrinv = jinv @ rh.T / est.alpha
    qr_dot = jrinv @ xr_dot
    qr_ddot = jrinv @ xr_ddot - jinv @ _jac_dot(l1, l2, q, qd) @ qr_dot
    sq = qd - qr_dot
    # regressor, column by column from the dynamics (linear in θ), then Yf (eq. 39)
    theta = np.array(state.theta)
    n_rigid = 5 if vertical else 3
    cols = [_dynamics_times_theta(np.eye(n_rigid)[k], q, qd, qr_dot, qr_ddot, vertical,
                                  config.robot.gravity) for k in range(n_rigid)]
    y = np.column_stack(cols)
    if c.kind == "sosm-friction":
        tf = np.tanh(c.xi_f * sq)
        yf = np.array([[abs(qd[0]) * tf[0], tf[0], 0.0, 0.0],
                       [0.0, 0.0, abs(qd[1]) * tf[1], tf[1]]])
        y = np.hstack([y, yf])
    viscous = c.kind == "sosm-friction" and c.viscous_regressor
    if viscous:  # Yv = diag(q̇r) for σ12 = σ1 + σ2 (eqs. 36–38)
        y = np.hstack([y, np.diag(qr_dot)])
    assert y.shape[1] == len(theta)
    gamma_rigid = c.gamma * n_rigid if len(c.gamma) == 1 else c.gamma
    gamma = list(gamma_rigid)
    if c.kind == "sosm-friction":
        gamma += list(c.gamma_f * 4 if len(c.gamma_f) == 1 else c.gamma_f)
    if viscous:
        gamma += list(c.gamma_v * 2 if len(c.gamma_v) == 1 else c.gamma_v)
    tau = -np.array(c.kd) * sq + y @ theta  # eq. 25/43
    theta_new = theta - dt * np.array(gamma) * (y.T @ sq)  # eq. 26/44
    return Tick(xsd, xsd_dot, xs_hat, xs_dot, sd, xr_dot, qr_dot, qr_ddot, sq, y, tau,
                theta_new)


# --- random controller states and inputs -------------------------------------------------

def pair(lo: float, hi: float) -> st.SearchStrategy[tuple[float, float]]:
    f = st.floats(lo, hi, allow_nan=False)
    return st.tuples(f, f)


@dataclass(frozen=True)
class Point:
    """A visual-servo tick: time after the circle's start, encoder angle, rig velocity, and
    the controller's memory (Ss(t0), integrals, Θ̂, last frame, M̂)."""

    tt: float
    q: tuple[float, float]
    qd: tuple[float, float]
    ss0: tuple[float, float]
    int_s: tuple[float, float]
    int_sign: tuple[float, float]
    theta_scale: float
    theta_seed: int
    frame_xs: tuple[float, float]
    frame_dp: tuple[float, float]
    frame_flow: tuple[float, float]
    cal: tuple[float, float, float, float]


points = st.builds(
    Point,
    tt=st.floats(0.0, 25.0),
    # elbow away from the straight-arm singularity (det Ĵ = l1 l2 sin q2)
    q=st.tuples(st.floats(-2.0, 2.0), st.one_of(st.floats(0.3, 2.6), st.floats(-2.6, -0.3))),
    qd=pair(-2.0, 2.0),
    ss0=pair(-200.0, 200.0),
    int_s=pair(-5.0, 5.0),
    int_sign=pair(-1.0, 1.0),
    theta_scale=st.floats(0.01, 2.0),
    theta_seed=st.integers(0, 2**31),
    frame_xs=pair(100.0, 540.0),
    frame_dp=pair(-30.0, 30.0),
    frame_flow=pair(-200.0, 200.0),
    cal=st.tuples(st.floats(0.7, 1.3), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3),
                  st.floats(0.7, 1.3)),
)


def _setup(name: str) -> tuple[RigConfig, sosm.ControllerParams]:
    config = load_config(overrides=CONFIGS[name])
    return config, sosm.controller_params(config)


SETUPS = {name: _setup(name) for name in CONFIGS}


def state_at(config: RigConfig, params: sosm.ControllerParams, p: Point
             ) -> tuple[sosm.ControllerState, float, tuple[float, float], tuple[float, float]]:
    """A servoing controller state for ``p`` and the tick's (t, q, q̇)."""
    est = config.estimates
    n = len(sosm.initial_state(params).theta)
    theta = p.theta_scale * np.random.default_rng(p.theta_seed).uniform(-1.0, 1.0, n)
    # the last frame was captured at some earlier angle; frame_p is α̂R̂f̂ of that angle, and
    # the test sets it from the present angle's image minus a random image displacement
    p_now = est.alpha * _rot(est.theta) @ _fk(est.l[0], est.l[1], np.array(p.q))
    frame_p = p_now - np.array(p.frame_dp)
    state = sosm.initial_state(params)._replace(
        q_init=(0.0, 0.0), servo=True, ss0=p.ss0, int_s=p.int_s, int_sign=p.int_sign,
        theta=tuple(float(v) for v in theta), frame_xs=p.frame_xs,
        frame_t=config.trajectory.pd_init_s + p.tt - 0.02,
        frame_p=(float(frame_p[0]), float(frame_p[1])), frame_flow=p.frame_flow, cal_m=p.cal)
    return state, config.trajectory.pd_init_s + p.tt, p.q, p.qd


def run_tick(name: str, p: Point) -> tuple[sosm.ControllerOutput, sosm.ControllerState, Tick]:
    config, params = SETUPS[name]
    state, t, q, qd = state_at(config, params, p)
    out, new = sosm.step(params, state, t, q, qd, None)
    return out, new, paper_tick(config, state, t, np.array(q), np.array(qd))


def close(actual: object, expected: Array, scale: float = 1.0) -> None:
    a = np.asarray(actual, dtype=np.float64)
    np.testing.assert_allclose(a, expected, rtol=1e-9,
                               atol=1e-9 * max(scale, float(np.max(np.abs(expected)))))


def recover_qr_ddot(name: str, p: Point) -> tuple[Array, Array]:
    """q̈r as the kernel used it: with Θ̂ = (θ1, 0, θ3, 0…) the torque's model part is
    [[θ1, θ3], [θ3, θ3]] q̈r (eq. 4), solved for q̈r; returns (kernel's, paper's)."""
    config, params = SETUPS[name]
    state, t, q, qd = state_at(config, params, p)
    th = [0.0] * len(state.theta)
    th[0], th[2] = 1.3, 0.4
    state = state._replace(theta=tuple(th))
    out, _ = sosm.step(params, state, t, q, qd, None)
    ref = paper_tick(config, state, t, np.array(q), np.array(qd))
    model = np.array(out.tau) + np.array(config.controller.kd) * np.array(out.sq_hat)
    return np.linalg.solve(np.array([[1.3, 0.4], [0.4, 0.4]]), model), ref.qr_ddot


# --- the tests -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_the_desired_image_is_the_circle_through_the_task_camera(name: str, p: Point) -> None:
    out, _, ref = run_tick(name, p)
    close(out.xsd, ref.xsd)
    close(out.xsd_dot, ref.xsd_dot)


@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_the_image_estimate_and_flow_come_from_the_estimates(name: str, p: Point) -> None:
    out, _, ref = run_tick(name, p)
    close(out.xs_hat, ref.xs_hat)
    close(out.xs_dot_hat, ref.xs_dot)


@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_s_sdelta_is_ss_minus_its_decaying_start_value(name: str, p: Point) -> None:
    out, _, ref = run_tick(name, p)
    close(out.s_sdelta, ref.s_sdelta)


@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_xr_dot_is_eq14_with_both_integrals_including_this_tick(name: str, p: Point) -> None:
    out, new, ref = run_tick(name, p)
    close(out.xr_dot, ref.xr_dot)
    dt = 1.0 / SETUPS[name][0].rates.control_hz
    close(new.int_s, np.array(p.int_s) + ref.s_sdelta * dt)
    close(new.int_sign, np.array(p.int_sign) + np.sign(ref.s_sdelta) * dt)


@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_sq_hat_is_qd_minus_the_uncalibrated_joint_reference_of_eq16(name: str, p: Point
                                                                      ) -> None:
    out, _, ref = run_tick(name, p)
    close(out.sq_hat, ref.sq)
    close(np.array(p.qd) - np.array(out.sq_hat), ref.qr_dot)


@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_qr_ddot_is_eq22_through_the_estimated_inverse_jacobian(name: str, p: Point) -> None:
    got, expected = recover_qr_ddot(name, p)
    close(got, expected, scale=1.0)


@given(p=points)
@TICK
def test_the_switching_term_of_eq22_pulls_qr_ddot_against_s_sdelta(p: Point) -> None:
    """Raising γs2 by δ (per axis) changes ẍr by −δ·tanh(vs Ssδ) only (∫sign enters ẋr, not
    ẍr)."""
    config, _ = SETUPS["sosm-jacobian-hold"]
    delta = np.array([7.0, 4.0])  # unequal: an axis mix-up of γs2 moves the other axis
    up = load_config(overrides=[*CONFIGS["sosm-jacobian-hold"],
                                f"controller.gamma_s2=[{config.controller.gamma_s2[0] + delta[0]},"
                                f"{config.controller.gamma_s2[1] + delta[1]}]"])
    params_up = sosm.controller_params(up)
    state, t, q, qd = state_at(up, params_up, p)
    th = [0.0] * len(state.theta)
    th[0], th[2] = 1.3, 0.4
    state = state._replace(theta=tuple(th))
    base = sosm.step(SETUPS["sosm-jacobian-hold"][1], state, t, q, qd, None)[0]
    raised = sosm.step(params_up, state, t, q, qd, None)[0]
    kd = np.array(config.controller.kd)
    hmat = np.array([[1.3, 0.4], [0.4, 0.4]])

    def qr_ddot(out: sosm.ControllerOutput) -> Array:
        return np.asarray(np.linalg.solve(hmat, np.array(out.tau) + kd * np.array(out.sq_hat)))

    est = config.estimates
    jh = _jac(est.l[0], est.l[1], np.array(q))
    qr_dot_base = np.array(qd) - np.array(base.sq_hat)
    qr_dot_up = np.array(qd) - np.array(raised.sq_hat)
    jdot = _jac_dot(est.l[0], est.l[1], np.array(q), np.array(qd))
    # the image-space second derivative each run used: α̂R̂(Ĵq̈r + dĴ/dt q̇r)
    rh = _rot(est.theta)
    xr_ddot_base = est.alpha * rh @ (jh @ qr_ddot(base) + jdot @ qr_dot_base)
    xr_ddot_up = est.alpha * rh @ (jh @ qr_ddot(raised) + jdot @ qr_dot_up)
    sd = np.array(base.s_sdelta)
    close(xr_ddot_up - xr_ddot_base, -delta * np.tanh(config.controller.tanh_slope * sd),
          scale=1.0)
    # and ẋr moves by −δ·∫sign(Ssδ)
    dt = 1.0 / config.rates.control_hz
    close(np.array(raised.xr_dot) - np.array(base.xr_dot),
          -delta * (np.array(p.int_sign) + np.sign(sd) * dt), scale=1.0)


@given(p=points)
@TICK
def test_the_friction_regressor_of_eq39_uses_the_speed_magnitude(p: Point) -> None:
    """With only the friction block of Θ̂ non-zero, τ + Kd Ŝq = Yf Θ̂f, per joint
    |q̇i|·tanh(ξf Ŝq,i)·θ̂a,i + tanh(ξf Ŝq,i)·θ̂b,i — even for q̇i < 0."""
    config, params = SETUPS["shipped-choices"]
    state, t, q, qd = state_at(config, params, p)
    n = len(state.theta)
    rng = np.random.default_rng(p.theta_seed)
    thf = rng.uniform(0.1, 1.0, 4)
    state = state._replace(theta=(0.0,) * (n - 4) + tuple(float(v) for v in thf))
    out, new = sosm.step(params, state, t, q, qd, None)
    sq = np.array(out.sq_hat)
    tf = np.tanh(config.controller.xi_f * sq)
    expected = np.array([abs(qd[0]) * tf[0] * thf[0] + tf[0] * thf[1],
                         abs(qd[1]) * tf[1] * thf[2] + tf[1] * thf[3]])
    close(np.array(out.tau) + np.array(config.controller.kd) * sq, expected)
    # its adaptation (eq. 44): θ̂f⁺ = θ̂f − dt Γf Yfᵀ Ŝq
    dt, gf = 1.0 / config.rates.control_hz, np.array(config.controller.gamma_f)
    assert len(gf) == 4 and len(set(gf.tolist())) == 4  # one gain a parameter, all different
    yf_sq = np.array([abs(qd[0]) * tf[0] * sq[0], tf[0] * sq[0],
                      abs(qd[1]) * tf[1] * sq[1], tf[1] * sq[1]])
    close(np.array(new.theta[n - 4:]), thf - dt * gf * yf_sq)


@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_the_torque_is_eq25_43(name: str, p: Point) -> None:
    out, _, ref = run_tick(name, p)
    close(out.tau, ref.tau)


@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_each_torque_term_is_its_block_of_eq25_43(name: str, p: Point) -> None:
    """−Kd Ŝq, Yr Θ̂b, Yf Θ̂f and Yv σ̂12 apart, and they sum to the demand."""
    config, params = SETUPS[name]
    out, _, ref = run_tick(name, p)
    state, *_ = state_at(config, params, p)
    theta = np.array(state.theta)
    nr = 5 if config.robot.plane == "vertical" else 3
    nf = nr + (4 if config.controller.kind == "sosm-friction" else 0)
    terms = out.terms
    close(terms.kd, -np.array(config.controller.kd) * ref.sq)
    close(terms.rigid, ref.y[:, :nr] @ theta[:nr])
    close(terms.friction, ref.y[:, nr:nf] @ theta[nr:nf])
    close(terms.viscous, ref.y[:, nf:] @ theta[nf:])
    close(np.sum([terms.kd, terms.rigid, terms.friction, terms.viscous], axis=0), ref.tau)


@pytest.mark.parametrize("name", CONFIGS)
@given(p=points)
@TICK
def test_the_parameter_update_is_eq26_44(name: str, p: Point) -> None:
    out, new, ref = run_tick(name, p)
    close(out.theta_hat, ref.theta_new, scale=float(np.max(np.abs(p.theta_scale))))
    close(new.theta, ref.theta_new, scale=float(np.max(np.abs(p.theta_scale))))


def test_theorem_1_has_no_friction_block_and_theorem_2_adds_four_parameters() -> None:
    p1 = sosm.controller_params(load_config(overrides=["controller.kind=sosm"]))
    p2 = sosm.controller_params(load_config())
    assert len(sosm.initial_state(p1).theta) == 3
    assert len(sosm.initial_state(p2).theta) == 3 + 4
    assert all(v == 0.0 for v in sosm.initial_state(p2).theta)  # 100 % uncertainty, §IX


@given(s=st.floats(0.0, 1.3), q=st.tuples(st.floats(-1.0, 1.0), st.floats(0.3, 2.0)),
       qd=pair(-2.0, 2.0), q0=st.tuples(st.floats(-1.0, 1.0), st.floats(0.3, 2.0)))
@TICK
def test_the_pd_initialisation_follows_a_minimum_jerk_path_to_the_circle_start(
        s: float, q: tuple[float, float], qd: tuple[float, float], q0: tuple[float, float]
) -> None:
    """§IX: a PD brings the arm to the start; τ = Kp(q_ref − q) + Kv(q̇_ref − q̇) on the
    minimum-jerk path q0 → q_start over pd_ramp_fraction·pd_init_s, q_start the elbow-up
    inverse kinematics of the circle's start with the estimated link lengths."""
    config, params = SETUPS["shipped-choices"]
    c, traj, est = config.controller, config.trajectory, config.estimates
    ramp = c.pd_ramp_fraction * traj.pd_init_s
    t = min(s * ramp, traj.pd_init_s - 1e-3)
    state = sosm.initial_state(params)._replace(q_init=q0)
    out, new = sosm.step(params, state, t, q, qd, None)
    assert out.mode == "pd-init" and new.theta == state.theta
    # elbow-up inverse kinematics of (cx + r, cy)
    x, y = traj.center[0] + traj.radius, traj.center[1]
    l1, l2 = est.l
    q2 = math.acos((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2))
    q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    span = np.array([q1, q2]) - np.array(q0)
    u = t / ramp
    blend = 10 * u**3 - 15 * u**4 + 6 * u**5 if u < 1 else 1.0
    rate = 30 * u**2 * (1 - u) ** 2 / ramp if u < 1 else 0.0
    q_ref, qd_ref = np.array(q0) + span * blend, span * rate
    expected = (np.array(c.pd_kp) * (q_ref - np.array(q)) + np.array(c.pd_kv) *
                (qd_ref - np.array(qd)))
    close(out.tau, expected)


@pytest.mark.parametrize("name", CONFIGS)
def test_every_pair_the_tick_is_checked_under_differs_between_its_entries(name: str) -> None:
    config, _ = SETUPS[name]
    c = config.controller
    pairs = {"alpha": c.alpha, "gamma_s1": c.gamma_s1, "gamma_s2": c.gamma_s2,
             "kappa_s": c.kappa_s, "kd": c.kd, "pd_kp": c.pd_kp, "pd_kv": c.pd_kv,
             "gamma": c.gamma, "gamma_f": c.gamma_f, "gamma_v": c.gamma_v,
             "estimates.l": config.estimates.l, "camera.beta": config.camera.beta,
             "trajectory.center": config.trajectory.center}
    for key, values in pairs.items():
        assert len(values) >= 2 and len(set(values)) == len(values), f"{key} = {values}"
