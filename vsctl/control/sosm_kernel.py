"""The paper's controller, compiled: :func:`tick` runs PD initialisation, then the visual
servo of Theorem 1 (``sosm``) or Theorem 2 (``sosm-friction``) on flat float64 vectors — the
parameters (slots ``P_*``), the state (slots ``X_*``, updated in place) and an output (slots
``O_*``) — in the simulated rig's loop and in open-loop replay; :mod:`vsctl.control.sosm`
builds the vectors. The steps are docs/controller.md's, each marked with its equation below;
integrals are rectangle sums including the current tick; only estimates (Ĵ, α̂, θ̂) enter.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from vsctl.jit import kernel

Array = NDArray[np.float64]
MAX_THETA = 5 + 4 + 2  # θb (vertical), Θf, σ12

# --- the kernel's vectors ------------------------------------------------------------------
# Parameters (controller_vector): one slot per scalar, pairs are [joint/axis 1, 2].
P_FRICTION, P_VERTICAL, P_GRAVITY, P_DT = 0, 1, 2, 3
P_KD, P_GS1, P_GS2, P_ALPHA, P_KAPPA = 4, 6, 8, 10, 12
P_NRIGID, P_VISCOUS, P_LAW, P_NU, P_LEAK, P_TANH, P_XIF = 14, 15, 16, 17, 18, 19, 20
P_FLOW, P_PREDICT, P_CAL_FORGET, P_CAL_P0, P_CAL_MIN = 21, 22, 23, 24, 25
P_LHAT, P_AHAT, P_COS, P_SIN = 26, 28, 29, 30  # l̂ (2), α̂, cos θ̂, sin θ̂
P_CX, P_CY, P_RADIUS, P_OMEGA, P_T0 = 31, 32, 33, 34, 35  # the circle
P_CAM_ALPHA, P_CAM_COS, P_CAM_SIN, P_CAM_BU, P_CAM_BV = 36, 37, 38, 39, 40  # nominal camera
P_QSTART, P_PDKP, P_PDKV, P_PDRAMP = 41, 43, 45, 47
P_NTHETA, P_GAMMA = 48, 49
P_SIZE = P_GAMMA + MAX_THETA

# State (state_vector): flags are 1.0/0.0.
X_HAS_QINIT, X_QINIT, X_SERVO, X_SS0, X_INT_S, X_INT_SIGN = 0, 1, 3, 4, 6, 8
X_HAS_FRAME, X_FRAME_XS, X_FRAME_T, X_FRAME_P, X_FRAME_FLOW = 10, 11, 13, 14, 16
X_CAL_M, X_CAL_P, X_THETA = 18, 22, 25  # M̂ row-major (4), P (p11, p12, p22), Θ̂
X_SIZE = X_THETA + MAX_THETA

# Output (one tick): the demand, the /controller/state fields, the torque terms.
O_TAU, O_MODE, O_XSD, O_XSD_DOT, O_XS_HAT, O_XS_DOT, O_SD, O_SQ, O_XR_DOT = (
    0, 2, 3, 5, 7, 9, 11, 13, 15)
O_KD, O_RIGID, O_FRICTION, O_VISCOUS, O_THETA = 17, 19, 21, 23, 25
O_SIZE = O_THETA + MAX_THETA


# --- the kernel ----------------------------------------------------------------------------

@kernel
def image_of(p: Array, q1: float, q2: float) -> tuple[float, float]:
    """α̂R̂(θ̂)f̂(q): the estimated image position up to the unknown offset β (eqs. 7, 9)."""
    l1, l2 = p[P_LHAT], p[P_LHAT + 1]
    q12 = q1 + q2
    x = l1 * math.cos(q1) + l2 * math.cos(q12)
    y = l1 * math.sin(q1) + l2 * math.sin(q12)
    a, c, s = p[P_AHAT], p[P_COS], p[P_SIN]
    return a * (c * x - s * y), a * (s * x + c * y)


@kernel
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@kernel
def _min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk blend and its derivative (per unit s) for s in [0, 1]."""
    if s >= 1.0:
        return 1.0, 0.0
    return (math.pow(s, 3.0) * (10.0 - 15.0 * s + 6.0 * s * s),
            30.0 * s * s * math.pow(1.0 - s, 2.0))


