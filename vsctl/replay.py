"""Replay: re-run the controller on a log (docs/replay.md).

*Open loop* feeds the logged measurements to the controller tick by tick as the rig received
them (:func:`vsctl.sim.loop.replay_block`, the kernel the simulated rig runs) and compares the
recomputed torques with the logged ones. *Closed loop* re-simulates the trial on the simulated
rig from the log's initial joint angles: the log's firmware (its configuration, with the user's
what-ifs) on the log's nominal plant or on a plant file (:mod:`vsctl.config.plant`).
"""

from __future__ import annotations

import contextlib
import io
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from vsctl import progress
from vsctl.analysis.torque_terms import TorqueTerms
from vsctl.analysis.tracking import TrackingSummary, tracking_summary
from vsctl.config.load import config_to_table, load_config, merge, read_toml, with_added_keys
from vsctl.config.params import dac_params_from_config
from vsctl.config.plant import PlantSource, Rig, build_rig
from vsctl.config.schema import CONTROLLER_KINDS, RigConfig
from vsctl.control import sosm
from vsctl.control import sosm_kernel as K
from vsctl.errors import ConfigError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.logio.writer import LogWriter, RecordTap, TrialMetadata
from vsctl.outputs import atomic_output
from vsctl.samples import Event, PixelSample, Sample, Sink, TickBlock, pipe
from vsctl.sim import loop
from vsctl.sim.log_blocks import controller_state
from vsctl.sim.rig import BLOCK_TICKS
from vsctl.sim.trial import TrialProgress, simulate_to_file

if TYPE_CHECKING:
    from vsctl.live.server import LiveView

Array = NDArray[np.float64]

# what replay reads of a log (the logged controller state and truth are not needed)
REPLAY_TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_EVENTS)


def replay_config(log: TrialLog, config_files: Sequence[Path] = (),
                  overrides: Sequence[str] = (), camera: dict[str, Any] | None = None
                  ) -> RigConfig:
    """The log's configuration, with ``camera`` (the plant's ``[camera]`` keys, e.g. fitted
    from the log) in place of its own, then ``-c`` files and ``--set`` overrides on top.
    Raises LogError when the log's own configuration is not a complete vsctl one."""
    table = log.rig_config_table
    if camera is not None:  # the plant's only: a log's task camera stays (with_added_keys)
        table = merge(with_added_keys(table), {"camera": camera})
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
    pixels: list[PixelSample]  # the camera's frames, in the log's order
    counts: NDArray[np.int64]  # the encoder's counts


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
    pixels = [PixelSample(int(m["frame"]), float(m["t"]), int(m["tick"]),
                          (float(m["xs"][0]), float(m["xs"][1])), bool(m["valid"]))
              for m in cam.messages]
    return _Inputs(tick, np.asarray(enc["t"], dtype=np.float64), q, qd, pixels,
                   np.asarray(enc["counts"], dtype=np.int64))


@dataclass(frozen=True)
class _Replayed:
    """The controller's outputs over a log (one row a tick, slots ``sosm.O_*``), the torque
    sent after saturation and the DAC, and the DAC codes."""

    out: Array
    n_theta: int
    tau: Array
    codes: NDArray[np.int64]


