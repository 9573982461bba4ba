"""Replay: re-run the controller on a log.

*Open loop* feeds the logged measurements to the controller tick by tick, exactly as the rig
received them — the encoder angles and the rig's ``qd`` as logged, each camera frame at the tick
it reached the controller, the encoder angle latched at its capture tick — and compares the
recomputed torques with the logged ones. It runs :func:`vsctl.control.sosm.step`, the kernel the
simulated rig runs, so a simulated trial is reproduced to rounding.

*Closed loop* re-simulates the trial on the simulated rig from the log's initial joint angles,
with the plant of the (possibly overridden) configuration.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from vsctl import progress
from vsctl.analysis.torque_terms import TermCollector, TorqueTerms
from vsctl.analysis.tracking import TrackingSummary, tracking_summary
from vsctl.config.load import config_to_table, load_config, merge, read_toml
from vsctl.config.schema import CONTROLLER_KINDS, RigConfig
from vsctl.control import sosm
from vsctl.errors import ConfigError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog, read_log
from vsctl.logio.writer import LogWriter, TrialMetadata, sample_message, seconds_to_ns
from vsctl.models.camera import capture_tick
from vsctl.models.sensors import dac_code, dac_params_from_config, dac_torque, saturate
from vsctl.outputs import atomic_output
from vsctl.samples import ControllerStateSample, TorqueSample
from vsctl.sim.trial import simulate_to_file

if TYPE_CHECKING:
    from vsctl.live.server import LiveView

Array = NDArray[np.float64]

# what replay reads of a log (the logged controller state and truth are not needed)
REPLAY_TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_EVENTS)


def replay_config(log: TrialLog, config_files: Sequence[Path] = (),
                  overrides: Sequence[str] = ()) -> RigConfig:
    """The log's configuration, with ``-c`` files and ``--set`` overrides applied on top."""
    table = log.rig_config_table
    kind = table.get("controller", {}).get("kind") if isinstance(table.get("controller"),
                                                                  dict) else None
    if kind is not None and kind not in CONTROLLER_KINDS:
        raise LogError(f"{log.path}: controller kind {kind!r} is not implemented by vsctl "
                       f"(it implements {', '.join(CONTROLLER_KINDS)})")
    try:
        return load_config(config_files, overrides, base=table)
    except ConfigError as err:
        if config_files or overrides:
            raise
        raise LogError(f"{log.path}: the log's rig_config is not a complete vsctl "
                       f"configuration ({err})") from None


@dataclass(frozen=True)
class Divergence:
    tick: int
    t: float
    tau_logged: tuple[float, float]
    tau_replayed: tuple[float, float]
    state: dict[str, Any]  # the replayed controller output at that tick


@dataclass(frozen=True)
class OpenLoopResult:
    ticks: int
    tau_max_abs_error: tuple[float, float]
    tau_rms_error: tuple[float, float]
    demand_max_abs_error: tuple[float, float]
    tolerance: float
    divergence: Divergence | None
    wall_s: float
    terms: TorqueTerms

    def as_dict(self) -> dict[str, Any]:
        return {"mode": "open-loop", "ticks": self.ticks,
                "tau_max_abs_error": list(self.tau_max_abs_error),
                "tau_rms_error": list(self.tau_rms_error),
                "tau_demand_max_abs_error": list(self.demand_max_abs_error),
                "tolerance": self.tolerance,
                "first_divergence_tick": self.divergence.tick if self.divergence else None,
                "divergence": None if self.divergence is None else {
                    "t": self.divergence.t, "tau_logged": list(self.divergence.tau_logged),
                    "tau_replayed": list(self.divergence.tau_replayed),
                    "controller_state": self.divergence.state},
                "torque_terms": self.terms.as_dict(),
                "wall_s": self.wall_s}


@dataclass(frozen=True)
class _Inputs:
    tick: NDArray[np.int64]
    t: Array
    q: Array
    qd: Array
    frames: dict[int, tuple[tuple[float, float], bool, float]]  # arrival tick → last frame


def _inputs(log: TrialLog) -> _Inputs:
    if log.experiment != "visual-servo":
        raise LogError(f"{log.path}: replay re-runs the visual-servo controller; this log's "
                       f"experiment is {log.experiment!r}")
    enc = log.channel(S.TOPIC_ENCODER, "replay")
    cam = log.channel(S.TOPIC_CAMERA, "replay (the controller's image feedback)")
    tick = np.asarray(enc["tick"], dtype=np.int64)
    if len(tick) == 0 or tick[0] != 0 or np.any(np.diff(tick) != 1):
        raise LogError(f"{log.path}: /rig/encoder is not a gap-free record from tick 0; "
                       "replay needs every tick")
    q = np.asarray(enc["q"], dtype=np.float64)
    qd = np.asarray(enc["qd"], dtype=np.float64)
    if not (np.isfinite(q).all() and np.isfinite(qd).all()):
        raise LogError(f"{log.path}: /rig/encoder holds NaN samples; replay needs finite "
                       "measurements")
    frames: dict[int, tuple[tuple[float, float], bool, float]] = {}
    for m in cam.messages:
        xs = m["xs"]
        frames[int(m["tick"])] = ((float(xs[0]), float(xs[1])), bool(m["valid"]),
                                  float(m["t"]))
    return _Inputs(tick, np.asarray(enc["t"], dtype=np.float64), q, qd, frames)


