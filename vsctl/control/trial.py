"""What runs in the torque loop for each experiment: one object per trial holding the pure
kernels' parameters and state (:mod:`vsctl.control.sosm`, :mod:`vsctl.control.experiments`)."""

from __future__ import annotations

from typing import Any

from vsctl.config.schema import RigConfig
from vsctl.control import experiments as ex
from vsctl.control import sosm
from vsctl.errors import ConfigError
from vsctl.models.sensors import counts_to_angle, encoder_counts
from vsctl.samples import ControllerStateSample, Event

Vec2 = tuple[float, float]

EXPERIMENTS = ("visual-servo", "friction-sweep", "presliding", "pd-hold")


def measured_start(config: RigConfig) -> Vec2:
    """The encoder angle the simulated rig reads at tick 0 (its true start, quantised)."""
    cpr = config.encoder.cpr
    return (counts_to_angle(encoder_counts(config.sim.q0[0], cpr), cpr),
            counts_to_angle(encoder_counts(config.sim.q0[1], cpr), cpr))


class TrialController:
    """Base: ``step`` returns (torque demand, controller-state sample or None, events)."""

    experiment = ""
    publishes_state = False

    def __init__(self, config: RigConfig) -> None:
        self.config = config
        self.dt = 1.0 / config.rates.control_hz

    @property
    def duration(self) -> float:
        raise NotImplementedError

    def params_record(self) -> dict[str, Any]:
        raise NotImplementedError

    def step(self, k: int, t: float, q: Vec2, qd: Vec2, frame: sosm.FrameInput | None
             ) -> tuple[Vec2, ControllerStateSample | None, list[Event]]:
        raise NotImplementedError


class VisualServo(TrialController):
    experiment = "visual-servo"
    publishes_state = True

    def __init__(self, config: RigConfig) -> None:
        super().__init__(config)
        self.params = sosm.controller_params(config)
        self.state = sosm.initial_state(self.params)

    @property
    def duration(self) -> float:
        return self.config.trajectory.duration_s

    def params_record(self) -> dict[str, Any]:
        t = self.config.trajectory
        return {"trajectory": {"kind": t.kind, "center": list(t.center), "radius": t.radius,
                               "omega": t.omega, "pd_init_s": t.pd_init_s},
                "controller": self.config.controller.kind}

    def step(self, k: int, t: float, q: Vec2, qd: Vec2, frame: sosm.FrameInput | None
             ) -> tuple[Vec2, ControllerStateSample | None, list[Event]]:
        out, self.state = sosm.step(self.params, self.state, t, q, qd, frame)
        return out.tau, sosm.state_sample(out, k, t), []


def _pid_gains(config: RigConfig) -> ex.PidGains:
    fs = config.experiments.friction_sweep
    share = config.experiments.integral_limit_share
    limit = (share * config.robot.tau_max[0], share * config.robot.tau_max[1])
    return ex.PidGains(fs.kp, fs.ki, fs.kv, limit)


class FrictionSweep(TrialController):
    experiment = "friction-sweep"

    def __init__(self, config: RigConfig, q0: Vec2) -> None:
        super().__init__(config)
        self.plan = ex.friction_sweep_plan(config, q0)
        self.gains = _pid_gains(config)
        self.state = ex.PidState((0.0, 0.0))
        self._next = 0

    @property
    def duration(self) -> float:
        return self.plan.duration

    def params_record(self) -> dict[str, Any]:
        return {**self.plan.record(), "pose": list(self.config.experiments.friction_sweep.pose)}

    def step(self, k: int, t: float, q: Vec2, qd: Vec2, frame: sosm.FrameInput | None
             ) -> tuple[Vec2, ControllerStateSample | None, list[Event]]:
        r1, r2 = self.plan.refs[0].at(t), self.plan.refs[1].at(t)
        tau, self.state = ex.pid_step(self.gains, self.state, self.dt, (r1[0], r2[0]),
                                      (r1[1], r2[1]), q, qd)
        events = []
        plateaus = self.plan.plateaus
        while self._next < len(plateaus) and plateaus[self._next].t_start <= t + 1e-12:
            p = plateaus[self._next]
            events.append(Event(t, "info", "plateau-start", f"joint {p.joint} plateau at "
                                f"{p.velocity:+.4g} rad/s", {"index": self._next,
                                                             **p._asdict()}))
            self._next += 1
        return tau, None, events


