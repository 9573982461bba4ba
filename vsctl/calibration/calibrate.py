"""Calibrate the simulated rig to a rig from its logs: a visual-servo trial, a friction sweep,
pre-sliding ramps and, for σ1, the bristle experiment's sines (docs/twin.md).

1. Camera and link lengths together from the (first) visual-servo trial's frames
   (:mod:`.camera_geometry`): α·l1, α·l2, θ, β identified, the latency from the logged
   capture and arrival times. The frames cannot tell α from l: the arm's reach l1 + l2 is
   held at the logs' configured value, and α and l follow from it (both assumed: the
   convention, not the data, sets the scale).
2. The static friction map per joint from the sweep (:func:`vsctl.analysis.friction.identify`).
3. The base parameters θb from the sweep's and the trial's sliding motion with that friction
   taken out (:mod:`.base_params`), and one physically consistent arm that has them
   (:mod:`.consistent`).
4. All six LuGre parameters per joint from the sweep and the ramps again, the pre-sliding fit
   now with the inertia of the fitted θb at the experiment's pose (not the nominal arm's);
   σ1 from a bristle log when one is given (:mod:`vsctl.analysis.friction.bristle`, its
   inertia fitted with it), else not determined. Where σ0 is only a lower bound, the plant
   file's σ0 is the candidate whose closed-loop replay of the trial follows its low-passed
   torque closest (:mod:`.stiffness`); the value stays a bound.
5. Drive noise and cogging: not determined by these experiments (left to the configuration).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vsctl.analysis.friction import identify
from vsctl.analysis.friction.result import Estimate, FrictionResult
from vsctl.calibration.base_params import BaseParams, fit_base_params, motion_data
from vsctl.calibration.camera_geometry import CameraGeometry, fit_camera_geometry
from vsctl.calibration.consistent import LinkParams, decompose
from vsctl.calibration.plant_file import LogRef, check_plant, plant_text
from vsctl.calibration.stiffness import PlantText, choose_sigma0
from vsctl.calibration.values import (
    ASSUMED,
    BOUND,
    IDENTIFIED,
    NOT_DETERMINED,
    CalValue,
    not_determined,
    uniform,
)
from vsctl.config.schema import RigConfig
from vsctl.errors import AnalysisError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog, read_log
from vsctl.models.lugre import LugreParams, passivity_warning

TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_EVENTS)
FRICTION_KEYS = ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs")
FRICTION_UNITS = {"sigma0": "N·m/rad", "sigma1": "N·m·s/rad", "sigma2": "N·m·s/rad",
                  "fc": "N·m", "fs": "N·m", "vs": "rad/s"}
COGGING_WHY = ("not determined: each sweep plateau covers about 0.1 rad around the same pose, "
               "too little angle to resolve the cogging period, and the ripple the controller "
               "commands there is not the drive's alone; the configuration's value is kept")
NOISE_WHY = ("not determined: the drives' torque noise acts inside the plant and is not in the "
             "logged (commanded) torque; the configuration's value is kept")


@dataclass(frozen=True)
class Calibration:
    """What :func:`calibrate_rig` found: every value with its status, the plant file's text."""

    values: tuple[CalValue, ...]
    text: str
    logs: tuple[LogRef, ...]
    camera: CameraGeometry
    base: BaseParams
    friction: FrictionResult
    warnings: tuple[str, ...]
    wall_s: float

    def value(self, key: str) -> CalValue:
        for v in self.values:
            if v.key == key:
                return v
        raise KeyError(key)

    def as_dict(self) -> dict[str, Any]:
        return {"format": "vsctl-plant/1",
                "logs": [{"name": r.name, "sha256": r.sha256, "experiment": r.experiment}
                         for r in self.logs],
                "values": {v.key: v.as_dict() for v in self.values},
                "camera_residual_rms_px": self.camera.residual_rms_px,
                "camera_frames": self.camera.frames,
                "torque_residual_rms_nm": list(self.base.residual_rms_nm),
                "warnings": list(self.warnings), "wall_s": self.wall_s}


def sha256_of(path: Path) -> str:
    with open(path, "rb") as stream:
        return hashlib.file_digest(stream, "sha256").hexdigest()


def _by_experiment(logs: Sequence[TrialLog]) -> dict[str, list[TrialLog]]:
    out: dict[str, list[TrialLog]] = {}
    for log in logs:
        out.setdefault(log.experiment, []).append(log)
    for need, what in (("visual-servo", "a visual-servo trial (camera, lengths, dynamics)"),
                       ("friction-sweep", "a friction sweep (friction, dynamics)")):
        if need not in out:
            raise AnalysisError(f"calibration needs {what}; the logs hold "
                                f"{', '.join(sorted(out)) or 'no experiment'}")
    other = set(out) - {"visual-servo", "friction-sweep", "presliding", "bristle"}
    if other:
        raise AnalysisError(f"calibration takes visual-servo, friction-sweep, presliding and "
                            f"bristle logs; got {', '.join(sorted(other))}")
    return out


