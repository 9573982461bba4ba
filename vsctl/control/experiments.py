"""Joint-space experiments (docs/friction.md): plans — what the rig is asked to do in
``friction-sweep``, ``presliding``, ``bristle`` (:func:`bristle_plan`, σ1's experiment) and
``pd-hold`` — and their controller kernels.

Every experiment starts with a smooth move from where the arm is to its pose. References are
velocity segments ``v(τ) = v0 + (v1 − v0)(1 − cos πτ/T)/2 + (d/T)(1 − cos 2πτ/T)`` whose
integrals are closed-form, so the position reference is exact at any tick.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.config.params import arm_params_from_config
from vsctl.config.schema import RigConfig
from vsctl.errors import ConfigError
from vsctl.jit import kernel
from vsctl.models.arm import base_parameters, inertia_matrix

Vec2 = tuple[float, float]


@kernel
def segment_velocity(t0: float, T: float, v0: float, v1: float, span: float, tau: float
                     ) -> float:
    """v(τ) of a segment starting at t0 (unused here) lasting T, rad/s."""
    return (v0 + (v1 - v0) * (1 - math.cos(math.pi * tau / T)) / 2
            + (span / T) * (1 - math.cos(2 * math.pi * tau / T)))


@kernel
def segment_displacement(t0: float, T: float, v0: float, v1: float, span: float, tau: float
                         ) -> float:
    """∫₀^τ v of a segment, rad (closed form)."""
    return (v0 * tau
            + (v1 - v0) / 2 * (tau - T / math.pi * math.sin(math.pi * tau / T))
            + (span / T) * (tau - T / (2 * math.pi) * math.sin(2 * math.pi * tau / T)))


class Segment(NamedTuple):
    t0: float  # s
    duration: float  # s
    v0: float  # rad/s at start
    v1: float  # rad/s at end
    span: float  # rad added by a raised-cosine bump (a move)

    def displacement(self, tau: float) -> float:
        return float(segment_displacement(*self, tau))


@kernel
def reference_at(table: NDArray[np.float64], q_start: float, t: float) -> tuple[float, float]:
    """(q_ref rad, qd_ref rad/s) at trial time t of a joint reference given as a table
    (:attr:`JointReference.table`: a row per segment, t0, T, v0, v1, span, q at t0); held
    after the last segment."""
    i = np.searchsorted(table[:, 0], t, side="right") - 1
    if i < 0:
        return q_start, 0.0
    t0, T, v0, v1, span, q_at = (table[i, 0], table[i, 1], table[i, 2], table[i, 3],
                                 table[i, 4], table[i, 5])
    tau = min(t - t0, T)
    return (q_at + segment_displacement(t0, T, v0, v1, span, tau),
            segment_velocity(t0, T, v0, v1, span, tau))


@dataclass(frozen=True)
class JointReference:
    """A joint's position reference: q_start plus the integral of its velocity segments."""

    q_start: float
    segments: tuple[Segment, ...]
    q_at: tuple[float, ...]  # reference position at each segment start

    @staticmethod
    def build(q_start: float, segments: list[Segment]) -> JointReference:
        ends = itertools.accumulate((seg.displacement(seg.duration) for seg in segments),
                                    initial=q_start)
        return JointReference(q_start, tuple(segments), tuple(ends)[:-1])

    @property
    def end(self) -> float:
        last = self.segments[-1]
        return last.t0 + last.duration

    @functools.cached_property
    def table(self) -> NDArray[np.float64]:
        """The reference as :func:`reference_at` takes it: a row per segment (t0, T, v0, v1,
        span, q at t0)."""
        rows = [(*seg, q) for seg, q in zip(self.segments, self.q_at, strict=True)]
        return np.array(rows, dtype=np.float64).reshape(len(rows), 6)

    def at(self, t: float) -> tuple[float, float]:
        """(q_ref rad, qd_ref rad/s) at trial time t; held after the last segment."""
        q, qd = reference_at(self.table, self.q_start, float(t))
        return float(q), float(qd)

    def extremes(self, step: float = 0.01) -> tuple[float, float]:
        lo = hi = self.q_start
        t = 0.0
        while t <= self.end:
            q, _ = self.at(t)
            lo, hi = min(lo, q), max(hi, q)
            t += step
        return lo, hi


