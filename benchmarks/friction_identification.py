"""Friction identification on simulated rigs with random LuGre parameters: errors and calibration.

Draws N rigs (default 20) with LuGre parameters per joint over the plausible range (facts.md's
published sets scaled to this rig, passive σ1), simulates on each a friction-sweep and a
presliding experiment with the rig's disturbances (encoder quantisation, cogging, torque noise,
the PD sweep controller that stick-slips at the slowest plateaus), identifies, and prints per
parameter:

- for values reported ``identified``: the coverage of the ±2σ interval (share of cases with the
  truth inside value ± 2·stderr; goal ≥ 90 %), the share within ±3σ, and the median and worst
  relative error;
- for values reported as a ``bound``: how many and the share that hold (goal 100 %), and how
  tight they are (median of |bound/truth − 1|);
- how many were not determined.

    .venv/bin/python benchmarks/friction_identification.py [N] [SEED] [--logs DIR] [--jobs J]
        [--baseline REV]

``--logs DIR`` keeps the simulated logs there and reuses them on the next run with the same
N and SEED (the simulation is most of the time; re-identifying 20 rigs takes ~2 min).
``--baseline REV`` then identifies every rig's logs again with this tree and with the vsctl of
git revision REV (``git archive``), in two long-lived processes taking the rigs in turn (so
both see the same machine load), and prints the time of each — reading, decoding the encoder
and torque columns, identifying — as CPU seconds and as the ratio REV / this tree, and how far
the two trees' results differ (statuses and notes, the largest relative difference of a value
and of a standard error).
``tests/test_identify_friction.py`` runs the same harness on seeds this script does not use.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vsctl.analysis.friction import FrictionResult, identify
from vsctl.config import load_config
from vsctl.errors import VsctlError
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file

DELTA = 2 * math.pi / 8192
PARAMS = ("fc", "fs", "vs", "sigma2", "sigma0", "sigma1")


def draw(rng: np.random.Generator) -> dict[str, list[float]]:
    """One rig's LuGre parameters for joints 1 and 2: Fc 0.15–0.5 / 0.06–0.25 N·m, Fs/Fc
    1.15–1.6, vs 0.03–0.1 rad/s, σ2 0.05–0.5 / 0.02–0.2 N·m·s/rad, σ0 for a pre-sliding span
    Fs/σ0 of 2–12 encoder counts, σ1 half the passivity limit σ2·Fc/(Fs − Fc)."""
    fc = [rng.uniform(0.15, 0.5), rng.uniform(0.06, 0.25)]
    ratio = [rng.uniform(1.15, 1.6) for _ in range(2)]
    fs = [fc[j] * ratio[j] for j in range(2)]
    vs = [rng.uniform(0.03, 0.1) for _ in range(2)]
    s2 = [rng.uniform(0.05, 0.5), rng.uniform(0.02, 0.2)]
    counts = [rng.uniform(2.0, 12.0) for _ in range(2)]  # pre-sliding Fs/σ0 in counts
    s0 = [fs[j] / (counts[j] * DELTA) for j in range(2)]
    s1 = [0.5 * s2[j] * fc[j] / (fs[j] - fc[j]) for j in range(2)]  # passive
    return {"fc": fc, "fs": fs, "vs": vs, "sigma2": s2, "sigma0": s0, "sigma1": s1}


def simulate_case(truth: dict[str, list[float]], seed: int, folder: Path,
                  extra: Sequence[str] = (), sweep_s: float | None = None) -> list[Path]:
    """A friction sweep and a presliding experiment on the rig ``truth``; reuses logs already
    in ``folder`` that were made from the same parameters."""
    folder.mkdir(parents=True, exist_ok=True)
    stamp = folder / "truth.json"
    paths = [folder / "sweep.mcap", folder / "presliding.mcap"]
    key = {"truth": truth, "seed": seed, "extra": list(extra), "sweep_s": sweep_s}
    if stamp.exists() and json.loads(stamp.read_text()) == key and all(
            p.exists() for p in paths):
        return paths
    overrides = [f"friction.{k}={v}" for k, v in truth.items()] + [f"sim.seed={seed}",
                                                                   *extra]
    cfg = load_config(overrides=overrides)
    simulate_to_file(cfg, paths[0], experiment="friction-sweep", force=True, duration_s=sweep_s)
    simulate_to_file(cfg, paths[1], experiment="presliding", force=True)
    stamp.write_text(json.dumps(key))
    return paths


@dataclass(frozen=True)
class Outcome:
    """One parameter of one joint of one rig, as reported, against the truth."""

    case: int
    joint: int
    param: str
    status: str
    value: float | None
    stderr: float | None
    side: str | None
    truth: float

    @property
    def z(self) -> float:
        """(value − truth)/stderr for an identified value."""
        assert self.value is not None and self.stderr is not None
        return (self.value - self.truth) / self.stderr if self.stderr > 0 else math.inf

    @property
    def rel(self) -> float:
        assert self.value is not None
        return abs(self.value / self.truth - 1.0)

    @property
    def holds(self) -> bool:
        """A bound on the side it names."""
        assert self.value is not None
        return self.value <= self.truth if self.side == "lower" else self.value >= self.truth


def score(case: int, result: FrictionResult, truth: dict[str, list[float]]) -> list[Outcome]:
    out = []
    for j in result.joints:
        for key in PARAMS:
            e = j.params[key]
            out.append(Outcome(case, j.joint, key, e.status, e.value, e.stderr, e.side,
                               truth[key][j.joint - 1]))
    return out


def summary(outcomes: list[Outcome]) -> str:
    head = (f"{'parameter':<9} {'identified':>10} {'±2σ cover':>10} {'±3σ':>6} "
            f"{'median err':>10} {'worst err':>10} {'bounds':>7} {'hold':>6} "
            f"{'bound gap':>9} {'not det.':>8}")
    lines = [head]
    for key in PARAMS:
        rows = [o for o in outcomes if o.param == key]
        ident = [o for o in rows if o.status == "identified"]
        bounds = [o for o in rows if o.status == "bound"]
        nd = sum(o.status == "not determined" for o in rows)
        if ident:
            z = np.array([abs(o.z) for o in ident])
            errs = np.array([o.rel for o in ident])
            part = (f"{len(ident):>10} {100 * np.mean(z <= 2):9.0f}% {100 * np.mean(z <= 3):5.0f}% "
                    f"{100 * np.median(errs):9.2f}% {100 * np.max(errs):9.2f}%")
        else:
            part = f"{0:>10} {'—':>10} {'—':>6} {'—':>10} {'—':>10}"
        if bounds:
            gap = np.median([o.rel for o in bounds])
            bpart = (f"{len(bounds):>7} {100 * np.mean([o.holds for o in bounds]):5.0f}% "
                     f"{100 * gap:8.1f}%")
        else:
            bpart = f"{0:>7} {'—':>6} {'—':>9}"
        lines.append(f"{key:<9} {part} {bpart} {nd:>8}")
    return "\n".join(lines)


def misses(outcomes: list[Outcome]) -> list[str]:
    """Identified values outside ±3σ and bounds that do not hold, one line each."""
    out = []
    for o in outcomes:
        if o.status == "identified" and abs(o.z) > 3:
            out.append(f"case {o.case} joint {o.joint} {o.param}: {o.value:.5g} ± "
                       f"{o.stderr:.2g}, truth {o.truth:.5g} (z = {o.z:+.1f})")
        elif o.status == "bound" and not o.holds:
            out.append(f"case {o.case} joint {o.joint} {o.param}: {o.side} bound "
                       f"{o.value:.5g}, truth {o.truth:.5g}")
    return out


def run_case(args: tuple[int, dict[str, list[float]], Path]) -> tuple[int, list[Outcome], str]:
    """Simulate (or reuse) and identify one rig: (case, outcomes, error text or "")."""
    case, truth, folder = args
    try:
        paths = simulate_case(truth, case, folder)
        result = identify([read_log(p) for p in paths])
    except VsctlError as err:
        return case, [], str(err)
    return case, score(case, result, truth), ""


ROOT = Path(__file__).resolve().parents[1]

# one tree's identification, timed: a process that reads {"paths": [...]} lines on stdin and
# answers each with a line of CPU times and the result (only public API, so that an earlier
# revision runs it too)
WORKER = """
import json, sys, time
from vsctl.analysis.friction import identify
from vsctl.logio import read_log
for line in sys.stdin:
    paths = json.loads(line)["paths"]
    c0 = time.process_time()
    logs = [read_log(p, topics=("/rig/encoder", "/rig/torque", "/rig/events")) for p in paths]
    c1 = time.process_time()
    for log in logs:
        for topic in ("/rig/encoder", "/rig/torque"):
            log.channel(topic).columns
    c2 = time.process_time()
    try:
        result, error = identify(logs).as_dict(), ""
    except Exception as err:  # a VsctlError of either tree: compared, not raised
        result, error = None, str(err)
    c3 = time.process_time()
    print(json.dumps({"read": c1 - c0, "decode": c2 - c1, "identify": c3 - c2,
                      "result": result, "error": error}), flush=True)
