"""The paper's controller as the rest of vsctl uses it: its parameters from a configuration
(:func:`controller_params`), the vectors of the kernel :func:`vsctl.control.sosm_kernel.tick`
(:func:`controller_vector`, :func:`state_vector`, :func:`output_from_vector`) and one tick on
named tuples (:func:`step`, from :func:`initial_state`) for tests and one-off use.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.config.schema import ADAPTATION_LAWS, RigConfig, n_rigid_parameters
from vsctl.control import sosm_kernel as K
from vsctl.control.trajectory import Circle, cartesian, circle_from_config
from vsctl.models.arm import inverse_kinematics

Vec2 = tuple[float, float]
Array = NDArray[np.float64]
ZERO: Vec2 = (0.0, 0.0)
FLOWS = ("jacobian", "frame-difference", "calibrated")
MODES = ("pd-init", "visual-servo")


class ControllerParams(NamedTuple):
    friction: bool  # Theorem 2
    vertical: bool
    gravity: float
    dt: float
    kd: Vec2
    gamma_s1: Vec2
    gamma_s2: Vec2
    alpha: Vec2
    kappa_s: Vec2
    gamma: tuple[float, ...]  # one per adapted parameter: θb, then Θf, then σ12
    n_rigid: int  # θb parameters (3 horizontal, 5 vertical)
    viscous: bool  # the σ12·q̇r column pair (Theorem 2 with viscous_regressor)
    law: int  # 0 gradient (eq. 26/44), 1 normalized, 2 sigma-modification
    nu: float  # ν of the normalized law
    leak: float  # σ of the sigma-modification, 1/s
    tanh_slope: float
    xi_f: float
    flow: str  # "jacobian", "frame-difference" or "calibrated"
    predict: bool
    cal_forget: float  # RLS forgetting factor per frame pair
    cal_p0: float  # RLS prior covariance, 1/px²
    cal_min_px: float  # frame-pair motion below which M̂ is not updated, px
    l_hat: Vec2
    alpha_hat: float
    theta_hat: float
    cos_hat: float  # cos θ̂
    sin_hat: float  # sin θ̂
    circle: Circle
    q_start: Vec2
    pd_kp: Vec2
    pd_kv: Vec2
    pd_ramp_s: float


class FrameInput(NamedTuple):
    """A camera frame as it reaches the torque loop."""

    xs: Vec2  # px
    valid: bool
    t_capture: float  # s, trial time of capture
    q_capture: Vec2  # rad, encoder angle at the capture tick


class ControllerState(NamedTuple):
    q_init: Vec2 | None  # encoder angle at tick 0
    servo: bool  # visual servo has started
    ss0: Vec2  # Ss(t0)
    int_s: Vec2  # ∫Ssδ
    int_sign: Vec2  # ∫sign(Ssδ)
    theta: tuple[float, ...]  # Θ̂
    frame_xs: Vec2 | None  # last valid frame
    frame_t: float
    frame_p: Vec2  # α̂R̂f̂(q_capture) of the last valid frame
    frame_flow: Vec2  # frame-difference flow, px/s
    cal_m: tuple[float, float, float, float]  # M̂ row-major, image gain of the flow
    cal_p: tuple[float, float, float]  # RLS covariance (p11, p12, p22), 1/px²


class TorqueTerms(NamedTuple):
    """The torque demand's terms (eq. 25/43), N·m a joint; they sum to the demand."""

    kd: Vec2  # −Kd Ŝq (during PD initialisation: the PD's torque)
    rigid: Vec2  # Yr Θ̂b
    friction: Vec2  # Yf Θ̂f (Theorem 2)
    viscous: Vec2  # Yv σ̂12 (Theorem 2 with viscous_regressor)


TERM_NAMES = ("kd", "rigid", "friction", "viscous")
TERM_SLOTS = (K.O_KD, K.O_RIGID, K.O_FRICTION, K.O_VISCOUS)


class ControllerOutput(NamedTuple):
    tau: Vec2  # torque demand, N·m, before saturation
    mode: str
    xsd: Vec2
    xsd_dot: Vec2
    xs_hat: Vec2
    xs_dot_hat: Vec2
    s_sdelta: Vec2
    sq_hat: Vec2
    xr_dot: Vec2
    theta_hat: tuple[float, ...]
    terms: TorqueTerms


