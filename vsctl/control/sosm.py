"""The paper's controller, one discrete-time implementation: PD initialisation, then the adaptive
second-order sliding-mode visual servo of Theorem 1 (``sosm``) or Theorem 2 (``sosm-friction``).

``step(params, state, inputs) -> (output, new_state)`` with :func:`initial_state`; the simulated
rig and ``vsctl replay`` both run exactly this kernel. Per tick k (time t, period dt):

* image estimate x̂s: the last valid frame, held (``hold``) or carried to the present through
  the estimated kinematics, x̂s = xs_frame + α̂R̂(f̂(q) − f̂(q_capture)) (``predict``);
* visual flow: α̂R̂Ĵ(q)q̇ (``jacobian``, eq. 11 with estimates), the last frame difference
  (``frame-difference``), or ``calibrated``: M̂α̂R̂Ĵ(q)q̇ with a 2×2 image gain M̂ fitted online
  by recursive least squares to the frame-to-frame displacements against the displacements the
  encoders predict through the estimates (M̂ also scales the ``predict`` step) — the estimated
  Jacobian's smoothness without its calibration bias (docs/controller.md);
* Δxs = x̂s − xsd, Δẋs = ẋs − ẋsd, Ss = Δẋs + αΔxs, Ssd = Ss(t0)e^{−κs(t−t0)}, Ssδ = Ss − Ssd;
* ẋr = ẋsd − αΔxs + Ssd − γs1∫Ssδ − γs2∫sign(Ssδ)                         (eq. 14);
* ẍr,cont = ẍsd − αΔẋs + Ṡsd − γs1 Ssδ − γs2 tanh(vs Ssδ)                  (eq. 22);
* q̇r = ĴRinv ẋr, ĴRinv = Ĵ(q)⁻¹R̂(θ̂)ᵀ/α̂ (eq. 16); q̈r = ĴRinv ẍr,cont − Ĵ⁻¹ dĴ/dt q̇r;
* Ŝq = q̇ − q̇r (eq. 17); Y = [Yr(q, q̇, q̇r, q̈r), Yf, Yv] with Yf per joint
  [|q̇i| tanh(ξf Ŝq,i), tanh(ξf Ŝq,i)] (eq. 39, Theorem 2 only) and, when
  ``viscous_regressor`` is on, Yv = diag(q̇r) for the viscous σ12 = σ1 + σ2 that eqs. 36–38
  carry on the nominal reference and eq. 40 drops (Theorem 2 only);
* τ = −Kd Ŝq + Y Θ̂ (eq. 25/43), returned with each term apart (:class:`TorqueTerms`);
* Θ̂ ← Θ̂ − dt Γ Yᵀ Ŝq (eq. 26/44, explicit Euler; ``adaptation_law = "gradient"``), or the
  normalized gradient Θ̂ ← Θ̂ − dt Γ Yᵀ Ŝq / (1 + ν‖Y‖²), or the σ-modification
  Θ̂ ← Θ̂ − dt (Γ Yᵀ Ŝq + σ Θ̂) — standard robust-adaptive remedies, configuration choices, never
  a silent change of the paper's law.

Integrals are rectangle sums including the current tick. The controller uses only
estimates (Ĵ from estimated link lengths, α̂, θ̂), never the true camera or robot.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from vsctl.config.schema import ADAPTATION_LAWS, RigConfig, n_rigid_parameters
from vsctl.control.trajectory import Circle, cartesian, circle_from_config, desired_image
from vsctl.models.arm import forward_kinematics, inverse_kinematics, regressor
from vsctl.samples import ControllerStateSample

Vec2 = tuple[float, float]
ZERO: Vec2 = (0.0, 0.0)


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


def state_sample(out: ControllerOutput, tick: int, t: float) -> ControllerStateSample:
    """The ``/controller/state`` record of a tick's output (every field but the torque and
    its terms)."""
    return ControllerStateSample(tick, t, *out[1:10])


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


def initial_state(params: ControllerParams) -> ControllerState:
    """State at tick 0: θ̂(0) = 0 (100 % parameter uncertainty, paper §IX)."""
    p = len(params.gamma)
    return ControllerState(None, False, ZERO, ZERO, ZERO, (0.0,) * p, None, 0.0, ZERO, ZERO,
                           (1.0, 0.0, 0.0, 1.0), (params.cal_p0, 0.0, params.cal_p0))


def _image_of(params: ControllerParams, q: Vec2) -> Vec2:
    """α̂R̂(θ̂)f̂(q): the estimated image position up to the unknown offset β."""
    x, y = forward_kinematics(params.l_hat[0], params.l_hat[1], q)
    a, c, s = params.alpha_hat, params.cos_hat, params.sin_hat
    return (a * (c * x - s * y), a * (s * x + c * y))


class _Kin(NamedTuple):
    """Estimated kinematics at one tick: Ĵ(q) = [[j11, j12], [j21, j22]], Ĵ⁻¹, dĴ/dt·(·)
    ingredients, and α̂R̂f̂(q)."""

    j11: float
    j12: float
    j21: float
    j22: float
    w1: float  # q̇1
    w12: float  # q̇1 + q̇2
    k1c: float  # l̂1 c1, l̂2 c12, l̂1 s1, l̂2 s12 (for dĴ/dt)
    k2c: float
    k1s: float
    k2s: float
    image: Vec2


def _kinematics(params: ControllerParams, q: Vec2, qd: Vec2) -> _Kin:
    l1, l2 = params.l_hat
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    a1c, a2c, a1s, a2s = l1 * c1, l2 * c12, l1 * s1, l2 * s12
    x, y = a1c + a2c, a1s + a2s
    a, c, s = params.alpha_hat, params.cos_hat, params.sin_hat
    return _Kin(-a1s - a2s, -a2s, a1c + a2c, a2c, qd[0], qd[0] + qd[1], a1c, a2c, a1s, a2s,
                (a * (c * x - s * y), a * (s * x + c * y)))


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk blend and its derivative (per unit s) for s in [0, 1]."""
    if s >= 1.0:
        return 1.0, 0.0
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2


