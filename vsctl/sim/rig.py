"""The closed-loop simulated rig: what the real rig does, tick by tick, with a simulated plant.

Multi-rate, like the hardware: a control tick every 1/control_hz with the plant sub-stepped
inside it under a zero-order-held torque; camera captures every 1/camera_hz at the sub-step
nearest the capture time, with pixel noise, rounding and out-of-view frames, each frame
reaching the controller ``camera.latency_s`` later (:func:`vsctl.models.camera.arrival_tick`).
Encoder counts are quantised (×4 decoding), torques saturated at ``robot.tau_max`` and
quantised by the DAC. Leaving the joint limits ends the trial with zero torque.

:func:`run_trial` yields the samples of every vsctl-log/1 channel in time order.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Generator
from typing import Any

import numpy as np

from vsctl.config.schema import RigConfig
from vsctl.control.sosm import FrameInput
from vsctl.control.trial import TrialController, VisualServo
from vsctl.models.arm import arm_params_from_config, forward_kinematics
from vsctl.models.camera import (
    arrival_tick,
    camera_params_from_config,
    capture_tick,
    measure_frame,
    project,
)
from vsctl.models.lugre import lugre_params_from_config
from vsctl.models.sensors import (
    counts_to_angle,
    dac_code,
    dac_params_from_config,
    dac_torque,
    encoder_counts,
    saturate,
)
from vsctl.samples import (
    EncoderSample,
    Event,
    PixelSample,
    Sample,
    TorqueSample,
    TruthSample,
)
from vsctl.sim.plant import Plant, PlantState, substeps
from vsctl.velocity import rig as rigvel

Vec2 = tuple[float, float]


def true_plant(config: RigConfig) -> dict[str, Any]:
    """The true plant of a simulated trial, as written to the log's ``vsctl.truth`` record."""
    return {
        "robot": {"m": list(config.robot.m), "l": list(config.robot.l),
                  "lc": list(config.robot.lc), "inertia": list(config.robot.inertia),
                  "plane": config.robot.plane},
        "camera": {"alpha": config.camera.alpha, "theta": config.camera.theta,
                   "beta": list(config.camera.beta), "latency_s": config.camera.latency_s},
        "friction": [{"joint": j + 1, "sigma0": config.friction.sigma0[j],
                      "sigma1": config.friction.sigma1[j], "sigma2": config.friction.sigma2[j],
                      "fc": config.friction.fc[j], "fs": config.friction.fs[j],
                      "vs": config.friction.vs[j]} for j in range(2)],
    }