class Plateau(NamedTuple):
    joint: int  # 1-based
    velocity: float  # rad/s
    t_start: float  # steady part, trial time, s
    t_end: float


@dataclass(frozen=True)
class SweepPlan:
    refs: tuple[JointReference, JointReference]
    plateaus: tuple[Plateau, ...]
    duration: float

    def record(self) -> dict[str, Any]:
        return {"plateaus": [p._asdict() for p in self.plateaus]}


def transition_accel(config: RigConfig) -> Vec2:
    """Acceleration allowed in transitions: ``experiments.transition_torque_share`` of each
    joint's torque limit over its largest inertia (H11 with the arm stretched, H22), rad/s²."""
    torque_share = config.experiments.transition_torque_share
    r = config.robot
    th1, th2, th3 = base_parameters(arm_params_from_config(r))[:3]  # eq. 1
    return (torque_share * r.tau_max[0] / (th1 + 2 * th2), torque_share * r.tau_max[1] / th3)


def move_to(config: RigConfig, t0: float, frm: float, to: float, joint: int) -> Segment:
    """Joint ``joint`` (0-based) from ``frm`` to ``to`` in ``experiments.move_s``: a raised-cosine
    velocity bump peaking at 2·|to − frm|/move_s, refused when that passes ``robot.qd_max`` (the
    rig's speed stop would end the trial)."""
    move_s = config.experiments.move_s
    span = to - frm
    peak, qd_max = 2 * abs(span) / move_s, config.robot.qd_max[joint]
    if peak > qd_max:
        raise ConfigError(f"experiments.move_s = {move_s:g} s: joint {joint + 1}'s move of "
                          f"{abs(span):.3g} rad would reach {peak:.3g} rad/s, above "
                          f"robot.qd_max = {qd_max:g} rad/s (the rig's speed stop would end "
                          f"the trial); lengthen experiments.move_s to at least "
                          f"{2 * abs(span) / qd_max:.2f} s")
    return Segment(t0, move_s, 0.0, 0.0, span)


def moves_to(config: RigConfig, q0: Vec2, pose: Vec2) -> tuple[JointReference, JointReference]:
    """Both joints' references of a move from ``q0`` to ``pose`` at trial time 0."""
    return (JointReference.build(q0[0], [move_to(config, 0.0, q0[0], pose[0], 0)]),
            JointReference.build(q0[1], [move_to(config, 0.0, q0[1], pose[1], 1)]))


def sweep_speeds(config: RigConfig, joint: int) -> list[float]:
    fs = config.experiments.friction_sweep
    v_lo = fs.v_min_factor * config.friction.vs[joint]
    v_hi = fs.v_max_fraction * config.robot.qd_max[joint]
    if v_lo >= v_hi:
        raise ConfigError(f"experiments.friction_sweep: lowest speed {v_lo:.3g} rad/s is not "
                          f"below the highest {v_hi:.3g} rad/s for joint {joint + 1}")
    return [v_lo * (v_hi / v_lo) ** (i / (fs.speeds - 1)) for i in range(fs.speeds)]