def _take_frame(params: ControllerParams, state: ControllerState,
                frame: FrameInput | None) -> ControllerState:
    if frame is None or not frame.valid:
        return state
    flow = ZERO
    p_new = _image_of(params, frame.q_capture)
    cal_m, cal_p = state.cal_m, state.cal_p
    if state.frame_xs is not None and frame.t_capture > state.frame_t:
        dtf = frame.t_capture - state.frame_t
        d = (frame.xs[0] - state.frame_xs[0], frame.xs[1] - state.frame_xs[1])
        flow = (d[0] / dtf, d[1] / dtf)
        r = (p_new[0] - state.frame_p[0], p_new[1] - state.frame_p[1])
        if params.flow == "calibrated" and r[0] * r[0] + r[1] * r[1] >= params.cal_min_px**2:
            cal_m, cal_p = _rls_update(cal_m, cal_p, r, d, params.cal_forget)
    return state._replace(frame_xs=frame.xs, frame_t=frame.t_capture, frame_p=p_new,
                          frame_flow=flow, cal_m=cal_m, cal_p=cal_p)


def _rls_update(m: tuple[float, float, float, float], p: tuple[float, float, float], r: Vec2,
                d: Vec2, lam: float) -> tuple[tuple[float, float, float, float],
                                              tuple[float, float, float]]:
    """Recursive least squares with forgetting for d ≈ M r (both image rows share P)."""
    p11, p12, p22 = p
    pr = (p11 * r[0] + p12 * r[1], p12 * r[0] + p22 * r[1])
    den = lam + r[0] * pr[0] + r[1] * pr[1]
    k = (pr[0] / den, pr[1] / den)
    e0 = d[0] - (m[0] * r[0] + m[1] * r[1])
    e1 = d[1] - (m[2] * r[0] + m[3] * r[1])
    m_new = (m[0] + k[0] * e0, m[1] + k[1] * e0, m[2] + k[0] * e1, m[3] + k[1] * e1)
    p_new = ((p11 - k[0] * pr[0]) / lam, (p12 - k[0] * pr[1]) / lam, (p22 - k[1] * pr[1]) / lam)
    return m_new, p_new


