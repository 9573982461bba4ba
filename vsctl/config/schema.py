"""The rig configuration: frozen, validated sections (documented in docs/configuration.md).

Units are SI (rad, rad/s, N·m, kg, m, s) and pixels (px). Per-joint values are pairs
[joint 1, joint 2]; per-image-axis values are pairs [u, v].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from vsctl.config.fields import (
    in_range,
    iter_field_docs,
    non_negative,
    param,
    positive,
)
from vsctl.errors import ConfigError

Pair = tuple[float, float]

CONTROLLER_KINDS = ("sosm", "sosm-friction")
ADAPTATION_LAWS = ("gradient", "normalized", "sigma-modification")


@dataclass(frozen=True)
class RigSection:
    id: str = param("free-text identifier of the rig, written to the log's rig_id")


@dataclass(frozen=True)
class Rates:
    control_hz: float = param("torque-loop rate", "Hz", in_range(1.0, 1e5))
    camera_hz: float = param("camera frame rate", "Hz", in_range(0.1, 1e4))


@dataclass(frozen=True)
class Encoder:
    cpr: int = param("counts per revolution after ×4 quadrature decoding", "counts",
                     in_range(4, 1 << 26))


@dataclass(frozen=True)
class Dac:
    bits: int = param("DAC resolution", "bit", in_range(2, 24))
    full_scale_v: float = param("DAC output range is ±full_scale_v", "V", positive(100.0))
    volts_per_nm: Pair = param("servopack torque-reference gain per joint", "V/(N·m)",
                               positive(1e3))


@dataclass(frozen=True)
class Robot:
    plane: str = param("plane the arm moves in", choices=("horizontal", "vertical"))
    gravity: float = param("gravitational acceleration (used in the vertical plane)", "m/s²",
                           non_negative(100.0))
    m: Pair = param("link masses", "kg", positive(1e3))
    l: Pair = param("link lengths", "m", positive(10.0))
    lc: Pair = param("distance from each joint to its link's centre of mass", "m", positive(10.0))
    inertia: Pair = param("link inertias about their centres of mass", "kg·m²", positive(1e3))
    tau_max: Pair = param("torque limits per joint (drives saturate here)", "N·m", positive(1e4))
    q_min: Pair = param("lower joint limits", "rad", in_range(-1e3, 1e3))
    q_max: Pair = param("upper joint limits", "rad", in_range(-1e3, 1e3))
    qd_max: Pair = param("joint speed limits", "rad/s", positive(1e4))


@dataclass(frozen=True)
class Friction:
    """LuGre parameters per joint (paper eq. 35, g(v) = Fc + (Fs − Fc)·exp(−(v/vs)²))."""

    sigma0: Pair = param("bristle stiffness σ0", "N·m/rad", positive(1e8))
    sigma1: Pair = param("bristle damping σ1", "N·m·s/rad", non_negative(1e5))
    sigma2: Pair = param("viscous friction σ2", "N·m·s/rad", non_negative(1e4))
    fc: Pair = param("Coulomb friction Fc = α0", "N·m", positive(1e4))
    fs: Pair = param("static friction Fs = α0 + α1 (≥ Fc)", "N·m", positive(1e4))
    vs: Pair = param("Stribeck velocity q̇s", "rad/s", positive(1e3))


@dataclass(frozen=True)
class Camera:
    alpha: float = param("camera scale α of xs = α·R(θ)·xb + β", "px/m", positive(1e7))
    theta: float = param("camera rotation θ about the optical axis", "rad", in_range(-7.0, 7.0))
    beta: Pair = param("image offset β", "px", in_range(-1e6, 1e6))
    width: int = param("image width", "px", in_range(1, 1 << 16))
    height: int = param("image height", "px", in_range(1, 1 << 16))
    latency_s: float = param("time from capture to the frame reaching the controller", "s",
                             non_negative(1.0))
    pixel_noise_px: float = param("standard deviation of centroid noise before rounding", "px",
                                  non_negative(100.0))


@dataclass(frozen=True)
class TaskCamera:
    """The firmware's camera model for the task: the circle of [trajectory] is mapped into the
    desired image path through it. What the lab believes, never the plant's [camera]."""

    alpha: float = param("camera scale the task's circle is mapped into the image with", "px/m",
                         positive(1e7))
    theta: float = param("camera rotation the task's circle is mapped into the image with",
                         "rad", in_range(-7.0, 7.0))
    beta: Pair = param("image offset the task's circle is mapped into the image with", "px",
                       in_range(-1e6, 1e6))