def _replayed(config: RigConfig, inp: _Inputs) -> Iterator[tuple[int, sosm.ControllerOutput,
                                                                 tuple[float, float],
                                                                 tuple[int, int]]]:
    """Run the controller over the logged inputs: (tick, output, tau sent, DAC codes)."""
    params = sosm.controller_params(config)
    state = sosm.initial_state(params)
    dac = dac_params_from_config(config)
    tau_max = config.robot.tau_max
    fs = config.rates.control_hz
    q_rows = inp.q.tolist()
    qd_rows = inp.qd.tolist()
    t_rows = inp.t.tolist()
    frames = inp.frames
    for k in range(len(q_rows)):
        q = (q_rows[k][0], q_rows[k][1])
        frame_in = None
        got = frames.get(k)
        if got is not None:
            xs, valid, t_cap = got
            k_cap = min(max(capture_tick(t_cap, fs), 0), k)
            frame_in = sosm.FrameInput(xs, valid, t_cap, (q_rows[k_cap][0], q_rows[k_cap][1]))
        out, state = sosm.step(params, state, t_rows[k], q, (qd_rows[k][0], qd_rows[k][1]),
                               frame_in)
        codes = (dac_code(dac, 0, saturate(out.tau[0], tau_max[0])),
                 dac_code(dac, 1, saturate(out.tau[1], tau_max[1])))
        yield k, out, (dac_torque(dac, 0, codes[0]), dac_torque(dac, 1, codes[1])), codes


def open_loop(log: TrialLog, config: RigConfig, *, tolerance: float = 1e-6,
              output: Path | None = None, force: bool = False, live: LiveView | None = None,
              speed: float | None = 1.0) -> OpenLoopResult:
    """Replay a log open loop and compare with its logged torques; ``output`` writes the
    replayed trial, ``live`` then streams it there at ``speed`` × real time."""
    start = time.perf_counter()
    inp = _inputs(log)
    torque = log.channel(S.TOPIC_TORQUE, "replay (the torques to compare with)")
    if len(torque) != len(inp.tick):
        raise LogError(f"{log.path}: /rig/torque has {len(torque)} samples for "
                       f"{len(inp.tick)} encoder samples")
    logged_tau = np.asarray(torque["tau"], dtype=np.float64)
    logged_demand = np.asarray(torque["tau_demand"], dtype=np.float64)
    n = len(inp.tick)
    tau = np.empty((n, 2))
    demand = np.empty((n, 2))
    samples: list[TorqueSample] = []  # kept for -o only
    outputs: list[sosm.ControllerOutput] = []
    keep_outputs = output is not None or live is not None
    divergence: Divergence | None = None
    collector = TermCollector(n)
    replayed = progress.tracked(_replayed(config, inp), "replaying", len(inp.q), "tick",
                                every=500)
    for k, out, sent, codes in replayed:
        collector.add(k, out)
        tau[k] = sent
        demand[k] = out.tau
        if keep_outputs:
            outputs.append(out)
            samples.append(TorqueSample(k, float(inp.t[k]), sent, out.tau, codes))
        if divergence is None and (abs(sent[0] - logged_tau[k, 0]) > tolerance
                                   or abs(sent[1] - logged_tau[k, 1]) > tolerance):
            divergence = Divergence(k, float(inp.t[k]), (float(logged_tau[k, 0]),
                                                         float(logged_tau[k, 1])),
                                    sent, _output_dict(out))
    err = tau - logged_tau
    derr = demand - logged_demand
    if output is not None:
        _write_replayed(log, config, output, force, outputs, samples)
    if live is not None:
        _stream_replayed(log, live, speed, outputs, samples)
    return OpenLoopResult(
        n, _pair(np.max(np.abs(err), axis=0)), _pair(np.sqrt(np.mean(err**2, axis=0))),
        _pair(np.max(np.abs(derr), axis=0)), tolerance, divergence, time.perf_counter() - start,
        collector.result(inp.t, logged_demand))


def torque_terms(log: TrialLog, config: RigConfig | None = None) -> TorqueTerms:
    """Each torque term of a visual-servo log, from an open-loop replay with the log's own
    configuration (or ``config``)."""
    return open_loop(log, replay_config(log) if config is None else config).terms


