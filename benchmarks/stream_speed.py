"""The three sources into the one writer, this tree against an earlier revision in one run:
``vsctl simulate`` of the paper's 30 s trial to a file, the open-loop replay of that trial
with ``-o`` (the replayed file written), and the recorder as fast as it goes (a daemon
replaying pre-encoded frames of the 30 s trial, :func:`record_speed.max_rate`); the writer
alone on the simulated trial's blocks held in memory and the recorder's clock remap of the
log it recorded (best of 3 in the process); the simulated rig daemon's trial runner at
``--speed max`` drained by a reader in the process.

Each measurement runs in a fresh process of the tree's own ``vsctl`` (``PYTHONPATH``), in
process (imports and start-up left out); the trees alternate round by round, so both see the
same load, and the best of ``--repeat`` rounds is printed with the ratio baseline / this tree
(above 1: this tree is faster).

    python benchmarks/stream_speed.py --baseline REV [--repeat 3]
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import orjson
from trees import ROOT, baseline_tree, with_bytecode

NEUTRAL = Path(tempfile.gettempdir())
HERE = Path(__file__).resolve().parent


def measure() -> dict[str, float]:
    """This process's tree: the four times, in s."""
    from record_speed import max_rate

    from vsctl.config import load_config
    from vsctl.logio import read_log
    from vsctl.logio.writer import LogWriter, TrialMetadata
    from vsctl.replay import open_loop, replay_config
    from vsctl.sim.log_blocks import trial_blocks
    from vsctl.sim.trial import SIM_TOPICS, simulate_to_file

    config = load_config()
    blocks = list(trial_blocks(config))
    write_s = float("inf")
    for _ in range(3):  # the writer alone, on the simulated trial's blocks held in memory
        writer = LogWriter(io.BytesIO(), TrialMetadata("visual-servo", "sim", "bench", {}),
                           topics=SIM_TOPICS)
        start = time.perf_counter()
        for block in blocks:
            writer.take(block)
        writer.finish()
        write_s = min(write_s, time.perf_counter() - start)
    with tempfile.TemporaryDirectory() as tmp:
        log_path = Path(tmp) / "trial.mcap"
        start = time.perf_counter()
        simulate_to_file(config, log_path)
        simulate_s = time.perf_counter() - start
        log = read_log(log_path)
        replay_config(log)
        start = time.perf_counter()
        open_loop(log, replay_config(log), output=Path(tmp) / "replayed.mcap")
        replay_s = time.perf_counter() - start
        _, record_s = max_rate(Path(tmp))
        remap_s = remap(Path(tmp) / "max.mcap")
    return {"simulate 30 s to a file": simulate_s, "replay open loop with -o": replay_s,
            "record as fast as it goes": record_s, "writing the 30 s trial's blocks": write_s,
            "clock remap of the recorded log": remap_s, "rig daemon --speed max, 30 s": rig_s()}


def remap(path: Path) -> float:
    """The recorder's clock remap of the 30 s log it recorded: the rewrite alone (the log
    scanned before), best of 3."""
    from vsctl.logio.clock import clock_shift_ns, write_remapped
    from vsctl.logio.reader import scan

    raw = scan(path)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        write_remapped(raw, io.BytesIO(), clock_shift_ns(raw))
        best = min(best, time.perf_counter() - start)
    return best


def rig_s() -> float:
    """The simulated rig daemon's trial runner at ``--speed max`` (a 30 s trial, set-up
    included) drained by one reader in this process, as the daemon's sender takes it."""
    from vsctl.config import load_config
    from vsctl.control.trial import make_controller
    from vsctl.riglink.runner import TrialRun

    config = load_config()
    run = TrialRun("bench", make_controller(config, "visual-servo"), config, 30.0, 2.0,
                   speed="max", buffer_s=10.0, notify=lambda: None, log=lambda line: None)
    cursor, _ = run.cursor_from({})
    start = time.perf_counter()
    run.start()
    while not run.at_end(cursor):
        if not run.take(cursor, 1 << 18):
            time.sleep(0.001)
    return time.perf_counter() - start


def run(tree: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tree), str(HERE)])}
    done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--measure"],
                          env=env, cwd=NEUTRAL, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        sys.exit(f"stream_speed: {tree}: {done.stderr.strip()}")
    got = orjson.loads(done.stdout.strip().splitlines()[-1])
    if not str(got.pop("tree")).startswith(str(tree)):
        sys.exit(f"stream_speed: {tree} was not the tree imported")
    return {key: float(value) for key, value in got.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", metavar="REV")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        import vsctl

        print(orjson.dumps({**measure(), "tree": vsctl.__file__}).decode())
        return
    if args.baseline is None:
        parser.error("--baseline REV is needed: the revision to compare with")
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.baseline],
                         check=True, capture_output=True, text=True).stdout.strip()
    base = NEUTRAL / f"vsctl-stream-baseline-{sha}"
    if not (base / "vsctl").is_dir():
        baseline_tree(sha, base)
    trees = {f"baseline {sha}": base, "this tree": with_bytecode(ROOT)}
    for tree in trees.values():  # untimed: kernels compiled or loaded
        run(tree)
    best: dict[str, dict[str, float]] = {}
    load = [os.getloadavg()[0]]
    for _ in range(args.repeat):
        for name, tree in trees.items():
            got = run(tree)
            mine = best.setdefault(name, got)
            for key, value in got.items():
                mine[key] = min(mine[key], value)
    load.append(os.getloadavg()[0])
    names = list(trees)
    print(f"on {os.cpu_count()} cores, load average {load[0]:.1f} at the start, {load[1]:.1f} "
          f"at the end (1 min); best of {args.repeat}, in process")
    print(f"  {'':<28}" + "".join(f"{n:>20}" for n in names) + f"{'ratio':>8}")
    for key in best[names[0]]:
        a, b = best[names[0]][key], best[names[1]][key]
        print(f"  {key:<28}" + "".join(f"{best[n][key]:18.2f} s" for n in names)
              + f"{a / b:8.2f}")


if __name__ == "__main__":
    main()
