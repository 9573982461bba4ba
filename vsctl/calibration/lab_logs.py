"""Logs as a lab records them: a trial simulated on one plant, written with another
configuration — the lab's nominal one — as its ``rig_config``.

On a real rig the log's configuration is what the lab believes (the nominal masses, lengths,
friction and camera) and the firmware runs from it; the rig itself is whatever it is. The
simulated rig can do the same: the experiment's controller is built from ``firmware`` (its
gains, estimates, task and, for the joint-space experiments, plans designed from its
friction), the plant from ``plant`` (its ``[robot]``, ``[friction]``, ``[camera]`` and
``[sim]`` noise), and the log carries ``firmware`` as its configuration and ``plant`` only in
its ``vsctl.truth`` record, which calibration never reads. Used by the calibration benchmark,
its tests and the demo's simulated lab.
"""

from __future__ import annotations

import time
from pathlib import Path

from vsctl.config.load import config_to_table
from vsctl.config.schema import RigConfig
from vsctl.control.trial import make_controller, measured_start
from vsctl.logio.writer import LogWriter, TrialMetadata
from vsctl.outputs import atomic_output
from vsctl.samples import pipe
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.rig import true_plant
from vsctl.sim.trial import sim_topics


def write_lab_log(plant: RigConfig, firmware: RigConfig, experiment: str, out: Path, *,
                  duration_s: float | None = None, force: bool = False) -> Path:
    """Simulate ``experiment`` with the controller of ``firmware`` on the plant of ``plant``
    and write it atomically to ``out`` with ``firmware`` as the log's configuration."""
    controller = make_controller(firmware, experiment, measured_start(plant))
    duration = controller.duration if duration_s is None else duration_s
    meta = TrialMetadata(experiment=experiment, source="sim", rig_id=firmware.rig.id,
                         rig_config=config_to_table(firmware),
                         experiment_params={**controller.params_record(),
                                            "duration_s": duration},
                         started_at_ns=time.time_ns())
    with atomic_output(out, force) as tmp, open(tmp, "wb") as stream:
        writer = LogWriter(stream, meta, truth=true_plant(plant),
                           topics=sim_topics(controller))
        pipe(trial_blocks(plant, duration, controller), writer)
        writer.finish()
    return out
