"""What-if trials for the sliding prediction (docs/sliding.md): the simulated rig built from a
log (:func:`what_if_rig`), the toggles that remove one limiting factor each, the torque-limited
ceiling of γs2, and one short closed-loop trial on the simulated rig's compiled loop, judged by
:func:`vsctl.analysis.sliding.judge`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from vsctl.analysis.camera_fit import CameraFit, fit_camera
from vsctl.analysis.sliding import CameraModel, TrialSignals, Verdict, judge
from vsctl.config.load import config_to_table, get_key, load_config
from vsctl.config.params import arm_params_from_config
from vsctl.config.plant import PlantSource, build_rig
from vsctl.config.schema import RigConfig
from vsctl.control import sosm
from vsctl.errors import ConfigError
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import inertia_matrix, inverse_kinematics, jacobian

BASELINE = "as logged"
# the baseline with other sensor noise: the trial-to-trial spread
OTHER_SEED = "as logged, seed + 1"
# name → what it changes (each removes one factor; the numbers are the project's choices)
TOGGLES: dict[str, str] = {
    "no-rounding": "frames not rounded to whole pixels (centroid noise kept)",
    "fast-camera": "a camera 4× faster: 4× the frame rate, 1/4 of the latency",
    "fast-inner-loop": "20-bit encoders, 100 Hz velocity filter, Kd × 4",
    "no-friction": "LuGre friction removed (Fc = Fs = 1 µN·m, σ1 = σ2 = 0)",
    "no-torque-limit": "torque limits × 1000 (DAC range × 1000 at the same resolution)",
}


FITTED_KEYS = ("camera.alpha", "camera.theta", "camera.beta", "camera.latency_s")


def what_if_rig(log: TrialLog, config_files: Sequence[Path] = (),
                overrides: Sequence[str] = (), fit: CameraFit | None = None,
                plant: Path | None = None) -> tuple[RigConfig, CameraFit, PlantSource]:
    """The simulated rig of the prediction, the camera fitted from the log (or ``fit``,
    already fitted from it) and which plant the rig is: the log's configuration with that
    camera, then ``-c`` files and ``--set`` overrides; or with ``plant`` the log's firmware
    (with ``-c``/``--set``) on that plant file as it is (its camera is the file's, not
    fitted)."""
    from vsctl.replay import replay_config

    fit = fit_camera(log) if fit is None else fit
    if plant is None:
        camera = {"alpha": fit.alpha, "theta": fit.theta, "beta": list(fit.beta),
                  "latency_s": fit.latency_s}
        config = replay_config(log, config_files, overrides, camera)
        have = config_to_table(config)
        nominal = config_to_table(load_config(base=log.rig_config_table))
        source = build_rig(log.rig_config_table, config_files, overrides).source
        fitted = tuple(k for k in FITTED_KEYS if get_key(have, k) != get_key(nominal, k)
                       and k not in source.modified)
        return config, fit, replace(source, fitted=fitted)
    rig = build_rig(log.rig_config_table, config_files, overrides, plant)
    if not np.array_equal(sosm.controller_vector(sosm.controller_params(rig.plant)),
                          sosm.controller_vector(sosm.controller_params(rig.firmware))):
        raise ConfigError(f"plant file {plant}: robot.plane or robot.gravity differ from the "
                          "log's, which the firmware's controller is built for; the what-if "
                          "trials run one configuration")
    return rig.plant, fit, rig.source


def toggled(config: RigConfig, toggle: str) -> RigConfig:
    """The rig with one limiting factor removed (``no-rounding`` acts in the trial itself)."""
    t = config_to_table(config)
    if toggle == OTHER_SEED:
        t["sim"]["seed"] = config.sim.seed + 1
    elif toggle == "fast-camera":
        t["rates"]["camera_hz"] = 4 * config.rates.camera_hz
        t["camera"]["latency_s"] = config.camera.latency_s / 4
    elif toggle == "fast-inner-loop":
        t["encoder"]["cpr"] = 2**20
        t["velocity_filter"]["cutoff_hz"] = 100.0
        t["controller"]["kd"] = [4 * k for k in config.controller.kd]
    elif toggle == "no-friction":
        f = t["friction"]
        f["fc"] = f["fs"] = [1e-6, 1e-6]
        f["sigma1"] = f["sigma2"] = [0.0, 0.0]
    elif toggle == "no-torque-limit":
        t["robot"]["tau_max"] = [1000 * x for x in config.robot.tau_max]
        t["dac"]["volts_per_nm"] = [x / 1000 for x in config.dac.volts_per_nm]
        t["dac"]["bits"] = min(24, config.dac.bits + 10)
    elif toggle not in ("no-rounding", BASELINE):
        raise ConfigError(f"unknown what-if toggle {toggle!r} (known: {', '.join(TOGGLES)})")
    return load_config(base=t)


def gamma_ceiling(config: RigConfig, points: int = 72) -> float:
    """The largest γs2 (px/s², both axes) the drives can deliver as image acceleration at
    every pose of the circle in every sign direction: min over poses, sign pairs and joints of
    τmax,j / |(H(q) J(q)⁻¹ R(θ)ᵀ s/α)_j|, with the configured robot and camera. Above it the
    sign term alone asks for more torque than the limits."""
    arm = arm_params_from_config(config.robot)
    l1, l2 = config.robot.l
    tr = config.trajectory
    c, s = math.cos(config.camera.theta), math.sin(config.camera.theta)
    best = math.inf
    for k in range(points):
        phi = 2 * math.pi * k / points
        x = (tr.center[0] + tr.radius * math.cos(phi), tr.center[1] + tr.radius * math.sin(phi))
        q = inverse_kinematics(l1, l2, x, elbow=1.0)
        h = np.asarray(inertia_matrix(arm, q))
        jac = np.asarray(jacobian(l1, l2, q))
        for sign in ((1.0, 1.0), (1.0, -1.0)):
            ab = np.array([c * sign[0] + s * sign[1], -s * sign[0] + c * sign[1]])
            tau = h @ np.linalg.solve(jac, ab / config.camera.alpha)
            for j in range(2):
                if abs(tau[j]) > 0:
                    best = min(best, config.robot.tau_max[j] / abs(float(tau[j])))
    return best


@dataclass(frozen=True)
class WhatIfTrial:
    """One simulated trial of the prediction and its verdict."""

    scenario: str  # BASELINE or a toggle name
    gamma_s2: float
    duration_s: float  # PD initialisation included
    verdict: Verdict
    wall_s: float

    def as_dict(self) -> dict[str, Any]:
        v = self.verdict
        return {"scenario": self.scenario, "gamma_s2": self.gamma_s2,
                "duration_s": self.duration_s, "holds": v.holds,
                "eps4_sup": list(v.eps4_sup), "eps4_sup_norm": v.eps4_sup_norm,
                "eps4_p99": list(v.eps4_p99), "reasons": list(v.reasons),
                "sliding_fraction": v.sliding_fraction,
                "saturated_fraction": v.saturated_fraction, "left_limits": v.left_limits,
                "estimator_error": v.estimator.as_dict() if v.estimator else None,
                "wall_s": self.wall_s}


def run_whatif(config: RigConfig, scenario: str, gamma_s2: float, duration_s: float,
               cutoff_hz: float) -> WhatIfTrial:
    """Simulate one closed-loop trial of ``duration_s`` (PD initialisation included) with
    γs2 on both axes and judge it with ε4 resolved at ``cutoff_hz`` — the baseline's, also
    for a faster camera (runs on a worker process)."""
    start = time.perf_counter()
    cfg = replace(config, controller=replace(config.controller, gamma_s2=(gamma_s2, gamma_s2)))
    sig = signals_from_trial(cfg, duration_s, round_pixels=scenario != "no-rounding")
    verdict, _ = judge(sig, CameraModel(cfg.camera.alpha, cfg.camera.theta, cfg.camera.beta),
                       cutoff_hz=cutoff_hz)
    return WhatIfTrial(scenario, gamma_s2, duration_s, verdict, time.perf_counter() - start)


def signals_from_trial(config: RigConfig, duration_s: float, *, round_pixels: bool = True
                       ) -> TrialSignals:
    """Run the simulated rig and keep what the verdict needs (and the truth), servo ticks;
    ``round_pixels`` false: the what-if camera without rounding to whole pixels."""
    from vsctl.control import sosm_kernel as K
    from vsctl.sim.rig import simulate

    blocks = list(simulate(config, duration_s, round_pixels=round_pixels))
    left = bool(blocks) and blocks[-1].limit
    n = sum(b.ticks for b in blocks)

    def cat(pick: Any) -> np.ndarray:
        return np.concatenate([pick(b) for b in blocks]) if blocks else np.zeros((0, 2))

    out = cat(lambda b: b.controller)
    truth = cat(lambda b: b.truth[:b.ticks])
    idx = np.nonzero(out[:, K.O_MODE] == 1.0)[0] if n else np.zeros(0, dtype=np.int64)  # servo
    t = cat(lambda b: b.t[:b.ticks])
    counts = cat(lambda b: b.counts)
    demand = cat(lambda b: b.torque[:, 2:4])
    sd, xr_dot, xs_hat = (out[idx, slot:slot + 2] for slot in (K.O_SD, K.O_XR_DOT, K.O_XS_HAT))
    c = config.controller
    return TrialSignals(
        t[idx], counts[idx] * (2 * math.pi / config.encoder.cpr), sd, xr_dot, xs_hat,
        demand[idx], c.gamma_s2, c.alpha, config.robot.l,
        config.robot.tau_max, config.rates.control_hz, config.rates.camera_hz, left,
        truth[idx, 0:2], truth[idx, 2:4])