@kernel
def _take_frame(p: Array, x: Array, u: float, v: float, t_cap: float, qc1: float,
                qc2: float) -> None:
    """A valid frame reaches the loop: keep it, its frame-difference flow and α̂R̂f̂(q_capture);
    with the calibrated flow, update M̂ by RLS on frame pairs that moved enough."""
    pn1, pn2 = image_of(p, qc1, qc2)
    f1 = f2 = 0.0
    if x[X_HAS_FRAME] != 0.0 and t_cap > x[X_FRAME_T]:
        dtf = t_cap - x[X_FRAME_T]
        d1, d2 = u - x[X_FRAME_XS], v - x[X_FRAME_XS + 1]
        f1, f2 = d1 / dtf, d2 / dtf
        r1, r2 = pn1 - x[X_FRAME_P], pn2 - x[X_FRAME_P + 1]
        if p[P_FLOW] == 2.0 and r1 * r1 + r2 * r2 >= math.pow(p[P_CAL_MIN], 2.0):
            _rls_update(x, r1, r2, d1, d2, p[P_CAL_FORGET])
    x[X_HAS_FRAME] = 1.0
    x[X_FRAME_XS], x[X_FRAME_XS + 1] = u, v
    x[X_FRAME_T] = t_cap
    x[X_FRAME_P], x[X_FRAME_P + 1] = pn1, pn2
    x[X_FRAME_FLOW], x[X_FRAME_FLOW + 1] = f1, f2


@kernel
def _rls_update(x: Array, r1: float, r2: float, d1: float, d2: float, lam: float) -> None:
    """Recursive least squares with forgetting for d ≈ M r (both image rows share P)."""
    m = X_CAL_M
    p11, p12, p22 = x[X_CAL_P], x[X_CAL_P + 1], x[X_CAL_P + 2]
    pr1, pr2 = p11 * r1 + p12 * r2, p12 * r1 + p22 * r2
    den = lam + r1 * pr1 + r2 * pr2
    k1, k2 = pr1 / den, pr2 / den
    e0 = d1 - (x[m] * r1 + x[m + 1] * r2)
    e1 = d2 - (x[m + 2] * r1 + x[m + 3] * r2)
    x[m], x[m + 1], x[m + 2], x[m + 3] = (x[m] + k1 * e0, x[m + 1] + k2 * e0,
                                          x[m + 2] + k1 * e1, x[m + 3] + k2 * e1)
    x[X_CAL_P] = (p11 - k1 * pr1) / lam
    x[X_CAL_P + 1] = (p12 - k1 * pr2) / lam
    x[X_CAL_P + 2] = (p22 - k2 * pr2) / lam


@kernel
def desired(p: Array, t: float) -> tuple[float, float, float, float, float, float]:
    """xsd (px), ẋsd (px/s), ẍsd (px/s²) at trial time t: the circle through the nominal
    camera (eq. 9, 10); held at its start before t0."""
    tt = t - p[P_T0] if t >= p[P_T0] else 0.0
    ph = p[P_OMEGA] * tt
    co, si = math.cos(ph), math.sin(ph)
    r, w = p[P_RADIUS], p[P_OMEGA]
    x, y = p[P_CX] + r * co, p[P_CY] + r * si
    a, c, s = p[P_CAM_ALPHA], p[P_CAM_COS], p[P_CAM_SIN]
    xsd1 = a * (c * x - s * y) + p[P_CAM_BU]
    xsd2 = a * (s * x + c * y) + p[P_CAM_BV]
    if t < p[P_T0]:
        return xsd1, xsd2, 0.0, 0.0, 0.0, 0.0
    vx, vy = -r * w * si, r * w * co
    ax, ay = -r * w * w * co, -r * w * w * si
    return (xsd1, xsd2, a * (c * vx - s * vy), a * (s * vx + c * vy),
            a * (c * ax - s * ay), a * (s * ax + c * ay))


