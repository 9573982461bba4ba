"""The reliability campaign's cases, counted: hostile ``configure`` requests against both
daemons (``vsctl rig serve --sim`` and ``vsctl-rigd --sim-hal``), bytes appended after a log's
closing magic, and FIFOs named where vsctl reads a file.

Prints, per part:
- configures: each case of the conformance suite (tests/riglink/test_conformance.py) sent to
  each daemon — refused as invalid-trial, accepted, and how many cases the two daemons decide
  differently (goal 0), then a burst of ``--burst`` random mutations of the trial (types and
  values swapped, seeded) to both: decided differently (goal 0), tracebacks (goal 0);
- appended bytes: 4 tails (1 zero byte, 100 bytes, 1 MiB random, a whole Message record) × 5
  commands (info, replay, velocity, export, report): runs that warned once and exited 3 (goal
  all), that passed as intact (goal 0);
- FIFOs: every place vsctl reads a file given a FIFO (simulate -c, record --token-file, rig
  serve --token-file, vsctl-rigd --token-file, info/replay/velocity/export/report of a log):
  one line and exit 2 (goal all), hangs past 20 s (goal 0).

Usage: python benchmarks/hostile_inputs.py [--burst 200] [--seed 30] [--skip-report]
(needs `make -C rigd`; run from the repository root)
"""

from __future__ import annotations

import argparse
import copy
import os
import random
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the suite's cases and helpers
from tests.rigd.conftest import RIGD, rigd
from tests.riglink.rigtools import VSCTL, daemon, trial_spec
from tests.riglink.test_conformance import REFUSED, TOKEN, _configure


def _verdict(reply: dict[str, Any]) -> str:
    return "accepted" if reply.get("ok") else str(reply.get("error", {}).get("type"))


