"""Regenerate the example logs of this folder (all simulated):
``python firmware_logs/make_examples.py``.
"""

from __future__ import annotations

from pathlib import Path

from vsctl.config import load_config
from vsctl.sim.trial import simulate_to_file

HERE = Path(__file__).resolve().parent
SHORT = ["trajectory.pd_init_s=1.0", 'rig.id="reference-rig (simulated example)"']
EXAMPLE = ['rig.id="reference-rig (simulated example)"']


def main() -> None:
    # the paper's whole 30 s trial: shorter ones are all convergence, and the two controllers
    # differ only once the transient is over (docs/controller.md)
    for kind in ("sosm-friction", "sosm"):
        simulate_to_file(load_config(overrides=[*EXAMPLE, f"controller.kind={kind}"]),
                         HERE / f"sim-circle-{kind}.mcap", force=True)
    simulate_to_file(load_config(overrides=[*SHORT, "experiments.friction_sweep.speeds=7"]),
                     HERE / "sim-friction-sweep.mcap", experiment="friction-sweep", force=True)


if __name__ == "__main__":
    main()
