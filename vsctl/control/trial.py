"""What runs in the torque loop for each experiment: one object per trial holding the
parameters of the kernels the compiled trial loop runs (:mod:`vsctl.sim.loop`: the visual
servo of :mod:`vsctl.control.sosm`, or a joint PID on the references and ramps of
:mod:`vsctl.control.experiments`) and raising the experiment's events."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.config.fields import section_to_dict
from vsctl.config.schema import RigConfig
from vsctl.control import experiments as ex
from vsctl.control import sosm
from vsctl.errors import ConfigError
from vsctl.models.sensors import counts_to_angle, encoder_counts
from vsctl.samples import Event

Vec2 = tuple[float, float]

EXPERIMENTS = ("visual-servo", "friction-sweep", "presliding", "bristle", "pd-hold")


def measured_start(config: RigConfig) -> Vec2:
    """The encoder angle the simulated rig reads at tick 0 (its true start, quantised)."""
    cpr = config.encoder.cpr
    return (counts_to_angle(encoder_counts(config.sim.q0[0], cpr), cpr),
            counts_to_angle(encoder_counts(config.sim.q0[1], cpr), cpr))


CONTROL_SOSM, CONTROL_PID, CONTROL_PRESLIDING = 0, 1, 2  # what the trial loop runs
NO_TABLE = np.zeros((0, 6))


class JointTables(NamedTuple):
    """A joint-space experiment as the compiled trial loop takes it."""

    refs: tuple[NDArray[np.float64], NDArray[np.float64]]  # JointReference.table per joint
    q0: Vec2  # each reference's start
    gains: ex.PidGains
    ramps: NDArray[np.float64]  # PreslidingPlan.table (0 rows: no ramps)
    ramp_s: float


class TrialController:
    """Base: what the torque loop runs (``control``: the visual servo's kernel, or a joint PID
    on :meth:`tables`) and the events it raises; the duration and the record are its
    experiment plan's (:mod:`vsctl.control.experiments`) unless it says otherwise."""

    experiment = ""
    publishes_state = False
    control = CONTROL_PID
    plan: Any = None

    def __init__(self, config: RigConfig) -> None:
        self.config = config

    @property
    def duration(self) -> float:
        return float(self.plan.duration)

    def params_record(self) -> dict[str, Any]:
        return dict(self.plan.record())

    def tables(self) -> JointTables:
        raise NotImplementedError

    def events(self, t: NDArray[np.float64], ramp_joint: NDArray[np.int64]
               ) -> list[tuple[int, Event]]:
        """The experiment's events in a block of ticks at times t, as (row, event); called on
        consecutive blocks in order."""
        return []


