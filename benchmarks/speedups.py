"""What each of the vsctl program's speed-ups (vsctl/cli/speedups.py) buys and costs.

Whole commands as fresh processes — ``info``, ``check-sliding --no-predict`` and ``report`` of
the same 30 s log — run the way the ``vsctl`` program runs them (``program()``) and with one
speed-up taken away at a time: scipy's BLAS extension loaded alone at numba's first call, and
``gc.freeze()`` there; and with both taken away. CPU time (user + system of the process and its
children), the minimum of ``--repeat`` runs, the variants taking turns so that all see the same
load. Also the cost of the cache's content key (hashing the kernels' sources) in a fresh
process (``--key``: that alone).
Both variants load the kernels from the same warm cache (warmed here first).

    python benchmarks/speedups.py [LOG.mcap] [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

from trees import ROOT, with_bytecode

VARIANTS = {
    "as the program runs (both)": "",
    "without BLAS loaded alone": "speedups.load_blas_alone = lambda: None\n",
    "without gc.freeze": "import gc\ngc.freeze = lambda: None\n",
    "without either": "speedups.load_blas_alone = lambda: None\nimport gc\n"
                      "gc.freeze = lambda: None\n",
}

ENTRY = """
import sys
from vsctl.cli import speedups, main
{change}
main.program()
"""


def cpu_of(argv: list[str], cwd: str) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True, check=False)
    if done.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(argv[3:])}: exit {done.returncode}: {done.stderr}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path, nargs="?",
                    default=ROOT / "firmware_logs" / "sim-circle-sosm-friction.mcap")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--key", action="store_true", help="only the content key's cost")
    args = ap.parse_args()
    if args.key:
        key_cost(args.repeat)
        return
    with_bytecode(ROOT)
    log = str(args.log.resolve())
    with tempfile.TemporaryDirectory() as tmp:
        commands = {"info": ["info", log], "check-sliding --no-predict":
                    ["check-sliding", log, "--no-predict"],
                    "report": ["report", log, "-o", f"{tmp}/r.pdf", "--force"]}
        # warm the cache (and the marker) once, as the first command after installing does
        subprocess.run([sys.executable, "-c", ENTRY.format(change=""), "info", log],
                       cwd=tmp, stdout=subprocess.DEVNULL, check=True)
        best: dict[tuple[str, str], float] = {}
        for _ in range(args.repeat):
            for cname, cargs in commands.items():
                for vname, change in VARIANTS.items():
                    argv = [sys.executable, "-c", ENTRY.format(change=change), *cargs]
                    cpu = cpu_of(argv, tmp)
                    key = (cname, vname)
                    best[key] = min(best.get(key, cpu), cpu)
    load = os.getloadavg()
    print(f"CPU s, minimum of {args.repeat} (load {load[0]:.1f}/{load[1]:.1f}/{load[2]:.1f})")
    print(f"{'command':<28}" + "".join(f"{v:>30}" for v in VARIANTS))
    for cname in commands:
        print(f"{cname:<28}" + "".join(f"{best[(cname, v)]:>30.2f}" for v in VARIANTS))
    print("saved by each (CPU s): BLAS alone / gc.freeze / both")
    for cname in commands:
        both = best[(cname, "as the program runs (both)")]
        print(f"  {cname:<26} {best[(cname, 'without BLAS loaded alone')] - both:+.2f} / "
              f"{best[(cname, 'without gc.freeze')] - both:+.2f} / "
              f"{best[(cname, 'without either')] - both:+.2f}")
    key_cost(args.repeat)


def key_cost(repeat: int) -> None:
    """The content key's cost in a fresh process with numba imported, as a command asks for it
    (numba's cache, or compiling): CPU and wall, minimum of ``repeat``."""
    code = ("import time, numba; from vsctl.cli import speedups; c, w = time.process_time(), "
            "time.perf_counter(); speedups.content_key(); "
            "print(time.process_time() - c, time.perf_counter() - w)")
    runs = [[float(x) for x in subprocess.run([sys.executable, "-c", code], capture_output=True,
                                              text=True, check=True).stdout.split()]
            for _ in range(repeat)]
    print(f"the cache's content key (hashing the kernels' sources) a command: "
          f"{1e3 * min(r[0] for r in runs):.0f} ms CPU, {1e3 * min(r[1] for r in runs):.0f} ms "
          f"wall, minimum of {repeat}")


if __name__ == "__main__":
    main()