def _friction_used(result: FrictionResult, nominal: RigConfig
                   ) -> tuple[LugreParams, LugreParams]:
    """Each joint's LuGre set for the rigid-body fit: the identified static map, the nominal
    value where a parameter is not identified (Fs at least Fc)."""
    out = []
    for fit in result.joints:
        j = fit.joint - 1
        vals = {k: (e.value if e.status == IDENTIFIED and e.value is not None
                    else float(getattr(nominal.friction, k)[j]))
                for k, e in ((k, fit.params[k]) for k in FRICTION_KEYS)}
        vals["fs"] = max(vals["fs"], vals["fc"])
        out.append(LugreParams(**vals))
    return out[0], out[1]


def _friction_values(result: FrictionResult, nominal: RigConfig
                     ) -> tuple[list[CalValue], dict[str, list[float]], list[str]]:
    """The calibration's friction values, the [friction] plant table and warnings."""
    values, table, warnings = [], {}, []
    for key in FRICTION_KEYS:
        est: list[Estimate] = [fit.params[key] for fit in result.joints]
        used: list[float] = []
        for j, e in enumerate(est):
            nom = float(getattr(nominal.friction, key)[j])
            if e.status == IDENTIFIED and e.value is not None:
                used.append(e.value)
            elif e.status == BOUND and e.value is not None and e.side == "lower":
                used.append(max(nom, e.value))
            elif e.status == BOUND and e.value is not None and e.side == "upper":
                used.append(min(nom, e.value))
            else:
                used.append(nom)
        values.append(CalValue(
            f"friction.{key}",
            tuple(e.value if e.value is not None else math.nan for e in est),
            tuple(e.stderr if e.stderr is not None and e.status == IDENTIFIED else math.nan
                  for e in est),
            tuple(e.status for e in est), FRICTION_UNITS[key],
            "; ".join(f"joint {j + 1}: {e.note}" for j, e in enumerate(est) if e.note),
            tuple(e.side or "" for e in est)))
        if any(e.status in (IDENTIFIED, BOUND) for e in est):
            table[key] = used
    fs, fc = table.get("fs"), table.get("fc")
    if fs is not None and fc is not None:
        table["fs"] = [max(a, b) for a, b in zip(fs, fc, strict=True)]
    for fit in result.joints:
        # identify-friction's σ1 line points at its own --fill-assumed; here σ1 is left to
        # the configuration the plant file is merged over
        warnings += [f"joint {fit.joint}: {w}" for w in fit.warnings if "--fill-assumed" not in w]
        if fit.params["sigma1"].status == NOT_DETERMINED:
            warnings.append(f"joint {fit.joint}: σ1 not determined "
                            f"({fit.params['sigma1'].note}); the plant file leaves it to the "
                            "configuration")
    return values, table, warnings


def _stiffer_where_bounded(servo: TrialLog, plant: dict[str, dict[str, Any]],
                           values: list[CalValue], friction: FrictionResult, cpr: int,
                           nominal_fs: tuple[float, float], make_text: PlantText
                           ) -> list[CalValue]:
    """Where σ0 is only a lower bound, the plant's σ0 of that joint chosen by replaying the
    visual-servo trial (:func:`.stiffness.choose_sigma0`; ``plant`` changed in place); the
    values with the choice in σ0's note (its status stays a bound)."""
    notes = []
    for fit in friction.joints:
        j, e = fit.joint - 1, fit.params["sigma0"]
        if e.status != BOUND or e.side != "lower" or e.value is None:
            continue
        fs_nm = float(plant["friction"].get("fs", nominal_fs)[j])
        s0, note = choose_sigma0(servo, plant, j, e.value, fs_nm, 2 * math.pi / cpr, make_text)
        plant["friction"]["sigma0"][j] = s0
        notes.append(f"joint {fit.joint}: {note}")
    if not notes:
        return values
    return [dataclasses.replace(v, note="; ".join([v.note, *notes]))
            if v.key == "friction.sigma0" else v for v in values]


