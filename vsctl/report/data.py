"""What a report shows, computed by the library before anything is drawn.

:func:`trial_report` gathers, for one log, the result of every analysis that applies to its
experiment (and a line saying why for each that does not). The drawing modules only render
these dataclasses.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl import __version__
from vsctl.analysis.info import LogInfo, log_info
from vsctl.analysis.sliding import SlidingCheck, check_sliding
from vsctl.analysis.torque_terms import TorqueTerms
from vsctl.analysis.tracking import (
    PixelErrors,
    ReversalErrors,
    TrackingSummary,
    pixel_errors,
    reversal_errors,
)
from vsctl.analysis.velocity import BEST, encoder_data, log_velocity
from vsctl.control.trajectory import circle_from_config, desired_image_array
from vsctl.errors import VsctlError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.models.arm import inverse_kinematics
from vsctl.models.camera import camera_params_from_config, unproject

Array = NDArray[np.float64]

# the controller's gains as the paper names them: (config key, symbol, unit)
GAINS = (("kd", "Kd", "N·m·s/rad"), ("gamma_s1", "γs1", "1/s"), ("gamma_s2", "γs2", "px/s²"),
         ("alpha", "α", "1/s"), ("kappa_s", "κs", "1/s"), ("gamma", "Γ (Θ̂b)", ""),
         ("gamma_f", "Γf (Θ̂f)", ""), ("tanh_slope", "tanh slope", "s/px"),
         ("xi_f", "ξf", "s/rad"))


@dataclass(frozen=True)
class Provenance:
    """Where a page's data come from: printed in every page's footer and the PDF metadata."""

    log_file: str  # the file name
    path: str
    trial_id: str  # the log's trial_id, or its rig id and start time (vsctl-log/1 has no id)
    experiment: str
    source: str
    rig_id: str
    started_at: str
    written_by: str  # vsctl version that wrote the log
    config_hash: str  # sha256 of the configuration (canonical JSON), first 12 hex digits
    report_version: str = __version__


def config_hash(table: dict[str, Any]) -> str:
    """sha256 of the configuration as canonical JSON (sorted keys, no spaces), 12 hex digits:
    two logs of the same configuration carry the same hash."""
    text = json.dumps(table, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def provenance(log: TrialLog) -> Provenance:
    m = log.metadata
    rig_id = m.get("rig_id", "")
    started = m.get("started_at", "")
    trial_id = m.get("trial_id") or f"{rig_id or 'unknown rig'} {started or '(no start time)'}"
    return Provenance(log.path.name, str(log.path), trial_id, log.experiment, log.source,
                      rig_id, started, m.get("vsctl_version", "?"),
                      config_hash(log.rig_config_table))


@dataclass(frozen=True)
class JointSeries:
    t: Array
    q: Array  # (T, 2) rad
    tau: Array  # (T, 2) N·m sent
    tau_demand: Array  # (T, 2) N·m before saturation
    tau_max: tuple[float, float]
    qd_rig: Array  # (T, 2) rad/s, the rig's estimate as logged
    qd_best: Array  # (T, 2) rad/s, offline
    best_method: str
    t_desired: Array | None = None  # decimated times of q_desired
    q_desired: Array | None = None  # from the image trajectory via the nominal camera and IK
    q_error: Array | None = None  # q − q_desired at t_desired, rad

    @property
    def saturated(self) -> NDArray[np.bool_]:
        """(T, 2): the demand of that joint beyond its limit (the sent torque is clipped)."""
        return np.asarray(np.abs(self.tau_demand) > np.asarray(self.tau_max))


@dataclass(frozen=True)
class ControllerSeries:
    t: Array
    servo_start: float  # s, end of the PD initialisation
    s_sdelta: Array  # (T, 2) px/s
    sq_hat: Array  # (T, 2) rad/s
    theta_hat: Array  # (T, P)
    theta_names: tuple[str, ...]
    theta_units: tuple[str, ...]
    rigid: int  # the first ``rigid`` columns are Θ̂b, the rest Θ̂f


@dataclass(frozen=True)
class HoldSeries:
    """A pd-hold trial: the joints against the pose they hold."""

    pose: tuple[float, float]  # rad
    settle_s: float  # error statistics from here on
    rms_mrad: tuple[float, float]
    max_mrad: tuple[float, float]


@dataclass(frozen=True)
class SlidingEnvelope:
    """|ε4| of a sliding check for drawing: its largest value in each 20 ms bucket."""

    t: Array  # bucket centres, s
    peak: Array  # (B, 2) px/s²


def sliding_envelope(sc: SlidingCheck, bucket_s: float = 0.02) -> SlidingEnvelope:
    t = sc.t
    e = np.abs(sc.eps4)
    if len(t) < 2:
        return SlidingEnvelope(t, e)
    k = max(1, round(bucket_s / float(np.median(np.diff(t)))))
    m = (len(t) // k) * k
    return SlidingEnvelope(t[:m].reshape(-1, k).mean(axis=1),
                           e[:m].reshape(-1, k, 2).max(axis=1))


@dataclass
class TrialReport:
    label: str
    info: LogInfo
    provenance: Provenance
    controller: str
    gains: list[tuple[str, str, str]]  # (symbol, value, unit)
    pixels: PixelErrors | None = None
    desired_path: Array | None = None  # (N, 2) px, dense
    reversals: ReversalErrors | None = None
    joints: JointSeries | None = None
    internals: ControllerSeries | None = None
    sliding: SlidingCheck | None = None
    envelope: SlidingEnvelope | None = None
    hold: HoldSeries | None = None
    notes: list[str] = field(default_factory=list)  # pages left out, and why

    @property
    def tracking(self) -> TrackingSummary | None:
        return self.info.tracking

    @property
    def terms(self) -> TorqueTerms | None:
        return self.info.torque_terms

    @property
    def experiment(self) -> str:
        return self.provenance.experiment

    @property
    def lost_samples(self) -> int:
        return sum(t.gaps for t in self.info.topics)

    @property
    def warnings(self) -> int:
        return self.info.events_by_level.get("warning", 0) + self.info.events_by_level.get(
            "error", 0)


def _desired_joints(log: TrialLog, t: Array) -> Array | None:
    """Desired joint angles: xsd(t) → nominal camera → base frame → IK with the configured
    link lengths (elbow as at the trajectory start); None if the path leaves the reach."""
    cfg = log.config
    xsd = desired_image_array(circle_from_config(cfg), t)
    cam = camera_params_from_config(cfg.camera)
    l1, l2 = cfg.robot.l
    out = np.empty_like(xsd)
    for i, (u, v) in enumerate(xsd):
        try:
            out[i] = inverse_kinematics(l1, l2, unproject(cam, (float(u), float(v))), elbow=1.0)
        except ValueError:
            return None
    return out


def theta_names(rigid: int, friction: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names and units of Θ̂ = [Θ̂b, Θ̂f] as the paper writes them: θ1..θ3 (kg·m²; θ4, θ5 in
    kg·m in the vertical plane, §Two-link regressor), then per joint i the friction regressor's
    (39) coefficients of |q̇i|·tanh(ξf Ŝq,i) (N·m·s/rad) and tanh(ξf Ŝq,i) (N·m)."""
    names = [f"θ{k + 1}" for k in range(rigid)]
    units = ["kg·m²" if k < 3 else "kg·m" for k in range(rigid)]
    for j in range(friction // 2):
        names += [f"θf,{j + 1}|q̇|", f"θf,{j + 1}"]
        units += ["N·m·s/rad", "N·m"]
    return tuple(names), tuple(units)


def _gains(table: dict[str, Any]) -> tuple[str, list[tuple[str, str, str]]]:
    ctrl = table.get("controller", {})
    if not isinstance(ctrl, dict):
        return "?", []
    out = []
    for key, symbol, unit in GAINS:
        if key in ctrl and not (key == "gamma_f" and ctrl.get("kind") != "sosm-friction"):
            value = ctrl[key]
            text = ", ".join(f"{v:g}" for v in value) if isinstance(value, list) else f"{value:g}"
            out.append((symbol, f"[{text}]" if isinstance(value, list) else text, unit))
    return str(ctrl.get("kind", "?")), out


def joint_series(log: TrialLog, desired: bool, method: str = BEST) -> JointSeries:
    """Angles, torques and velocities of a log; ``desired``: the angles the image trajectory
    asks for too; ``method``: the offline velocity estimator (vsctl.analysis.velocity)."""
    enc = log.channel(S.TOPIC_ENCODER)
    tq = log.channel(S.TOPIC_TORQUE)
    data = encoder_data(log)
    tau_max = tuple(log.rig_config_table.get("robot", {}).get("tau_max", [np.inf, np.inf]))
    t = np.asarray(enc["t"], dtype=np.float64)
    t_des = q_des = q_err = None
    if desired:
        step = max(1, len(t) // 3000)
        t_des = t[::step]
        q_des = _desired_joints(log, t_des)
        if q_des is None:
            t_des = None
        else:
            q_err = data.q[::step] - q_des
    return JointSeries(t, data.q, np.asarray(tq["tau"], dtype=np.float64),
                       np.asarray(tq["tau_demand"], dtype=np.float64),
                       (float(tau_max[0]), float(tau_max[1])), data.qd_logged,
                       log_velocity(log, method), method, t_des, q_des, q_err)


def controller_series(log: TrialLog) -> ControllerSeries:
    st = log.channel(S.TOPIC_STATE)
    theta = np.asarray(st["theta_hat"], dtype=np.float64)
    rigid = 5 if log.config.robot.plane == "vertical" else 3
    names, units = theta_names(rigid, theta.shape[1] - rigid)
    return ControllerSeries(np.asarray(st["t"], dtype=np.float64),
                            float(log.config.trajectory.pd_init_s),
                            np.asarray(st["s_sdelta"], dtype=np.float64),
                            np.asarray(st["sq_hat"], dtype=np.float64), theta, names, units,
                            rigid)


def hold_series(log: TrialLog, joints: JointSeries) -> HoldSeries:
    pose_raw = log.experiment_params.get("pose", [np.nan, np.nan])
    pose = (float(pose_raw[0]), float(pose_raw[1]))
    settle = min(1.0, 0.5 * float(joints.t[-1] - joints.t[0])) + float(joints.t[0])
    keep = joints.t >= settle
    err = 1e3 * (joints.q[keep] - np.asarray(pose))
    rms = np.sqrt(np.mean(err**2, axis=0))
    mx = np.max(np.abs(err), axis=0)
    return HoldSeries(pose, settle, (float(rms[0]), float(rms[1])), (float(mx[0]), float(mx[1])))


def trial_report(log: TrialLog, label: str, *, sliding: SlidingCheck | None = None,
                 terms: TorqueTerms | None = None) -> TrialReport:
    """Every analysis of one log that its experiment supports; ``sliding`` and ``terms`` (the
    torque terms of its open-loop replay) when the caller has computed them already (they are
    not computed again)."""
    info = log_info(log, torque_terms=terms)
    kind, gains = _gains(log.rig_config_table)
    servo = log.experiment == "visual-servo"
    rep = TrialReport(label, info, provenance(log), kind, gains if servo else [])
    if servo:
        if info.tracking is None:
            rep.notes.append(f"no tracking pages: {info.tracking_unavailable}")
        else:
            rep.pixels = pixel_errors(log)
            cfg = log.config
            t_dense = np.arange(cfg.trajectory.pd_init_s, cfg.trajectory.duration_s, 0.02)
            rep.desired_path = desired_image_array(circle_from_config(cfg), t_dense)
            try:
                rep.reversals = reversal_errors(log)
            except VsctlError as err:
                rep.notes.append(f"no reversal errors: {err}")
    if log.has(S.TOPIC_ENCODER) and log.has(S.TOPIC_TORQUE):
        try:
            # joint-space experiments: the zero-phase estimate friction identification uses
            rep.joints = joint_series(log, desired=servo,
                                      method=BEST if servo else "zero-phase")
        except VsctlError as err:
            rep.notes.append(f"no joint pages: {err}")
    elif servo:
        rep.notes.append("no joint pages: the log has no /rig/encoder or /rig/torque")
    if servo and log.has(S.TOPIC_STATE):
        rep.internals = controller_series(log)
        try:
            rep.sliding = sliding if sliding is not None else check_sliding(log)
            rep.envelope = sliding_envelope(rep.sliding)
        except VsctlError as err:
            rep.notes.append(f"no sliding-condition page: {err}")
        if info.torque_terms is None or not info.torque_terms.determined:
            why = (info.torque_terms_unavailable if info.torque_terms is None else
                   f"open-loop replay differs from the logged demand by "
                   f"{info.torque_terms.reproduction_error:.3g} N·m")
            rep.notes.append(f"{label}: torque terms not determined ({why})")
    elif servo:
        rep.notes.append("no controller pages: the log has no /controller/state")
    if log.experiment == "pd-hold" and rep.joints is not None:
        rep.hold = hold_series(log, rep.joints)
    return rep
