"""How long ``vsctl --help`` and ``vsctl CMD --help`` take (target: under 0.3 s each).

Each is run as a fresh process, 5 times, and the median wall time printed, with and without
bytecode caching (``PYTHONDONTWRITEBYTECODE=1`` stops Python writing ``.pyc`` files, so a
machine that sets it compiles vsctl's modules on every start). ``python -c pass`` and
``python -c "import click"`` are timed alongside as the floor on this machine: the machine is
shared, so read the ratios as much as the seconds.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time

from vsctl.cli.main import COMMANDS

REPEATS = 5
ENTRY = [sys.executable, "-c", "from vsctl.cli.main import main; main()"]


def median_s(argv: list[str], env: dict[str, str]) -> float:
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       check=False)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    cached = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    uncached = {**cached, "PYTHONDONTWRITEBYTECODE": "1"}
    median_s([*ENTRY, "--help"], cached)  # warm the .pyc files and the disk cache
    rows: list[tuple[str, list[str]]] = [
        ("python -c pass", [sys.executable, "-c", "pass"]),
        ("python -c 'import click'", [sys.executable, "-c", "import click"]),
        ("vsctl --help", [*ENTRY, "--help"]),
        ("vsctl --version", [*ENTRY, "--version"]),
        *((f"vsctl {c} --help", [*ENTRY, c, "--help"]) for c in sorted(COMMANDS)),
    ]
    print(f"median of {REPEATS} runs, s        .pyc cached   PYTHONDONTWRITEBYTECODE=1")
    worst = 0.0
    for name, argv in rows:
        a, b = median_s(argv, cached), median_s(argv, uncached)
        if name.startswith("vsctl"):
            worst = max(worst, a, b)
        print(f"  {name:<30} {a:10.3f}   {b:10.3f}")
    print(f"slowest vsctl start: {worst:.3f} s (target < 0.3 s)")


if __name__ == "__main__":
    main()