@dataclass(frozen=True)
class VelocityFilter:
    order: int = param("Butterworth order of the rig's velocity filter", "", in_range(1, 8))
    cutoff_hz: float = param("cutoff of the rig's velocity filter", "Hz", positive(1e5))


@dataclass(frozen=True)
class Trajectory:
    kind: str = param("desired trajectory", choices=("circle",))
    center: Pair = param("circle centre in the robot base frame", "m", in_range(-100.0, 100.0))
    radius: float = param("circle radius", "m", positive(100.0))
    omega: float = param("angular rate along the circle", "rad/s", in_range(-1e3, 1e3))
    pd_init_s: float = param("PD initialisation to the trajectory start before servoing", "s",
                             non_negative(3600.0))
    duration_s: float = param("whole trial length, PD initialisation included", "s",
                              positive(3600.0))


@dataclass(frozen=True)
class Controller:
    kind: str = param("controller: sosm (Theorem 1) or sosm-friction (Theorem 2)",
                      choices=CONTROLLER_KINDS)
    kd: Pair = param("Kd, joint damping gain per joint (eq. 25/43)", "N·m·s/rad", positive(1e4))
    gamma_s1: Pair = param("γs1 per image axis (eq. 14)", "1/s", non_negative(1e4))
    gamma_s2: Pair = param("γs2 per image axis, sign-term gain (eq. 14)", "px/s²",
                           non_negative(1e6))
    alpha: Pair = param("α per image axis, slope of the error surface Ss (not the camera scale)",
                        "1/s", positive(1e4))
    kappa_s: Pair = param("κs per image axis, decay of Ssd = Ss(t0)·exp(−κs t)", "1/s",
                          positive(1e4))
    gamma: tuple[float, ...] = param(
        "Γ of the rigid-body parameters θb (eq. 26/44): one value, or one per parameter "
        "(3 horizontal, 5 vertical)", "", positive(1e6))
    gamma_f: tuple[float, ...] = param(
        "Γ of the friction parameters Θf (eq. 44, sosm-friction only): one value, or 4 "
        "([|q̇1|, 1] terms of joint 1, then joint 2)", "", positive(1e6))
    tanh_slope: float = param("slope vs of tanh(vs·Ssδ) in eq. 22", "s/px", positive(1e4))
    xi_f: float = param("ξf of the friction regressor tanh(ξf·Ŝq) (eq. 39)", "s/rad", positive(1e4))
    visual_flow: str = param("source of the visual flow used by the controller",
                             choices=("calibrated", "jacobian", "frame-difference"))
    calibration_memory_s: float = param("memory of the online flow calibration (visual_flow = "
                                        "calibrated)", "s", positive(1e5))
    image_position: str = param("image position between frames: hold the last frame, or "
                                "predict it from the encoders since capture",
                                choices=("predict", "hold"))
    viscous_regressor: bool = param(
        "adapt the viscous term σ12·q̇r of eqs. 36–38 (σ12 = σ1 + σ2) as one regressor column "
        "per joint (sosm-friction only; eq. 40 as printed drops it)")
    gamma_v: tuple[float, ...] = param(
        "Γ of the viscous parameters σ12 (controller.viscous_regressor): one value, or 2 "
        "(joint 1, joint 2)", "", positive(1e6))
    adaptation_law: str = param(
        "update law of Θ̂: gradient (eq. 26/44 as printed), normalized "
        "(Γ Yᵀ Ŝq / (1 + ν‖Y‖²)) or sigma-modification (−Γ Yᵀ Ŝq − σ Θ̂, Ioannou & Kokotović)",
        choices=ADAPTATION_LAWS)
    adaptation_nu: float = param("ν of the normalized law (‖Y‖² in SI units of the regressor)",
                                 "", non_negative(1e6))
    adaptation_sigma: float = param("σ of the sigma-modification law (leakage rate)", "1/s",
                                    non_negative(1e4))
    calibration_p0: float = param("prior covariance of the online flow calibration's RLS "
                                  "(visual_flow = calibrated)", "1/px²", positive(1e6))
    calibration_min_px: float = param("encoder-predicted frame-to-frame motion below which the "
                                      "flow calibration does not update", "px", non_negative(1e3))
    pd_kp: Pair = param("PD initialisation stiffness", "N·m/rad", positive(1e6))
    pd_kv: Pair = param("PD initialisation damping", "N·m·s/rad", non_negative(1e5))
    pd_ramp_fraction: float = param("share of trajectory.pd_init_s the PD's minimum-jerk path to "
                                    "the start takes (it holds the start for the rest)", "",
                                    in_range(0.0, 1.0))


