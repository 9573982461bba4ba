"""The replay gate: does a plant predict the lab's logs? (docs/twin.md, "Validating a twin")

Each visual-servo log is re-run closed loop on the plant with the log's own firmware (its
configuration; :func:`vsctl.replay.closed_loop_rig`) from its first encoder angle, ``seeds``
times with other sensor noise (seeds the log's ``sim.seed`` + 1, + 2, …, never the log's own).
The first run is the *prediction*; its gap to the log is compared with the *noise floor*, the
largest gap between any two of the runs — what the twin cannot predict of itself, drive and
pixel noise. Gaps per channel, over the servo phase (from the end of the PD initialisation) and
over the last ``LAST_S`` seconds:

* joint angles — the encoder angles, rad per joint, tick by tick;
* torque — the torque sent to the drives, N·m per joint, both low-passed by a zero-phase
  Butterworth filter (order ``TORQUE_ORDER`` forward and backward, cutoff ``TORQUE_CUTOFF_HZ``)
  before the difference, so that the sliding-mode chatter (tens of Hz up to the control rate)
  does not drown the slow torque a wrong plant changes (friction at velocity reversals, inertia
  over the 0.1 Hz circle);
* pixel — the distance between the landmark centroids of the same camera frame, px, frames
  valid in both.

RMS and max of each; the *verdict* takes the RMS over the last ``LAST_S`` s: the twin predicts
the log when every channel's gap is at most ``FACTOR`` × its floor (the floor never below the
instrument's resolution: an encoder count, a DAC step, a pixel). A run that leaves the joint
limits where the other does not fails the log.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl.config.params import dac_params_from_config
from vsctl.config.plant import PlantSource, Rig, read_plant_file
from vsctl.errors import ConfigError, LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog, read_log
from vsctl.velocity.filters import filtfilt
from vsctl.velocity.rig import butterworth

Array = NDArray[np.float64]

FACTOR = 3.0  # gap ≤ FACTOR × floor (docs/twin.md: why 3)
LAST_S = 10.0
TORQUE_CUTOFF_HZ = 2.0
TORQUE_ORDER = 2
DEFAULT_SEEDS = 3
GATE_TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_EVENTS)
CHANNELS = ("joint_angle", "torque", "pixel")
UNITS = {"joint_angle": "rad", "torque": "N·m", "pixel": "px"}


@dataclass(frozen=True)
class Traces:
    """One trial as the gate compares it: per tick the encoder angle q (rad, (T, 2)) and the
    torque sent τ (N·m, (T, 2)); per camera frame its number, capture time (s), centroid
    (px, (F, 2)) and validity. ``limit``: the trial ended at the joint limits."""

    fs: float
    q: Array
    tau: Array
    frame: NDArray[np.int64]
    frame_t: Array
    xs: Array
    valid: NDArray[np.bool_]
    limit: bool


def log_traces(log: TrialLog) -> Traces:
    enc = log.channel(S.TOPIC_ENCODER, "the replay gate")
    torque = log.channel(S.TOPIC_TORQUE, "the replay gate")
    cam = log.channel(S.TOPIC_CAMERA, "the replay gate")
    if len(torque) != len(enc):
        raise LogError(f"{log.path}: /rig/torque has {len(torque)} samples for {len(enc)} "
                       "encoder samples")
    limit = any(e.get("code") == "joint-limit" for e in log.events())
    return Traces(log.config.rates.control_hz, np.asarray(enc["q"], dtype=np.float64),
                  np.asarray(torque["tau"], dtype=np.float64),
                  np.asarray(cam["frame"], dtype=np.int64),
                  np.asarray(cam["t"], dtype=np.float64),
                  np.asarray(cam["xs"], dtype=np.float64),
                  np.asarray(cam["valid"], dtype=np.bool_), limit)


def twin_traces(rig: Rig, n_ticks: int) -> Traces:
    """The trial of ``n_ticks`` the simulated plant gives with the rig's firmware."""
    from vsctl.control.trial import VisualServo
    from vsctl.sim.rig import simulate

    fs = rig.plant.rates.control_hz
    blocks = list(simulate(rig.plant, n_ticks / fs, VisualServo(rig.firmware)))
    q = np.concatenate([b.encoder[:b.ticks, 0:2] for b in blocks])
    tau = np.concatenate([b.torque[:, 0:2] for b in blocks])
    frames = np.concatenate([b.frames for b in blocks])
    return Traces(fs, q, tau, frames[:, 0].astype(np.int64), frames[:, 1], frames[:, 3:5],
                  frames[:, 5] != 0.0, bool(blocks) and blocks[-1].limit)


@dataclass(frozen=True)
class Stat:
    """RMS and max of a gap, per joint (joint angle, torque) or one value (pixel)."""

    rms: tuple[float, ...]
    max: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        return {"rms": list(self.rms), "max": list(self.max)}


