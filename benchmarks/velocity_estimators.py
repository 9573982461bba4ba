"""Velocity estimators against the true velocity on simulated trials.

Runs every method on the paper's circle and on a friction sweep (both simulated, so the true
joint velocity is in /sim/truth) and prints, per trial and method, the RMS error against the
truth per joint and combined, and the lag (ms) that minimises the RMS difference.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from vsctl.analysis.velocity import compare
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file


def main() -> None:
    trials = [("paper circle (30 s)", "visual-servo", []),
              ("friction sweep", "friction-sweep", ["experiments.friction_sweep.speeds=9"])]
    with tempfile.TemporaryDirectory() as tmp:
        for name, experiment, overrides in trials:
            path = Path(tmp) / "t.mcap"
            simulate_to_file(load_config(overrides=overrides), path, experiment=experiment,
                             force=True)
            c = compare(read_log(path))
            scores = {s.method: s for s in c.scores}
            rig = np.hypot(*scores["rig"].rms_vs_reference) / np.sqrt(2)
            print(f"\n{name}: {c.ticks} ticks, against the true velocity")
            print(f"  {'method':<11} {'RMS j1':>10} {'RMS j2':>10} {'RMS both':>10} "
                  f"{'rig/this':>9} {'lag j1':>8} {'lag j2':>8}  (rad/s, ms)")
            for m, s in scores.items():
                assert s.rms_vs_reference is not None and s.lag_ms is not None
                both = np.hypot(*s.rms_vs_reference) / np.sqrt(2)
                print(f"  {m:<11} {s.rms_vs_reference[0]:10.2e} {s.rms_vs_reference[1]:10.2e} "
                      f"{both:10.2e} {rig / both:9.2f} {s.lag_ms[0]:8.2f} {s.lag_ms[1]:8.2f}")


if __name__ == "__main__":
    main()