def controller_params(config: RigConfig) -> ControllerParams:
    """The controller's parameters from a configuration; only estimates enter Ĵ, α̂, θ̂."""
    c = config.controller
    est = config.estimates
    circle = circle_from_config(config)
    start, _, _ = cartesian(circle, 0.0)
    q_start = inverse_kinematics(est.l[0], est.l[1], start, elbow=1.0)
    p = n_rigid_parameters(config.robot.plane)
    gamma = c.gamma * p if len(c.gamma) == 1 else c.gamma
    friction = c.kind == "sosm-friction"
    viscous = friction and c.viscous_regressor
    if friction:
        gamma = gamma + (c.gamma_f * 4 if len(c.gamma_f) == 1 else c.gamma_f)
    if viscous:
        gamma = gamma + (c.gamma_v * 2 if len(c.gamma_v) == 1 else c.gamma_v)
    return ControllerParams(
        friction=friction, vertical=config.robot.plane == "vertical",
        gravity=config.robot.gravity, dt=1.0 / config.rates.control_hz, kd=c.kd,
        gamma_s1=c.gamma_s1, gamma_s2=c.gamma_s2, alpha=c.alpha, kappa_s=c.kappa_s,
        gamma=gamma, n_rigid=p, viscous=viscous, law=ADAPTATION_LAWS.index(c.adaptation_law),
        nu=c.adaptation_nu, leak=c.adaptation_sigma, tanh_slope=c.tanh_slope, xi_f=c.xi_f,
        flow=c.visual_flow, predict=c.image_position == "predict",
        cal_forget=1.0 - 1.0 / (c.calibration_memory_s * config.rates.camera_hz),
        cal_p0=c.calibration_p0, cal_min_px=c.calibration_min_px,
        l_hat=est.l, alpha_hat=est.alpha, theta_hat=est.theta, cos_hat=math.cos(est.theta),
        sin_hat=math.sin(est.theta), circle=circle, q_start=q_start,
        pd_kp=c.pd_kp, pd_kv=c.pd_kv,
        pd_ramp_s=c.pd_ramp_fraction * config.trajectory.pd_init_s)


def controller_vector(params: ControllerParams) -> Array:
    """The parameters as the kernel takes them (slots ``P_*``), a fresh array (writable, as
    every array the compiled loop takes, so that it is compiled once for one set of types)."""
    v = np.zeros(K.P_SIZE)
    for slot, pair in ((K.P_KD, params.kd), (K.P_GS1, params.gamma_s1), (K.P_GS2, params.gamma_s2),
                       (K.P_ALPHA, params.alpha), (K.P_KAPPA, params.kappa_s),
                       (K.P_LHAT, params.l_hat), (K.P_QSTART, params.q_start),
                       (K.P_PDKP, params.pd_kp), (K.P_PDKV, params.pd_kv)):
        v[slot:slot + 2] = pair
    c, cam = params.circle, params.circle.camera
    v[[K.P_FRICTION, K.P_VERTICAL, K.P_GRAVITY, K.P_DT, K.P_NRIGID, K.P_VISCOUS, K.P_LAW,
       K.P_NU, K.P_LEAK, K.P_TANH, K.P_XIF, K.P_FLOW, K.P_PREDICT, K.P_CAL_FORGET, K.P_CAL_P0,
       K.P_CAL_MIN, K.P_AHAT, K.P_COS, K.P_SIN, K.P_CX, K.P_CY, K.P_RADIUS, K.P_OMEGA, K.P_T0,
       K.P_CAM_ALPHA, K.P_CAM_COS, K.P_CAM_SIN, K.P_CAM_BU, K.P_CAM_BV, K.P_PDRAMP,
       K.P_NTHETA]] = (
        params.friction, params.vertical, params.gravity, params.dt, params.n_rigid,
        params.viscous, params.law, params.nu, params.leak, params.tanh_slope, params.xi_f,
        FLOWS.index(params.flow), params.predict, params.cal_forget, params.cal_p0,
        params.cal_min_px, params.alpha_hat, params.cos_hat, params.sin_hat, c.cx, c.cy,
        c.radius, c.omega, c.t0, cam.alpha, math.cos(cam.theta), math.sin(cam.theta),
        cam.beta_u, cam.beta_v, params.pd_ramp_s, len(params.gamma))
    v[K.P_GAMMA:K.P_GAMMA + len(params.gamma)] = params.gamma
    return v


