"""The closed-loop simulated rig (docs/controller.md, "The simulated rig"): its constants as the
compiled loop of :mod:`vsctl.sim.loop` takes them, the loop run a block of ``BLOCK_TICKS`` at a
time (:func:`simulate`: the blocks' arrays, what sweeps and the sliding prediction read), and
the trial's events. :mod:`vsctl.sim.log_blocks` turns the blocks into the trial's stream of
:class:`~vsctl.samples.TickBlock` (what the writer, the live view and the rig daemon take).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl.config.params import (
    arm_params_from_config,
    dac_params_from_config,
    lugre_params_from_config,
)
from vsctl.config.schema import RigConfig
from vsctl.control import sosm
from vsctl.control import sosm_kernel as K
from vsctl.control.trial import JointTables, TrialController, VisualServo
from vsctl.errors import ConfigError
from vsctl.samples import Event, PixelSample
from vsctl.sim import loop as L
from vsctl.sim.plant import Plant, plant_vector
from vsctl.velocity import rig as rigvel

Vec2 = tuple[float, float]
Array = NDArray[np.float64]
BLOCK_TICKS = 1000
LUGRE_KEYS = ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs")  # a joint's [friction] keys


def true_plant(config: RigConfig) -> dict[str, Any]:
    """The true plant of a simulated trial, as written to the log's ``vsctl.truth`` record."""
    r, cam, f = config.robot, config.camera, config.friction
    return {
        "robot": {"m": list(r.m), "l": list(r.l), "lc": list(r.lc), "inertia": list(r.inertia),
                  "plane": r.plane},
        "camera": {"alpha": cam.alpha, "theta": cam.theta, "beta": list(cam.beta),
                   "latency_s": cam.latency_s},
        "friction": [{"joint": j + 1, **{k: getattr(f, k)[j] for k in LUGRE_KEYS}}
                     for j in range(2)],
    }


def rig_vector(config: RigConfig, controller: TrialController, tables: JointTables,
               round_pixels: bool = True) -> Array:
    """The rig's constants as :func:`vsctl.sim.loop.run_block` takes them (slots ``R_*``)."""
    fs = config.rates.control_hz
    dt = 1.0 / fs
    latency, frame_period = config.camera.latency_s, 1.0 / config.rates.camera_hz
    vf = config.velocity_filter
    vfilter = rigvel.rig_filter(vf.order, vf.cutoff_hz, fs)
    order = len(vfilter.a) - 1  # at most L.MAX_ORDER: the schema's velocity_filter.order
    in_flight = math.ceil(latency / frame_period) + 2
    if in_flight > L.PENDING:
        raise ConfigError(f"camera.latency_s = {latency:g} s keeps {in_flight} frames in flight "
                          f"at {config.rates.camera_hz:g} Hz; the simulated rig holds up to "
                          f"{L.PENDING}")
    dac = dac_params_from_config(config)
    r = np.zeros(L.R_SIZE)
    pairs = ((L.R_TAU_MAX, config.robot.tau_max), (L.R_Q_MIN, config.robot.q_min),
             (L.R_Q_MAX, config.robot.q_max), (L.R_QD_MAX, config.robot.qd_max),
             (L.R_VPN, dac.volts_per_nm),
             (L.R_COG_A, config.sim.cogging_nm), (L.R_COG_N, config.sim.cogging_cycles),
             (L.R_NOISE_NM, config.sim.torque_noise_nm), (L.R_PID_KP, tables.gains.kp),
             (L.R_PID_KI, tables.gains.ki), (L.R_PID_KV, tables.gains.kv),
             (L.R_PID_ILIM, tables.gains.i_limit), (L.R_REF_Q0, tables.q0))
    for slot, pair in pairs:
        r[slot:slot + 2] = pair
    cam = config.camera
    r[[L.R_DT, L.R_NSUB, L.R_H, L.R_CPR, L.R_FS, L.R_CAM_ALPHA, L.R_CAM_COS, L.R_CAM_SIN,
       L.R_CAM_BU, L.R_CAM_BV, L.R_WIDTH, L.R_HEIGHT, L.R_NOISE_PX, L.R_LATENCY,
       L.R_FRAME_PERIOD, L.R_L1, L.R_L2, L.R_DAC_LSB, L.R_DAC_MIN, L.R_DAC_MAX, L.R_CONTROL,
       L.R_RAMP_S, L.R_HIST, L.R_ROUND_PX, L.R_FORDER]] = (
        dt, config.sim.plant_substeps, dt / config.sim.plant_substeps, config.encoder.cpr, fs,
        cam.alpha, math.cos(cam.theta), math.sin(cam.theta), cam.beta[0], cam.beta[1],
        cam.width, cam.height, cam.pixel_noise_px, latency, frame_period, config.robot.l[0],
        config.robot.l[1], dac.lsb_v, dac.code_min, dac.code_max, controller.control,
        tables.ramp_s, max(8, round((latency + 2 * frame_period) * fs) + 4), round_pixels,
        order)
    r[L.R_FB:L.R_FB + order + 1] = vfilter.b
    r[L.R_FA:L.R_FA + order + 1] = vfilter.a
    return r