class VisualServo(TrialController):
    experiment = "visual-servo"
    publishes_state = True
    control = CONTROL_SOSM

    def __init__(self, config: RigConfig) -> None:
        super().__init__(config)
        self.params = sosm.controller_params(config)

    @property
    def duration(self) -> float:
        return self.config.trajectory.duration_s

    def params_record(self) -> dict[str, Any]:
        trajectory = section_to_dict(self.config.trajectory)
        del trajectory["duration_s"]  # the trial's own, beside it
        return {"trajectory": trajectory, "controller": self.config.controller.kind}

    def tables(self) -> JointTables:
        zero = ex.PidGains((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
        return JointTables((NO_TABLE, NO_TABLE), (0.0, 0.0), zero, np.zeros((0, 4)), 1.0)


def _pid_gains(config: RigConfig) -> ex.PidGains:
    fs = config.experiments.friction_sweep
    share = config.experiments.integral_limit_share
    limit = (share * config.robot.tau_max[0], share * config.robot.tau_max[1])
    return ex.PidGains(fs.kp, fs.ki, fs.kv, limit)


def _ref_tables(refs: tuple[ex.JointReference, ex.JointReference], gains: ex.PidGains,
                ramps: NDArray[np.float64] | None = None, ramp_s: float = 1.0) -> JointTables:
    return JointTables((refs[0].table, refs[1].table), (refs[0].q_start, refs[1].q_start),
                       gains, np.zeros((0, 4)) if ramps is None else ramps, ramp_s)


class FrictionSweep(TrialController):
    experiment = "friction-sweep"

    def __init__(self, config: RigConfig, q0: Vec2) -> None:
        super().__init__(config)
        self.plan = ex.friction_sweep_plan(config, q0)
        self._next = 0

    def params_record(self) -> dict[str, Any]:
        return {**self.plan.record(), "pose": list(self.config.experiments.friction_sweep.pose)}

    def tables(self) -> JointTables:
        return _ref_tables(self.plan.refs, _pid_gains(self.config))

    def events(self, t: NDArray[np.float64], ramp_joint: NDArray[np.int64]
               ) -> list[tuple[int, Event]]:
        """A plateau-start event at the first tick of each plateau's steady part."""
        out = []
        plateaus = self.plan.plateaus
        reached = t + 1e-12
        while self._next < len(plateaus):
            p = plateaus[self._next]
            row = int(np.searchsorted(reached, p.t_start, side="left"))
            if row == len(t):
                break
            out.append((row, Event(float(t[row]), "info", "plateau-start",
                                   f"joint {p.joint} plateau at {p.velocity:+.4g} rad/s",
                                   {"index": self._next, **p._asdict()})))
            self._next += 1
        return out


class _TorqueRows(TrialController):
    """Open-loop torque rows on the presliding experiment's path (the rows of ``plan.table``,
    each rising over ``rise_s``), the joint PID holding the other joint, and a ``start_code``
    event where a joint's rows begin."""

    control = CONTROL_PRESLIDING
    start_code = ""
    start_what = ""

    def __init__(self, config: RigConfig, plan: ex.PreslidingPlan | ex.BristlePlan,
                 rise_s: float) -> None:
        super().__init__(config)
        self.plan = plan
        self._rise_s = rise_s
        self._active = -1

    def tables(self) -> JointTables:
        return _ref_tables(self.plan.refs, _pid_gains(self.config), self.plan.table,
                           self._rise_s)

    def events(self, t: NDArray[np.float64], ramp_joint: NDArray[np.int64]
               ) -> list[tuple[int, Event]]:
        """Events ``start_code`` at the rows where the open-loop joint (``ramp_joint``, -1 for
        none) changes to a joint, from the joint active at the end of the last block."""
        prev = np.concatenate(([self._active], ramp_joint[:-1]))
        rows = np.nonzero((ramp_joint != prev) & (ramp_joint >= 0))[0]
        if len(ramp_joint):
            self._active = int(ramp_joint[-1])
        return [(int(i), Event(float(t[i]), "info", self.start_code,
                               f"joint {int(ramp_joint[i]) + 1} {self.start_what}",
                               {"joint": int(ramp_joint[i]) + 1})) for i in rows]


class PreslidingRamps(_TorqueRows):
    """The pre-sliding torque ramps (:func:`.experiments.presliding_plan`); a ramp-start event
    where a joint's ramps begin."""

    experiment = "presliding"
    start_code, start_what = "ramp-start", "torque ramps"

    def __init__(self, config: RigConfig, q0: Vec2) -> None:
        plan = ex.presliding_plan(config, q0)
        super().__init__(config, plan, plan.ramp_s)


class BristleSines(_TorqueRows):
    """The bristle experiment (:func:`.experiments.bristle_plan`): its sines run through the
    presliding experiment's open-loop torque path (sine rows of the same table); a
    bristle-start event where a joint's sines begin."""

    experiment = "bristle"
    start_code, start_what = "bristle-start", "bristle sines"

    def __init__(self, config: RigConfig, q0: Vec2) -> None:
        super().__init__(config, ex.bristle_plan(config, q0), 1.0)


class PdHold(TrialController):
    experiment = "pd-hold"

    def __init__(self, config: RigConfig, q0: Vec2) -> None:
        super().__init__(config)
        self.refs = ex.moves_to(config, q0, config.experiments.pd_hold.pose)
        c = config.controller
        self.gains = ex.PidGains(c.pd_kp, (0.0, 0.0), c.pd_kv, (0.0, 0.0))

    @property
    def duration(self) -> float:
        return self.config.experiments.pd_hold.duration_s

    def params_record(self) -> dict[str, Any]:
        return {"pose": list(self.config.experiments.pd_hold.pose)}

    def tables(self) -> JointTables:
        return _ref_tables(self.refs, self.gains)


def make_controller(config: RigConfig, experiment: str, q0: Vec2 | None = None
                    ) -> TrialController:
    """The controller of an experiment; ``q0`` is the measured start (default: the simulated
    rig's)."""
    if experiment == "visual-servo":
        return VisualServo(config)
    joint_space = {c.experiment: c for c in (FrictionSweep, PreslidingRamps, BristleSines, PdHold)}
    if experiment not in joint_space:
        raise ConfigError(f"experiment {experiment!r}: expected one of {', '.join(EXPERIMENTS)}")
    return joint_space[experiment](config, measured_start(config) if q0 is None else q0)
