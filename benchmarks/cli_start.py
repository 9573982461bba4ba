"""How long ``vsctl --help`` and ``vsctl CMD --help`` take (target: under 0.3 s each).

Each is run as a fresh process, 5 times, and the median wall time printed, from bytecode (as an
install starts: vsctl's ``.pyc`` files written first, ``trees.with_bytecode``) and compiling
every vsctl module from source (a copy of the package without ``__pycache__`` and
``PYTHONDONTWRITEBYTECODE=1``: what a fresh tree in a shell that sets it pays on every start;
other packages from their bytecode either way). ``python -c pass`` and
``python -c "import click"`` are timed alongside as the floor on this machine: the machine is
shared, so read the ratios as much as the seconds.
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from trees import ROOT, with_bytecode

from vsctl.cli.main import COMMANDS

REPEATS = 5
# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
ENTRY = [sys.executable, "-c", PROGRAM]


def median_s(argv: list[str], env: dict[str, str]) -> float:
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        # run outside the repository: ``python -c`` puts the working directory first on sys.path
        subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       check=False, cwd=env["CLI_START_CWD"])
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        source = os.path.join(tmp, "source")
        shutil.copytree(with_bytecode(ROOT) / "vsctl", os.path.join(source, "vsctl"),
                        ignore=shutil.ignore_patterns("__pycache__"))
        table({**os.environ, "PYTHONPATH": str(ROOT), "CLI_START_CWD": tmp},
              {**os.environ, "PYTHONPATH": source, "PYTHONDONTWRITEBYTECODE": "1",
               "CLI_START_CWD": tmp})


def table(cached: dict[str, str], uncached: dict[str, str]) -> None:
    median_s([*ENTRY, "--help"], cached)  # warm the disk cache
    rows: list[tuple[str, list[str]]] = [
        ("python -c pass", [sys.executable, "-c", "pass"]),
        ("python -c 'import click'", [sys.executable, "-c", "import click"]),
        ("vsctl --help", [*ENTRY, "--help"]),
        ("vsctl --version", [*ENTRY, "--version"]),
        *((f"vsctl {c} --help", [*ENTRY, c, "--help"]) for c in sorted(COMMANDS)),
    ]
    print(f"median of {REPEATS} runs, s        from .pyc     from source")
    worst = 0.0
    for name, argv in rows:
        a, b = median_s(argv, cached), median_s(argv, uncached)
        if name.startswith("vsctl"):
            worst = max(worst, a, b)
        print(f"  {name:<30} {a:10.3f}   {b:10.3f}")
    print(f"slowest vsctl start: {worst:.3f} s (target < 0.3 s)")


if __name__ == "__main__":
    main()
