"""The replay gate (``vsctl validate-twin``) on the reference rig: how it judges logs of the
reference plant (false alarms) and of other plants (misses) against the nominal plant file.

Each log is simulated as a lab's would be written: the firmware is the reference rig's
configuration (its ``rig_config``), the plant another (a plant file), the sensor seed one of
``--logs`` seeds. Every log is gated against the nominal plant (the reference rig's) and against
its own plant. Prints, per plant, the gate's ratios (gap / noise floor, RMS over the last 10 s)
and how many logs passed. ``--duration`` is the whole trial (2 s PD initialisation included).

    .venv/bin/python benchmarks/twin_gate.py --logs 5 --duration 30
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from vsctl.calibration.twin_gate import FACTOR, gate_log
from vsctl.config import load_config
from vsctl.config.plant import plant_toml
from vsctl.logio.reader import read_log
from vsctl.sim.trial import simulate_to_file

# name → overrides of the reference plant (each within the ranges of docs/twin.md)
PLANTS: dict[str, tuple[str, ...]] = {
    "reference": (),
    "masses +19/+23 %": ("robot.m=[8.0, 2.5]",),
    "lengths +5/-3 %": ("robot.l=[0.42, 0.29]",),
    "friction Fc, Fs +29/+30 %": ("friction.fc=[0.45, 0.2]", "friction.fs=[0.65, 0.28]"),
    "camera θ +0.05 rad": ("camera.theta=0.15",),
    "latency 50 ms": ("camera.latency_s=0.05",),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=5, help="logs (sensor seeds) per plant")
    ap.add_argument("--duration", type=float, default=30.0, help="trial length, s")
    ap.add_argument("--seeds", type=int, default=3, help="twin runs per log")
    args = ap.parse_args()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        nominal = d / "nominal.toml"
        nominal.write_text(plant_toml(load_config(), "the reference rig's plant"))
        print(f"{args.logs} logs a plant, {args.duration:g} s trials, {args.seeds} twin runs a "
              f"log; ratio = RMS gap / noise floor over the last 10 s (fails above {FACTOR:g})")
        print(f"{'plant':<26} {'gated against':<10} {'passed':>7}  worst ratio: joint angle "
              "j1/j2, torque j1/j2, pixel")
        for name, overrides in PLANTS.items():
            own = d / f"plant-{len(list(d.iterdir()))}.toml"
            own.write_text(plant_toml(load_config(overrides=overrides), name))
            logs = []
            for seed in range(args.logs):
                fw = load_config(overrides=[f"sim.seed={seed}"])
                plant = load_config(overrides=[*overrides, f"sim.seed={seed}"])
                path = d / f"{own.stem}-{seed}.mcap"
                simulate_to_file(plant, path, duration_s=args.duration, firmware=fw)
                logs.append(path)
            for label, plant_file in (("nominal", nominal), ("own", own)):
                if label == "own" and not overrides:
                    continue
                verdicts = [gate_log(read_log(p), plant_file, seeds=args.seeds)[0]
                            for p in logs]
                worst = [max(v.channel(c).ratio[i] for v in verdicts)
                         for c, i in (("joint_angle", 0), ("joint_angle", 1), ("torque", 0),
                                      ("torque", 1), ("pixel", 0))]
                passed = sum(v.predicts for v in verdicts)
                print(f"{name:<26} {label:<10} {passed:>3}/{len(verdicts):<3}  "
                      + "  ".join(f"{w:6.1f}" for w in worst), flush=True)
    print(f"wall {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