@dataclass(frozen=True)
class Estimates:
    """What the controller believes; never the true plant (uncalibrated control)."""

    l: Pair = param("estimated link lengths used in Ĵ(q)", "m", positive(10.0))
    alpha: float = param("estimated camera scale α̂", "px/m", positive(1e7))
    theta: float = param("estimated camera rotation θ̂", "rad", in_range(-7.0, 7.0))


@dataclass(frozen=True)
class Sim:
    q0: Pair = param("initial joint angles of the simulated arm", "rad", in_range(-1e3, 1e3))
    plant_substeps: int = param("plant integration sub-steps per control tick", "",
                                in_range(1, 1000))
    seed: int = param("random seed of the simulated sensors", "", in_range(0, 2**32 - 1))
    cogging_nm: Pair = param("cogging torque amplitude per joint", "N·m", non_negative(1e3))
    cogging_cycles: tuple[int, int] = param("cogging periods per revolution", "",
                                            in_range(1, 10_000))
    torque_noise_nm: Pair = param("white torque noise per control tick (standard deviation)",
                                  "N·m", non_negative(1e3))


@dataclass(frozen=True)
class FrictionSweep:
    speeds: int = param("plateau speeds per direction, log-spaced", "", in_range(2, 200))
    v_min_factor: float = param("lowest plateau speed as a multiple of friction.vs", "",
                                in_range(1e-3, 1e3))
    v_max_fraction: float = param("highest plateau speed as a fraction of robot.qd_max", "",
                                  in_range(0.01, 1.0))
    min_counts: int = param("encoder counts each plateau's steady part travels at least",
                            "counts", in_range(1, 1_000_000))
    settle_s: float = param("transition into a plateau before its steady part", "s",
                            positive(3600.0))
    hold_s: float = param("shortest steady part of a plateau", "s", positive(3600.0))
    pose: Pair = param("joint angles the sweep starts from and holds the idle joint at", "rad",
                       in_range(-1e3, 1e3))
    kp: Pair = param("experiment PID: stiffness", "N·m/rad", positive(1e6))
    ki: Pair = param("experiment PID: integral gain", "N·m/(rad·s)", non_negative(1e6))
    kv: Pair = param("experiment PID: damping", "N·m·s/rad", non_negative(1e5))


@dataclass(frozen=True)
class Presliding:
    peak_fraction: float = param("peak of the torque ramps as a fraction of friction.fs", "",
                                 in_range(0.05, 0.99))
    ramp_s: float = param("one ramp cycle 0 → +peak → 0 → −peak → 0", "s", positive(3600.0))
    cycles: int = param("ramp cycles per joint", "", in_range(1, 100))
    settle_s: float = param("PD hold before each joint's ramps", "s", positive(3600.0))