def friction_sweep_plan(config: RigConfig, q0: Vec2, joints: tuple[int, ...] = (0, 1)
                        ) -> SweepPlan:
    """The sweep: move to the pose, then for each joint its plateaus (±v at each speed)."""
    fs = config.experiments.friction_sweep
    delta = 2 * math.pi / config.encoder.cpr
    pose = fs.pose
    a_max = transition_accel(config)
    move_s, settle_s = config.experiments.move_s, config.experiments.settle_after_move_s
    segs = [[move_to(config, 0.0, q0[j], pose[j], j)] for j in (0, 1)]
    t = move_s + settle_s
    plateaus: list[Plateau] = []
    for j in joints:
        v_prev = 0.0
        for v in sweep_speeds(config, j):
            for signed in (v, -v):
                # a raised-cosine blend peaks at π/2·|Δv|/T: keep it within a_max
                blend = max(fs.settle_s, math.pi / 2 * abs(signed - v_prev) / a_max[j])
                segs[j].append(Segment(t, blend, v_prev, signed, 0.0))
                t += blend
                hold = max(fs.hold_s, fs.min_counts * delta / v)
                segs[j].append(Segment(t, hold, signed, signed, 0.0))
                plateaus.append(Plateau(j + 1, signed, t, t + hold))
                t += hold
                v_prev = signed
        blend = max(fs.settle_s, math.pi / 2 * abs(v_prev) / a_max[j])
        segs[j].append(Segment(t, blend, v_prev, 0.0, 0.0))
        t += blend + settle_s
        # return the joint to its pose before the next joint's sweep
        ref = JointReference.build(q0[j], segs[j])
        q_end, _ = ref.at(t)
        segs[j].append(move_to(config, t, q_end, pose[j], j))
        t += move_s + settle_s
    refs = (JointReference.build(q0[0], segs[0]), JointReference.build(q0[1], segs[1]))
    for j, ref in enumerate(refs):
        lo, hi = ref.extremes()
        if lo < config.robot.q_min[j] or hi > config.robot.q_max[j]:
            raise ConfigError(
                f"experiments.friction_sweep: joint {j + 1} would travel [{lo:.2f}, {hi:.2f}] "
                f"rad, outside its limits [{config.robot.q_min[j]}, {config.robot.q_max[j]}]; "
                "lower v_max_fraction or hold_s, or move the pose")
    return SweepPlan(refs, tuple(plateaus), t)


class Ramp(NamedTuple):
    joint: int  # 1-based
    t_start: float
    t_end: float
    peak_nm: float


@dataclass(frozen=True)
class PreslidingPlan:
    refs: tuple[JointReference, JointReference]
    ramps: tuple[Ramp, ...]
    ramp_s: float
    duration: float

    def record(self) -> dict[str, Any]:
        return {"ramps": [r._asdict() for r in self.ramps], "ramp_s": self.ramp_s}

    @functools.cached_property
    def table(self) -> NDArray[np.float64]:
        """The ramps as :func:`ramp_torque` takes them: a row per ramp (joint index, start,
        end, peak N·m)."""
        rows = [(r.joint - 1, r.t_start, r.t_end, r.peak_nm) for r in self.ramps]
        return np.array(rows, dtype=np.float64).reshape(len(rows), 4)


@kernel
def ramp_torque(table: NDArray[np.float64], ramp_s: float, t: float) -> tuple[int, float]:
    """(joint index, open-loop torque N·m) of the ramp active at t — triangles 0 → +P → 0 →
    −P → 0 of ``ramp_s`` each — or (−1, 0) between ramps. A table with a fifth column (the
    bristle experiment's :attr:`BristlePlan.table`) gives a sine P·sin 2πf(t − t_start) of
    f = that column's Hz instead, where it is positive."""
    for i in range(table.shape[0]):
        t_start, t_end = table[i, 1], table[i, 2]
        if t_start <= t < t_end:
            if table.shape[1] > 4 and table[i, 4] > 0:
                return int(table[i, 0]), table[i, 3] * math.sin(
                    2 * math.pi * table[i, 4] * (t - t_start))
            phase = ((t - t_start) / ramp_s) % 1.0
            tri = 4 * phase if phase < 0.25 else (2 - 4 * phase if phase < 0.75
                                                  else 4 * phase - 4)
            return int(table[i, 0]), table[i, 3] * tri
    return -1, 0.0


def presliding_plan(config: RigConfig, q0: Vec2) -> PreslidingPlan:
    ps = config.experiments.presliding
    pose = config.experiments.friction_sweep.pose
    refs = moves_to(config, q0, pose)
    t = config.experiments.move_s + config.experiments.settle_after_move_s
    ramps = []
    for j in range(2):
        t += ps.settle_s
        length = ps.cycles * ps.ramp_s
        ramps.append(Ramp(j + 1, t, t + length, ps.peak_fraction * config.friction.fs[j]))
        t += length
    return PreslidingPlan(refs, tuple(ramps), ps.ramp_s, t + ps.settle_s)