@dataclass(frozen=True)
class Block:
    """Ticks ``k0 …`` of a simulated trial: row i of every per-tick array is tick k0 + i.

    ``ticks`` rows are complete; a block that ends the trial at the joint limits has one more
    row of ``truth`` and of the encoder (``limit``; ``over_speed`` when it was the speed
    limit). ``frames`` are the camera frames delivered in the block (columns of
    :data:`vsctl.sim.loop.FRAME_COLUMNS`), ``events`` the controller's (row, event)."""

    k0: int
    ticks: int
    limit: bool
    over_speed: bool
    t: Array
    truth: Array
    counts: NDArray[np.int64]
    encoder: Array  # q (2), qd (2)
    torque: Array  # tau (2), tau_demand (2)
    dac: NDArray[np.int64]
    controller: Array | None  # sosm output vectors (visual servo)
    n_theta: int  # adapted parameters in the controller's output
    frames: Array
    events: list[tuple[int, Event]]
    undelivered: list[PixelSample]  # the last block: frames captured, not yet delivered


@dataclass
class _Loop:
    """The arrays the compiled loop carries from block to block."""

    r: Array
    plant: Array
    cp: Array
    cx: Array
    cy: Array
    s: Array
    hist: Array
    pend: Array
    refs: tuple[Array, Array]
    ramps: Array
    pixel_noise: Array


def _start(config: RigConfig, ctrl: TrialController, n_ticks: int, round_pixels: bool
           ) -> _Loop:
    tables = ctrl.tables()
    r = rig_vector(config, ctrl, tables, round_pixels)
    plant = plant_vector(Plant(arm_params_from_config(config.robot),
                               lugre_params_from_config(config.friction)))
    if isinstance(ctrl, VisualServo):
        cp = sosm.controller_vector(ctrl.params)
        cx = sosm.state_vector(sosm.initial_state(ctrl.params))
    else:
        cp, cx = np.zeros(K.P_SIZE), np.zeros(K.X_SIZE)
    s = np.zeros(L.S_SIZE)
    s[L.S_Q:L.S_Q + 2] = config.sim.q0
    noise_px = config.camera.pixel_noise_px
    n_frames = int(n_ticks * r[L.R_DT] / r[L.R_FRAME_PERIOD]) + 2
    rng = np.random.default_rng(config.sim.seed)
    pixel_noise = (rng.normal(0.0, noise_px, (n_frames, 2)) if noise_px > 0
                   else np.zeros((n_frames, 2)))
    return _Loop(r, plant, cp, cx, np.zeros((2, K.MAX_THETA)), s,
                 np.zeros((int(r[L.R_HIST]), 2)), np.zeros((L.PENDING, 6)),
                 (np.ascontiguousarray(tables.refs[0]), np.ascontiguousarray(tables.refs[1])),
                 np.ascontiguousarray(tables.ramps), pixel_noise)


