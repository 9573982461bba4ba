"""Speed of ``vsctl replay`` (open loop) on a 30 s simulated trial: the whole command, as a
subprocess of the installed ``vsctl``, against real time. Also the in-process parts."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from trees import with_bytecode

from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.replay import REPLAY_TOPICS, open_loop, replay_config
from vsctl.sim.trial import simulate_to_file


def main() -> None:
    with_bytecode()  # the command starts as an install starts it: from bytecode
    exe = shutil.which("vsctl", path=str(Path(sys.executable).parent)) or "vsctl"
    with tempfile.TemporaryDirectory() as tmp:
        log_path = Path(tmp) / "trial.mcap"
        simulate_to_file(load_config(), log_path)
        duration = 30.0
        walls = []
        for _ in range(5):
            start = time.perf_counter()
            subprocess.run([exe, "replay", str(log_path)], check=True, capture_output=True)
            walls.append(time.perf_counter() - start)
        best = min(walls)
        start = time.perf_counter()
        log = read_log(log_path, topics=REPLAY_TOPICS)
        read_s = time.perf_counter() - start
        result = open_loop(log, replay_config(log))
    print(f"open-loop replay of a {duration:g} s trial ({result.ticks} ticks), best of 5:")
    print(f"  whole command  {best:.3f} s = {duration / best:.0f}x faster than real time "
          "(target 30x, aim 300x)")
    print(f"  reading the log {read_s:.3f} s; decoding + controller {result.wall_s:.3f} s")


if __name__ == "__main__":
    main()