def step(params: ControllerParams, state: ControllerState, t: float, q: Vec2, qd: Vec2,
         frame: FrameInput | None) -> tuple[ControllerOutput, ControllerState]:
    """One control tick at trial time t (s) with encoder angle q (rad), the rig's velocity qd
    (rad/s) and the camera frame that reached the controller at this tick, if any."""
    if state.q_init is None:
        state = state._replace(q_init=q)
    state = _take_frame(params, state, frame)
    xsd, xsd_dot, xsd_ddot = desired_image(params.circle, t)

    # Image position and flow the controller uses at this tick.
    kin = _kinematics(params, q, qd)
    xb1 = kin.j11 * qd[0] + kin.j12 * qd[1]  # Ĵ(q) q̇, m/s
    xb2 = kin.j21 * qd[0] + kin.j22 * qd[1]
    a_hat, c_hat, s_hat = params.alpha_hat, params.cos_hat, params.sin_hat
    flow_jac = (a_hat * (c_hat * xb1 - s_hat * xb2), a_hat * (s_hat * xb1 + c_hat * xb2))
    m = state.cal_m
    if params.flow == "calibrated":
        flow_jac = (m[0] * flow_jac[0] + m[1] * flow_jac[1],
                    m[2] * flow_jac[0] + m[3] * flow_jac[1])
    if state.frame_xs is None:
        xs_hat, xs_dot = (math.nan, math.nan), flow_jac
    else:
        if params.predict:
            p_now = kin.image
            dp = (p_now[0] - state.frame_p[0], p_now[1] - state.frame_p[1])
            if params.flow == "calibrated":
                dp = (m[0] * dp[0] + m[1] * dp[1], m[2] * dp[0] + m[3] * dp[1])
            xs_hat = (state.frame_xs[0] + dp[0], state.frame_xs[1] + dp[1])
        else:
            xs_hat = state.frame_xs
        xs_dot = state.frame_flow if params.flow == "frame-difference" else flow_jac

    if t < params.circle.t0 or state.frame_xs is None:
        return _pd_init(params, state, t, q, qd, xsd, xsd_dot, xs_hat, xs_dot)

    a1, a2 = params.alpha
    dx = (xs_hat[0] - xsd[0], xs_hat[1] - xsd[1])
    dxd = (xs_dot[0] - xsd_dot[0], xs_dot[1] - xsd_dot[1])
    ss = (dxd[0] + a1 * dx[0], dxd[1] + a2 * dx[1])
    if not state.servo:
        state = state._replace(servo=True, ss0=ss)
    tt = t - params.circle.t0
    ssd = (state.ss0[0] * math.exp(-params.kappa_s[0] * tt),
           state.ss0[1] * math.exp(-params.kappa_s[1] * tt))
    ssd_dot = (-params.kappa_s[0] * ssd[0], -params.kappa_s[1] * ssd[1])
    sd = (ss[0] - ssd[0], ss[1] - ssd[1])
    dt = params.dt
    int_s = (state.int_s[0] + sd[0] * dt, state.int_s[1] + sd[1] * dt)
    int_sign = (state.int_sign[0] + _sign(sd[0]) * dt, state.int_sign[1] + _sign(sd[1]) * dt)
    g1, g2 = params.gamma_s1
    k1, k2 = params.gamma_s2
    xr_dot = (xsd_dot[0] - a1 * dx[0] + ssd[0] - g1 * int_s[0] - k1 * int_sign[0],
              xsd_dot[1] - a2 * dx[1] + ssd[1] - g2 * int_s[1] - k2 * int_sign[1])
    vs = params.tanh_slope
    xr_ddot = (xsd_ddot[0] - a1 * dxd[0] + ssd_dot[0] - g1 * sd[0] - k1 * math.tanh(vs * sd[0]),
               xsd_ddot[1] - a2 * dxd[1] + ssd_dot[1] - g2 * sd[1] - k2 * math.tanh(vs * sd[1]))

    # Uncalibrated joint reference (eq. 16) and its continuous derivative:
    # q̇r = Ĵ⁻¹ R̂ᵀ ẋr / α̂,  q̈r = Ĵ⁻¹ (R̂ᵀ ẍr,cont / α̂ − dĴ/dt q̇r).
    det = kin.j11 * kin.j22 - kin.j12 * kin.j21
    i11, i12, i21, i22 = kin.j22 / det, -kin.j12 / det, -kin.j21 / det, kin.j11 / det
    u1 = (c_hat * xr_dot[0] + s_hat * xr_dot[1]) / a_hat  # R̂ᵀ ẋr / α̂, m/s
    u2 = (-s_hat * xr_dot[0] + c_hat * xr_dot[1]) / a_hat
    qr_dot = (i11 * u1 + i12 * u2, i21 * u1 + i22 * u2)
    w1, w12 = kin.w1, kin.w12
    jd1 = -(kin.k1c * w1 + kin.k2c * w12) * qr_dot[0] - kin.k2c * w12 * qr_dot[1]  # dĴ/dt q̇r
    jd2 = -(kin.k1s * w1 + kin.k2s * w12) * qr_dot[0] - kin.k2s * w12 * qr_dot[1]
    u1 = (c_hat * xr_ddot[0] + s_hat * xr_ddot[1]) / a_hat - jd1
    u2 = (-s_hat * xr_ddot[0] + c_hat * xr_ddot[1]) / a_hat - jd2
    qr_ddot = (i11 * u1 + i12 * u2, i21 * u1 + i22 * u2)
    sq = (qd[0] - qr_dot[0], qd[1] - qr_dot[1])

    row1, row2 = regressor(q, qd, qr_dot, qr_ddot, params.vertical, params.gravity)
    if params.friction:  # Yf (eq. 39)
        t1 = math.tanh(params.xi_f * sq[0])
        t2 = math.tanh(params.xi_f * sq[1])
        row1 = (*row1, abs(qd[0]) * t1, t1, 0.0, 0.0)
        row2 = (*row2, 0.0, 0.0, abs(qd[1]) * t2, t2)
    if params.viscous:  # Yv = diag(q̇r) for σ12 (eqs. 36–38)
        row1 = (*row1, qr_dot[0], 0.0)
        row2 = (*row2, 0.0, qr_dot[1])
    theta = state.theta
    # τ = −Kd Ŝq + Y Θ̂ (eq. 25/43), term by term: θb, then Θf, then σ12.
    kd_term = (-params.kd[0] * sq[0], -params.kd[1] * sq[1])
    tau1, tau2 = kd_term
    sums = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    nr, nf = params.n_rigid, params.n_rigid + (4 if params.friction else 0)
    for i in range(len(theta)):
        y1, y2 = row1[i] * theta[i], row2[i] * theta[i]
        tau1 += y1
        tau2 += y2
        block = sums[0] if i < nr else (sums[1] if i < nf else sums[2])
        block[0] += y1
        block[1] += y2
    tau = (tau1, tau2)
    terms = TorqueTerms(kd_term, (sums[0][0], sums[0][1]), (sums[1][0], sums[1][1]),
                        (sums[2][0], sums[2][1]))

    theta_t = _adapt(params, theta, row1, row2, sq)
    out = ControllerOutput(tau, "visual-servo", xsd, xsd_dot, xs_hat, xs_dot, sd, sq, xr_dot,
                           theta_t, terms)
    return out, state._replace(int_s=int_s, int_sign=int_sign, theta=theta_t)


