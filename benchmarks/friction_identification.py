"""Friction identification on simulated sweeps with random LuGre parameters.

Draws N parameter sets (default 20) per joint from ranges around the published sets of
facts.md scaled to this rig, simulates a friction-sweep and a presliding experiment with the
rig's noise (encoder quantisation, cogging, torque noise, the PD sweep controller), identifies,
and prints error statistics per parameter (median and worst |relative error|), and for σ0 how
often it was identified and whether every reported bound was correct.

    .venv/bin/python benchmarks/friction_identification.py [N] [SEED]
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from vsctl.analysis.friction import identify
from vsctl.config import load_config
from vsctl.errors import VsctlError
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file

DELTA = 2 * math.pi / 8192


def draw(rng: np.random.Generator) -> dict[str, list[float]]:
    fc = [rng.uniform(0.15, 0.5), rng.uniform(0.06, 0.25)]
    ratio = [rng.uniform(1.15, 1.6) for _ in range(2)]
    fs = [fc[j] * ratio[j] for j in range(2)]
    vs = [rng.uniform(0.03, 0.1) for _ in range(2)]
    s2 = [rng.uniform(0.05, 0.5), rng.uniform(0.02, 0.2)]
    counts = [rng.uniform(2.0, 12.0) for _ in range(2)]  # pre-sliding Fs/σ0 in counts
    s0 = [fs[j] / (counts[j] * DELTA) for j in range(2)]
    s1 = [0.5 * s2[j] * fc[j] / (fs[j] - fc[j]) for j in range(2)]  # passive
    return {"fc": fc, "fs": fs, "vs": vs, "sigma2": s2, "sigma0": s0, "sigma1": s1}


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    rng = np.random.default_rng(int(sys.argv[2]) if len(sys.argv) > 2 else 7)
    errors: dict[str, list[float]] = {k: [] for k in ("fc", "fs", "vs", "sigma2", "sigma0")}
    s0_identified = s0_bounds = s0_bad_bounds = failures = 0
    s0_small_identified = 0  # identified although the true pre-sliding is < 5 counts
    with tempfile.TemporaryDirectory() as tmp:
        for case in range(n):
            truth = draw(rng)
            overrides = [f"friction.{k}={v}" for k, v in truth.items()]
            overrides.append(f"sim.seed={case}")
            try:
                cfg = load_config(overrides=overrides)
                sweep, pre = Path(tmp) / "s.mcap", Path(tmp) / "p.mcap"
                simulate_to_file(cfg, sweep, experiment="friction-sweep", force=True)
                simulate_to_file(cfg, pre, experiment="presliding", force=True)
                result = identify([read_log(sweep), read_log(pre)])
            except VsctlError as err:
                failures += 1
                print(f"case {case}: failed: {err}", flush=True)
                continue
            for j in result.joints:
                i = j.joint - 1
                for key in ("fc", "fs", "vs", "sigma2"):
                    errors[key].append(abs(j.params[key].value / truth[key][i] - 1))
                s0 = j.params["sigma0"]
                true_counts = truth["fs"][i] / truth["sigma0"][i] / DELTA
                if s0.status == "identified" and true_counts >= 5:
                    s0_identified += 1
                    errors["sigma0"].append(abs(s0.value / truth["sigma0"][i] - 1))
                elif s0.status == "identified":
                    s0_small_identified += 1
                elif s0.status == "bound":
                    s0_bounds += 1
                    s0_bad_bounds += int(s0.value > truth["sigma0"][i])
            print(f"case {case}: done", flush=True)
    print(f"\n{n} cases x 2 joints ({failures} failed)")
    print(f"{'parameter':<10} {'median |err|':>12} {'worst |err|':>12} {'cases':>6}")
    for key, errs in errors.items():
        if errs:
            print(f"{key:<10} {100 * np.median(errs):11.2f}% {100 * np.max(errs):11.2f}% "
                  f"{len(errs):6d}")
    print(f"σ0: identified {s0_identified} with ≥ 5 counts of true pre-sliding (errors above), "
          f"{s0_small_identified} identified with < 5, bound {s0_bounds} "
          f"(bounds above the truth: {s0_bad_bounds})")


if __name__ == "__main__":
    main()
