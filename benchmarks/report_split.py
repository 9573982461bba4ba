"""CPU of each of the two processes that draw one ``vsctl report``: how evenly the pages are
shared (the wall time of the drawing, on a machine with two free cores, is the larger of the
two).

For one 30 s simulated visual-servo trial (the reference configuration, as
``firmware_logs/sim-circle-sosm-friction.mcap``), a fresh process reads the log, computes the
report, draws a throw-away page (as the drawing process does before the report arrives) and
then draws the report with two processes (``vsctl.report.pdf.write_pdf(jobs=2)``): the CPU of
the process that draws and puts the pages together, and of the second one, ``--repeat`` times.
With ``--baseline REV`` the vsctl of git revision REV the same way, its runs alternating with
this tree's. CPU times are measured, not wall times, so a loaded machine shifts them less; the
larger of the two is the drawing's wall time with two free cores.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from trees import baseline_tree, with_bytecode

from vsctl.config import load_config
from vsctl.sim.trial import simulate_to_file

ROOT = Path(__file__).resolve().parents[1]

# run in a fresh process: one report drawn by two processes, the CPU of each
SPLIT = r"""
import json, resource, sys, time
from pathlib import Path
from vsctl.logio.reader import read_log
from vsctl.report import build
from vsctl.report import pdf
rep = build([read_log(Path(sys.argv[2]))])
pdf.warm_up()
children = resource.getrusage(resource.RUSAGE_CHILDREN)
own = time.process_time()
pdf.write_pdf(Path(sys.argv[1]), rep, jobs=2)
own = time.process_time() - own
after = resource.getrusage(resource.RUSAGE_CHILDREN)
other = sum(getattr(after, f) - getattr(children, f) for f in ("ru_utime", "ru_stime"))
print(json.dumps({"own": own, "other": other}))
"""


def split(log: Path, out: Path, env: dict[str, str]) -> dict[str, float]:
    done = subprocess.run([sys.executable, "-c", SPLIT, str(out), str(log)], env=env,
                          cwd=tempfile.gettempdir(), check=True, capture_output=True, text=True)
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="reports drawn by each tree")
    parser.add_argument("--baseline", metavar="REV", help="also time vsctl at git revision REV")
    args = parser.parse_args()
    trees = {"this tree": {**os.environ, "PYTHONPATH": str(with_bytecode(ROOT))}}
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        log = tmp / "circle-sosm-friction.mcap"
        simulate_to_file(load_config(), log)
        if args.baseline:
            trees[f"baseline {args.baseline}"] = {
                **os.environ, "PYTHONPATH": str(baseline_tree(args.baseline, tmp / "base"))}
        for env in trees.values():  # warm-up: bytecode, compiled kernels
            split(log, tmp / "warm.pdf", env)
        runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
        for _ in range(args.repeat):
            for name, env in trees.items():  # alternating: both see the same load
                runs[name].append(split(log, tmp / "r.pdf", env))
    load = os.getloadavg()[0]
    print(f"CPU of the two drawing processes of one 30 s trial's report, {args.repeat} runs "
          f"each (load average {load:.1f} at the end): the one that draws and puts the pages "
          "together / the second, per run; the larger of the two (min, median)")
    for name, got in runs.items():
        larger = sorted(max(r["own"], r["other"]) for r in got)
        pairs = ", ".join(f"{r['own']:.2f}/{r['other']:.2f}" for r in got)
        print(f"  {name:<24} {pairs}   larger: {larger[0]:.2f} s, "
              f"{larger[len(larger) // 2]:.2f} s")


if __name__ == "__main__":
    main()