class PreslidingRamps(TrialController):
    experiment = "presliding"

    def __init__(self, config: RigConfig, q0: Vec2) -> None:
        super().__init__(config)
        self.plan = ex.presliding_plan(config, q0)
        self.gains = _pid_gains(config)
        self.state = ex.PidState((0.0, 0.0))
        self._active: int | None = None

    @property
    def duration(self) -> float:
        return self.plan.duration

    def params_record(self) -> dict[str, Any]:
        return self.plan.record()

    def step(self, k: int, t: float, q: Vec2, qd: Vec2, frame: sosm.FrameInput | None
             ) -> tuple[Vec2, ControllerStateSample | None, list[Event]]:
        r1, r2 = self.plan.refs[0].at(t), self.plan.refs[1].at(t)
        ramp = self.plan.torque(t)
        active = (True, True) if ramp is None else (ramp[0] != 0, ramp[0] != 1)
        tau, self.state = ex.pid_step(self.gains, self.state, self.dt, (r1[0], r2[0]),
                                      (r1[1], r2[1]), q, qd, active)
        events = []
        joint = None if ramp is None else ramp[0]
        if joint != self._active and joint is not None:
            events.append(Event(t, "info", "ramp-start", f"joint {joint + 1} torque ramps",
                                {"joint": joint + 1}))
        self._active = joint
        if ramp is not None:
            tau = (ramp[1], tau[1]) if ramp[0] == 0 else (tau[0], ramp[1])
        return tau, None, events


class PdHold(TrialController):
    experiment = "pd-hold"

    def __init__(self, config: RigConfig, q0: Vec2) -> None:
        super().__init__(config)
        pose = config.experiments.pd_hold.pose
        self.refs = tuple(ex.JointReference.build(q0[j], [ex.move_to(config, 0.0, q0[j],
                                                                      pose[j])])
                          for j in range(2))
        c = config.controller
        self.gains = ex.PidGains(c.pd_kp, (0.0, 0.0), c.pd_kv, (0.0, 0.0))
        self.state = ex.PidState((0.0, 0.0))

    @property
    def duration(self) -> float:
        return self.config.experiments.pd_hold.duration_s

    def params_record(self) -> dict[str, Any]:
        return {"pose": list(self.config.experiments.pd_hold.pose)}

    def step(self, k: int, t: float, q: Vec2, qd: Vec2, frame: sosm.FrameInput | None
             ) -> tuple[Vec2, ControllerStateSample | None, list[Event]]:
        r1, r2 = self.refs[0].at(t), self.refs[1].at(t)
        tau, self.state = ex.pid_step(self.gains, self.state, self.dt, (r1[0], r2[0]),
                                      (r1[1], r2[1]), q, qd)
        return tau, None, []


def make_controller(config: RigConfig, experiment: str, q0: Vec2 | None = None
                    ) -> TrialController:
    """The controller of an experiment; ``q0`` is the measured start (default: the simulated
    rig's)."""
    start = measured_start(config) if q0 is None else q0
    if experiment == "visual-servo":
        return VisualServo(config)
    if experiment == "friction-sweep":
        return FrictionSweep(config, start)
    if experiment == "presliding":
        return PreslidingRamps(config, start)
    if experiment == "pd-hold":
        return PdHold(config, start)
    raise ConfigError(f"experiment {experiment!r}: expected one of {', '.join(EXPERIMENTS)}")
