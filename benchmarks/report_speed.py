"""Speed of ``vsctl report`` (target: one 30 s trial ≤ 3 s on a quiet 2-core machine).

For one 30 s simulated visual-servo trial, and for two compared, prints

- the whole command — a fresh ``vsctl report`` process: start-up, imports, reading, analyses,
  drawing, writing — best of ``--repeat`` runs after one warm-up, as wall time and as CPU time
  (the CPU time of the process and of the ones that draw): as this tree decides by the load
  average, and forced with ``VSCTL_REPORT_JOBS=1`` (everything in one process) and ``=2`` (a
  drawing process started before the logs are read, drawing with a second one; what the
  command does on a quiet 2-core machine);
- its phases, timed inside one fresh process the way the command runs them: import, load
  (``read_log``), compute (``vsctl.report.build``: every analysis, with the modules it imports
  on first use), draw (the pages saved as PDF) and write (outline, metadata, the parts put
  together);
- with ``--baseline REV``: the whole command of the vsctl of git revision REV (extracted with
  ``git archive`` into a temporary folder), its runs alternating with this tree's so both see
  the same load, and the ratio of the two.

The machine is shared: the load average and a CPU-bound reference loop timed in the same run
say how loaded it was; compare ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from trees import baseline_tree, with_bytecode

from vsctl.config import load_config
from vsctl.sim.trial import simulate_to_file

ROOT = Path(__file__).resolve().parents[1]
# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
ENTRY = [sys.executable, "-c", PROGRAM]
# `python -c` puts the working directory first on sys.path, before PYTHONPATH: run from the
# repository root, every tree would import the root's vsctl. The subprocesses run here instead
# (and vsctl_of checks which vsctl each imports).
NEUTRAL = Path(tempfile.gettempdir())


def vsctl_of(env: dict[str, str]) -> str:
    """The folder of the vsctl package a subprocess with ``env`` imports."""
    done = subprocess.run([sys.executable, "-c", "import vsctl; print(vsctl.__file__)"],
                          env=env, cwd=NEUTRAL, check=True, capture_output=True, text=True)
    return str(Path(done.stdout.strip()).parent)

# run in a fresh process: the phases of one report as vsctl.report.make_report runs them
PHASES = r"""
import inspect, json, resource, sys, time
from pathlib import Path
clock = {"wall": time.perf_counter, "cpu": lambda: time.process_time() + sum(
    getattr(resource.getrusage(resource.RUSAGE_CHILDREN), f) for f in ("ru_utime", "ru_stime"))}
marks = [{k: c() for k, c in clock.items()}]
def mark():
    marks.append({k: c() for k, c in clock.items()})
from vsctl.logio.reader import read_log
from vsctl.report import build
from vsctl.report.pdf import write_pdf
mark()
logs = [read_log(Path(p)) for p in sys.argv[3:]]
mark()
rep = build(logs)
mark()
if "timings" in inspect.signature(write_pdf).parameters:
    timings = {}
    jobs = int(sys.argv[2]) or None
    write_pdf(Path(sys.argv[1]), rep, jobs=jobs, timings=timings)
    mark()
    split = timings["draw"] / (timings["draw"] + timings["write"])
else:  # an older vsctl: drawing and writing timed together
    write_pdf(Path(sys.argv[1]), rep)
    mark()
    split = 1.0
out = {}
for kind in clock:
    d = [b[kind] - a[kind] for a, b in zip(marks, marks[1:])]
    out[kind] = {"import": d[0], "load": d[1], "compute": d[2], "draw": d[3] * split,
                 "write": d[3] * (1 - split)}