@dataclass(frozen=True)
class Bristle:
    """The bristle experiment's stepped sines (:func:`vsctl.control.experiments.bristle_plan`),
    designed from the configuration's friction and arm: its resonance ω_n = √(σ0/J) at the
    decoupled pose, its Fc and σ2."""

    deflection: float = param("bristle deflection each sine aims at, as a fraction of "
                              "friction.fc/σ0, with σ1 = 0 (the least damping: a real σ1 only "
                              "lowers it)", "", in_range(0.05, 0.95))
    torque_fraction: float = param("cap of every sine's peak torque as a fraction of "
                                   "friction.fc", "", in_range(0.05, 0.95))
    band: Pair = param("lowest and highest sine frequency as multiples of the bristle "
                       "resonance √(σ0/J)", "", in_range(0.05, 20.0))
    steps: int = param("sine frequencies per joint, evenly spaced over band", "",
                       in_range(2, 200))
    cycles: int = param("whole cycles each frequency lasts at least", "", in_range(1, 1000))
    min_step_s: float = param("shortest time a frequency lasts (rounded up to whole cycles)",
                              "s", positive(3600.0))
    settle_s: float = param("PID hold before each joint's sines", "s", positive(3600.0))
    min_cycle_ticks: int = param("control ticks per cycle of the highest frequency, at least "
                                 "(a faster resonance is refused)", "", in_range(4, 10_000))


@dataclass(frozen=True)
class PdHold:
    pose: Pair = param("joint angles held", "rad", in_range(-1e3, 1e3))
    duration_s: float = param("default length of a pd-hold trial", "s", positive(3600.0))


@dataclass(frozen=True)
class Experiments:
    move_s: float = param("the joint-space experiments' first move from the measured start to "
                          "their pose (minimum jerk)", "s", in_range(0.1, 60.0))
    settle_after_move_s: float = param("hold after that move (and after each joint's "
                                       "plateaus) before the next part starts", "s",
                                       in_range(0.0, 60.0))
    transition_torque_share: float = param("share of each joint's torque limit the sweep's "
                                           "speed transitions may use for acceleration", "",
                                           in_range(0.01, 1.0))
    integral_limit_share: float = param("clamp of the experiment PID's integral term as a "
                                        "share of each joint's torque limit", "",
                                        in_range(0.0, 1.0))
    friction_sweep: FrictionSweep = param("friction-sweep experiment")
    presliding: Presliding = param("presliding experiment")
    bristle: Bristle = param("bristle experiment (σ1)")
    pd_hold: PdHold = param("pd-hold experiment")


@dataclass(frozen=True)
class RigConfig:
    rig: RigSection = param("rig identity")
    rates: Rates = param("loop rates")
    encoder: Encoder = param("encoders")
    dac: Dac = param("analog torque outputs")
    robot: Robot = param("arm")
    friction: Friction = param("LuGre friction per joint")
    camera: Camera = param("the plant's camera (the simulated truth; the firmware never reads it)")
    velocity_filter: VelocityFilter = param("the rig's velocity estimator")
    trajectory: Trajectory = param("desired trajectory")
    task_camera: TaskCamera = param("the firmware's camera model of the task's image path")
    controller: Controller = param("controller and gains")
    estimates: Estimates = param("the controller's uncalibrated estimates")
    sim: Sim = param("simulated rig")
    experiments: Experiments = param("joint-space experiments")

    def __post_init__(self) -> None:
        _check_consistency(self)


def _require(ok: bool, key: str, value: object, expected: str) -> None:
    if not ok:
        raise ConfigError(f"config key {key}: got {value!r}, expected {expected}")