def calibrate_rig(paths: Sequence[Path]) -> Calibration:
    """Calibrate the plant from the logs at ``paths`` (see the module docstring)."""
    start = time.perf_counter()
    logs = [read_log(p, topics=TOPICS) for p in paths]
    groups = _by_experiment(logs)
    try:
        nominal = logs[0].config
    except LogError as err:
        raise AnalysisError(f"calibration needs the logs' configuration: {err}") from None
    refs = tuple(LogRef(Path(p).name, sha256_of(Path(p)), log.experiment)
                 for p, log in zip(paths, logs, strict=True))
    servo, sweeps = groups["visual-servo"], groups["friction-sweep"]
    ramps = groups.get("presliding", [])
    bristle = groups.get("bristle", [])

    cam = fit_camera_geometry(servo[0])
    reach = nominal.robot.l[0] + nominal.robot.l[1]
    alpha = (cam.alpha_l[0] + cam.alpha_l[1]) / reach
    lengths = (cam.alpha_l[0] / alpha, cam.alpha_l[1] / alpha)

    static = identify(sweeps)
    pose = sweeps[0].experiment_params.get("pose", list(nominal.experiments.friction_sweep.pose))
    base = fit_base_params([motion_data(log) for log in (*servo, *sweeps)],
                           _friction_used(static, nominal), float(pose[1]))
    th1, th2, th3 = base.theta
    inertia = (th1 + 2.0 * th2 * math.cos(float(pose[1])), th3)
    friction = identify([*sweeps, *ramps, *bristle], pose_inertia=inertia)

    r = nominal.robot
    links = decompose(base.theta, lengths, LinkParams(r.m, r.lc, r.inertia))
    fvalues, ftable, warnings = _friction_values(friction, nominal)
    scale_note = ("the frames observe α·l only; the scale is resolved by holding the arm's "
                  f"reach l1 + l2 at the logs' configured {reach:g} m (α = (α·l1 + α·l2) / "
                  "reach, l = α·l / α)")
    decomposition = ("one physically consistent arm with the identified θb (robot.theta_b) "
                     "and these lengths, closest to the nominal one: the motion determines θb "
                     "only")
    values = [
        uniform("camera.alpha_l", cam.alpha_l, cam.alpha_l_se, IDENTIFIED, "px",
                "α·l1, α·l2 from the frames against the encoder angles"),
        uniform("camera.alpha", (alpha,), (math.nan,), ASSUMED, "px/m", scale_note),
        uniform("robot.l", lengths, (math.nan, math.nan), ASSUMED, "m", scale_note),
        uniform("camera.theta", (cam.theta,), (cam.theta_se,), IDENTIFIED, "rad"),
        uniform("camera.beta", cam.beta, cam.beta_se, IDENTIFIED, "px"),
        uniform("camera.latency_s", (cam.latency_s,), (cam.latency_se,), IDENTIFIED, "s",
                f"from the logged capture and arrival times: L in "
                f"[{cam.latency_interval_s[0]:.6f}, {cam.latency_interval_s[1]:.6f}] s"),
        not_determined("camera.pixel_noise_px", 1, "px",
                       "not determined: the frames' residual mixes the centroid noise with "
                       "the rounding to whole pixels"),
        uniform("robot.theta_b", base.theta, base.se, IDENTIFIED, "kg·m²",
                f"θ1, θ2, θ3 of the regressor (eq. 4) from {base.rows[0]} / {base.rows[1]} "
                "ticks of sliding motion"),
        uniform("robot.m", links.m, (math.nan,) * 2, ASSUMED, "kg", decomposition),
        uniform("robot.lc", links.lc, (math.nan,) * 2, ASSUMED, "m", decomposition),
        uniform("robot.inertia", links.inertia, (math.nan,) * 2, ASSUMED, "kg·m²",
                decomposition),
        *fvalues,
        not_determined("sim.cogging_nm", 2, "N·m", COGGING_WHY),
        not_determined("sim.torque_noise_nm", 2, "N·m", NOISE_WHY),
    ]
    plant: dict[str, dict[str, Any]] = {
        "robot": {"plane": r.plane, "gravity": r.gravity, "m": list(links.m),
                  "l": list(lengths), "lc": list(links.lc), "inertia": list(links.inertia),
                  "tau_max": list(r.tau_max), "q_min": list(r.q_min), "q_max": list(r.q_max),
                  "qd_max": list(r.qd_max)},
        "friction": ftable,
        "camera": {"alpha": alpha, "theta": cam.theta, "beta": list(cam.beta),
                   "latency_s": cam.latency_s, "width": nominal.camera.width,
                   "height": nominal.camera.height},
    }
    for fit in friction.joints:
        j = fit.joint - 1
        p = LugreParams(*(float(ftable.get(k, getattr(nominal.friction, k))[j])
                          for k in FRICTION_KEYS))
        w = passivity_warning(p, fit.joint)
        if w:
            warnings.append(f"the calibrated plant: {w}")
    header = ["vsctl calibrate-rig: a plant for the simulated rig, calibrated from "
              + ", ".join(ref.name for ref in refs),
              "Values the data leave open are not written (the configuration keeps them); "
              "[calibration] has each value's",
              "standard error and status (identified / bound / assumed / not determined), "
              "docs/twin.md."]
    values = _stiffer_where_bounded(servo[0], plant, values, friction, nominal.encoder.cpr,
                                    nominal.friction.fs,
                                    lambda p: plant_text(p, refs, values, header))
    text = plant_text(plant, refs, values, header)
    check_plant(text, logs[0].rig_config_table)
    return Calibration(tuple(values), text, refs, cam, base, friction, tuple(warnings),
                       time.perf_counter() - start)
