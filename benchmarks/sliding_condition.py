"""The sliding condition across γs2, on the reference rig and on a rig with a fast inner loop.

Simulates 12 s trials (1 s PD initialisation, 11 s of the paper's circle) and runs
``check_sliding`` on each. Prints per trial: ε4 p99 per image axis, whether γs2 exceeds it,
the share of time Ssδ stays in its boundary layer after reaching, and the reaching times (eq. 34
with the ε4 measured while reaching, the observed one, and the worst-case bound). The figures go
into docs/sliding.md.

    .venv/bin/python benchmarks/sliding_condition.py [reference|fast] ...

"fast": what the joint loop would be with 20-bit encoders (2^20 counts a revolution), a 100 Hz
velocity filter and Kd four times Table I's — an inner loop fast enough to carry out the 1 kHz
switching. κs = 1000 s⁻¹ variants remove Ssd, so that Ssδ starts at Ss(t0) and the trial has a
real reaching phase.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from vsctl.analysis.sliding import check_sliding
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file

BASE = ["trajectory.pd_init_s=1.0"]
FAST = ["encoder.cpr=1048576", "velocity_filter.cutoff_hz=100.0", "controller.kd=[80.0,6.6]"]
REACH = ["controller.kappa_s=[1000.0,1000.0]"]


def gamma(g: float) -> list[str]:
    return [f"controller.gamma_s2=[{g},{g}]"]


TRIALS: dict[str, list[tuple[str, list[str]]]] = {
    "reference": [(f"reference rig, γs2 = {g:g}", gamma(g)) for g in (0.0, 20.0, 100.0, 300.0)],
    "fast": [(f"fast inner loop, γs2 = {g:g}", FAST + gamma(g)) for g in (20.0, 100.0, 300.0)]
    + [("fast inner loop, γs2 = 300, κs = 1000", FAST + gamma(300.0) + REACH),
       ("fast inner loop, γs2 = 600, κs = 1000", FAST + gamma(600.0) + REACH)],
}


def fmt(x: float | None) -> str:
    return f"{x:.3f}" if x is not None else "—"


def main() -> None:
    groups = sys.argv[1:] or list(TRIALS)
    print(f"{'trial':<40} {'ε4 p99 u, v':>13} {'holds':>5} {'in layer':>8} {'layer u, v':>11} "
          f"{'reach pred':>10} {'observed':>8} {'bound':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "trial.mcap"
        for group in groups:
            for name, overrides in TRIALS[group]:
                simulate_to_file(load_config(overrides=BASE + overrides), path, duration_s=12.0,
                                 force=True)
                r = check_sliding(read_log(path))
                print(f"{name:<40} {r.eps4_p99[0]:6.0f},{r.eps4_p99[1]:6.0f} "
                      f"{'yes' if r.holds else 'no':>5} {100 * r.sliding_fraction:7.0f}% "
                      f"{r.boundary_layer[0]:5.1f},{r.boundary_layer[1]:5.1f} "
                      f"{fmt(r.reach_predicted_s):>10} {fmt(r.reach_observed_s):>8} "
                      f"{fmt(r.reach_bound_s):>7}", flush=True)


if __name__ == "__main__":
    main()
