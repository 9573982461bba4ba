"""How fast the simulated rig runs a 30 s paper trial, as a fraction of real time."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from vsctl.config import load_config
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.trial import simulate_to_file


def main() -> None:
    config = load_config()
    duration = config.trajectory.duration_s
    best_loop = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        n = sum(len(b.t) for b in trial_blocks(config))
        best_loop = min(best_loop, time.perf_counter() - start)
    best_file = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(3):
            result = simulate_to_file(config, Path(tmp) / f"t{i}.mcap")
            best_file = min(best_file, result.wall_s)
    print(f"simulated trial: {duration:g} s, {n} ticks, best of 3")
    print(f"  closed loop only      {best_loop:6.2f} s  = {best_loop / duration:.3f} of real time"
          f"  ({duration / best_loop:.1f}x faster)")
    print(f"  with vsctl-log/1 file {best_file:6.2f} s  = {best_file / duration:.3f} of real time"
          f"  ({duration / best_file:.1f}x faster)")
    print("  target: at most 0.1 of real time (aim 0.01)")


if __name__ == "__main__":
    main()