@kernel
def tick(p: Array, x: Array, out: Array, y: Array, t: float, q1: float, q2: float,
         w1: float, w2: float, frame: bool, u: float, v: float, valid: bool, t_cap: float,
         qc1: float, qc2: float) -> None:
    """One control tick at trial time t (s) with encoder angle q (rad) and the rig's velocity
    q̇ = w (rad/s); ``frame``: a camera frame (u, v) px captured at t_cap with the encoder at
    qc reached the controller at this tick. Updates the state x in place and writes the tick's
    output to out; y is scratch space for the regressor (2 × MAX_THETA)."""
    if x[X_HAS_QINIT] == 0.0:
        x[X_HAS_QINIT], x[X_QINIT], x[X_QINIT + 1] = 1.0, q1, q2
    if frame and valid:
        _take_frame(p, x, u, v, t_cap, qc1, qc2)
    xsd1, xsd2, xsdd1, xsdd2, xsddd1, xsddd2 = desired(p, t)
    out[O_XSD], out[O_XSD + 1] = xsd1, xsd2
    out[O_XSD_DOT], out[O_XSD_DOT + 1] = xsdd1, xsdd2

    # Estimated kinematics: Ĵ(q) = [[j11, j12], [j21, j22]] and α̂R̂f̂(q).
    l1, l2 = p[P_LHAT], p[P_LHAT + 1]
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    a1c, a2c, a1s, a2s = l1 * c1, l2 * c12, l1 * s1, l2 * s12
    j11, j12, j21, j22 = -a1s - a2s, -a2s, a1c + a2c, a2c
    bx, by = a1c + a2c, a1s + a2s
    a_hat, c_hat, s_hat = p[P_AHAT], p[P_COS], p[P_SIN]
    img1, img2 = a_hat * (c_hat * bx - s_hat * by), a_hat * (s_hat * bx + c_hat * by)

    # Image position and flow the controller uses at this tick.
    xb1 = j11 * w1 + j12 * w2  # Ĵ(q) q̇, m/s
    xb2 = j21 * w1 + j22 * w2
    fj1 = a_hat * (c_hat * xb1 - s_hat * xb2)  # α̂R̂Ĵ(q)q̇ (eq. 11 with estimates)
    fj2 = a_hat * (s_hat * xb1 + c_hat * xb2)
    calibrated = p[P_FLOW] == 2.0
    m = X_CAL_M
    if calibrated:
        fj1, fj2 = x[m] * fj1 + x[m + 1] * fj2, x[m + 2] * fj1 + x[m + 3] * fj2
    if x[X_HAS_FRAME] == 0.0:
        xh1, xh2, xd1, xd2 = math.nan, math.nan, fj1, fj2
    else:
        if p[P_PREDICT] != 0.0:
            dp1, dp2 = img1 - x[X_FRAME_P], img2 - x[X_FRAME_P + 1]
            if calibrated:
                dp1, dp2 = x[m] * dp1 + x[m + 1] * dp2, x[m + 2] * dp1 + x[m + 3] * dp2
            xh1, xh2 = x[X_FRAME_XS] + dp1, x[X_FRAME_XS + 1] + dp2
        else:
            xh1, xh2 = x[X_FRAME_XS], x[X_FRAME_XS + 1]
        if p[P_FLOW] == 1.0:
            xd1, xd2 = x[X_FRAME_FLOW], x[X_FRAME_FLOW + 1]
        else:
            xd1, xd2 = fj1, fj2
    out[O_XS_HAT], out[O_XS_HAT + 1] = xh1, xh2
    out[O_XS_DOT], out[O_XS_DOT + 1] = xd1, xd2
    n = int(p[P_NTHETA])
    for i in range(n):
        out[O_THETA + i] = x[X_THETA + i]

    if t < p[P_T0] or x[X_HAS_FRAME] == 0.0:
        _pd_init(p, x, out, t, q1, q2, w1, w2)
        return

    out[O_MODE] = 1.0
    a1, a2 = p[P_ALPHA], p[P_ALPHA + 1]
    dx1, dx2 = xh1 - xsd1, xh2 - xsd2  # Δxs
    dxd1, dxd2 = xd1 - xsdd1, xd2 - xsdd2  # Δẋs
    ss1, ss2 = dxd1 + a1 * dx1, dxd2 + a2 * dx2  # Ss = Δẋs + αΔxs
    if x[X_SERVO] == 0.0:
        x[X_SERVO], x[X_SS0], x[X_SS0 + 1] = 1.0, ss1, ss2
    tt = t - p[P_T0]
    k1s, k2s = p[P_KAPPA], p[P_KAPPA + 1]
    ssd1 = x[X_SS0] * math.exp(-k1s * tt)  # Ssd = Ss(t0) e^{−κs(t−t0)}
    ssd2 = x[X_SS0 + 1] * math.exp(-k2s * tt)
    ssdd1, ssdd2 = -k1s * ssd1, -k2s * ssd2
    sd1, sd2 = ss1 - ssd1, ss2 - ssd2  # Ssδ
    dt = p[P_DT]
    is1 = x[X_INT_S] + sd1 * dt  # ∫Ssδ
    is2 = x[X_INT_S + 1] + sd2 * dt
    ig1 = x[X_INT_SIGN] + _sign(sd1) * dt  # ∫sign(Ssδ)
    ig2 = x[X_INT_SIGN + 1] + _sign(sd2) * dt
    g1, g2 = p[P_GS1], p[P_GS1 + 1]
    k1, k2 = p[P_GS2], p[P_GS2 + 1]
    # ẋr = ẋsd − αΔxs + Ssd − γs1∫Ssδ − γs2∫sign(Ssδ)  (eq. 14)
    xr1 = xsdd1 - a1 * dx1 + ssd1 - g1 * is1 - k1 * ig1
    xr2 = xsdd2 - a2 * dx2 + ssd2 - g2 * is2 - k2 * ig2
    # ẍr,cont = ẍsd − αΔẋs + Ṡsd − γs1 Ssδ − γs2 tanh(vs Ssδ)  (eq. 22)
    vs = p[P_TANH]
    xrr1 = xsddd1 - a1 * dxd1 + ssdd1 - g1 * sd1 - k1 * math.tanh(vs * sd1)
    xrr2 = xsddd2 - a2 * dxd2 + ssdd2 - g2 * sd2 - k2 * math.tanh(vs * sd2)

    # Uncalibrated joint reference (eq. 16) and its continuous derivative:
    # q̇r = Ĵ⁻¹ R̂ᵀ ẋr / α̂,  q̈r = Ĵ⁻¹ (R̂ᵀ ẍr,cont / α̂ − dĴ/dt q̇r).
    det = j11 * j22 - j12 * j21
    i11, i12, i21, i22 = j22 / det, -j12 / det, -j21 / det, j11 / det
    u1 = (c_hat * xr1 + s_hat * xr2) / a_hat  # R̂ᵀ ẋr / α̂, m/s
    u2 = (-s_hat * xr1 + c_hat * xr2) / a_hat
    qr1, qr2 = i11 * u1 + i12 * u2, i21 * u1 + i22 * u2
    w12 = w1 + w2
    jd1 = -(a1c * w1 + a2c * w12) * qr1 - a2c * w12 * qr2  # dĴ/dt q̇r
    jd2 = -(a1s * w1 + a2s * w12) * qr1 - a2s * w12 * qr2
    u1 = (c_hat * xrr1 + s_hat * xrr2) / a_hat - jd1
    u2 = (-s_hat * xrr1 + c_hat * xrr2) / a_hat - jd2
    qrr1, qrr2 = i11 * u1 + i12 * u2, i21 * u1 + i22 * u2
    sq1, sq2 = w1 - qr1, w2 - qr2  # Ŝq = q̇ − q̇r (eq. 17)

    # Y: Yr(q, q̇, q̇r, q̈r) with Yr θb = H q̈r + C q̇r + g (eq. 4), then Yf (eq. 39), then Yv.
    cq2, sq2s = math.cos(q2), math.sin(q2)
    y[0, 0] = qrr1
    y[0, 1] = cq2 * (2.0 * qrr1 + qrr2) - sq2s * (w2 * qr1 + (w1 + w2) * qr2)
    y[0, 2] = qrr2
    y[1, 0] = 0.0
    y[1, 1] = cq2 * qrr1 + sq2s * w1 * qr1
    y[1, 2] = qrr1 + qrr2
    i = 3
    if p[P_VERTICAL] != 0.0:
        gr = p[P_GRAVITY]
        y[0, 3], y[0, 4] = gr * math.cos(q1), gr * math.cos(q1 + q2)
        y[1, 3], y[1, 4] = 0.0, gr * math.cos(q1 + q2)
        i = 5
    if p[P_FRICTION] != 0.0:  # Yf (eq. 39)
        t1 = math.tanh(p[P_XIF] * sq1)
        t2 = math.tanh(p[P_XIF] * sq2)
        y[0, i], y[0, i + 1], y[0, i + 2], y[0, i + 3] = abs(w1) * t1, t1, 0.0, 0.0
        y[1, i], y[1, i + 1], y[1, i + 2], y[1, i + 3] = 0.0, 0.0, abs(w2) * t2, t2
        i += 4
    if p[P_VISCOUS] != 0.0:  # Yv = diag(q̇r) for σ12 (eqs. 36–38)
        y[0, i], y[0, i + 1] = qr1, 0.0
        y[1, i], y[1, i + 1] = 0.0, qr2

    # τ = −Kd Ŝq + Y Θ̂ (eq. 25/43), term by term: θb, then Θf, then σ12.
    kd1, kd2 = -p[P_KD] * sq1, -p[P_KD + 1] * sq2
    tau1, tau2 = kd1, kd2
    nr = int(p[P_NRIGID])
    nf = nr + (4 if p[P_FRICTION] != 0.0 else 0)
    for j in range(6):
        out[O_RIGID + j] = 0.0
    for j in range(n):
        th = x[X_THETA + j]
        y1, y2 = y[0, j] * th, y[1, j] * th
        tau1 += y1
        tau2 += y2
        block = O_RIGID if j < nr else (O_FRICTION if j < nf else O_VISCOUS)
        out[block] += y1
        out[block + 1] += y2
    out[O_TAU], out[O_TAU + 1] = tau1, tau2
    out[O_KD], out[O_KD + 1] = kd1, kd2
    out[O_SD], out[O_SD + 1] = sd1, sd2
    out[O_SQ], out[O_SQ + 1] = sq1, sq2
    out[O_XR_DOT], out[O_XR_DOT + 1] = xr1, xr2

    _adapt(p, x, y, n, sq1, sq2)
    for j in range(n):
        out[O_THETA + j] = x[X_THETA + j]
    x[X_INT_S], x[X_INT_S + 1] = is1, is2
    x[X_INT_SIGN], x[X_INT_SIGN + 1] = ig1, ig2


