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

from pathlib import Path

from vsctl.config.schema import RigConfig
from vsctl.sim.trial import simulate_to_file


def write_lab_log(plant: RigConfig, firmware: RigConfig, experiment: str, out: Path, *,
                  duration_s: float | None = None, force: bool = False) -> Path:
    """Simulate ``experiment`` with the controller of ``firmware`` on the plant of ``plant``
    and write it atomically to ``out`` with ``firmware`` as the log's configuration (the
    simulated rig's one writer, :func:`vsctl.sim.trial.simulate_to_file`, given both)."""
    simulate_to_file(plant, out, duration_s=duration_s, experiment=experiment, force=force,
                     firmware=firmware)
    return out
