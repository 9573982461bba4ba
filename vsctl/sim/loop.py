"""The simulated rig's trial loop, compiled: sensors, controller and plant, tick by tick
(docs/controller.md, "The simulated rig").

:func:`run_block` runs a block of control ticks and writes every channel into preallocated
arrays: no Python object per tick. The loop's state lives in flat arrays carried from block to
block (constants in slots ``R_*``, state in slots ``S_*``), so a trial of any length runs in
constant memory and a block can be streamed as soon as it is computed; :mod:`vsctl.sim.rig`
builds the arrays. Random numbers are drawn by numpy, in the order the rig draws them (per tick
two torque-noise normals; per frame two pixel-noise normals), before the block runs.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from vsctl.control import sosm_kernel as K
from vsctl.control.experiments import pid_joint, ramp_torque, reference_at
from vsctl.control.trial import CONTROL_PRESLIDING, CONTROL_SOSM
from vsctl.jit import kernel
from vsctl.models.arm import end_effector
from vsctl.models.camera import arrival_tick, capture_tick, image_point, measure_frame
from vsctl.models.sensors import (
    counts_to_angle,
    dac_code_value,
    dac_torque_value,
    encoder_counts,
    saturate,
)
from vsctl.sim.plant import substeps_kernel
from vsctl.velocity.rig import df2t_sample

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

MAX_ORDER = 8  # of the rig's Butterworth filter
PENDING = 64  # frames captured and not yet delivered (latency / frame period, with margin)

# Rig constants (rig_vector).
R_DT, R_NSUB, R_H, R_CPR, R_FS = 0, 1, 2, 3, 4
R_CAM_ALPHA, R_CAM_COS, R_CAM_SIN, R_CAM_BU, R_CAM_BV = 5, 6, 7, 8, 9
R_WIDTH, R_HEIGHT, R_NOISE_PX, R_LATENCY, R_FRAME_PERIOD, R_L1, R_L2 = 10, 11, 12, 13, 14, 15, 16
R_TAU_MAX, R_Q_MIN, R_Q_MAX = 17, 19, 21
R_DAC_LSB, R_DAC_MIN, R_DAC_MAX, R_VPN = 23, 24, 25, 26
R_COG_A, R_COG_N, R_NOISE_NM = 28, 30, 32
R_CONTROL, R_PID_KP, R_PID_KI, R_PID_KV, R_PID_ILIM, R_RAMP_S, R_REF_Q0 = 34, 35, 37, 39, 41, 43, 44
R_HIST, R_ROUND_PX, R_FORDER, R_FB, R_FA = 46, 47, 48, 49, 49 + MAX_ORDER + 1
R_QD_MAX = R_FA + MAX_ORDER + 1
R_SIZE = R_QD_MAX + 2

# Loop state (carried across blocks).
S_Q, S_QD, S_Z, S_HAS_PREV, S_Q_PREV, S_FZ = 0, 2, 4, 6, 7, 9
S_FRAME_NO, S_NEXT_CAPTURE, S_PID_I, S_PEND_HEAD, S_PEND_COUNT, S_LIMIT = (
    9 + 2 * MAX_ORDER, 10 + 2 * MAX_ORDER, 11 + 2 * MAX_ORDER, 13 + 2 * MAX_ORDER,
    14 + 2 * MAX_ORDER, 15 + 2 * MAX_ORDER)
S_SIZE = S_LIMIT + 1

# Why the loop stopped the trial (``s[S_LIMIT]``): the rig's limit stop.
LIMIT_NONE, LIMIT_ANGLE, LIMIT_SPEED = 0.0, 1.0, 2.0

# Columns of the block outputs.
TRUTH_COLUMNS = 8  # q (2), q̇ (2), z (2), xs (2)
ENCODER_COLUMNS = 4  # q (2), qd (2)
TORQUE_COLUMNS = 4  # tau (2), tau_demand (2)
FRAME_COLUMNS = 7  # frame, t_capture, arrival tick, u, v, valid, tick delivered


@kernel
def run_block(r: Array, plant: Array, cp: Array, cx: Array, cy: Array, s: Array,
              hist: Array, pend: Array, refs1: Array, refs2: Array, ramps: Array,
              k0: int, k1: int, torque_noise: Array, pixel_noise: Array,
              truth: Array, counts: IntArray, enc: Array, torque: Array, codes: IntArray,
              ctrl: Array, ramp_joint: IntArray, frames: Array) -> tuple[int, int]:
    """Ticks k0 ≤ k < k1 of a trial; row i of each output is tick k0 + i. Returns (complete
    ticks, frames delivered into ``frames``). A tick that leaves the joint limits
    (``robot.q_min``/``q_max``), or whose velocity estimate — the rig's own, the one the
    controller sees — exceeds ``robot.qd_max`` on a joint, sets ``s[S_LIMIT]`` (to
    :data:`LIMIT_ANGLE` or :data:`LIMIT_SPEED`) and ends the trial: its truth row, delivered
    frames and encoder row are written, its torque is not (zero torque from then on)."""
    dt, n_sub, h, cpr, fs = r[R_DT], int(r[R_NSUB]), r[R_H], int(r[R_CPR]), r[R_FS]
    l1, l2 = r[R_L1], r[R_L2]
    ca, cc, cs, bu, bv = r[R_CAM_ALPHA], r[R_CAM_COS], r[R_CAM_SIN], r[R_CAM_BU], r[R_CAM_BV]
    order = int(r[R_FORDER])
    control = int(r[R_CONTROL])
    n_hist = int(r[R_HIST])
    n_frames = 0
    for k in range(k0, k1):
        i = k - k0
        t = k * dt
        # Encoders (×4 decoding) and the rig's velocity: Euler difference, then Butterworth
        # in direct form II transposed (vsctl.velocity.rig).
        c1, c2 = encoder_counts(s[S_Q], cpr), encoder_counts(s[S_Q + 1], cpr)
        q1, q2 = counts_to_angle(c1, cpr), counts_to_angle(c2, cpr)
        hist[k % n_hist, 0], hist[k % n_hist, 1] = q1, q2
        if s[S_HAS_PREV] == 0.0:
            v1 = v2 = 0.0
        else:
            v1, v2 = (q1 - s[S_Q_PREV]) * fs, (q2 - s[S_Q_PREV + 1]) * fs
        s[S_HAS_PREV], s[S_Q_PREV], s[S_Q_PREV + 1] = 1.0, q1, q2
        fb, fa = r[R_FB:R_FB + order + 1], r[R_FA:R_FA + order + 1]
        w1 = df2t_sample(fb, fa, s[S_FZ:S_FZ + order], v1)
        w2 = df2t_sample(fb, fa, s[S_FZ + MAX_ORDER:S_FZ + MAX_ORDER + order], v2)
        enc[i, 0], enc[i, 1], enc[i, 2], enc[i, 3] = q1, q2, w1, w2
        x_true, y_true = end_effector(l1, l2, s[S_Q], s[S_Q + 1])
        truth[i, 0:6] = s[S_Q:S_Q + 6]
        truth[i, 6], truth[i, 7] = image_point(ca, cc, cs, bu, bv, x_true, y_true)

        # Frames whose latency has passed reach the controller; the last one is used.
        got = False
        fu = fv = ft = fq1 = fq2 = 0.0
        fvalid = False
        while s[S_PEND_COUNT] > 0 and pend[int(s[S_PEND_HEAD]), 2] <= k:
            row = pend[int(s[S_PEND_HEAD])]
            s[S_PEND_HEAD] = (s[S_PEND_HEAD] + 1) % PENDING
            s[S_PEND_COUNT] -= 1
            k_cap = capture_tick(row[1], fs)
            got, fu, fv, ft, fvalid = True, row[3], row[4], row[1], row[5] != 0.0
            fq1, fq2 = hist[k_cap % n_hist, 0], hist[k_cap % n_hist, 1]
            frames[n_frames, 0:6] = row[0:6]
            frames[n_frames, 6] = k
            n_frames += 1

        # The controller's torque demand.
        ramp_joint[i] = -1
        if control == CONTROL_SOSM:
            K.tick(cp, cx, ctrl[i], cy, t, q1, q2, w1, w2, got, fu, fv, fvalid, ft, fq1, fq2)
            d1, d2 = ctrl[i, K.O_TAU], ctrl[i, K.O_TAU + 1]
        else:
            a1 = a2 = True
            ramp = 0.0
            if control == CONTROL_PRESLIDING:
                joint, ramp = ramp_torque(ramps, r[R_RAMP_S], t)
                ramp_joint[i] = joint
                a1, a2 = joint != 0, joint != 1
            d1 = d2 = 0.0
            if a1:
                rq, rqd = reference_at(refs1, r[R_REF_Q0], t)
                d1, s[S_PID_I] = pid_joint(r[R_PID_KP], r[R_PID_KI], r[R_PID_KV],
                                           r[R_PID_ILIM], dt, rq, rqd, q1, w1, s[S_PID_I])
            if a2:
                rq, rqd = reference_at(refs2, r[R_REF_Q0 + 1], t)
                d2, s[S_PID_I + 1] = pid_joint(r[R_PID_KP + 1], r[R_PID_KI + 1],
                                               r[R_PID_KV + 1], r[R_PID_ILIM + 1], dt, rq,
                                               rqd, q2, w2, s[S_PID_I + 1])
            if ramp_joint[i] == 0:
                d1 = ramp
            elif ramp_joint[i] == 1:
                d2 = ramp
        if (q1 < r[R_Q_MIN] or q1 > r[R_Q_MAX] or q2 < r[R_Q_MIN + 1]
                or q2 > r[R_Q_MAX + 1]):
            s[S_LIMIT] = LIMIT_ANGLE
            return i, n_frames
        if abs(w1) > r[R_QD_MAX] or abs(w2) > r[R_QD_MAX + 1]:
            s[S_LIMIT] = LIMIT_SPEED
            return i, n_frames

        # Saturation and the DAC.
        e1 = dac_code_value(r[R_DAC_LSB], int(r[R_DAC_MIN]), int(r[R_DAC_MAX]), r[R_VPN],
                            saturate(d1, r[R_TAU_MAX]))
        e2 = dac_code_value(r[R_DAC_LSB], int(r[R_DAC_MIN]), int(r[R_DAC_MAX]), r[R_VPN + 1],
                            saturate(d2, r[R_TAU_MAX + 1]))
        tau1 = dac_torque_value(r[R_DAC_LSB], r[R_VPN], e1)
        tau2 = dac_torque_value(r[R_DAC_LSB], r[R_VPN + 1], e2)
        counts[i, 0], counts[i, 1] = c1, c2
        torque[i, 0], torque[i, 1], torque[i, 2], torque[i, 3] = tau1, tau2, d1, d2
        codes[i, 0], codes[i, 1] = e1, e2

        # Drive disturbances, held over the tick: cogging at the tick's angle, torque noise.
        u1 = tau1 + (r[R_COG_A] * math.sin(r[R_COG_N] * s[S_Q])
                     + r[R_NOISE_NM] * torque_noise[i, 0])
        u2 = tau2 + (r[R_COG_A + 1] * math.sin(r[R_COG_N + 1] * s[S_Q + 1])
                     + r[R_NOISE_NM + 1] * torque_noise[i, 1])
        # Plant sub-steps; a capture falls on the sub-step boundary nearest its time.
        i_cap = math.ceil((s[S_NEXT_CAPTURE] - t) / h - 0.5)
        if i_cap < n_sub:
            _substeps(plant, s, u1, u2, h, i_cap)
            _capture(r, s, pend, pixel_noise)
            _substeps(plant, s, u1, u2, h, n_sub - i_cap)
        else:
            _substeps(plant, s, u1, u2, h, n_sub)
    return k1 - k0, n_frames


@kernel
def _substeps(plant: Array, s: Array, u1: float, u2: float, h: float, n: int) -> None:
    s[S_Q], s[S_Q + 1], s[S_QD], s[S_QD + 1], s[S_Z], s[S_Z + 1] = substeps_kernel(
        plant, s[S_Q], s[S_Q + 1], s[S_QD], s[S_QD + 1], s[S_Z], s[S_Z + 1], u1, u2, h, n)


@kernel
def _capture(r: Array, s: Array, pend: Array, pixel_noise: Array) -> None:
    """The camera captures the true landmark now: noise, rounding, the out-of-view rule; the
    frame is queued for its arrival tick."""
    x, y = end_effector(r[R_L1], r[R_L2], s[S_Q], s[S_Q + 1])
    xs_u, xs_v = image_point(r[R_CAM_ALPHA], r[R_CAM_COS], r[R_CAM_SIN], r[R_CAM_BU],
                             r[R_CAM_BV], x, y)
    frame_no = int(s[S_FRAME_NO])
    if frame_no >= pixel_noise.shape[0]:
        raise IndexError("trial loop: more camera frames than pixel-noise samples drawn")
    nu = nv = 0.0
    if r[R_NOISE_PX] > 0:
        nu, nv = pixel_noise[frame_no, 0], pixel_noise[frame_no, 1]
    (u, v), valid = measure_frame((xs_u, xs_v), (nu, nv), int(r[R_WIDTH]), int(r[R_HEIGHT]),
                                  r[R_ROUND_PX] != 0.0)
    t_cap = frame_no * r[R_FRAME_PERIOD]
    slot = int((s[S_PEND_HEAD] + s[S_PEND_COUNT]) % PENDING)
    pend[slot, 0], pend[slot, 1] = frame_no, t_cap
    pend[slot, 2] = arrival_tick(t_cap, r[R_LATENCY], r[R_FS])
    pend[slot, 3], pend[slot, 4], pend[slot, 5] = u, v, 1.0 if valid else 0.0
    s[S_PEND_COUNT] += 1
    s[S_FRAME_NO] = frame_no + 1
    s[S_NEXT_CAPTURE] = (frame_no + 1) * r[R_FRAME_PERIOD]


@kernel
def replay_block(cp: Array, cx: Array, cy: Array, fs: float, dac: Array, t: Array, q: Array,
                 qd: Array, frame: NDArray[np.bool_], xs: Array, valid: NDArray[np.bool_],
                 t_cap: Array, ctrl: Array, tau: Array, codes: IntArray) -> None:
    """Open-loop replay: the controller over logged inputs, tick by tick as the rig ran it —
    the logged encoder angles and the rig's qd, each frame at the tick it reached the
    controller with the encoder angle latched at its capture tick — then saturation and the
    DAC. ``dac``: lsb (V), code min, code max, V/N·m (2), τmax (2)."""
    for k in range(t.size):
        qc1 = qc2 = 0.0
        if frame[k]:
            k_cap = min(max(capture_tick(t_cap[k], fs), 0), k)
            qc1, qc2 = q[k_cap, 0], q[k_cap, 1]
        K.tick(cp, cx, ctrl[k], cy, t[k], q[k, 0], q[k, 1], qd[k, 0], qd[k, 1], frame[k],
                  xs[k, 0], xs[k, 1], valid[k], t_cap[k], qc1, qc2)
        for j in range(2):
            code = dac_code_value(dac[0], int(dac[1]), int(dac[2]), dac[3 + j],
                                  saturate(ctrl[k, K.O_TAU + j], dac[5 + j]))
            codes[k, j] = code
            tau[k, j] = dac_torque_value(dac[0], dac[3 + j], code)