@kernel
def _adapt(p: Array, x: Array, y: Array, n: int, sq1: float, sq2: float) -> None:
    """One explicit-Euler step of the adaptation: dΘ̂/dt = −Γ Yᵀ Ŝq (eq. 26/44), divided by
    1 + ν‖Y‖² (normalized gradient), or with the leakage −σ Θ̂ (σ-modification)."""
    dt = p[P_DT]
    law = p[P_LAW]
    scale = 1.0
    if law == 1.0:
        norm2 = 0.0
        for j in range(n):
            norm2 += y[0, j] * y[0, j] + y[1, j] * y[1, j]
        scale = 1.0 / (1.0 + p[P_NU] * norm2)
    for j in range(n):
        th, g = x[X_THETA + j], p[P_GAMMA + j]
        grad = y[0, j] * sq1 + y[1, j] * sq2  # (Yᵀ Ŝq)_j
        if law == 0.0:
            x[X_THETA + j] = th - dt * g * grad
        elif law == 1.0:
            x[X_THETA + j] = th - dt * g * scale * grad
        else:
            x[X_THETA + j] = th - dt * (g * grad + p[P_LEAK] * th)


@kernel
def _pd_init(p: Array, x: Array, out: Array, t: float, q1: float, q2: float, w1: float,
             w2: float) -> None:
    """PD on a minimum-jerk path from the initial pose to the trajectory start (paper §IX:
    the robot is initialised with a high-gain PD)."""
    ramp = p[P_PDRAMP]
    s = t / ramp if ramp > 0 else 1.0
    blend, rate = _min_jerk(max(0.0, s))
    rate = rate / ramp if ramp > 0 else 0.0
    out[O_MODE] = 0.0
    for j in range(2):
        q0 = x[X_QINIT + j]
        span = p[P_QSTART + j] - q0
        q_ref = q0 + span * blend
        qd_ref = span * rate
        qj = q1 if j == 0 else q2
        wj = w1 if j == 0 else w2
        tau = p[P_PDKP + j] * (q_ref - qj) + p[P_PDKV + j] * (qd_ref - wj)
        out[O_TAU + j] = tau
        out[O_KD + j] = tau
        out[O_RIGID + j] = out[O_FRICTION + j] = out[O_VISCOUS + j] = 0.0
        out[O_SD + j] = out[O_SQ + j] = out[O_XR_DOT + j] = 0.0
