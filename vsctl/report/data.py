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

from vsctl.analysis.info import LogInfo, log_info
from vsctl.analysis.sliding import SlidingCheck, check_sliding
from vsctl.analysis.torque_terms import TorqueTerms
from vsctl.analysis.tracking import (
    PixelErrors,
    ReversalErrors,
    TrackingSummary,
    desired_joint_path,
    pixel_errors,
    reversal_errors,
)
from vsctl.analysis.velocity import BEST, encoder_data, log_velocity
from vsctl.control.trajectory import circle_from_config, desired_image_array
from vsctl.errors import AnalysisError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog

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
    config_hash: str  # sha256 of the configuration (canonical JSON), first 12 hex digits


def config_hash(table: dict[str, Any]) -> str:
    """sha256 of the configuration as canonical JSON (sorted keys, no spaces), 12 hex digits:
    two logs of the same configuration carry the same hash."""
    text = json.dumps(table, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def provenance(log: TrialLog) -> Provenance:
    m = log.metadata
    trial_id = m.get("trial_id") or (f"{m.get('rig_id') or 'unknown rig'} "
                                     f"{m.get('started_at') or '(no start time)'}")
    return Provenance(log.path.name, str(log.path), trial_id, log.experiment, log.source,
                      config_hash(log.rig_config_table))


@dataclass(frozen=True)
class DesiredJoints:
    """The angles the image trajectory asks for (via the nominal camera and IK), decimated."""

    t: Array  # s
    q: Array  # (N, 2) rad
    error: Array  # (N, 2) rad, the encoder's angles less ``q`` at ``t``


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
    desired: DesiredJoints | None = None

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
    theta_names: tuple[str, ...]  # :func:`theta_names`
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


@dataclass(frozen=True)
class ThetaReference:
    """What the adapted Θ̂ = [Θ̂b, Θ̂f] are drawn against: one value a column (None: no reference
    for it) and what the values are. Θ̂b's reference is the arm's θb (paper notes, two-link
    regressor); Θ̂f's are the LuGre coefficients the regressor (39) stands for, σ2 for the
    |q̇i|·tanh column and Fc for the tanh column (the adaptation need not converge to them: they
    show the scale, not a target)."""

    values: tuple[float | None, ...]
    source: str  # "true (simulated plant)" or "configured (rig_config)"


@dataclass(frozen=True)
class FrictionCompare:
    """The compensator's torque Yf Θ̂f against the friction it should cancel, over the
    visual-servo phase, N·m (T, 2)."""

    t: Array  # s
    friction: Array
    compensation: Array
    source: str  # what ``friction`` is: the simulated plant's, or a model's
    is_model: bool

    def rms_residual(self) -> tuple[float, float]:
        r = np.sqrt(np.mean((self.friction - self.compensation) ** 2, axis=0))
        return float(r[0]), float(r[1])

    def rms_friction(self) -> tuple[float, float]:
        r = np.sqrt(np.mean(self.friction**2, axis=0))
        return float(r[0]), float(r[1])


@dataclass(frozen=True)
class PhasePortrait:
    """The sliding variables Ssδ against their rate in the visual-servo phase, one point a
    camera frame period (the rate a central difference over one period), per image axis."""

    s: Array  # (N, 2) px/s
    sdot: Array  # (N, 2) px/s²
    layer: tuple[float, float] | None  # the boundary layer's half-width, px/s
    reaching_points: int  # the points of the first REACHING_S after the servo start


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
    servo_start: float = 0.0  # s, the end of the PD initialisation (visual-servo trials)
    t_end: float = 0.0  # s, the last encoder sample's trial time
    theta_reference: ThetaReference | None = None
    friction_compare: FrictionCompare | None = None
    phase: PhasePortrait | None = None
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
        return sum(self.info.events_by_level.get(level, 0) for level in ("warning", "error"))


def theta_names(rigid: int, friction: int) -> tuple[str, ...]:
    """Names of Θ̂ = [Θ̂b, Θ̂f] as the paper writes them: θ1..θ3 (kg·m²; θ4, θ5 in kg·m in the
    vertical plane, §Two-link regressor), then per joint i the friction regressor's (39)
    coefficients of |q̇i|·tanh(ξf Ŝq,i) (N·m·s/rad) and tanh(ξf Ŝq,i) (N·m)."""
    names = [f"θ{k + 1}" for k in range(rigid)]
    for j in range(friction // 2):
        names += [f"θf,{j + 1}|q̇|", f"θf,{j + 1}"]
    return tuple(names)


def _gains(table: dict[str, Any]) -> tuple[str, list[tuple[str, str, str]]]:
    """The controller's kind and (symbol, value, unit) of each gain its configuration table
    sets, as the report prints them; the table is a log's, validated (:func:`_require`)."""
    ctrl = table.get("controller", {})
    out = []
    for key, symbol, unit in GAINS:
        if key in ctrl and not (key == "gamma_f" and ctrl.get("kind") != "sosm-friction"):
            value = ctrl[key]
            text = (f"[{', '.join(f'{v:g}' for v in value)}]" if isinstance(value, list)
                    else f"{value:g}")
            out.append((symbol, text, unit))
    return str(ctrl.get("kind", "?")), out


def joint_series(log: TrialLog, desired: bool, method: str = BEST) -> JointSeries:
    """Angles, torques and velocities of a log; ``desired``: the angles the image trajectory
    asks for too; ``method``: the offline velocity estimator (vsctl.analysis.velocity)."""
    enc = log.channel(S.TOPIC_ENCODER)
    tq = log.channel(S.TOPIC_TORQUE)
    data = encoder_data(log)
    t = np.asarray(enc["t"], dtype=np.float64)
    goal = None
    if desired:
        step = max(1, len(t) // 3000)
        try:
            q_des = desired_joint_path(log.config, t[::step])
            goal = DesiredJoints(t[::step], q_des, data.q[::step] - q_des)
        except AnalysisError:  # the circle leaves the reach: no desired angles
            pass
    return JointSeries(t, data.q, np.asarray(tq["tau"], dtype=np.float64),
                       np.asarray(tq["tau_demand"], dtype=np.float64), log.config.robot.tau_max,
                       data.qd_logged, log_velocity(log, method), method, goal)


def controller_series(log: TrialLog) -> ControllerSeries:
    st = log.channel(S.TOPIC_STATE)
    theta = np.asarray(st["theta_hat"], dtype=np.float64)
    rigid = 5 if log.config.robot.plane == "vertical" else 3
    return ControllerSeries(np.asarray(st["t"], dtype=np.float64),
                            float(log.config.trajectory.pd_init_s),
                            np.asarray(st["s_sdelta"], dtype=np.float64),
                            np.asarray(st["sq_hat"], dtype=np.float64), theta,
                            theta_names(rigid, theta.shape[1] - rigid), rigid)


def hold_series(log: TrialLog, joints: JointSeries) -> HoldSeries:
    pose_raw = log.experiment_params.get("pose", [np.nan, np.nan])
    pose = (float(pose_raw[0]), float(pose_raw[1]))
    settle = min(1.0, 0.5 * float(joints.t[-1] - joints.t[0])) + float(joints.t[0])
    keep = joints.t >= settle
    err = 1e3 * (joints.q[keep] - np.asarray(pose))
    rms = np.sqrt(np.mean(err**2, axis=0))
    mx = np.max(np.abs(err), axis=0)
    return HoldSeries(pose, settle, (float(rms[0]), float(rms[1])), (float(mx[0]), float(mx[1])))


def _plant(log: TrialLog) -> dict[str, Any] | None:
    """The simulated plant a log's truth record holds, or None (a rig log)."""
    rec = log.truth_record
    if not rec or "plant" not in rec:
        return None
    try:
        plant = json.loads(rec["plant"])
    except ValueError as err:
        raise LogError(f"{log.path}: the vsctl.truth record's plant is not valid JSON "
                       f"({err})") from err
    return plant if isinstance(plant, dict) else None


def theta_reference(log: TrialLog, columns: int, rigid: int) -> ThetaReference:
    """θb of the simulated plant (true) or of the configured robot, and the LuGre Fc and σ2 a
    joint of the plant's friction (simulated logs only)."""
    from vsctl.config.params import arm_params_from_config
    from vsctl.models.arm import ArmParams, base_parameters

    plant = _plant(log)
    cfg = log.config
    arm: ArmParams = arm_params_from_config(cfg.robot)
    source = "configured (rig_config)"
    fc: list[float | None] = [None, None]
    s2: list[float | None] = [None, None]
    if plant is not None and isinstance(plant.get("robot"), dict):
        r = plant["robot"]
        try:
            arm = ArmParams(float(r["m"][0]), float(r["m"][1]), float(r["l"][0]),
                            float(r["l"][1]), float(r["lc"][0]), float(r["lc"][1]),
                            float(r["inertia"][0]), float(r["inertia"][1]),
                            r.get("plane", "horizontal") == "vertical", arm.gravity)
        except (KeyError, IndexError, TypeError, ValueError) as err:
            raise LogError(f"{log.path}: the vsctl.truth record's robot is incomplete "
                           f"({err!r})") from err
        source = "true (simulated plant)"
        for f in plant.get("friction", []):
            j = int(f.get("joint", 0)) - 1
            if j in (0, 1):
                fc[j], s2[j] = float(f["fc"]), float(f["sigma2"])
    # a rig log: θb of the configured arm (the controller's model); the configuration's friction
    # section is the simulator's, not the rig's, so Θ̂f has no reference there
    values: list[float | None] = []
    values += [float(v) for v in base_parameters(arm)][:rigid]
    values += [None] * (rigid - len(values))
    for j in range((columns - rigid) // 2):
        values += [s2[j] if j < 2 else None, fc[j] if j < 2 else None]
    return ThetaReference(tuple(values[:columns]), source)


def _lugre_friction(params: list[tuple[float, ...]], z: Array, v: Array) -> Array:
    """F = σ0 z + σ1 ż + σ2 v per joint (eq. 35), ż = v − σ0|v| z / g(v), N·m (T, 2);
    ``params`` (σ0, σ1, σ2, Fc, Fs, vs) per joint."""
    out = np.empty_like(v)
    for j, (s0, s1, s2, fc, fs, vs) in enumerate(params):
        g = fc + (fs - fc) * np.exp(-((v[:, j] / vs) ** 2))
        zdot = v[:, j] - s0 * np.abs(v[:, j]) * z[:, j] / g
        out[:, j] = s0 * z[:, j] + s1 * zdot + s2 * v[:, j]
    return out


def truth_friction(log: TrialLog, terms: TorqueTerms) -> FrictionCompare | None:
    """The simulated plant's friction torque at each tick (its LuGre model at the true bristle
    state and velocity, /sim/truth) against the compensator's Yf Θ̂f; None for a rig log or a
    trial without a friction term."""
    plant = _plant(log)
    comp = terms.terms.get("friction")
    if plant is None or comp is None or not comp.any() or not log.has(S.TOPIC_TRUTH):
        return None
    truth = log.channel(S.TOPIC_TRUTH)
    # the truth sample of each replayed tick, by trial time (a cut log may hold a sample more)
    t_truth = np.asarray(truth["t"], dtype=np.float64)
    at = np.searchsorted(t_truth, terms.t)
    if np.any(at >= len(t_truth)) or not np.allclose(t_truth[np.minimum(at, len(t_truth) - 1)],
                                                     terms.t, rtol=0.0, atol=1e-7):
        raise LogError(f"{log.path}: /sim/truth has no sample at some ticks of the replay "
                       f"({len(truth)} samples, {len(terms.t)} ticks)")
    params: list[tuple[float, ...]] = [(), ()]
    for f in plant.get("friction", []):
        params[int(f["joint"]) - 1] = tuple(float(f[k]) for k in
                                            ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs"))
    if any(len(p) != 6 for p in params):
        return None
    fr = _lugre_friction(params, np.asarray(truth["z"], dtype=np.float64)[at],
                         np.asarray(truth["qd"], dtype=np.float64)[at])
    keep = terms.servo
    return FrictionCompare(terms.t[keep], fr[keep], comp[keep], "true friction torque "
                           "(simulated plant, /sim/truth)", False)


def model_friction(rep: TrialReport, maps: dict[int, tuple[float, float, float, float]]
                   ) -> FrictionCompare | None:
    """The identified static friction map (eq. 35 at steady speed: g(v)·sign(v) + σ2 v, with
    ``maps`` joint → (Fc, Fs, vs, σ2)) driven by the trial's offline velocity estimate, against
    the compensator's Yf Θ̂f: a model of the friction (its pre-sliding dynamics left out), not
    the friction. None without both joints' maps, the torque terms or a friction term."""
    from vsctl.models.lugre import steady_friction_array

    terms, j = rep.terms, rep.joints
    comp = terms.terms.get("friction") if terms is not None else None
    if (terms is None or j is None or comp is None or not comp.any() or set(maps) != {1, 2}
            or len(j.t) != len(terms.t)):
        return None
    fr = np.column_stack([steady_friction_array(maps[k + 1][3], maps[k + 1][0], maps[k + 1][1],
                                                maps[k + 1][2], j.qd_best[:, k])
                          for k in range(2)])
    keep = terms.servo
    return FrictionCompare(terms.t[keep], fr[keep], comp[keep], "the identified static map "
                           f"driven by the {j.best_method} velocity (a model: pre-sliding "
                           "dynamics left out)", True)


REACHING_S = 0.5  # the phase portrait's first part, drawn as a line


def phase_portrait(ci: ControllerSeries, camera_hz: float, control_hz: float,
                   layer: tuple[float, float] | None) -> PhasePortrait | None:
    h = max(1, round(control_hz / camera_hz))
    keep = ci.t >= ci.servo_start
    s = ci.s_sdelta[keep]
    if len(s) < 4 * h:
        return None
    idx = np.arange(h, len(s) - h, h)
    rate = (s[idx + h] - s[idx - h]) / (2.0 * h / control_hz)
    return PhasePortrait(s[idx], rate, layer, int(REACHING_S * camera_hz))


def _require(log: TrialLog) -> None:
    """What every report needs of a log, refused as the other commands refuse it: a valid
    configuration, the encoder and torque channels (decoded), the camera channel of a
    visual-servo trial, and an encoder record without gaps."""
    _ = log.config  # LogError: not a complete vsctl configuration
    what = f"the report of a {log.experiment} trial"
    needed = [S.TOPIC_ENCODER, S.TOPIC_TORQUE]
    if log.experiment == "visual-servo":
        needed.append(S.TOPIC_CAMERA)
    for topic in needed:
        _ = log.channel(topic, what).columns  # LogError: a message that does not decode
    encoder_data(log)  # LogError: gaps, or counts that are not numbers


def _replayed_terms(log: TrialLog) -> TorqueTerms:
    """The torque terms of the log's open-loop replay (:func:`vsctl.replay.torque_terms`; the
    replay is imported when a log needs it)."""
    from vsctl.replay import torque_terms

    return torque_terms(log)


def trial_report(log: TrialLog, label: str, *, sliding: SlidingCheck | None = None,
                 terms: TorqueTerms | None = None) -> TrialReport:
    """Every analysis of one log that its experiment supports; ``sliding`` and ``terms`` (the
    torque terms of its open-loop replay) when the caller has computed them already (they are
    not computed again). A log the analyses cannot read (:func:`_require`) raises
    :class:`LogError`, as the other commands do; what one analysis cannot determine from an
    intact log is a note."""
    _require(log)
    info = log_info(log, torque_terms=terms if terms is not None else _replayed_terms)
    kind, gains = _gains(log.rig_config_table)
    servo = log.experiment == "visual-servo"
    rep = TrialReport(label, info, provenance(log), kind, gains if servo else [])
    cfg = log.config
    if servo:
        rep.servo_start = float(cfg.trajectory.pd_init_s)
        if info.tracking is None:
            rep.notes.append(f"no tracking pages: {info.tracking_unavailable}")
        else:
            rep.pixels = pixel_errors(log)
            t_dense = np.arange(cfg.trajectory.pd_init_s, cfg.trajectory.duration_s, 0.02)
            rep.desired_path = desired_image_array(circle_from_config(cfg), t_dense)
            try:
                rep.reversals = reversal_errors(log)
            except AnalysisError as err:
                rep.notes.append(f"no reversal errors: {err}")
    # joint-space experiments: the zero-phase estimate friction identification uses
    rep.joints = joint_series(log, desired=servo, method=BEST if servo else "zero-phase")
    rep.t_end = float(rep.joints.t[-1]) if len(rep.joints.t) else 0.0
    if servo and log.has(S.TOPIC_STATE):
        rep.internals = controller_series(log)
        rep.theta_reference = theta_reference(log, rep.internals.theta_hat.shape[1],
                                              rep.internals.rigid)
        try:
            rep.sliding = sliding if sliding is not None else check_sliding(log)
            rep.envelope = sliding_envelope(rep.sliding)
        except AnalysisError as err:
            rep.notes.append(f"no sliding-condition page: {err}")
        layer = rep.sliding.verdict.boundary_layer if rep.sliding is not None else None
        rep.phase = phase_portrait(rep.internals, float(cfg.rates.camera_hz),
                                   float(cfg.rates.control_hz), layer)
        if info.torque_terms is None or not info.torque_terms.determined:
            why = (info.torque_terms_unavailable if info.torque_terms is None else
                   f"open-loop replay differs from the logged demand by "
                   f"{info.torque_terms.reproduction_error:.3g} N·m")
            rep.notes.append(f"{label}: torque terms not determined ({why})")
        else:
            rep.friction_compare = truth_friction(log, info.torque_terms)
    elif servo:
        rep.notes.append("no controller pages: the log has no /controller/state")
    if log.experiment == "pd-hold":
        rep.hold = hold_series(log, rep.joints)
    return rep