"""
PHASES = ("read", "decode", "identify")


class Worker:
    """A :data:`WORKER` process on one source tree."""

    def __init__(self, tree: Path) -> None:
        env = {**os.environ, "PYTHONPATH": str(tree)}
        # run in the tree: ``python -c`` puts the working directory first on sys.path
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER], env=env, text=True,
                                     cwd=tree, stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def identify(self, paths: list[Path]) -> dict[str, object]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps({"paths": [str(p.resolve()) for p in paths]}) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"identification worker exited {self.proc.wait()}")
        return dict(json.loads(line))

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait()


def differences(a: object, b: object, out: dict[str, float], key: str = "") -> list[str]:
    """Where two results differ in anything but a float (paths), and into ``out`` the largest
    relative difference of a value and of a standard error."""
    if isinstance(a, dict) and isinstance(b, dict) and a.keys() == b.keys():
        return [d for k in a for d in differences(a[k], b[k], out, k if k in (
            "stderr", "value") else key)]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for x, y in zip(a, b, strict=True) for d in differences(x, y, out, key)]
    if isinstance(a, float) and isinstance(b, float):
        kind = "stderr" if key == "stderr" else "value"
        rel = abs(a - b) / max(abs(b), 1e-300)
        out[kind] = max(out.get(kind, 0.0), rel)
        return []
    return [] if a == b else [f"{str(a)[:60]} / {str(b)[:60]}"]


def compare_trees(rev: str, cases: list[list[Path]]) -> None:
    """Identify each case's logs with this tree and with revision ``rev`` in turn; print the
    CPU times, their ratios and the results' differences."""
    # imported here, not at the top: the tests import this file as ``benchmarks.friction_
    # identification``, where the sibling ``trees`` is not on sys.path; run as a script it is
    from trees import baseline_tree

    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT, rev: baseline_tree(rev, Path(tmp) / "baseline")}
        workers = {name: Worker(tree) for name, tree in trees.items()}
        try:
            for w in workers.values():
                w.identify(cases[0])  # compile or load each tree's kernels, import scipy
            times: dict[str, dict[str, list[float]]] = {
                name: {ph: [] for ph in PHASES} for name in workers}
            worst: dict[str, float] = {}
            unequal = 0
            for i, paths in enumerate(cases):
                order = list(workers) if i % 2 == 0 else list(workers)[::-1]
                got = {name: workers[name].identify(paths) for name in order}
                for name, g in got.items():
                    for ph in PHASES:
                        times[name][ph].append(float(g[ph]))  # type: ignore[arg-type]
                diff = differences(got["this tree"]["result"], got[rev]["result"], worst)
                diff += differences(got["this tree"]["error"], got[rev]["error"], worst)
                if diff:
                    unequal += 1
                    print(f"case {i}: results differ: {diff[:3]}")
        finally:
            for w in workers.values():
                w.close()
    print(f"\nidentification CPU time per rig, this tree against {rev} (median [min–max] of "
          f"{len(cases)} rigs, the two trees in turn in one run)")
    for ph in PHASES:
        a, b = np.array(times["this tree"][ph]), np.array(times[rev][ph])
        ratio = b / a
        print(f"  {ph:<9} this tree {np.median(a):6.2f} s [{a.min():.2f}–{a.max():.2f}]   "
              f"{rev} {np.median(b):6.2f} s   ratio {np.median(ratio):5.2f}× "
              f"[{ratio.min():.2f}–{ratio.max():.2f}]")
    print(f"  results: statuses, notes and bounds' sides equal on {len(cases) - unequal} of "
          f"{len(cases)} rigs; largest relative difference of a value "
          f"{worst.get('value', 0.0):.1e}, of a standard error {worst.get('stderr', 0.0):.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("n", nargs="?", type=int, default=20)
    ap.add_argument("seed", nargs="?", type=int, default=7)
    ap.add_argument("--logs", type=Path, help="keep (and reuse) the simulated logs here")
    ap.add_argument("--jobs", type=int, default=1, help="rigs run in parallel processes")
    ap.add_argument("--baseline", metavar="REV",
                    help="also time the identification against git revision REV")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    truths = [draw(rng) for _ in range(args.n)]
    outcomes: list[Outcome] = []
    failures = 0
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.logs if args.logs is not None else Path(tmp)
        work = [(case, truth, root / f"seed{args.seed}-case{case:02d}")
                for case, truth in enumerate(truths)]
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            for case, got, error in pool.imap_unordered(run_case, work):
                if error:
                    failures += 1
                    print(f"case {case}: failed: {error}", flush=True)
                    continue
                outcomes += got
                print(f"case {case}: done ({time.perf_counter() - start:.0f} s)", flush=True)
        outcomes.sort(key=lambda o: (o.case, o.joint))
        print(f"\n{args.n} rigs × 2 joints, seed {args.seed} ({failures} failed), "
              f"{time.perf_counter() - start:.0f} s")
        print(summary(outcomes))
        for line in misses(outcomes):
            print("  miss:", line)
        if args.baseline:
            pairs = [[w[2] / "sweep.mcap", w[2] / "presliding.mcap"] for w in work]
            compare_trees(args.baseline, [p for p in pairs if all(x.exists() for x in p)])


if __name__ == "__main__":
    main()