def simulate(config: RigConfig, duration_s: float | None = None,
             controller: TrialController | None = None, *, round_pixels: bool = True,
             block_ticks: int = BLOCK_TICKS) -> Iterator[Block]:
    """Simulate a trial in the compiled loop and yield its blocks of ticks in order.

    ``controller`` (default: the visual servo) is what runs in the torque loop;
    ``duration_s`` (default: the experiment's) is the whole recorded trial, PD initialisation
    included; the trial has round(duration_s · control_hz) control ticks. ``round_pixels``
    false gives a what-if camera without rounding to whole pixels."""
    ctrl = VisualServo(config) if controller is None else controller
    duration = ctrl.duration if duration_s is None else duration_s
    n_ticks = round(duration * config.rates.control_hz)
    lp = _start(config, ctrl, n_ticks, round_pixels)
    torque_rng = np.random.default_rng([config.sim.seed, 1])
    dt = float(lp.r[L.R_DT])
    n_theta = len(ctrl.params.gamma) if isinstance(ctrl, VisualServo) else 0
    for k0 in range(0, n_ticks, block_ticks):
        b = min(block_ticks, n_ticks - k0)
        truth = np.zeros((b, L.TRUTH_COLUMNS))
        counts = np.zeros((b, 2), dtype=np.int64)
        enc = np.zeros((b, L.ENCODER_COLUMNS))
        torque = np.zeros((b, L.TORQUE_COLUMNS))
        dac = np.zeros((b, 2), dtype=np.int64)
        out = np.zeros((b, K.O_SIZE))
        ramp_joint = np.zeros(b, dtype=np.int64)
        frames = np.zeros((b + L.PENDING, L.FRAME_COLUMNS))
        done, n_frames = L.run_block(
            lp.r, lp.plant, lp.cp, lp.cx, lp.cy, lp.s, lp.hist, lp.pend, lp.refs[0],
            lp.refs[1], lp.ramps, k0, k0 + b, torque_rng.normal(0.0, 1.0, (b, 2)),
            lp.pixel_noise, truth, counts, enc, torque, dac, out, ramp_joint, frames)
        limit = bool(lp.s[L.S_LIMIT])
        rows = done + (1 if limit else 0)
        t = np.arange(k0, k0 + rows, dtype=np.float64) * dt
        last = limit or k0 + b == n_ticks
        over_speed = bool(lp.s[L.S_LIMIT] == L.LIMIT_SPEED)
        yield Block(k0, done, limit, over_speed, t, truth[:rows], counts[:done], enc[:rows],
                    torque[:done], dac[:done],
                    out[:done] if ctrl.publishes_state else None, n_theta, frames[:n_frames],
                    ctrl.events(t, ramp_joint[:rows]), _undelivered(lp) if last else [])
        if limit:
            return


def _undelivered(lp: _Loop) -> list[PixelSample]:
    """The frames captured and not yet delivered, in capture order."""
    head, count = int(lp.s[L.S_PEND_HEAD]), int(lp.s[L.S_PEND_COUNT])
    rows = [lp.pend[(head + i) % L.PENDING] for i in range(count)]
    return [PixelSample(int(r[0]), float(r[1]), int(r[2]), (float(r[3]), float(r[4])), bool(r[5]))
            for r in rows]


def trial_start_event(config: RigConfig, ctrl: TrialController, duration: float,
                      n_ticks: int) -> Event:
    """The first event of a simulated trial of ``duration`` s (``n_ticks`` ticks)."""
    what = (f"controller {config.controller.kind}" if ctrl.experiment == "visual-servo"
            else ctrl.experiment)
    return Event(0.0, "info", "trial-start", f"simulated trial of {duration:g} s, {what}",
                 {"ticks": n_ticks, "experiment": ctrl.experiment})


def trial_end_event(limit_ticks: int | None, n_ticks: int, fs: float, *,
                    over_speed: bool = False) -> Event:
    """The last event: the trial complete, or ended at the joint limits (``over_speed``: the
    speed limits) after ``limit_ticks``."""
    if limit_ticks is not None:
        which = "speed limits" if over_speed else "limits"
        return Event(limit_ticks * (1.0 / fs), "info", "trial-end", f"trial ended at the joint "
                     f"{which} after {limit_ticks} of {n_ticks} ticks",
                     {"ticks": limit_ticks, "planned_ticks": n_ticks})
    return Event(n_ticks * (1.0 / fs), "info", "trial-end", "trial complete",
                 {"ticks": n_ticks})


def invalid_frame_event(t: float, frame: int) -> Event:
    return Event(t, "warning", "invalid-frame", f"landmark not found in frame {frame}",
                 {"frame": frame})


def joint_limit_event(t: float, q: list[float]) -> Event:
    return Event(t, "error", "joint-limit", "joint limit reached: torque zeroed, trial ended",
                 {"q": q})


def joint_speed_event(t: float, q: list[float], qd: list[float], qd_max: Vec2) -> Event:
    """The rig's speed stop: code ``joint-limit`` too (what ends the trial is the same stop,
    and every reader of the log that looks for it finds it), told apart by its text and
    ``data.qd_max``."""
    return Event(t, "error", "joint-limit", "joint speed limit reached (the rig's velocity "
                 "beyond robot.qd_max): torque zeroed, trial ended",
                 {"q": q, "qd": qd, "qd_max": list(qd_max)})


def saturation_event(t: float, demand: list[float], tau_max: Vec2) -> Event:
    return Event(t, "warning", "saturation", "torque demand beyond the limit",
                 {"tau_demand": demand, "tau_max": list(tau_max)})