@dataclass(frozen=True)
class ChannelGaps:
    """One channel's gaps: of the prediction to the log, and the floor, over the servo phase
    and the last ``LAST_S`` s; ``ratio`` the verdict's gap / floor, per component."""

    channel: str
    gap_servo: Stat
    gap_last: Stat
    floor_servo: Stat
    floor_last: Stat
    resolution: float
    ratio: tuple[float, ...]
    predicts: bool

    def as_dict(self) -> dict[str, Any]:
        return {"unit": UNITS[self.channel], "gap_servo": self.gap_servo.as_dict(),
                "gap_last": self.gap_last.as_dict(), "floor_servo": self.floor_servo.as_dict(),
                "floor_last": self.floor_last.as_dict(), "resolution": self.resolution,
                "ratio": list(self.ratio), "predicts": self.predicts}


@dataclass(frozen=True)
class LogVerdict:
    path: Path
    ticks: int
    seeds: tuple[int, ...]
    servo_from_s: float
    last_from_s: float
    channels: tuple[ChannelGaps, ...]
    reasons: tuple[str, ...]  # why the twin does not predict the log (empty: it does)

    @property
    def predicts(self) -> bool:
        return not self.reasons

    def channel(self, name: str) -> ChannelGaps:
        return next(c for c in self.channels if c.channel == name)

    def as_dict(self) -> dict[str, Any]:
        return {"log": str(self.path), "ticks": self.ticks, "seeds": list(self.seeds),
                "servo_from_s": self.servo_from_s, "last_from_s": self.last_from_s,
                "predicts": self.predicts, "reasons": list(self.reasons),
                "channels": {c.channel: c.as_dict() for c in self.channels}}


@dataclass(frozen=True)
class GateResult:
    plant: PlantSource
    logs: tuple[LogVerdict, ...]
    factor: float
    torque_cutoff_hz: float

    @property
    def predicts(self) -> bool:
        return all(v.predicts for v in self.logs)

    def as_dict(self) -> dict[str, Any]:
        return {"plant": self.plant.as_dict(), "predicts": self.predicts,
                "rule": {"factor": self.factor, "window": f"last {LAST_S:g} s of the servo "
                         "phase, RMS", "channels": list(CHANNELS)},
                "torque_filter": {"kind": "butterworth, zero-phase (forward and backward)",
                                  "order": TORQUE_ORDER, "passes": 2,
                                  "cutoff_hz": self.torque_cutoff_hz},
                "logs": [v.as_dict() for v in self.logs]}


def validate_twin(plant_file: Path, logs: Sequence[Path], *, seeds: int = DEFAULT_SEEDS,
                  factor: float = FACTOR, torque_cutoff_hz: float = TORQUE_CUTOFF_HZ,
                  config_files: Sequence[Path] = (), overrides: Sequence[str] = ()
                  ) -> GateResult:
    """Gate every log on the plant file (see the module docstring)."""
    if seeds < 2:
        raise ConfigError(f"--seeds {seeds}: the noise floor needs at least 2 runs of the twin")
    if not logs:
        raise ConfigError("validate-twin needs at least one log")
    read_plant_file(plant_file)  # refused before any log is read
    gated = [gate_log(read_log(path, GATE_TOPICS), plant_file, seeds=seeds, factor=factor,
                      torque_cutoff_hz=torque_cutoff_hz, config_files=config_files,
                      overrides=overrides) for path in logs]
    return GateResult(gated[-1][1], tuple(v for v, _ in gated), factor, torque_cutoff_hz)


def gate_log(log: TrialLog, plant_file: Path | None, *, seeds: int = DEFAULT_SEEDS,
             factor: float = FACTOR, torque_cutoff_hz: float = TORQUE_CUTOFF_HZ,
             config_files: Sequence[Path] = (), overrides: Sequence[str] = ()
             ) -> tuple[LogVerdict, PlantSource]:
    """One log against the plant file (None: the log's nominal plant)."""
    verdict, source, _ = _gate(log, plant_file, seeds, factor, torque_cutoff_hz, config_files,
                               overrides)
    return verdict, source


@dataclass(frozen=True)
class TwinComparison:
    """What the report's twin page draws of one log: tick times t (s, (n,)), the logged and
    the predicted (the twin's first run) encoder angles (rad, (n, 2)) and torques low-passed
    as the gate compares them (N·m, (n, 2)), and the gate's verdict."""

    label: str
    plant: PlantSource
    t: Array
    q_log: Array
    q_twin: Array
    tau_log: Array
    tau_twin: Array
    torque_cutoff_hz: float
    verdict: LogVerdict


def twin_comparison(log: TrialLog, plant_file: Path | None, label: str, *,
                    seeds: int = DEFAULT_SEEDS) -> TwinComparison:
    """The gate of one log and the traces it compared."""
    verdict, source, (logged, twin, smooth) = _gate(log, plant_file, seeds, FACTOR,
                                                    TORQUE_CUTOFF_HZ, (), ())
    n = verdict.ticks
    return TwinComparison(label, source, np.arange(n) / logged.fs, logged.q[:n], twin.q[:n],
                          smooth[0], smooth[1], TORQUE_CUTOFF_HZ, verdict)


