"""Replay: re-run the controller on a log.

*Open loop* feeds the logged measurements to the controller tick by tick, exactly as the rig
received them — the encoder angles and the rig's ``qd`` as logged, each camera frame at the tick
it reached the controller, the encoder angle latched at its capture tick — and compares the
recomputed torques with the logged ones. It runs :func:`vsctl.sim.loop.replay_block`, the
controller kernel :func:`vsctl.control.K.tick` in a compiled loop — the kernel the simulated
rig runs — so a simulated trial is reproduced to the last bit.

*Closed loop* re-simulates the trial on the simulated rig from the log's initial joint angles:
the log's firmware (its configuration, with the user's what-ifs) on the log's nominal plant or
on a plant file (:mod:`vsctl.config.plant`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from vsctl import progress
from vsctl.analysis.torque_terms import TorqueTerms
from vsctl.analysis.tracking import TrackingSummary, tracking_summary
from vsctl.config.load import config_to_table, load_config, read_toml
from vsctl.config.plant import PlantSource, Rig, build_rig
from vsctl.config.schema import CONTROLLER_KINDS, RigConfig
from vsctl.control import sosm
from vsctl.control import sosm_kernel as K
from vsctl.errors import ConfigError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.logio.writer import LogWriter, TrialMetadata, sample_message, seconds_to_ns
from vsctl.models.sensors import dac_params_from_config
from vsctl.outputs import atomic_output
from vsctl.samples import ControllerStateSample, TorqueSample
from vsctl.sim import loop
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


@dataclass(frozen=True)
class _Replayed:
    """The controller's outputs over a log (one row a tick, slots ``sosm.O_*``), the torque
    sent after saturation and the DAC, and the DAC codes."""

    out: Array
    n_theta: int
    tau: Array
    codes: NDArray[np.int64]

    def output(self, k: int) -> sosm.ControllerOutput:
        return sosm.output_from_vector(self.out[k], self.n_theta)


def _replayed(config: RigConfig, inp: _Inputs) -> _Replayed:
    """Run the controller over the logged inputs (the compiled :func:`loop.replay_block`)."""
    params = sosm.controller_params(config)
    dac = dac_params_from_config(config)
    n = len(inp.t)
    frame = np.zeros(n, dtype=np.bool_)
    xs = np.zeros((n, 2))
    valid = np.zeros(n, dtype=np.bool_)
    t_cap = np.zeros(n)
    for k, (pos, ok, t) in inp.frames.items():
        if 0 <= k < n:
            frame[k], xs[k], valid[k], t_cap[k] = True, pos, ok, t
    out = np.zeros((n, K.O_SIZE))
    tau = np.zeros((n, 2))
    codes = np.zeros((n, 2), dtype=np.int64)
    loop.replay_block(sosm.controller_vector(params),
                      sosm.state_vector(sosm.initial_state(params)),
                      np.zeros((2, K.MAX_THETA)), float(config.rates.control_hz),
                      np.array([dac.lsb_v, dac.code_min, dac.code_max, *dac.volts_per_nm,
                                *config.robot.tau_max], dtype=np.float64),
                      np.ascontiguousarray(inp.t, dtype=np.float64),
                      np.ascontiguousarray(inp.q, dtype=np.float64),
                      np.ascontiguousarray(inp.qd, dtype=np.float64), frame, xs, valid, t_cap,
                      out, tau, codes)
    return _Replayed(out, len(params.gamma), tau, codes)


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
    rep = _replayed(config, inp)
    tau = rep.tau
    demand = rep.out[:, K.O_TAU:K.O_TAU + 2]
    err = tau - logged_tau
    derr = demand - logged_demand
    divergence: Divergence | None = None
    off = np.nonzero(np.any(np.abs(err) > tolerance, axis=1))[0]
    if len(off):
        k = int(off[0])
        divergence = Divergence(k, float(inp.t[k]), (float(logged_tau[k, 0]),
                                                     float(logged_tau[k, 1])),
                                (float(tau[k, 0]), float(tau[k, 1])),
                                _output_dict(rep.output(k)))
    if output is not None:
        _write_replayed(log, config, output, force, inp, rep)
    if live is not None:
        _stream_replayed(log, live, speed, inp, rep)
    terms = TorqueTerms(np.asarray(inp.t, dtype=np.float64),
                        rep.out[:, K.O_MODE] == 1.0,
                        {name: rep.out[:, slot:slot + 2].copy()
                         for name, slot in zip(sosm.TERM_NAMES, sosm.TERM_SLOTS, strict=True)},
                        demand.copy(), logged_demand)
    return OpenLoopResult(
        n, _pair(np.max(np.abs(err), axis=0)), _pair(np.sqrt(np.mean(err**2, axis=0))),
        _pair(np.max(np.abs(derr), axis=0)), tolerance, divergence, time.perf_counter() - start,
        terms)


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
                    inp: _Inputs, rep: _Replayed) -> None:
    """A vsctl-log/1 file: the log's measurements, with the replayed torque and state."""
    params = dict(log.experiment_params)
    params["replay"] = {"of": str(log.path), "mode": "open-loop"}
    meta = TrialMetadata(log.experiment, log.source, log.metadata.get("rig_id", ""),
                         config_to_table(config), params, started_at_ns=log.t0_ns)
    copied = _copied_topics(log)
    with atomic_output(output, force) as tmp, open(tmp, "wb") as stream:
        writer = LogWriter(stream, meta, topics=(*copied, S.TOPIC_TORQUE, S.TOPIC_STATE))
        for t, topic, obj in _replayed_rows(log, inp, rep):
            writer.write_message(topic, t, obj)
        writer.finish()