def _mutant(rng: random.Random, spec: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The trial with one leaf (or a trial key) replaced by a value of another type or range."""
    out = copy.deepcopy(spec)
    node: Any = out
    path: list[str] = []
    while isinstance(node, dict) and node:
        key = rng.choice(sorted(node))
        path.append(key)
        if not isinstance(node[key], dict) or rng.random() < 0.1:
            break
        node = node[key]
    values: list[Any] = [None, True, False, 0, -1, 0.0, 1e308, -1e-300, 2**40, "10", "",
                         [], [0], [0, 0], [-1, -1], [1, 2, 3], {}, {"zzz": 1}]
    value = rng.choice(values)
    node[path[-1]] = value
    return out, f"{'.'.join(path)} = {value!r}"


def configures(burst: int, seed: int, token_file: Path) -> None:
    options = ("--token-file", str(token_file))
    verdicts: dict[str, dict[str, str]] = {}
    rng = random.Random(seed)
    mutants, changes = zip(*(_mutant(rng, trial_spec(1.0, 2.0)) for _ in range(burst)),
                           strict=True)
    mutant_verdicts: dict[str, list[str]] = {}
    for kind in ("python", "rigd"):
        context = daemon(*options) if kind == "python" else rigd(RIGD / "build" / "vsctl-rigd",
                                                                 *options)
        with context as rig:
            for case, change in REFUSED.items():
                spec = trial_spec(1.0, 2.0)
                change(spec)
                verdicts.setdefault(case, {})[kind] = _verdict(_configure(rig.port, spec))
            started = time.monotonic()
            mutant_verdicts[kind] = [_verdict(_configure(rig.port, m)) for m in mutants]
            elapsed = time.monotonic() - started
            tracebacks = rig.log.count("Traceback")
        print(f"configures/{kind}: {len(REFUSED)} campaign cases: "
              f"{sum(v[kind] == 'invalid-trial' for v in verdicts.values())} refused "
              f"invalid-trial, {sum(v[kind] == 'accepted' for v in verdicts.values())} accepted; "
              f"{burst} random mutants in {elapsed:.1f} s: "
              f"{dict(Counter(mutant_verdicts[kind]))}; tracebacks in its log: {tracebacks}")
    differ = [c for c, v in verdicts.items() if v["python"] != v["rigd"]]
    mdiffer = 0
    for change, a, b in zip(changes, mutant_verdicts["python"], mutant_verdicts["rigd"],
                            strict=True):
        if a != b:
            mdiffer += 1
            print(f"  decided differently: {change}: python {a}, rigd {b}")
    print(f"configures: campaign cases decided differently by the two daemons: {len(differ)} "
          f"{differ}; random mutants decided differently: {mdiffer} of {burst} (goal 0, 0)")


def _message_record() -> bytes:
    import struct

    body = struct.pack("<HIQQ", 1, 7, 10**9, 10**9) + b'{"tick": 0}'
    return struct.pack("<BQ", 0x05, len(body)) + body


def _run(args: list[str], timeout: float = 300) -> tuple[int | None, str]:
    try:
        done = subprocess.run([*VSCTL, *args], capture_output=True, text=True, timeout=timeout,
                              stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return None, "hang"
    return done.returncode, done.stderr


def appended(tmp: Path, skip_report: bool) -> None:
    log = tmp / "short.mcap"
    code, err = _run(["simulate", "--duration", "3", "--set", "trajectory.pd_init_s=0.5", "-o",
                      str(log)])
    assert code == 0, err
    import numpy as np

    tails = {"1 zero byte": b"\x00", "100 bytes": bytes(range(100)),
             "1 MiB random": np.random.default_rng(30).bytes(1 << 20),
             "a Message record": _message_record()}
    commands = [["info"], ["replay"], ["velocity"], ["export", "-O", "{tmp}/tables"]]
    if not skip_report:
        commands.append(["report", "-o", "{tmp}/r.pdf"])
    outcome: Counter[str] = Counter()
    for name, tail in tails.items():
        path = tmp / f"tail-{len(tail)}.mcap"
        path.write_bytes(log.read_bytes() + tail)
        for command in commands:
            work = Path(tempfile.mkdtemp(dir=tmp))
            code, err = _run([*[a.format(tmp=work) for a in command], str(path)])
            warned = sum(line.startswith("vsctl: warning:") for line in err.splitlines())
            key = ("warned once, exit 3" if code == 3 and warned == 1 else
                   "passed as intact" if code == 0 and warned == 0 else f"exit {code}, "
                   f"{warned} warnings")
            outcome[key] += 1
            if key != "warned once, exit 3":
                print(f"  appended {name} / {command[0]}: {key}")
    print(f"appended bytes: {len(tails)} tails × {len(commands)} commands: {dict(outcome)}")


def fifos(tmp: Path) -> None:
    fifo = tmp / "fifo"
    os.mkfifo(fifo)
    cases = {
        "simulate -c": ["simulate", "-c", str(fifo), "-o", str(tmp / "x.mcap")],
        "record --token-file": ["record", "--rig", "127.0.0.1:9", "-o", str(tmp / "r.mcap"),
                                "--token-file", str(fifo)],
        "rig serve --token-file": ["rig", "serve", "--sim", "--port", "0", "--token-file",
                                   str(fifo)],
        "info LOG": ["info", str(fifo)], "replay LOG": ["replay", str(fifo)],
        "velocity LOG": ["velocity", str(fifo)],
        "export LOG": ["export", str(fifo), "-O", str(tmp / "t")],
        "report LOG": ["report", str(fifo), "-o", str(tmp / "r.pdf")],
    }
    outcome: Counter[str] = Counter()
    for name, args in cases.items():
        code, err = _run(args, timeout=20)
        lines = err.strip().splitlines()
        ok = code == 2 and len(lines) == 1 and lines[0].startswith("vsctl: error:")
        outcome["one line, exit 2" if ok else "hang" if code is None else f"exit {code}"] += 1
        if not ok:
            print(f"  fifo {name}: {code} {err.strip()[:120]}")
    try:
        done = subprocess.run([str(RIGD / "build" / "vsctl-rigd"), "--sim-hal", "--port", "0",
                               "--token-file", str(fifo)], capture_output=True, text=True,
                              timeout=20)
        ok = done.returncode == 2 and done.stderr.count("\n") == 1
        outcome["one line, exit 2" if ok else f"exit {done.returncode}"] += 1
    except subprocess.TimeoutExpired:
        outcome["hang"] += 1
    print(f"FIFOs: {len(cases) + 1} places a file is read: {dict(outcome)}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--burst", type=int, default=200)
    parser.add_argument("--seed", type=int, default=30)
    parser.add_argument("--skip-report", action="store_true")
    args = parser.parse_args()
    subprocess.run(["make", "-s", "-C", str(RIGD)], check=True)
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        token = tmp / "token"
        token.write_bytes(TOKEN + b"\n")
        configures(args.burst, args.seed, token)
        fifos(tmp)
        appended(tmp, args.skip_report)


if __name__ == "__main__":
    main()
