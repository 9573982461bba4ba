"""What every command pays before and around its own work, this tree against ``--baseline REV``
in one run: numba's import and first (cached) call, vsctl's imports, reading a 30 s log into
columns and the report's analyses, each in a fresh process; and whole commands (``report``,
``simulate``, ``replay``, ``velocity``, ``check-sliding --no-predict``) of the same log.

CPU time (user + system, the process and its children), the minimum of ``--repeat`` runs, the
trees taking turns so that both see the same load. Both trees start from bytecode
(``trees.with_bytecode``) and from a warm JIT cache of their own (warmed here first: a baseline
tree compiles every kernel once, about a minute). Run by ``speed.py --baseline REV`` or alone:

    python benchmarks/fixed_cost.py LOG.mcap --baseline REV [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

from trees import ROOT, baseline_tree, with_bytecode

# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
ENTRY = [sys.executable, "-c", PROGRAM]

# a fresh process: CPU of each phase, as the report's computing process runs them
PHASES = r"""
import json, sys, time
from pathlib import Path
c = time.process_time
marks = [c()]
import vsctl.jit
marks.append(c())
from vsctl.logio.reader import read_log
from vsctl.report import build
from vsctl.report import data  # noqa: F401 - the analyses' modules, imported by build
marks.append(c())
from vsctl.warmup import warm_up_reader
warm_up_reader()  # numba's first call: a reader kernel loaded from the cache
marks.append(c())
log = read_log(Path(sys.argv[1]))
for channel in log.channels.values():
    channel.columns
marks.append(c())
build([log])
marks.append(c())
import vsctl
names = ["numba import", "vsctl imports", "numba first call", "read + columns", "analyses"]
print(json.dumps({"vsctl": vsctl.__file__, **{n: b - a for n, a, b in
                                               zip(names, marks, marks[1:])}}))
"""


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(args: list[str], env: dict[str, str], cwd: str) -> tuple[float, str]:
    """(CPU seconds, stdout) of one process; its exit status is not checked (check-sliding
    exits 1 when the condition did not hold)."""
    before = children_cpu()
    done = subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True, check=False)
    if done.returncode not in (0, 1):
        raise SystemExit(f"fixed_cost: {args[3:]} exited {done.returncode}: {done.stderr}")
    return children_cpu() - before, done.stdout


def measure(log: Path, baseline: str, repeat: int) -> None:
    with tempfile.TemporaryDirectory(prefix="vsctl-fixed-") as tmp:
        trees = {"this tree": with_bytecode(ROOT),
                 baseline: baseline_tree(baseline, Path(tmp) / "baseline")}
        envs = {name: {**os.environ, "PYTHONPATH": str(tree)} for name, tree in trees.items()}
        for env in envs.values():  # each tree's own kernels in its own cache folder
            subprocess.run([sys.executable, "-c", "from vsctl.warmup import warm_up; warm_up()"],
                           env=env, cwd=tmp, check=True, capture_output=True)
        out = str(Path(tmp) / "out")
        commands = {
            "report, one 30 s trial": ["report", str(log), "-o", out + ".pdf", "--force", "-q"],
            "simulate, 30 s paper trial": ["simulate", "-o", out + ".mcap", "--force", "-q"],
            "replay (open loop)": ["replay", str(log)],
            "velocity": ["velocity", str(log)],
            "check-sliding --no-predict": ["check-sliding", str(log), "--no-predict"],
        }
        phases: dict[str, dict[str, float]] = {}
        whole: dict[tuple[str, str], float] = {}
        print(f"fixed costs, CPU s, min of {repeat}, the trees in turn "
              f"(load {os.getloadavg()[0]:.1f}):")
        for _ in range(repeat):
            for name, env in envs.items():
                _, text = run([sys.executable, "-c", PHASES, str(log)], env, tmp)
                got = json.loads(text.strip().splitlines()[-1])
                if not got.pop("vsctl").startswith(str(trees[name])):
                    raise SystemExit(f"fixed_cost: {name} did not import its own vsctl")
                mine = phases.setdefault(name, {})
                for phase, seconds in got.items():
                    mine[phase] = min(mine.get(phase, seconds), seconds)
                for what, args in commands.items():
                    cpu, _ = run([*ENTRY, *args], env, tmp)
                    whole[(what, name)] = min(whole.get((what, name), cpu), cpu)
        names = list(envs)
        print(f"  {'phase (fresh process)':<32} " + "  ".join(f"{n:>12}" for n in names))
        for phase in phases[names[0]]:
            print(f"  {phase:<32} " + "  ".join(f"{phases[n][phase]:12.3f}" for n in names))
        print(f"  {'whole command':<32} " + "  ".join(f"{n:>12}" for n in names) + "   saved")
        for what in commands:
            a, b = whole[(what, names[0])], whole[(what, names[1])]
            print(f"  {what:<32} {a:12.2f}  {b:12.2f}   {b - a:+.2f} s ({b / a:.2f}x)")
        print(f"  (load {os.getloadavg()[0]:.1f} at the end)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path)
    ap.add_argument("--baseline", required=True, metavar="REV")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    measure(args.log.resolve(), args.baseline, args.repeat)


if __name__ == "__main__":
    main()
