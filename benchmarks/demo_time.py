"""How long ``vsctl demo`` takes, phase by phase (the README quotes the total).

Runs the installed command line's demo once as a fresh process (``vsctl demo --json -q``) in
a temporary folder and prints the wall time of each phase, as the demo measures them, and of
the whole process (Python start and imports included). The machine is shared: run it when it
is quiet, or read it with the load average it prints.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import orjson
from trees import with_bytecode


def main() -> None:
    with_bytecode()  # the demo starts as an install starts it: from bytecode
    with tempfile.TemporaryDirectory(prefix="vsctl-demo-") as tmp:
        load = os.getloadavg()[0]
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", "from vsctl.cli.main import main; main()",
                               "demo", "--json", "-q", "-O", tmp], capture_output=True,
                              text=True, check=False)
        wall = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"vsctl demo exited {done.returncode}: {done.stderr.strip()}")
    doc = orjson.loads(done.stdout)
    print(f"vsctl demo on {os.cpu_count()} cores (load average {load:.1f} at the start)")
    for name, seconds in doc["phase_s"].items():
        print(f"  {name:<28} {seconds:6.1f} s")
    print(f"  {'phases together':<28} {doc['wall_s']:6.1f} s")
    print(f"  {'the whole process':<28} {wall:6.1f} s")


if __name__ == "__main__":
    main()