def _check_consistency(c: RigConfig) -> None:
    """Rules that involve more than one key."""
    _require(c.rates.camera_hz <= c.rates.control_hz, "rates.camera_hz", c.rates.camera_hz,
             f"at most rates.control_hz = {c.rates.control_hz}")
    nyquist = c.rates.control_hz / 2
    _require(c.velocity_filter.cutoff_hz < nyquist, "velocity_filter.cutoff_hz",
             c.velocity_filter.cutoff_hz, f"below the Nyquist frequency {nyquist} Hz")
    for j in range(2):
        _require(c.friction.fs[j] >= c.friction.fc[j], f"friction.fs[{j}]", c.friction.fs[j],
                 f"at least friction.fc[{j}] = {c.friction.fc[j]} N·m")
        _require(c.robot.q_min[j] < c.robot.q_max[j], f"robot.q_min[{j}]", c.robot.q_min[j],
                 f"below robot.q_max[{j}] = {c.robot.q_max[j]} rad")
        _require(c.robot.lc[j] <= c.robot.l[j], f"robot.lc[{j}]", c.robot.lc[j],
                 f"at most the link length robot.l[{j}] = {c.robot.l[j]} m")
    for name, pose in (("sim.q0", c.sim.q0),
                       ("experiments.friction_sweep.pose", c.experiments.friction_sweep.pose),
                       ("experiments.pd_hold.pose", c.experiments.pd_hold.pose)):
        for j in range(2):
            _require(c.robot.q_min[j] <= pose[j] <= c.robot.q_max[j], f"{name}[{j}]", pose[j],
                     f"within the joint limits [{c.robot.q_min[j]}, {c.robot.q_max[j]}]")
    band = c.experiments.bristle.band
    _require(band[0] < band[1], "experiments.bristle.band[0]", band[0],
             f"below experiments.bristle.band[1] = {band[1]}")
    _require(c.trajectory.pd_init_s < c.trajectory.duration_s, "trajectory.pd_init_s",
             c.trajectory.pd_init_s, f"shorter than trajectory.duration_s = "
             f"{c.trajectory.duration_s} s")
    p = n_rigid_parameters(c.robot.plane)
    _require(len(c.controller.gamma) in (1, p), "controller.gamma", list(c.controller.gamma),
             f"one value or {p} values (rigid-body parameters in the {c.robot.plane} plane)")
    _require(len(c.controller.gamma_f) in (1, 4), "controller.gamma_f",
             list(c.controller.gamma_f), "one value or 4 values (2 friction parameters a joint)")
    _require(len(c.controller.gamma_v) in (1, 2), "controller.gamma_v",
             list(c.controller.gamma_v), "one value or 2 values (one viscous parameter a joint)")
    reach = c.robot.l[0] + c.robot.l[1]
    far = (abs(c.trajectory.center[0]) ** 2 + abs(c.trajectory.center[1]) ** 2) ** 0.5
    _require(far + c.trajectory.radius < reach, "trajectory.radius", c.trajectory.radius,
             f"a circle inside the arm's reach of {reach} m")


def n_rigid_parameters(plane: str) -> int:
    """Number of rigid-body parameters θb of the planar two-link regressor."""
    return 3 if plane == "horizontal" else 5


# Which side of the rig each key belongs to (docs/configuration.md, "Plant and firmware").
PLANT_TABLES = ("robot", "friction", "camera")
PLANT_SIM_KEYS = ("cogging_nm", "cogging_cycles", "torque_noise_nm")

Role = Literal["plant", "firmware", "simulation"]


def key_role(key: str) -> Role:
    """The side of the rig a dotted configuration key (or table) belongs to.

    ``plant``: what the simulator simulates and the firmware never knows — the arm (``[robot]``),
    its friction, the camera and the drives' disturbances (``sim.cogging_nm``,
    ``sim.cogging_cycles``, ``sim.torque_noise_nm``); a plant file holds exactly these.
    ``simulation``: how the simulator runs a trial (``sim.q0``, ``sim.plant_substeps``,
    ``sim.seed``). ``firmware``: everything else — rates, encoders, DAC, the velocity filter,
    the task and its camera model, the gains, the estimates, the experiments."""
    head, _, rest = key.partition(".")
    if head in PLANT_TABLES:
        return "plant"
    if head == "sim":
        return "plant" if rest.split(".")[0].split("[")[0] in PLANT_SIM_KEYS else "simulation"
    return "firmware"


def plant_keys() -> tuple[str, ...]:
    """Every dotted key of the plant, in schema order."""
    return tuple(key for key, _, _ in iter_field_docs(RigConfig, "") if key_role(key) == "plant")