class BristleTarget(NamedTuple):
    """What the bristle experiment is designed from, for one joint (the identification result
    when the configuration carries one)."""

    fc: float  # Coulomb level, N·m
    sigma0: float  # bristle stiffness, N·m/rad
    sigma2: float  # viscous coefficient, N·m·s/rad
    inertia: float  # the joint's inertia H_jj at the pose, kg·m²

    @property
    def omega_n(self) -> float:
        """The bristle resonance √(σ0/J), rad/s."""
        return math.sqrt(self.sigma0 / self.inertia)

    @property
    def zeta_min(self) -> float:
        """The damping ratio with σ1 = 0: σ2 / (2√(σ0 J))."""
        return self.sigma2 / (2 * math.sqrt(self.sigma0 * self.inertia))


class BristleStep(NamedTuple):
    joint: int  # 1-based
    t_start: float  # s
    t_end: float  # s, a whole number of cycles after t_start
    peak_nm: float
    freq_hz: float


def bristle_pose(config: RigConfig) -> Vec2:
    """Where the bristle experiment holds the arm: joint 1 at the sweep's pose, joint 2 where
    the inertial coupling H12 = θ3 + θ2 cos q2 (eq. 1) vanishes, cos q2 = −θ3/θ2 (the sign of
    the sweep's q2), so each joint rings alone and none of its energy leaks into the held one
    (which, held by the PID far more softly than by its bristles at the other's resonance,
    would add its own damping to the one measured). From ``[robot]``: the calibrated arm when
    the configuration carries a plant file. Where θ3 ≥ θ2 no pose decouples the joints and the
    least coupled one, q2 = ±π, is taken."""
    r = config.robot
    sweep = config.experiments.friction_sweep.pose
    _, th2, th3 = base_parameters(arm_params_from_config(r))[:3]
    q2 = math.acos(max(-1.0, -th3 / th2)) if th2 > 0 else math.pi / 2
    q2 = math.copysign(q2, sweep[1]) if sweep[1] != 0 else q2
    if not r.q_min[1] < q2 < r.q_max[1]:
        raise ConfigError(f"bristle experiment: the decoupled pose q2 = {q2:.3f} rad lies "
                          f"outside joint 2's limits [{r.q_min[1]}, {r.q_max[1]}]")
    return (sweep[0], q2)


def bristle_targets(config: RigConfig) -> tuple[BristleTarget, BristleTarget]:
    """Each joint's target from the configuration: ``[friction]`` fc, sigma0, sigma2 and the
    ``[robot]`` inertia H_jj at :func:`bristle_pose` (eq. 1)."""
    pose = bristle_pose(config)
    h = inertia_matrix(arm_params_from_config(config.robot), (pose[0], pose[1]))
    f = config.friction
    return (BristleTarget(f.fc[0], f.sigma0[0], f.sigma2[0], float(h[0][0])),
            BristleTarget(f.fc[1], f.sigma0[1], f.sigma2[1], float(h[1][1])))


@dataclass(frozen=True)
class BristlePlan:
    refs: tuple[JointReference, JointReference]
    pose: Vec2
    steps: tuple[BristleStep, ...]
    targets: tuple[BristleTarget, BristleTarget]
    duration: float

    def record(self) -> dict[str, Any]:
        return {"pose": list(self.pose), "bristle_steps": [s._asdict() for s in self.steps],
                "bristle_targets": [t._asdict() for t in self.targets]}

    @functools.cached_property
    def table(self) -> NDArray[np.float64]:
        """The sines as :func:`ramp_torque` takes them: a row per step (joint index, start,
        end, peak N·m, frequency Hz)."""
        rows = [(s.joint - 1, s.t_start, s.t_end, s.peak_nm, s.freq_hz) for s in self.steps]
        return np.array(rows, dtype=np.float64).reshape(len(rows), 5)