print(json.dumps(out))
"""

def reference_loop() -> float:
    """Seconds for a fixed pure-Python loop (≈ 0.1 s on an idle core of this class)."""
    start = time.perf_counter()
    x = 0
    for i in range(2_000_000):
        x += i
    return time.perf_counter() - start


def run_command(logs: list[Path], out: Path, env: dict[str, str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one ``vsctl report`` process (CPU: it and its children)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([*ENTRY, "report", *map(str, logs), "-o", str(out), "--force", "-q"],
                   env=env, cwd=NEUTRAL, check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def phases(logs: list[Path], out: Path, env: dict[str, str], jobs: int = 0
           ) -> dict[str, dict[str, float]]:
    """{"wall": {phase: s}, "cpu": {phase: s}} of one report in a fresh process (CPU: the
    process and the one that draws half the pages); ``jobs``: drawing processes (0: the
    default)."""
    done = subprocess.run([sys.executable, "-c", PHASES, str(out), str(jobs), *map(str, logs)],
                          env=env, cwd=NEUTRAL, check=True, capture_output=True, text=True)
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def best_of(runs: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    """Each phase's smallest wall and CPU time over ``runs`` (the least disturbed)."""
    return {kind: {phase: min(r[kind][phase] for r in runs) for phase in runs[0][kind]}
            for kind in runs[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed runs of each command")
    parser.add_argument("--baseline", metavar="REV", help="also time vsctl at git revision REV")
    parser.add_argument("--trials", choices=("1", "2", "both"), default="both",
                        help="report one trial, two compared, or both (default)")
    args = parser.parse_args()
    here = {**os.environ, "PYTHONPATH": str(with_bytecode(ROOT))}
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        one = [tmp / "circle-sosm-friction.mcap"]
        two = [*one, tmp / "circle-sosm.mcap"]
        simulate_to_file(load_config(), one[0])
        simulate_to_file(load_config(overrides=["controller.kind=sosm"]), two[1])
        base = f"baseline {args.baseline}"
        envs = {"this tree": here,
                "this tree, VSCTL_REPORT_JOBS=1": {**here, "VSCTL_REPORT_JOBS": "1"},
                "this tree, VSCTL_REPORT_JOBS=2": {**here, "VSCTL_REPORT_JOBS": "2"}}
        if args.baseline:
            base_tree = baseline_tree(args.baseline, tmp / "baseline")
            envs[base] = {**os.environ, "PYTHONPATH": str(base_tree)}
        for name, env in envs.items():
            where = vsctl_of(env)
            want = base_tree if name == base else ROOT
            if Path(where) != want / "vsctl":
                raise SystemExit(f"report_speed: {name} imports vsctl from {where}")
        cases = {"one trial": one, "two trials": two}
        if args.trials != "both":
            cases = {k: v for k, v in cases.items() if k.startswith(
                "one" if args.trials == "1" else "two")}
        best: dict[tuple[str, str], tuple[float, float]] = {}
        load_before = os.getloadavg()
        ref = [reference_loop()]
        for case, logs in cases.items():
            for env in envs.values():  # warm-up: .pyc files, compiled kernels, disk cache
                run_command(logs, tmp / "warm.pdf", env)
            for _ in range(args.repeat):
                for name, env in envs.items():  # alternating: both see the same load
                    got = run_command(logs, tmp / "r.pdf", env)
                    key = (case, name)
                    best[key] = min(best.get(key, got), got)
            ref.append(reference_loop())
        # phases, best of --repeat, alternating: each tree drawing in one process (the CPU of
        # each phase compared), and this tree in two
        one, two = "this tree, one drawing process", "this tree, two drawing processes"
        variants = {one: (here, 1), two: (here, 2)}
        if args.baseline:
            variants[f"baseline {args.baseline}, one drawing process"] = (envs[base], 1)
        runs: dict[tuple[str, str], list[dict[str, dict[str, float]]]] = {}
        for _ in range(args.repeat):
            for case, logs in cases.items():
                for name, (env, jobs) in variants.items():
                    runs.setdefault((case, name), []).append(
                        phases(logs, tmp / "p.pdf", env, jobs))
        parts = {key: best_of(got) for key, got in runs.items()}
        ref.append(reference_loop())
        load_after = os.getloadavg()
    print(f"vsctl report, 30 s simulated visual-servo trials; {os.cpu_count()} cores; load "
          f"average {load_before[0]:.1f} → {load_after[0]:.1f} (1 min); reference loop "
          f"{min(ref):.3f}–{max(ref):.3f} s (≈ 0.1 s on an idle core)")
    print("  this tree draws in other processes when a second core is free (1-min load average "
          "≤ cores − 1): at the load at the end of this run, "
          + ("yes" if load_after[0] <= (os.cpu_count() or 1) - 1 else "no"))
    head = "".join(f"{c:>12}" for c in cases)
    print(f"{'':60}{head}")
    for name in envs:
        print(f"  whole command, wall (best of {args.repeat}), {name}{'':<60}"[:60]
              + "".join(f"{best[(c, name)][0]:11.2f}s" for c in cases))
        print(f"  whole command, CPU, {name}{'':<60}"[:60]
              + "".join(f"{best[(c, name)][1]:11.2f}s" for c in cases))
    if args.baseline:
        for name in (n for n in envs if n.startswith("this tree")):
            print(f"  ratio baseline / {name}, wall{'':<60}"[:60]
                  + "".join(f"{best[(c, base)][0] / best[(c, name)][0]:11.2f}×"
                            for c in cases))
    for name in variants:
        for kind in ("wall", "cpu"):
            print(f"  phases, {name}, {kind} (best of {args.repeat}):")
            for phase in ("import", "load", "compute", "draw", "write"):
                print(f"    {phase:<48}"
                      + "".join(f"{parts[(c, name)][kind][phase]:11.2f}s" for c in cases))
            print(f"    {'sum':<48}"
                  + "".join(f"{sum(parts[(c, name)][kind].values()):11.2f}s" for c in cases))
    if args.baseline:
        base_one = f"baseline {args.baseline}, one drawing process"
        print("  ratio baseline / this tree, CPU of each phase, one drawing process each (best "
              "of each):")

        def cpu(case: str, name: str, phase: str) -> float:
            got = parts[(case, name)]["cpu"]
            return got["draw"] + got["write"] if phase == "draw and write" else got[phase]

        for phase in ("import", "load", "compute", "draw and write"):
            print(f"    {phase:<48}" + "".join(
                f"{cpu(c, base_one, phase) / cpu(c, one, phase):11.2f}×" for c in cases))
        print("  ratio baseline (one drawing process) / this tree, wall of drawing and writing "
              "(best of each):")

        def wall(case: str, name: str) -> float:
            got = parts[(case, name)]["wall"]
            return got["draw"] + got["write"]

        for name in (one, two):
            print(f"    {name:<48}" + "".join(
                f"{wall(c, base_one) / wall(c, name):11.2f}×" for c in cases))
    print("target: one trial ≤ 3 s on a quiet 2-core machine (whole command, wall)")


if __name__ == "__main__":
    main()
