"""How long ``vsctl demo`` takes, phase by phase (the README quotes the total).

Runs the command line's demo as a fresh process (``vsctl demo --json -q``) in a temporary
folder and prints the wall time of each phase, as the demo measures them (in the process that
ran the phase), of all of them together and of the whole process (Python's start and imports
included), and the CPU time of the process and of the ones it started.

This tree runs twice per round: with ``VSCTL_REPORT_JOBS=2`` and ``VSCTL_DEMO_JOBS=2`` (the
demo's own knob; an earlier tree reads the first for both) (a second core taken as free: the
friction branch in a process of its own, the report drawn by drawing processes — what the demo
does on a quiet 2-core machine) and ``=1`` (everything in one process: what it does on a busy
one). With ``--baseline REV`` the vsctl of git revision REV (``git archive``, kept in the
temporary folder under its commit so its compiled kernels are cached across runs) runs the
same two ways, the runs alternating so that all see the same load, and the ratios are printed.
Every tree is compiled to bytecode (``trees.with_bytecode``, as an install has it) and first
runs ``vsctl demo --short`` once (its kernels compiled or loaded), which is not timed. The
machine is shared: compare the ratios of one run, and read the figures with the load average
printed.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import orjson
from trees import ROOT, baseline_tree, with_bytecode

# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
ENTRY = [sys.executable, "-c", PROGRAM]
# `python -c` puts the working directory first on sys.path: run elsewhere than the repository
NEUTRAL = Path(tempfile.gettempdir())


def children_cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


@dataclass(frozen=True)
class Run:
    phase_s: dict[str, float]  # each phase's wall time, as the demo measured it
    wall_s: float  # the phases together, as the demo measured them
    process_s: float  # the whole process, start-up and imports included
    cpu_s: float  # CPU of the process and of the processes it started
    parallel: bool | None  # the friction branch ran in a process of its own (None: not said)
    cpu_of: dict[str, float]  # CPU by process, as the demo counts it (empty: not said)


def run_demo(env: dict[str, str], out: Path, *, short: bool = False) -> Run:
    """One demo as a fresh process."""
    out.mkdir(parents=True, exist_ok=True)
    cpu, start = children_cpu(), time.perf_counter()
    done = subprocess.run([*ENTRY, "demo", "--json", "-q", "-O", str(out),
                           *(["--short"] if short else [])], capture_output=True, text=True,
                          check=False, env=env, cwd=NEUTRAL)
    wall, cpu = time.perf_counter() - start, children_cpu() - cpu
    if done.returncode != 0:
        sys.exit(f"vsctl demo exited {done.returncode}: {done.stderr.strip()}")
    doc = orjson.loads(done.stdout)
    return Run(doc["phase_s"], doc["wall_s"], wall, cpu, doc.get("parallel"),
               doc.get("cpu_s", {}))


def vsctl_of(env: dict[str, str]) -> Path:
    done = subprocess.run([sys.executable, "-c", "import vsctl; print(vsctl.__file__)"],
                          env=env, cwd=NEUTRAL, check=True, capture_output=True, text=True)
    return Path(done.stdout.strip()).parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", metavar="REV", help="also time vsctl at git revision REV")
    parser.add_argument("--repeat", type=int, default=1, help="rounds (the best is printed)")
    args = parser.parse_args()
    trees = {"this tree": ROOT}
    if args.baseline:
        sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.baseline],
                             check=True, capture_output=True, text=True).stdout.strip()
        kept = NEUTRAL / f"vsctl-demo-baseline-{sha}"
        if not (kept / "vsctl").is_dir():
            baseline_tree(sha, kept)
        trees[f"baseline {args.baseline}"] = kept
    variants: dict[str, dict[str, str]] = {}
    for name, tree in trees.items():
        env = {**os.environ, "PYTHONPATH": str(tree)}
        if vsctl_of(env) != tree / "vsctl":
            sys.exit(f"demo_time: {name} imports vsctl from {vsctl_of(env)}")
        with_bytecode(tree)  # each demo starts as an install starts it: from bytecode
        for jobs in ("2", "1"):
            variants[f"{name}, VSCTL_REPORT_JOBS={jobs}"] = {**env, "VSCTL_REPORT_JOBS": jobs,
                                                          "VSCTL_DEMO_JOBS": jobs}
    best: dict[str, Run] = {}
    with tempfile.TemporaryDirectory(prefix="vsctl-demo-") as tmp:
        for name in trees:  # untimed: kernels compiled or loaded
            run_demo(variants[f"{name}, VSCTL_REPORT_JOBS=1"], Path(tmp) / "warm", short=True)
        load = [os.getloadavg()[0]]
        for _ in range(args.repeat):
            for name, env in variants.items():  # alternating: all see the same load
                got = run_demo(env, Path(tmp) / "runs")
                if name not in best or got.process_s < best[name].process_s:
                    best[name] = got
        load.append(os.getloadavg()[0])
    print(f"vsctl demo on {os.cpu_count()} cores, load average {load[0]:.1f} at the start, "
          f"{load[1]:.1f} at the end (1 min); best of {args.repeat} by the whole process")
    names = list(variants)
    print(f"  {'':<28}" + "".join(f"{n.split(', ')[0]:>26}" for n in names))
    print(f"  {'':<28}" + "".join(f"{n.split(', ')[1]:>26}" for n in names))
    for phase in best[names[0]].phase_s:
        print(f"  {phase:<28}" + "".join(
            f"{best[n].phase_s.get(phase, float('nan')):24.1f} s" for n in names))
    for label, row in (("phases together", [best[n].wall_s for n in names]),
                       ("the whole process", [best[n].process_s for n in names]),
                       ("CPU, all its processes", [best[n].cpu_s for n in names])):
        print(f"  {label:<28}" + "".join(f"{x:24.1f} s" for x in row))
    for part in ("this process", "friction branch", "twin", "drawing processes"):
        print(f"  {'  CPU, ' + part:<28}" + "".join(
            f"{best[n].cpu_of[part]:24.1f} s" if part in best[n].cpu_of else f"{'not said':>26}"
            for n in names))
    print(f"  {'friction branch forked':<28}" + "".join(
        f"{'not said' if best[n].parallel is None else str(best[n].parallel).lower():>26}"
        for n in names))
    if args.baseline:
        for jobs in ("2", "1"):
            mine, base = (best[f"{t}, VSCTL_REPORT_JOBS={jobs}"] for t in trees)
            print(f"  ratio baseline / this tree, whole process, VSCTL_REPORT_JOBS={jobs}: "
                  f"{base.process_s / mine.process_s:.2f}×")


if __name__ == "__main__":
    main()