def bristle_plan(config: RigConfig, q0: Vec2,
                 targets: tuple[BristleTarget, BristleTarget] | None = None) -> BristlePlan:
    """The bristle experiment: move to :func:`bristle_pose`, then per joint — the other held by
    the experiment PID — open-loop sines P·sin 2πft stepped through ``band``·ω_n, each a whole
    number of cycles (it starts and ends at zero torque), back to back; ``band``,
    ``deflection``, ``torque_fraction`` and the steps' counts and lengths are the keys of
    ``[experiments.bristle]`` (docs/configuration.md).

    Designed from ``targets`` (default :func:`bristle_targets` of ``config``): give the
    configuration the identification result — ``-c`` the ``[friction]`` fragment
    ``identify-friction`` writes, or the plant file ``calibrate-rig`` writes (its inertia, Fc,
    σ0 and σ2 from the sweep, the ramps and the servo trial) — and the sines sit on that rig's
    resonance √(σ0/J) with amplitudes from its Fc, not the nominal model's. A step at ω has
    the peak min(deflection·Fc·|1 − r² + 2jζ_min r|, torque_fraction·Fc), r = ω/ω_n: in the
    linear pre-sliding model J θ̈ + (σ1 + σ2) θ̇ + σ0 θ = τ (facts.md) that drives the bristles
    to ``deflection``·Fc/σ0 at most for any σ1 ≥ 0. Raises ConfigError when the resonance is
    too fast for the control rate, a peak would reach the torque limit (the joint
    itself moves only its bristle deflection about the pose, which lies within its limits)."""
    design = config.experiments.bristle
    if config.robot.plane != "horizontal":
        raise ConfigError("bristle experiment: the excited joint runs open loop, so it needs "
                          "robot.plane = \"horizontal\" (no gravity torque to hold)")
    targets = targets or bristle_targets(config)
    pose = bristle_pose(config)
    refs = moves_to(config, q0, pose)
    fs = config.rates.control_hz
    t = config.experiments.move_s + config.experiments.settle_after_move_s
    steps: list[BristleStep] = []
    lo, hi = design.band
    for j, tg in enumerate(targets):
        if not (tg.fc > 0 and tg.sigma0 > 0 and tg.sigma2 >= 0 and tg.inertia > 0):
            raise ConfigError(f"bristle experiment, joint {j + 1}: Fc, σ0 and J must be "
                              f"positive and σ2 non-negative, got {tg}")
        f_top = hi * tg.omega_n / (2 * math.pi)
        if f_top * design.min_cycle_ticks > fs:
            raise ConfigError(
                f"bristle experiment, joint {j + 1}: the resonance √(σ0/J) = "
                f"{tg.omega_n / (2 * math.pi):.3g} Hz needs sines up to {f_top:.3g} Hz, more "
                f"than rates.control_hz / experiments.bristle.min_cycle_ticks = "
                f"{fs:g}/{design.min_cycle_ticks} = {fs / design.min_cycle_ticks:.3g} Hz")
        t += design.settle_s
        for i in range(design.steps):
            r = lo + (hi - lo) * i / (design.steps - 1)
            f_hz = r * tg.omega_n / (2 * math.pi)
            gain = math.hypot(1 - r * r, 2 * tg.zeta_min * r)
            peak = min(design.deflection * tg.fc * gain, design.torque_fraction * tg.fc)
            if peak >= config.robot.tau_max[j]:
                raise ConfigError(f"bristle experiment, joint {j + 1}: a peak of {peak:.3g} "
                                  f"N·m reaches robot.tau_max = {config.robot.tau_max[j]}")
            n = max(design.cycles, math.ceil(design.min_step_s * f_hz))
            length = n / f_hz
            steps.append(BristleStep(j + 1, t, t + length, peak, f_hz))
            t += length
    return BristlePlan(refs, pose, tuple(steps), targets, t + design.settle_s)


class PidGains(NamedTuple):
    kp: Vec2
    ki: Vec2
    kv: Vec2
    i_limit: Vec2  # clamp of the integral term, N·m


@kernel
def pid_joint(kp: float, ki: float, kv: float, i_limit: float, dt: float, q_ref: float,
              qd_ref: float, q: float, qd: float, integral: float) -> tuple[float, float]:
    """One joint's PID on position with velocity damping toward the reference velocity (on
    the rig's qd), the integral clamped to ``i_limit`` N·m (anti-windup): (τ, new ∫e dt)."""
    e = q_ref - q
    if ki > 0:
        integral += e * dt
        lim = i_limit / ki
        integral = max(-lim, min(lim, integral))
    return kp * e + ki * integral + kv * (qd_ref - qd), integral
