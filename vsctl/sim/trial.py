"""Run a simulated trial and write it as vsctl-log/1."""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vsctl import progress
from vsctl.config.load import config_to_table
from vsctl.config.schema import RigConfig
from vsctl.control.trial import TrialController, make_controller, measured_start
from vsctl.logio import schemas as S
from vsctl.logio.writer import LogWriter, TrialMetadata, write_trial
from vsctl.outputs import atomic_output
from vsctl.samples import Sample
from vsctl.sim.log_blocks import write_simulated
from vsctl.sim.rig import run_trial, true_plant

if TYPE_CHECKING:
    from vsctl.live.server import LiveView

SIM_TOPICS = (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_STATE, S.TOPIC_EVENTS,
              S.TOPIC_TRUTH)


@dataclass(frozen=True)
class SimulationResult:
    path: Path
    counts: dict[str, int]
    wall_s: float
    duration_s: float


def sim_topics(controller: TrialController) -> tuple[str, ...]:
    return tuple(t for t in SIM_TOPICS if t != S.TOPIC_STATE or controller.publishes_state)


def simulate_to_file(config: RigConfig, out: Path, *, duration_s: float | None = None,
                     experiment: str = "visual-servo", force: bool = False,
                     rig_toml: str | None = None, live: LiveView | None = None,
                     speed: float | None = 1.0, firmware: RigConfig | None = None,
                     plant_record: dict[str, Any] | None = None) -> SimulationResult:
    """Simulate a trial of ``experiment`` on the built-in rig and write it atomically; with
    ``live``, also serve it there as it runs, paced at ``speed`` × real time (None: as fast
    as it goes). The file is the same either way.

    ``config`` is the simulated rig; ``firmware`` (default: ``config``) the configuration the
    controller is built from and the log's ``rig_config`` holds, as on a real rig whose plant
    differs from its nominal configuration (:class:`vsctl.config.plant.Rig`);
    ``plant_record`` goes to ``experiment_params`` as ``plant`` (which plant it ran on)."""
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
    label = f"simulating {experiment}"
    with atomic_output(out, force) as tmp:
        if live is None:  # no one takes the samples: written from the loop's blocks
            counts = _write_blocks(tmp, config, controller, duration, meta, rig_toml, label)
        else:
            from vsctl.live.server import live_samples

            samples: Iterator[Sample] = live_samples(run_trial(config, duration, controller),
                                                     live, meta.started_at_ns, speed)
            counts = write_trial(tmp, progress.tracked_by_time(samples, label, duration), meta,
                                 rig_toml=rig_toml, truth=true_plant(config),
                                 topics=sim_topics(controller))
    return SimulationResult(out, counts, time.perf_counter() - start, duration)


def _write_blocks(path: Path, config: RigConfig, controller: TrialController, duration: float,
                  meta: TrialMetadata, rig_toml: str | None, label: str) -> dict[str, int]:
    """The trial written by :func:`vsctl.sim.log_blocks.write_simulated` (the bytes
    ``write_trial`` writes from ``run_trial``'s samples), reporting trial seconds per block."""
    with progress.task(label, duration, "s") as bar, open(path, "wb") as stream:
        writer = LogWriter(stream, meta, rig_toml=rig_toml, truth=true_plant(config),
                           topics=sim_topics(controller))
        done = [0.0]

        def advance(seconds: float) -> None:
            bar.advance(seconds)
            done[0] += seconds

        write_simulated(writer, config, duration, controller, advance)
        writer.finish()
        bar.advance(max(0.0, duration - done[0]))
    return writer.counts