def _gate(log: TrialLog, plant_file: Path | None, seeds: int, factor: float,
          torque_cutoff_hz: float, config_files: Sequence[Path], overrides: Sequence[str]
          ) -> tuple[LogVerdict, PlantSource, tuple[Traces, Traces, list[Array]]]:
    from vsctl.replay import closed_loop_rig

    logged = log_traces(log)
    base_seed = log.config.sim.seed
    seed_list = tuple((base_seed + i) % 2**32 for i in range(1, seeds + 1))
    rigs = [closed_loop_rig(log, config_files, [*overrides, f"sim.seed={seed}"], plant=plant_file)
            for seed in seed_list]
    runs = [twin_traces(rig, len(logged.q)) for rig in rigs]
    rig = rigs[-1]  # the runs differ only in their seed
    fw = rig.firmware
    n = min(len(r.q) for r in (logged, *runs))
    t_end = n / logged.fs
    servo_from = fw.trajectory.pd_init_s
    last_from = max(servo_from, t_end - LAST_S)
    reasons: list[str] = []
    if servo_from >= t_end:
        raise LogError(f"{log.path}: the trial ends ({t_end:g} s) before its servo phase "
                       f"starts ({servo_from:g} s); the gate compares servo phases")
    if logged.limit != runs[0].limit:
        reasons.append("the log ended at the joint limits and the twin did not" if logged.limit
                       else "the twin left the joint limits and the log did not")
    dac = dac_params_from_config(fw)  # the torque of one DAC step, the finer joint's
    resolution = {"joint_angle": 2 * math.pi / fw.encoder.cpr,
                  "torque": min(dac.lsb_v / v for v in dac.volts_per_nm), "pixel": 1.0}
    b, a = butterworth(TORQUE_ORDER, torque_cutoff_hz, logged.fs)
    smooth = [filtfilt(b, a, r.tau[:n]) for r in (logged, *runs)]
    channels = []
    for name in CHANNELS:
        gap = _gaps(name, logged, runs[0], smooth[0], smooth[1], n, servo_from, last_from)
        floors = [_gaps(name, runs[i], runs[j], smooth[i + 1], smooth[j + 1], n, servo_from,
                        last_from)
                  for i in range(len(runs)) for j in range(i + 1, len(runs))]
        floor_servo = _worst([f[0] for f in floors])
        floor_last = _worst([f[1] for f in floors])
        ratio = tuple(g / max(f, resolution[name])
                      for g, f in zip(gap[1].rms, floor_last.rms, strict=True))
        ok = all(r <= factor for r in ratio)
        if not ok:
            worst = max(range(len(ratio)), key=lambda i: ratio[i])
            part = f" joint {worst + 1}" if len(ratio) == 2 else ""
            reasons.append(f"{name.replace('_', ' ')}{part} gap {gap[1].rms[worst]:.3g} "
                           f"{UNITS[name]} RMS is {ratio[worst]:.1f}× the noise floor "
                           f"(at most {factor:g}×)")
        channels.append(ChannelGaps(name, gap[0], gap[1], floor_servo, floor_last,
                                    resolution[name], ratio, ok))
    return (LogVerdict(log.path, n, seed_list, servo_from, last_from, tuple(channels),
                       tuple(reasons)), rig.source, (logged, runs[0], smooth))


def _stat(diff: Array) -> Stat:
    """RMS and max |·| over axis 0 of a (N, k) difference (nan when N = 0)."""
    if len(diff) == 0:
        k = diff.shape[1] if diff.ndim == 2 else 1
        return Stat((math.nan,) * k, (math.nan,) * k)
    d = diff if diff.ndim == 2 else diff[:, None]
    return Stat(tuple(float(x) for x in np.sqrt(np.mean(d**2, axis=0))),
                tuple(float(x) for x in np.max(np.abs(d), axis=0)))


def _gaps(name: str, a: Traces, b: Traces, tau_a: Array, tau_b: Array, n: int,
          servo_from: float, last_from: float) -> tuple[Stat, Stat]:
    """The gap of trial b to trial a on one channel over (servo phase, last window)."""
    if name == "pixel":
        _, ia, ib = np.intersect1d(a.frame, b.frame, return_indices=True)
        t = a.frame_t[ia]
        keep = a.valid[ia] & b.valid[ib] & (t < n / a.fs)
        dist = np.hypot(*(a.xs[ia] - b.xs[ib]).T)
        return (_stat(dist[keep & (t >= servo_from)]), _stat(dist[keep & (t >= last_from)]))
    t = np.arange(n) / a.fs
    diff = (a.q[:n] - b.q[:n]) if name == "joint_angle" else (tau_a - tau_b)
    return _stat(diff[t >= servo_from]), _stat(diff[t >= last_from])


def _worst(stats: list[Stat]) -> Stat:
    """Per component, the largest of several floors (the floor the gate allows)."""
    return Stat(tuple(max(s.rms[i] for s in stats) for i in range(len(stats[0].rms))),
                tuple(max(s.max[i] for s in stats) for i in range(len(stats[0].max))))
