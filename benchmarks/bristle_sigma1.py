"""σ1 from the bristle experiment on random plants: recovery, standard errors, statuses.

Draws N plants (default 6): LuGre per joint as benchmarks/friction_identification.py draws it
(Fs/σ0 spans 2–12 counts) but σ1 at 0.2–0.9 of the passivity limit σ2·Fc/(Fs − Fc), masses,
centres of mass and inertias ±20 % of the reference rig. Each is recorded as a lab would
(:func:`vsctl.calibration.lab_logs.write_lab_log`): the plant simulated (quantised encoder,
DAC, torque noise, cogging), the bristle experiment designed from the firmware's
configuration — an "identified" arm and friction: the plant's masses, centres of mass and
inertias each off by a random 2 % (as calibrate-rig's rigid-body fit leaves them; with
``--nominal-arm`` the reference rig's instead), its Fc, σ0, σ2 each off by a random 5 %.
σ1 is then fitted (:func:`vsctl.analysis.friction.bristle.sigma1_estimate`) with the static
map the sweep would give: the true Fc, Fs, vs and a σ2 off by a random 3 %, that its
standard error.

Prints per joint the truth, the estimate ± se, (estimate − truth)/se and the status, then the
±2σ coverage of the identified values and their median relative error.

    .venv/bin/python benchmarks/bristle_sigma1.py [--plants N] [--seed S] [--nominal-arm]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from vsctl.analysis.friction import joint_data
from vsctl.analysis.friction.bristle import sigma1_estimate
from vsctl.analysis.friction.logdata import listed_bristle
from vsctl.analysis.friction.result import IDENTIFIED, Estimate
from vsctl.calibration.lab_logs import write_lab_log
from vsctl.config.load import config_from_table, default_table, merge
from vsctl.logio.reader import read_log

DELTA = 2 * math.pi / 8192


def draw_friction(rng: np.random.Generator) -> dict[str, list[float]]:
    fc = [rng.uniform(0.15, 0.5), rng.uniform(0.06, 0.25)]
    fs = [fc[j] * rng.uniform(1.15, 1.6) for j in range(2)]
    vs = [rng.uniform(0.03, 0.1) for _ in range(2)]
    s2 = [rng.uniform(0.05, 0.5), rng.uniform(0.02, 0.2)]
    s0 = [fs[j] / (rng.uniform(2.0, 12.0) * DELTA) for j in range(2)]
    s1 = [rng.uniform(0.2, 0.9) * s2[j] * fc[j] / (fs[j] - fc[j]) for j in range(2)]
    return {"fc": fc, "fs": fs, "vs": vs, "sigma2": s2, "sigma0": s0, "sigma1": s1}


def draw_robot(rng: np.random.Generator, nominal: dict[str, Any]) -> dict[str, list[float]]:
    def scaled(key: str) -> list[float]:
        return [float(x) * rng.uniform(0.8, 1.2) for x in nominal[key]]

    lc = [min(a, b) for a, b in zip(scaled("lc"), nominal["l"], strict=True)]
    return {"m": scaled("m"), "lc": lc, "inertia": scaled("inertia")}


def run_plant(i: int, rng: np.random.Generator, folder: Path, nominal_arm: bool
              ) -> list[dict[str, Any]]:
    base = default_table()
    truth = draw_friction(rng)
    robot = draw_robot(rng, base["robot"])
    plant = config_from_table(merge(base, {"friction": truth, "robot": robot,
                                           "sim": {"seed": int(rng.integers(1 << 30))}}))
    identified = {k: [v * (1 + 0.05 * rng.standard_normal()) for v in truth[k]]
                  for k in ("fc", "sigma0", "sigma2")}
    identified["fs"] = [max(a, b) for a, b in zip(truth["fs"], identified["fc"], strict=True)]
    arm = {k: [v * (1 + 0.02 * rng.standard_normal()) for v in robot[k]] for k in robot}
    arm["lc"] = [min(a, b) for a, b in zip(arm["lc"], base["robot"]["l"], strict=True)]
    firmware = config_from_table(merge(base, {"friction": {**truth, **identified},
                                              **({} if nominal_arm else {"robot": arm})}))
    path = folder / f"bristle-{i}.mcap"
    start = time.perf_counter()
    write_lab_log(plant, firmware, "bristle", path)
    sim_s = time.perf_counter() - start
    log = read_log(path)
    d = joint_data(log)
    rows = []
    for j in range(2):
        s2_err = 0.03 * truth["sigma2"][j]
        s2 = truth["sigma2"][j] + s2_err * float(rng.standard_normal())
        static = (truth["fc"][j], truth["fs"][j], truth["vs"][j], s2)
        start = time.perf_counter()
        est, bf = sigma1_estimate(d, j, listed_bristle(log, j), static,
                                  Estimate(s2, s2_err, IDENTIFIED), None,
                                  identified["sigma0"][j])
        rows.append({"plant": i, "joint": j + 1, "truth": truth["sigma1"][j], "est": est,
                     "s2": truth["sigma2"][j],
                     "fit_s": time.perf_counter() - start, "sim_s": sim_s,
                     "span": bf.span_counts if bf else math.nan,
                     "hz": bf.resonance_hz if bf else math.nan})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plants", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--nominal-arm", action="store_true",
                    help="design the experiment from the nominal arm, not an identified one")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.plants):
            for r in run_plant(i, rng, Path(tmp), args.nominal_arm):
                e: Estimate = r["est"]
                z = ((e.value - r["truth"]) / e.stderr
                     if e.value is not None and e.stderr else math.nan)
                shown = (f"{e.value:.4g} ± {e.stderr:.2g}" if e.value is not None and e.stderr
                         else "—")
                print(f"plant {r['plant']} joint {r['joint']}: σ2 {r['s2']:.3g}, "
                      f"σ1 true {r['truth']:.4g}, "
                      f"fitted {shown} (z {z:+.2f}), {e.status}; resonance {r['hz']:.3g} Hz, "
                      f"response {r['span']:.0f} counts; fit {r['fit_s']:.1f} s "
                      f"(simulation {r['sim_s']:.0f} s)"
                      + ("" if e.status == IDENTIFIED else f" — {e.note}"), flush=True)
                rows.append(r)
    ident = [r for r in rows if r["est"].status == IDENTIFIED]
    inside = [r for r in ident
              if abs(r["est"].value - r["truth"]) <= 2 * r["est"].stderr]
    rel = [abs(r["est"].value - r["truth"]) / r["truth"] for r in ident]
    rse = [r["est"].stderr / r["est"].value for r in ident]
    print(f"identified {len(ident)} of {len(rows)} joints; ±2σ coverage {len(inside)}/"
          f"{len(ident)}; relative error median {np.median(rel) if rel else math.nan:.1%}, "
          f"max {max(rel) if rel else math.nan:.1%}; relative se median "
          f"{np.median(rse) if rse else math.nan:.1%}")


if __name__ == "__main__":
    main()