def _adapt(params: ControllerParams, theta: tuple[float, ...], row1: tuple[float, ...],
           row2: tuple[float, ...], sq: Vec2) -> tuple[float, ...]:
    """One explicit-Euler step of the adaptation: dΘ̂/dt = −Γ Yᵀ Ŝq (eq. 26/44), divided by
    1 + ν‖Y‖² (normalized gradient), or with the leakage −σ Θ̂ (σ-modification)."""
    dt = params.dt
    terms = zip(theta, params.gamma, row1, row2, strict=True)
    if params.law == 0:
        return tuple(th - dt * g * (y1 * sq[0] + y2 * sq[1]) for th, g, y1, y2 in terms)
    if params.law == 1:
        norm2 = 0.0
        for y1, y2 in zip(row1, row2, strict=True):
            norm2 += y1 * y1 + y2 * y2
        scale = 1.0 / (1.0 + params.nu * norm2)
        return tuple(th - dt * g * scale * (y1 * sq[0] + y2 * sq[1])
                     for th, g, y1, y2 in terms)
    return tuple(th - dt * (g * (y1 * sq[0] + y2 * sq[1]) + params.leak * th)
                 for th, g, y1, y2 in terms)


def _pd_init(params: ControllerParams, state: ControllerState, t: float, q: Vec2, qd: Vec2,
             xsd: Vec2, xsd_dot: Vec2, xs_hat: Vec2, xs_dot: Vec2
             ) -> tuple[ControllerOutput, ControllerState]:
    """PD on a minimum-jerk path from the initial pose to the trajectory start (paper §IX:
    the robot is initialised with a high-gain PD)."""
    q0 = state.q_init if state.q_init is not None else q
    s = t / params.pd_ramp_s if params.pd_ramp_s > 0 else 1.0
    blend, rate = _min_jerk(max(0.0, s))
    rate = rate / params.pd_ramp_s if params.pd_ramp_s > 0 else 0.0
    tau_j = []
    for j in range(2):
        span = params.q_start[j] - q0[j]
        q_ref = q0[j] + span * blend
        qd_ref = span * rate
        tau_j.append(params.pd_kp[j] * (q_ref - q[j]) + params.pd_kv[j] * (qd_ref - qd[j]))
    tau = (tau_j[0], tau_j[1])
    out = ControllerOutput(tau, "pd-init", xsd, xsd_dot, xs_hat, xs_dot, ZERO, ZERO, ZERO,
                           state.theta, TorqueTerms(tau, ZERO, ZERO, ZERO))
    return out, state