def initial_state(params: ControllerParams) -> ControllerState:
    """State at tick 0: θ̂(0) = 0 (100 % parameter uncertainty, paper §IX)."""
    p = len(params.gamma)
    return ControllerState(None, False, ZERO, ZERO, ZERO, (0.0,) * p, None, 0.0, ZERO, ZERO,
                           (1.0, 0.0, 0.0, 1.0), (params.cal_p0, 0.0, params.cal_p0))


def state_vector(state: ControllerState) -> Array:
    """A state as the kernel takes it (slots ``X_*``), a fresh array."""
    x = np.zeros(K.X_SIZE)
    if state.q_init is not None:
        x[K.X_HAS_QINIT], x[K.X_QINIT:K.X_QINIT + 2] = 1.0, state.q_init
    if state.frame_xs is not None:
        x[K.X_HAS_FRAME], x[K.X_FRAME_XS:K.X_FRAME_XS + 2] = 1.0, state.frame_xs
    x[K.X_SERVO] = state.servo
    for slot, values in ((K.X_SS0, state.ss0), (K.X_INT_S, state.int_s),
                         (K.X_INT_SIGN, state.int_sign), (K.X_FRAME_P, state.frame_p),
                         (K.X_FRAME_FLOW, state.frame_flow), (K.X_CAL_M, state.cal_m),
                         (K.X_CAL_P, state.cal_p), (K.X_THETA, state.theta)):
        x[slot:slot + len(values)] = values
    x[K.X_FRAME_T] = state.frame_t
    return x


def _pair(a: Array, i: int) -> Vec2:
    return (float(a[i]), float(a[i + 1]))


def state_from_vector(x: Array, n_theta: int) -> ControllerState:
    return ControllerState(
        _pair(x, K.X_QINIT) if x[K.X_HAS_QINIT] else None, bool(x[K.X_SERVO]), _pair(x, K.X_SS0),
        _pair(x, K.X_INT_S), _pair(x, K.X_INT_SIGN),
        tuple(float(v) for v in x[K.X_THETA:K.X_THETA + n_theta]),
        _pair(x, K.X_FRAME_XS) if x[K.X_HAS_FRAME] else None, float(x[K.X_FRAME_T]),
        _pair(x, K.X_FRAME_P), _pair(x, K.X_FRAME_FLOW),
        (float(x[K.X_CAL_M]), float(x[K.X_CAL_M + 1]), float(x[K.X_CAL_M + 2]),
         float(x[K.X_CAL_M + 3])),
        (float(x[K.X_CAL_P]), float(x[K.X_CAL_P + 1]), float(x[K.X_CAL_P + 2])))


def output_from_vector(o: Array, n_theta: int) -> ControllerOutput:
    """One tick's output vector (slots ``O_*``) as a :class:`ControllerOutput`."""
    terms = TorqueTerms(*(_pair(o, slot) for slot in TERM_SLOTS))
    return ControllerOutput(
        _pair(o, K.O_TAU), MODES[int(o[K.O_MODE])], _pair(o, K.O_XSD), _pair(o, K.O_XSD_DOT),
        _pair(o, K.O_XS_HAT), _pair(o, K.O_XS_DOT), _pair(o, K.O_SD), _pair(o, K.O_SQ),
        _pair(o, K.O_XR_DOT), tuple(float(v) for v in o[K.O_THETA:K.O_THETA + n_theta]), terms)


def step(params: ControllerParams, state: ControllerState, t: float, q: Vec2, qd: Vec2,
         frame: FrameInput | None) -> tuple[ControllerOutput, ControllerState]:
    """One control tick (the kernel's) at trial time t (s) with encoder angle q (rad), the
    rig's velocity qd (rad/s) and the camera frame that reached the controller at this tick,
    if any."""
    x = state_vector(state)
    out = np.zeros(K.O_SIZE)
    y = np.zeros((2, K.MAX_THETA))
    f = frame if frame is not None else FrameInput(ZERO, False, 0.0, ZERO)
    K.tick(controller_vector(params), x, out, y, float(t), float(q[0]), float(q[1]),
         float(qd[0]), float(qd[1]), frame is not None, float(f.xs[0]), float(f.xs[1]),
         bool(f.valid), float(f.t_capture), float(f.q_capture[0]), float(f.q_capture[1]))
    n = len(params.gamma)
    return output_from_vector(out, n), state_from_vector(x, n)
