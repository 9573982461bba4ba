"""A simulated trial: the simulated rig's blocks piped into the log writer and the running
summaries (progress, tracking), and into a live view when one is given."""

from __future__ import annotations

import time
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vsctl import progress
from vsctl.config.load import config_to_table
from vsctl.config.schema import RigConfig
from vsctl.control.trial import TrialController, make_controller, measured_start
from vsctl.logio import schemas as S
from vsctl.logio.writer import LogWriter, RecordTap, TrialMetadata
from vsctl.outputs import atomic_output
from vsctl.samples import Sink, TickBlock, pipe
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.rig import true_plant

if TYPE_CHECKING:
    from vsctl.analysis.tracking import TrackingSummary, TrackingTally
    from vsctl.live.server import LiveView
    from vsctl.logio.memory import KeptLog
    from vsctl.logio.trial import TrialLog

SIM_TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_STATE, S.TOPIC_EVENTS,
              S.TOPIC_TRUTH)


@dataclass(frozen=True)
class SimulationResult:
    path: Path
    counts: dict[str, int]
    wall_s: float
    duration_s: float
    tally: TrackingTally | None = None  # visual servo: the running tracking summary
    log: TrialLog | None = None  # with ``keep``: the trial as read_log would give it

    def tracking(self) -> TrackingSummary | None:
        """The tracking summary of a visual-servo trial (AnalysisError without a valid frame
        after the PD initialisation), None for other experiments."""
        return None if self.tally is None else self.tally.summary()


def sim_topics(controller: TrialController) -> tuple[str, ...]:
    return tuple(t for t in SIM_TOPICS if t != S.TOPIC_STATE or controller.publishes_state)


class TrialProgress:
    """Reports a trial's seconds per block (``fs``: its control rate, Hz)."""

    def __init__(self, bar: progress.Task, fs: float) -> None:
        self.bar, self.fs, self.done = bar, fs, 0.0

    def take(self, block: TickBlock) -> None:
        if len(block.t):
            self.bar.advance(len(block.t) / self.fs)
            self.done += len(block.t) / self.fs


def simulate_to_file(config: RigConfig, out: Path, *, duration_s: float | None = None,
                     experiment: str = "visual-servo", force: bool = False,
                     rig_toml: str | None = None, live: LiveView | None = None,
                     speed: float | None = 1.0, keep: Collection[str] | None = None,
                     firmware: RigConfig | None = None,
                     plant_record: dict[str, Any] | None = None) -> SimulationResult:
    """Simulate a trial of ``experiment`` on the built-in rig and write it atomically; with
    ``live``, also serve it there as it runs, paced at ``speed`` × real time (None: as fast
    as it goes) — the same messages the file gets. ``keep`` (topics): the result also holds
    the trial's channels of those topics as a :class:`~vsctl.logio.trial.TrialLog` — what
    ``read_log(out, keep)`` would give, without reading the file.

    ``config`` is the simulated rig; ``firmware`` (default: ``config``) the configuration the
    controller is built from and the log's ``rig_config`` holds, as on a real rig whose plant
    differs from its nominal configuration (:class:`vsctl.config.plant.Rig`);
    ``plant_record`` goes to ``experiment_params`` as ``plant`` (which plant it ran on)."""
    from vsctl.analysis.tracking import TrackingTally

    fw = config if firmware is None else firmware
    controller = make_controller(fw, experiment, measured_start(config))
    duration = controller.duration if duration_s is None else duration_s
    params: dict[str, Any] = {**controller.params_record(), "duration_s": duration}
    if plant_record is not None:
        params["plant"] = plant_record
    meta = TrialMetadata(experiment=experiment, source="sim", rig_id=fw.rig.id,
                         rig_config=config_to_table(fw), experiment_params=params,
                         started_at_ns=time.time_ns())
    start = time.perf_counter()
    taps: list[RecordTap] = []
    if live is not None:
        from vsctl.live.server import LiveTap

        taps.append(LiveTap(live, meta.started_at_ns, speed))
    kept: KeptLog | None = None
    if keep is not None:
        from vsctl.logio.memory import KeptLog

        kept = KeptLog(keep)
        taps.append(kept)
    # the tracking error against the firmware's desired path (its task camera)
    tally = TrackingTally(fw, str(out)) if experiment == "visual-servo" else None
    with atomic_output(out, force) as tmp, progress.task(f"simulating {experiment}", duration,
                                                         "s") as bar, open(tmp, "wb") as stream:
        writer = LogWriter(stream, meta, rig_toml=rig_toml, truth=true_plant(config),
                           topics=sim_topics(controller), taps=taps)
        sinks: list[Sink] = [writer, done := TrialProgress(bar, config.rates.control_hz)]
        if tally is not None:
            sinks.append(tally)
        pipe(trial_blocks(config, duration, controller), *sinks)
        writer.finish()
        bar.advance(max(0.0, duration - done.done))  # a trial ended at the joint limits
    log = None if kept is None else kept.trial_log(out, writer, rig_toml)
    return SimulationResult(out, writer.counts, time.perf_counter() - start, duration, tally,
                            log)