def _replayed(config: RigConfig, inp: _Inputs) -> _Replayed:
    """Run the controller over the logged inputs (the compiled :func:`loop.replay_block`)."""
    params = sosm.controller_params(config)
    dac = dac_params_from_config(config)
    n = len(inp.t)
    frame = np.zeros(n, dtype=np.bool_)
    xs = np.zeros((n, 2))
    valid = np.zeros(n, dtype=np.bool_)
    t_cap = np.zeros(n)
    for p in inp.pixels:  # the last frame that reached the controller at a tick
        if 0 <= p.tick < n:
            frame[p.tick], xs[p.tick], valid[p.tick], t_cap[p.tick] = True, p.xs, p.valid, p.t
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
    rep = _replayed(config, inp)
    demand = rep.out[:, K.O_TAU:K.O_TAU + 2]
    err = rep.tau - logged_tau
    derr = demand - logged_demand
    divergence: Divergence | None = None
    off = np.nonzero(np.any(np.abs(err) > tolerance, axis=1))[0]
    if len(off):
        k = int(off[0])
        divergence = Divergence(k, float(inp.t[k]), _pair(logged_tau[k]), _pair(rep.tau[k]),
                                _output_dict(sosm.output_from_vector(rep.out[k], rep.n_theta)))
    if output is not None or live is not None:
        _write_replayed(log, config, output, force, inp, rep, live, speed)
    terms = TorqueTerms(inp.t, rep.out[:, K.O_MODE] == 1.0,
                        {name: rep.out[:, slot:slot + 2].copy()
                         for name, slot in zip(sosm.TERM_NAMES, sosm.TERM_SLOTS, strict=True)},
                        demand.copy(), logged_demand)
    return OpenLoopResult(
        len(inp.tick), _pair(np.max(np.abs(err), axis=0)), _pair(np.sqrt(np.mean(err**2, axis=0))),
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


def _write_replayed(log: TrialLog, config: RigConfig, output: Path | None, force: bool,
                    inp: _Inputs, rep: _Replayed, live: LiveView | None,
                    speed: float | None) -> None:
    """The replayed trial (:func:`replayed_blocks`) into the log writer: a vsctl-log/1 file at
    ``output``, and with ``live`` served there as it is written, at the log's own times paced
    at ``speed`` × real time (without ``output``, the file's bytes go nowhere)."""
    params = {**log.experiment_params, "replay": {"of": str(log.path), "mode": "open-loop"}}
    meta = TrialMetadata(log.experiment, log.source, log.metadata.get("rig_id", ""),
                         config_to_table(config), params, started_at_ns=log.t0_ns)
    kept = [t for t in (S.TOPIC_ENCODER, S.TOPIC_CAMERA, S.TOPIC_EVENTS) if log.has(t)]
    topics = (*kept, S.TOPIC_TORQUE, S.TOPIC_STATE)  # the log's measurements, then the replay's
    fs = config.rates.control_hz
    with contextlib.ExitStack() as stack:
        stream: IO[bytes] = io.BytesIO()  # without a file, its bytes go nowhere
        if output is not None:
            stream = stack.enter_context(open(stack.enter_context(atomic_output(output, force)),
                                              "wb"))
        taps: list[RecordTap] = []
        sinks: list[Sink] = []
        if live is not None:  # served at its pace, with how far it is
            from vsctl.live.server import LiveTap

            taps.append(LiveTap(live, log.t0_ns, speed))
            sinks.append(TrialProgress(stack.enter_context(progress.task(
                "streaming the replay", len(inp.t) / fs, "s")), fs))
        writer = LogWriter(stream, meta, topics=topics, taps=taps)
        pipe(replayed_blocks(log, inp, rep), writer, *sinks)
        writer.finish()


def replayed_blocks(log: TrialLog, inp: _Inputs, rep: _Replayed,
                    block_ticks: int = BLOCK_TICKS) -> Iterator[TickBlock]:
    """The replayed trial as blocks of ``block_ticks``: per tick the log's encoder sample and
    the replayed torque and controller state; the log's camera frames at the tick they reached
    the controller (their ``tick``) and its events at the first tick at or after their time,
    each before that tick's encoder — where the rig produced them — and those later than the
    last tick after it. No truth: a replay knows only what the log measured."""
    n = len(inp.t)
    irregular: list[tuple[int, int, int, Sample]] = []
    for p in inp.pixels:
        irregular.append((min(max(p.tick, 0), n), 0, len(irregular), p))
    if log.has(S.TOPIC_EVENTS):
        events = log.channels[S.TOPIC_EVENTS].messages
        rows = np.searchsorted(inp.t, [float(m["t"]) for m in events]).tolist()
        for row, m in zip(rows, events, strict=True):
            irregular.append((row, 1, len(irregular), Event(float(m["t"]), str(m["level"]),
                                                            str(m["code"]), str(m["text"]),
                                                            m.get("data"))))
    irregular.sort(key=lambda e: e[:3])
    rows_of = np.array([e[0] for e in irregular], dtype=np.int64)
    state, mode = controller_state(rep.out, rep.n_theta)
    encoder = np.concatenate((inp.q, inp.qd), axis=1)
    torque = np.concatenate((rep.tau, rep.out[:, K.O_TAU:K.O_TAU + 2]), axis=1)
    for k0 in range(0, n, block_ticks):
        k1 = min(k0 + block_ticks, n)
        lo = int(np.searchsorted(rows_of, k0))
        hi = int(np.searchsorted(rows_of, k1)) if k1 < n else len(irregular)
        yield TickBlock(k0, inp.t[k0:k1], None, inp.counts[k0:k1], encoder[k0:k1],
                        torque[k0:k1], rep.codes[k0:k1], state[k0:k1], mode[k0:k1],
                        [(row - k0, sample) for row, _, _, sample in irregular[lo:hi]],
                        sosm.MODES)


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
    inp = _inputs(log)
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
    rig = closed_loop_rig(log, config_files, overrides, friction, plant)
    duration = len(_inputs(log).tick) / rig.plant.rates.control_hz
    sim = simulate_to_file(rig.plant, output, duration_s=duration, force=force, live=live,
                           speed=speed, firmware=rig.firmware,
                           plant_record=rig.source.as_dict())
    original = tracking_summary(log)
    replayed = sim.tracking()  # summarised as it was written, not read back
    assert replayed is not None  # a visual-servo trial
    return ClosedLoopResult(output, original, replayed, time.perf_counter() - start,
                            rig.source)