def _copied_topics(log: TrialLog) -> list[str]:
    """The measurement channels a replayed trial keeps from its log."""
    return [t for t in (S.TOPIC_ENCODER, S.TOPIC_CAMERA, S.TOPIC_EVENTS) if log.has(t)]


def _replayed_rows(log: TrialLog, inp: _Inputs, rep: _Replayed
                   ) -> list[tuple[float, str, dict[str, Any]]]:
    """The replayed trial's messages in time order: the log's measurements, the replayed
    torque and controller state."""
    rows: list[tuple[float, str, dict[str, Any]]] = []
    for topic in _copied_topics(log):
        rows.extend((float(m["t"]), topic, m) for m in log.channels[topic].messages)
    t_rows = inp.t.tolist()
    out_rows = rep.out.tolist()
    tau_rows = rep.tau.tolist()
    code_rows = rep.codes.tolist()
    for k, t in enumerate(t_rows):
        o = out_rows[k]
        demand = (o[K.O_TAU], o[K.O_TAU + 1])
        rows.append((t, S.TOPIC_TORQUE, _sample_obj(TorqueSample(
            k, t, (tau_rows[k][0], tau_rows[k][1]), demand,
            (code_rows[k][0], code_rows[k][1])))))
        rows.append((t, S.TOPIC_STATE, _sample_obj(sosm.state_record(k, t, o, rep.n_theta))))
    rows.sort(key=lambda r: r[0])
    return rows


def _stream_replayed(log: TrialLog, live: LiveView, speed: float | None, inp: _Inputs,
                     rep: _Replayed) -> None:
    """Serve the replayed trial live, at the log's own times, paced at ``speed``."""
    from vsctl.live.server import Pacer

    rows = _replayed_rows(log, inp, rep)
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
    plant: PlantSource

    def as_dict(self) -> dict[str, Any]:
        return {"mode": "closed-loop", "output": str(self.output),
                "plant": self.plant.as_dict(),
                "original": self.original.as_dict(), "replayed": self.replayed.as_dict(),
                "wall_s": self.wall_s}


def closed_loop_rig(log: TrialLog, config_files: Sequence[Path] = (),
                    overrides: Sequence[str] = (), friction: Path | None = None,
                    plant: Path | None = None) -> Rig:
    """The firmware and the plant of a closed-loop replay: the firmware is the log's
    configuration with ``-c`` files and ``--set`` overrides; the plant the log's nominal one,
    or the plant file ``plant``, with the plant keys of ``friction`` (a friction fragment),
    the files and the overrides on top; the trial starts from the log's first encoder angle."""
    return _closed_loop_rig(log, _inputs(log), config_files, overrides, friction, plant)


def _closed_loop_rig(log: TrialLog, inp: _Inputs, config_files: Sequence[Path],
                     overrides: Sequence[str], friction: Path | None, plant: Path | None
                     ) -> Rig:
    files = list(config_files)
    if friction is not None:
        if plant is not None:
            raise ConfigError("--friction and --plant both give the plant's friction: give one "
                              "(a plant file holds the whole plant)")
        fragment = read_toml(friction)
        if set(fragment) - {"friction"}:
            raise ConfigError(f"{friction}: a friction file holds only a [friction] table "
                              f"(found {', '.join(sorted(set(fragment) - {'friction'}))})")
        files.insert(0, friction)
    q0 = [float(inp.q[0, 0]), float(inp.q[0, 1])]
    return build_rig(log.rig_config_table, files, [*overrides, f"sim.q0={q0}"], plant)


def closed_loop(log: TrialLog, config_files: Sequence[Path], overrides: Sequence[str],
                friction: Path | None, output: Path, *, force: bool = False,
                live: LiveView | None = None, speed: float | None = 1.0,
                plant: Path | None = None) -> ClosedLoopResult:
    """Re-simulate the trial from its initial joint angles: the log's firmware on the
    simulated plant of :func:`closed_loop_rig`."""
    start = time.perf_counter()
    inp = _inputs(log)
    rig = _closed_loop_rig(log, inp, config_files, overrides, friction, plant)
    duration = len(inp.tick) / rig.plant.rates.control_hz
    sim = simulate_to_file(rig.plant, output, duration_s=duration, force=force, live=live,
                           speed=speed, firmware=rig.firmware,
                           plant_record=rig.source.as_dict())
    original = tracking_summary(log)
    replayed = sim.tracking()  # summarised as it was written, not read back
    assert replayed is not None  # a visual-servo trial
    return ClosedLoopResult(output, original, replayed, time.perf_counter() - start,
                            rig.source)
