"""What a report shows, computed by the library before anything is drawn."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl.analysis.friction import FrictionResult, identify
from vsctl.analysis.info import LogInfo, log_info
from vsctl.analysis.sliding import SlidingCheck, check_sliding
from vsctl.analysis.tracking import PixelErrors, TrackingSummary, pixel_errors, tracking_summary
from vsctl.analysis.velocity import BEST, encoder_data, estimate
from vsctl.control.trajectory import circle_from_config, desired_image_array
from vsctl.errors import VsctlError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import inverse_kinematics
from vsctl.models.camera import camera_params_from_config, unproject

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointSeries:
    t: Array
    q: Array
    q_desired: Array | None  # from the image trajectory via the nominal camera and IK
    tau: Array
    tau_demand: Array
    tau_max: tuple[float, float]
    saturated: NDArray[np.bool_]
    qd_rig: Array
    qd_best: Array
    best_method: str


@dataclass(frozen=True)
class ControllerSeries:
    t: Array
    s_sdelta: Array
    sq_hat: Array
    theta_hat: Array
    gamma_s2: tuple[float, float]


@dataclass
class TrialReport:
    label: str
    info: LogInfo
    metadata: dict[str, str]
    controller: str
    gains: dict[str, Any]
    tracking: TrackingSummary | None = None
    pixels: PixelErrors | None = None
    desired_path: Array | None = None  # (N, 2) px, dense
    joints: JointSeries | None = None
    internals: ControllerSeries | None = None
    friction: FrictionResult | None = None
    sliding: SlidingCheck | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def lost_samples(self) -> int:
        return sum(t.gaps for t in self.info.topics)

    @property
    def warnings(self) -> int:
        return self.info.events_by_level.get("warning", 0) + self.info.events_by_level.get(
            "error", 0)


def _desired_joints(log: TrialLog, t: Array) -> Array | None:
    """Desired joint angles: xsd(t) → nominal camera → base frame → IK with the configured
    link lengths (elbow as at the trajectory start)."""
    cfg = log.config
    xsd = desired_image_array(circle_from_config(cfg), t)
    cam = camera_params_from_config(cfg.camera)
    l1, l2 = cfg.robot.l
    out = np.empty_like(xsd)
    for i, (u, v) in enumerate(xsd):
        try:
            out[i] = inverse_kinematics(l1, l2, unproject(cam, (float(u), float(v))), elbow=1.0)
        except ValueError:  # the desired path leaves the configured arm's reach
            return None
    return out


def trial_report(log: TrialLog, label: str) -> TrialReport:
    info = log_info(log)
    table = log.rig_config_table
    ctrl = table.get("controller", {}) if isinstance(table.get("controller"), dict) else {}
    gains = {k: ctrl[k] for k in ("kd", "gamma_s1", "gamma_s2", "alpha", "kappa_s", "gamma",
                                  "gamma_f", "tanh_slope", "xi_f") if k in ctrl}
    rep = TrialReport(label, info, dict(log.metadata), str(ctrl.get("kind", "?")), gains)
    servo = log.experiment == "visual-servo"
    if servo:
        try:
            rep.tracking = tracking_summary(log)
            rep.pixels = pixel_errors(log)
            cfg = log.config
            t_dense = np.arange(cfg.trajectory.pd_init_s, cfg.trajectory.duration_s, 0.02)
            rep.desired_path = desired_image_array(circle_from_config(cfg), t_dense)
        except VsctlError as err:
            rep.notes.append(f"no tracking pages: {err}")
    if log.has(S.TOPIC_ENCODER) and log.has(S.TOPIC_TORQUE):
        enc = log.channel(S.TOPIC_ENCODER)
        tq = log.channel(S.TOPIC_TORQUE)
        data = encoder_data(log)
        tau_max = tuple(table.get("robot", {}).get("tau_max", [np.inf, np.inf]))
        demand = np.asarray(tq["tau_demand"], dtype=np.float64)
        t = np.asarray(enc["t"], dtype=np.float64)
        q_des = None
        if servo:
            try:
                q_des = _desired_joints(log, t[:: max(1, len(t) // 3000)])
            except VsctlError:
                q_des = None
        rep.joints = JointSeries(
            t, data.q, q_des, np.asarray(tq["tau"], dtype=np.float64), demand,
            (float(tau_max[0]), float(tau_max[1])),
            np.any(np.abs(demand) > np.asarray(tau_max), axis=1), data.qd_logged,
            estimate(data, BEST), BEST)
    if log.has(S.TOPIC_STATE):
        st = log.channel(S.TOPIC_STATE)
        g2 = ctrl.get("gamma_s2", [0.0, 0.0])
        rep.internals = ControllerSeries(
            np.asarray(st["t"], dtype=np.float64), np.asarray(st["s_sdelta"], dtype=np.float64),
            np.asarray(st["sq_hat"], dtype=np.float64),
            np.asarray(st["theta_hat"], dtype=np.float64), (float(g2[0]), float(g2[1])))
    if rep.internals is not None and servo:
        try:
            rep.sliding = check_sliding(log)
        except VsctlError as err:
            rep.notes.append(f"no sliding-check page: {err}")
    if log.experiment == "friction-sweep":
        try:
            rep.friction = identify([log])
        except VsctlError as err:
            rep.notes.append(f"no friction page: {err}")
    return rep
