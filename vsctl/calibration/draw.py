"""Plants unlike the reference rig, drawn at random: what the calibration benchmark
(benchmarks/twin_calibration.py) calibrates and the demo's simulated rig runs.

Masses, lengths, centres of mass and inertias within ±20 % of the reference rig; LuGre per
joint over the literature ranges of facts.md (the draw of benchmarks/friction_identification.py:
passive σ1, pre-sliding spans of 2–12 encoder counts); camera α ±15 %, θ −0.1…0.3 rad, latency
20–60 ms, β aiming the camera at the task (the circle's centre within ±10 px of the image
centre; the lengths redrawn until the arm reaches ``REACH_M``, so that the firmware's circle
seen through the true camera is reachable); cogging and drive noise, and the noise seed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vsctl.config.load import default_table

DELTA = 2 * math.pi / 8192  # one encoder count, rad
# the firmware's circle, seen through the true camera, can lie up to 15 % further out in the
# true base frame (α ±15 %): the arm must reach it
REACH_M = 0.7


def draw_plant(rng: np.random.Generator) -> dict[str, Any]:
    """One plant as a configuration fragment (``[robot]``, ``[friction]``, ``[camera]`` and
    the plant's ``[sim]`` keys with a noise seed), to be merged over the reference rig's."""
    nom = default_table()
    r = nom["robot"]

    def spread(values: list[float], share: float) -> list[float]:
        return [v * rng.uniform(1 - share, 1 + share) for v in values]

    lengths = spread(r["l"], 0.2)
    while sum(lengths) < REACH_M:
        lengths = spread(r["l"], 0.2)
    alpha, theta = nom["camera"]["alpha"] * rng.uniform(0.85, 1.15), rng.uniform(-0.1, 0.3)
    centre = nom["trajectory"]["center"]
    aim = (alpha * (math.cos(theta) * centre[0] - math.sin(theta) * centre[1]),
           alpha * (math.sin(theta) * centre[0] + math.cos(theta) * centre[1]))
    beta = [0.5 * nom["camera"]["width"] - aim[0] + rng.uniform(-10, 10),
            0.5 * nom["camera"]["height"] - aim[1] + rng.uniform(-10, 10)]
    fc = [rng.uniform(0.15, 0.5), rng.uniform(0.06, 0.25)]
    fs = [fc[j] * rng.uniform(1.15, 1.6) for j in range(2)]
    s2 = [rng.uniform(0.05, 0.5), rng.uniform(0.02, 0.2)]
    s0 = [fs[j] / (rng.uniform(2.0, 12.0) * DELTA) for j in range(2)]
    return {
        "robot": {"m": spread(r["m"], 0.2), "l": lengths,
                  "lc": spread(r["lc"], 0.2), "inertia": spread(r["inertia"], 0.2)},
        "friction": {"fc": fc, "fs": fs, "vs": [rng.uniform(0.03, 0.1) for _ in range(2)],
                     "sigma2": s2, "sigma0": s0,
                     "sigma1": [0.5 * s2[j] * fc[j] / (fs[j] - fc[j]) for j in range(2)]},
        "camera": {"alpha": alpha, "theta": theta, "beta": beta,
                   "latency_s": rng.uniform(0.02, 0.06)},
        "sim": {"cogging_nm": [rng.uniform(0.005, 0.02), rng.uniform(0.002, 0.01)],
                "torque_noise_nm": [rng.uniform(0.001, 0.004), rng.uniform(0.0005, 0.002)],
                "seed": int(rng.integers(1 << 30))},
    }
