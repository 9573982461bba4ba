"""Speed of ``vsctl report`` on one 30 s simulated visual-servo trial (target ≤ 5 s).

Prints the whole command (a subprocess of the installed ``vsctl``: start-up, imports, reading,
analyses, drawing), best of 3, and the in-process parts of one report: reading the log, each
analysis the report runs, and drawing. On a shared machine compare the parts as shares of one
run; a CPU-bound reference loop timed in the same run says how loaded the machine was.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from vsctl.config import load_config
from vsctl.sim.trial import simulate_to_file

T = TypeVar("T")


def _reference_loop() -> float:
    """Seconds for a fixed pure-Python loop (≈ 0.1 s on an idle core of this class)."""
    start = time.perf_counter()
    x = 0
    for i in range(2_000_000):
        x += i
    return time.perf_counter() - start


def main() -> None:
    exe = shutil.which("vsctl", path=str(Path(sys.executable).parent)) or "vsctl"
    with tempfile.TemporaryDirectory() as tmp:
        log_path = Path(tmp) / "trial.mcap"
        simulate_to_file(load_config(), log_path)
        walls = []
        for i in range(3):
            start = time.perf_counter()
            subprocess.run([exe, "report", str(log_path), "-o", str(Path(tmp) / f"r{i}.pdf")],
                           check=True, capture_output=True)
            walls.append(time.perf_counter() - start)
        ref = _reference_loop()

        from vsctl.analysis.info import log_info
        from vsctl.analysis.sliding import check_sliding
        from vsctl.logio import read_log
        from vsctl.report import build
        from vsctl.report.data import joint_series
        from vsctl.report.pdf import write_pdf

        parts: list[tuple[str, float]] = []

        def timed(name: str, fn: Callable[[], T]) -> T:
            start = time.perf_counter()
            out = fn()
            parts.append((name, time.perf_counter() - start))
            return out

        log = timed("read the log", lambda: read_log(log_path))
        timed("  info (tracking, torque terms by open-loop replay)", lambda: log_info(log))
        timed("  joint series (offline velocity)", lambda: joint_series(log, desired=True))
        timed("  sliding check", lambda: check_sliding(log))
        rep = timed("build every result (the three above and the rest)", lambda: build([log]))
        timed("draw and write the PDF", lambda: write_pdf(Path(tmp) / "inproc.pdf", rep))
    print(f"vsctl report of one 30 s visual-servo trial: whole command {min(walls):.2f} s "
          f"(best of 3; target ≤ 5 s); reference loop {ref:.3f} s (≈ 0.1 s idle)")
    for name, s in parts:
        print(f"  {name:<55} {s:6.2f} s")


if __name__ == "__main__":
    main()