def _pair(a: Array) -> tuple[float, float]:
    return (float(a[0]), float(a[1]))


def _output_dict(out: sosm.ControllerOutput) -> dict[str, Any]:
    d = out._asdict()
    d["terms"] = {k: list(v) for k, v in out.terms._asdict().items()}
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def _write_replayed(log: TrialLog, config: RigConfig, output: Path, force: bool,
                    outputs: list[sosm.ControllerOutput], torques: list[TorqueSample]) -> None:
    """A vsctl-log/1 file: the log's measurements, with the replayed torque and state."""
    params = dict(log.experiment_params)
    params["replay"] = {"of": str(log.path), "mode": "open-loop"}
    meta = TrialMetadata(log.experiment, log.source, log.metadata.get("rig_id", ""),
                         config_to_table(config), params, started_at_ns=log.t0_ns)
    copied = _copied_topics(log)
    with atomic_output(output, force) as tmp, open(tmp, "wb") as stream:
        writer = LogWriter(stream, meta, topics=(*copied, S.TOPIC_TORQUE, S.TOPIC_STATE))
        for t, topic, obj in _replayed_rows(log, outputs, torques):
            writer.write_message(topic, t, obj)
        writer.finish()


def _copied_topics(log: TrialLog) -> list[str]:
    """The measurement channels a replayed trial keeps from its log."""
    return [t for t in (S.TOPIC_ENCODER, S.TOPIC_CAMERA, S.TOPIC_EVENTS) if log.has(t)]


def _replayed_rows(log: TrialLog, outputs: list[sosm.ControllerOutput],
                   torques: list[TorqueSample]) -> list[tuple[float, str, dict[str, Any]]]:
    """The replayed trial's messages in time order: the log's measurements, the replayed
    torque and controller state."""
    rows: list[tuple[float, str, dict[str, Any]]] = []
    for topic in _copied_topics(log):
        rows.extend((float(m["t"]), topic, m) for m in log.channels[topic].messages)
    for out, torque in zip(outputs, torques, strict=True):
        rows.append((torque.t, S.TOPIC_TORQUE, _sample_obj(torque)))
        rows.append((torque.t, S.TOPIC_STATE,
                     _sample_obj(sosm.state_sample(out, torque.tick, torque.t))))
    rows.sort(key=lambda r: r[0])
    return rows


def _stream_replayed(log: TrialLog, live: LiveView, speed: float | None,
                     outputs: list[sosm.ControllerOutput], torques: list[TorqueSample]) -> None:
    """Serve the replayed trial live, at the log's own times, paced at ``speed``."""
    from vsctl.live.server import Pacer

    rows = _replayed_rows(log, outputs, torques)
    pacer = Pacer(speed)
    for t, topic, obj in progress.tracked(rows, "streaming the replay", len(rows), "message",
                                          every=1000):
        pacer.wait(t)
        live.publish(topic, log.t0_ns + seconds_to_ns(t), obj)


def _sample_obj(sample: TorqueSample | ControllerStateSample) -> dict[str, Any]:
    return sample_message(sample)[2]


@dataclass(frozen=True)
class ClosedLoopResult:
    output: Path
    original: TrackingSummary
    replayed: TrackingSummary
    wall_s: float

    def as_dict(self) -> dict[str, Any]:
        return {"mode": "closed-loop", "output": str(self.output),
                "original": self.original.as_dict(), "replayed": self.replayed.as_dict(),
                "wall_s": self.wall_s}


def closed_loop(log: TrialLog, config_files: Sequence[Path], overrides: Sequence[str],
                friction: Path | None, output: Path, *, force: bool = False,
                live: LiveView | None = None, speed: float | None = 1.0) -> ClosedLoopResult:
    """Re-simulate the trial from its initial joint angles on the simulated plant."""
    start = time.perf_counter()
    inp = _inputs(log)
    base = log.rig_config_table
    if friction is not None:
        fragment = read_toml(friction)
        if set(fragment) - {"friction"}:
            raise ConfigError(f"{friction}: a friction file holds only a [friction] table "
                              f"(found {', '.join(sorted(set(fragment) - {'friction'}))})")
        base = merge(base, fragment)
    q0 = [float(inp.q[0, 0]), float(inp.q[0, 1])]
    config = load_config(config_files, [*overrides, f"sim.q0={q0}"], base=base)
    duration = len(inp.tick) / config.rates.control_hz
    simulate_to_file(config, output, duration_s=duration, force=force, live=live, speed=speed)
    original = tracking_summary(log)
    replayed = tracking_summary(read_log(output))
    return ClosedLoopResult(output, original, replayed, time.perf_counter() - start)