def run_trial(config: RigConfig, duration_s: float | None = None,
              controller: TrialController | None = None) -> Generator[Sample, None, None]:
    """Simulate a trial and yield its samples in time order.

    ``controller`` (default: the visual servo) is what runs in the torque loop;
    ``duration_s`` (default: the experiment's) is the whole recorded trial, PD initialisation
    included; the trial has round(duration_s · control_hz) control ticks."""
    ctrl = VisualServo(config) if controller is None else controller
    duration = ctrl.duration if duration_s is None else duration_s
    fs = config.rates.control_hz
    dt = 1.0 / fs
    n_ticks = round(duration * fs)
    n_sub = config.sim.plant_substeps
    h = dt / n_sub
    cpr = config.encoder.cpr
    cam = camera_params_from_config(config.camera)
    width, height = config.camera.width, config.camera.height
    noise_px = config.camera.pixel_noise_px
    latency = config.camera.latency_s
    frame_period = 1.0 / config.rates.camera_hz
    plant = Plant(arm_params_from_config(config.robot), lugre_params_from_config(config.friction))
    l1, l2 = config.robot.l
    tau_max = config.robot.tau_max
    q_min, q_max = config.robot.q_min, config.robot.q_max
    dac = dac_params_from_config(config)
    vfilter = rigvel.rig_filter_from_config(config)
    vstate = rigvel.initial_state(vfilter)
    rng = np.random.default_rng(config.sim.seed)
    torque_rng = np.random.default_rng([config.sim.seed, 1])
    cog_a, cog_n = config.sim.cogging_nm, config.sim.cogging_cycles
    noise_nm = config.sim.torque_noise_nm

    s = PlantState(config.sim.q0, (0.0, 0.0), (0.0, 0.0))
    q_hist: deque[Vec2] = deque(maxlen=max(8, round((latency + 2 * frame_period) * fs) + 4))
    pending: deque[tuple[int, PixelSample]] = deque()
    frame_no = 0
    next_capture = 0.0
    saturated = False
    invalid = False
    what = (f"controller {config.controller.kind}" if ctrl.experiment == "visual-servo"
            else ctrl.experiment)
    yield Event(0.0, "info", "trial-start", f"simulated trial of {duration:g} s, {what}",
                {"ticks": n_ticks, "experiment": ctrl.experiment})

    for k in range(n_ticks):
        t = k * dt
        counts = (encoder_counts(s.q[0], cpr), encoder_counts(s.q[1], cpr))
        q = (counts_to_angle(counts[0], cpr), counts_to_angle(counts[1], cpr))
        q_hist.append(q)
        qd, vstate = rigvel.rig_velocity_step(vfilter, vstate, q)
        yield TruthSample(k, t, s.q, s.qd, s.z, project(cam, forward_kinematics(l1, l2, s.q)))

        frame_in: FrameInput | None = None
        while pending and pending[0][0] <= k:
            _, px = pending.popleft()
            k_cap = capture_tick(px.t, fs)
            q_cap = q_hist[len(q_hist) - 1 - (k - k_cap)]
            frame_in = FrameInput(px.xs, px.valid, px.t, q_cap)
            yield px
            if not px.valid and not invalid:
                yield Event(t, "warning", "invalid-frame", f"landmark not found in frame "
                            f"{px.frame}", {"frame": px.frame})
            invalid = not px.valid

        demand, state_sample, events = ctrl.step(k, t, q, qd, frame_in)
        yield from events
        if q[0] < q_min[0] or q[0] > q_max[0] or q[1] < q_min[1] or q[1] > q_max[1]:
            yield Event(t, "error", "joint-limit", "joint limit reached: torque zeroed, trial "
                        "ended", {"q": list(q)})
            break
        codes = (dac_code(dac, 0, saturate(demand[0], tau_max[0])),
                 dac_code(dac, 1, saturate(demand[1], tau_max[1])))
        tau = (dac_torque(dac, 0, codes[0]), dac_torque(dac, 1, codes[1]))
        sat = abs(demand[0]) > tau_max[0] or abs(demand[1]) > tau_max[1]
        if sat and not saturated:
            yield Event(t, "warning", "saturation", "torque demand beyond the limit",
                        {"tau_demand": list(demand), "tau_max": list(tau_max)})
        saturated = sat

        yield EncoderSample(k, t, counts, q, qd)
        yield TorqueSample(k, t, tau, demand, codes)
        if state_sample is not None:
            yield state_sample

        # Drive disturbances, held over the tick: cogging at the tick's angle, torque noise.
        n1, n2 = torque_rng.normal(0.0, 1.0, 2)
        dist = (cog_a[0] * math.sin(cog_n[0] * s.q[0]) + noise_nm[0] * float(n1),
                cog_a[1] * math.sin(cog_n[1] * s.q[1]) + noise_nm[1] * float(n2))
        # Plant sub-steps; a capture falls on the sub-step boundary nearest its time.
        i_cap = math.ceil((next_capture - t) / h - 0.5)
        if i_cap < n_sub:
            s = substeps(plant, s, tau, h, i_cap, dist)
            true_xs = project(cam, forward_kinematics(l1, l2, s.q))
            nu, nv = rng.normal(0.0, noise_px, 2) if noise_px > 0 else (0.0, 0.0)
            xs, valid = measure_frame(true_xs, (float(nu), float(nv)), width, height)
            t_cap = frame_no * frame_period
            k_arr = arrival_tick(t_cap, latency, fs)
            pending.append((k_arr, PixelSample(frame_no, t_cap, k_arr, xs, valid)))
            frame_no += 1
            next_capture = frame_no * frame_period
            s = substeps(plant, s, tau, h, n_sub - i_cap, dist)
        else:
            s = substeps(plant, s, tau, h, n_sub, dist)

    for _, px in pending:  # captured during the trial, delivered after its last tick
        yield px
    yield Event(n_ticks * dt, "info", "trial-end", "trial complete", {"ticks": n_ticks})
