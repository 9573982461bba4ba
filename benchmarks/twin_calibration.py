"""The rig's twin: calibration on random plants, validated by closed-loop replay on trials it
did not see.

Draws N plants (default 10) unlike the reference rig — masses, lengths, centres of mass and
inertias within ±20 %, LuGre per joint over the literature ranges of facts.md (the draw of
benchmarks/friction_identification.py: passive σ1, pre-sliding spans of 2–12 counts), camera
α ±15 %, θ −0.1…0.3 rad, latency 20–60 ms, β aiming the camera at the task (the circle's
centre within ±10 px of the image centre; the lengths redrawn until the arm reaches
``REACH_M``, so that the firmware's circle seen through the true camera is reachable),
cogging and drive noise (:func:`vsctl.calibration.draw.draw_plant`) — and records on each, as
a lab would
(:func:`vsctl.calibration.lab_logs.write_lab_log`: the plant simulated, the NOMINAL reference
configuration written into the log and run by the firmware, the plant only in the log's
``vsctl.truth`` record, which calibration never reads), the training logs: a visual-servo
trial, a friction sweep and the pre-sliding ramps. It calibrates from those, then records the
bristle experiment designed from that calibration (the firmware given the plant file as ``-c
plant.toml`` gives it: the sines on the calibrated σ0/J, at the pose that decouples the
calibrated arm) and calibrates again from all four logs (``calibrate_rig``, timed; the time
printed is this calibration's) — σ1 from the bristle sines — and prints per plant

- the ±2σ coverage of every identified value against the truth, and how many bounds are on
  their stated side;
- on a validation trial with other gains (Kd halved) and a faster circle (ω × 1.5), the
  joint-angle gap (RMS over the last 10 s, per joint, of the encoder angles of a closed-loop
  replay against the logged ones) with the log's nominal plant, with the calibrated plant
  file, and the noise floor (the true plant with another noise seed); and a torque gap,
  both torques through a 4 Hz zero-phase low-pass (the sliding-mode chatter removed).

Closed-loop replay here runs the firmware side (gains, estimates, task) from the validation
log's configuration and the plant from the plant file (or the log's nominal plant, or the
truth) — the replay the plant/firmware split defines. Every replay uses a noise seed other
than the one the log was recorded with (a real rig's noise is not the simulator's).

    .venv/bin/python benchmarks/twin_calibration.py [--plants N] [--seed S] [--short]

``--no-bristle`` leaves the bristle experiment out (one calibration, from the first three logs:
σ1 not determined). ``--redesign`` records the pre-sliding ramps a second time after the first
calibration, their peak set from the friction it identified (the plant file's ``[friction]``
over the nominal configuration) rather than from the nominal Fs, and calibrates again from the
trial, the sweep and the new ramps (the time printed is the second calibration's).
``--short`` records a 15 s trial and a 10-speed sweep (the validation trial is 15 s too);
the default run records the paper's 30 s trial and the shipped 14-speed sweep. ``--plants 3``
is a smoke run.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from vsctl.analysis.filters import filtfilt
from vsctl.calibration.calibrate import Calibration, calibrate_rig
from vsctl.calibration.draw import draw_plant
from vsctl.calibration.lab_logs import write_lab_log
from vsctl.calibration.values import BOUND, IDENTIFIED
from vsctl.config.load import (
    config_from_table,
    default_table,
    merge,
    parse_toml,
    without_metadata,
)
from vsctl.config.schema import RigConfig
from vsctl.control.trial import VisualServo
from vsctl.errors import ConfigError
from vsctl.logio import schemas as S
from vsctl.logio.reader import read_log
from vsctl.models.arm import ArmParams, base_parameters
from vsctl.sim.rig import simulate
from vsctl.velocity.rig import butterworth

LAST_S = 10.0
GOAL_RATIO = 3.0


def truth_values(plant: dict[str, Any]) -> dict[str, tuple[float, ...]]:
    r, c, f = plant["robot"], plant["camera"], plant["friction"]
    arm = ArmParams(*r["m"], *r["l"], *r["lc"], *r["inertia"], False, 9.81)
    out: dict[str, tuple[float, ...]] = {
        "camera.alpha_l": (c["alpha"] * r["l"][0], c["alpha"] * r["l"][1]),
        "camera.theta": (c["theta"],), "camera.beta": tuple(c["beta"]),
        "camera.latency_s": (c["latency_s"],), "robot.theta_b": base_parameters(arm)}
    out.update({f"friction.{k}": tuple(v) for k, v in f.items()})
    return out


def coverage(cal: Calibration, truth: dict[str, tuple[float, ...]]
             ) -> tuple[int, int, int, int, list[str], dict[str, list[int]]]:
    """(identified, within ±2σ, bounds, bounds on their side, misses, per key [identified,
    within ±2σ, bounds, held, not determined])."""
    n = inside = nb = held = 0
    misses = []
    per_key: dict[str, list[int]] = {}
    for key, true in truth.items():
        v = cal.value(key)
        tally = per_key.setdefault(key, [0, 0, 0, 0, 0])
        for i, t in enumerate(true):
            if v.status[i] == IDENTIFIED:
                n += 1
                ok = abs(v.value[i] - t) <= 2 * v.se[i]
                inside += ok
                tally[0] += 1
                tally[1] += ok
                if not ok:
                    misses.append(f"{key}[{i}] {v.value[i]:.5g} ± {v.se[i]:.2g} vs "
                                  f"{t:.5g} ({(v.value[i] - t) / v.se[i]:+.1f}σ)")
            elif v.status[i] == BOUND:
                nb += 1
                lower = v.side[i] == "lower"
                ok = t >= v.value[i] if lower else t <= v.value[i]
                held += ok
                tally[2] += 1
                tally[3] += ok
                if not ok:
                    misses.append(f"{key}[{i}] bound {v.value[i]:.5g} broken by {t:.5g}")
            else:
                tally[4] += 1
    return n, inside, nb, held, misses, per_key


def replay(plant: RigConfig, firmware: RigConfig, duration: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """Encoder angles (T, 2) and torques (T, 2) of the firmware's trial on ``plant``."""
    q, tau = [], []
    for block in simulate(plant, duration, VisualServo(firmware)):
        q.append(block.encoder[:block.ticks, :2])
        tau.append(block.torque[:, :2])
    return np.vstack(q), np.vstack(tau)


def gaps(logged_q: np.ndarray, logged_tau: np.ndarray, q: np.ndarray, tau: np.ndarray,
         fs: float) -> tuple[np.ndarray, np.ndarray]:
    n = min(len(q), len(logged_q))
    k = n - int(LAST_S * fs)
    b, a = butterworth(2, 4.0, fs)
    dq = q[k:n] - logged_q[k:n]
    dtau = filtfilt(b, a, tau[:n])[k:] - filtfilt(b, a, logged_tau[:n])[k:]
    return np.sqrt(np.mean(dq**2, axis=0)), np.sqrt(np.mean(dtau**2, axis=0))


def run_plant(index: int, plant_t: dict[str, Any], folder: Path, short: bool,
              rng: np.random.Generator, redesign: bool = False, bristle: bool = True
              ) -> dict[str, Any]:
    nominal = default_table()
    plant = config_from_table(merge(nominal, plant_t))
    fw_t = merge(nominal, {"sim": {"seed": int(rng.integers(1 << 30))}})
    if short:
        fw_t = merge(fw_t, {"experiments": {"friction_sweep": {"speeds": 10}}})
    firmware = config_from_table(fw_t)
    trial_s = 15.0 if short else 30.0
    t0 = time.perf_counter()
    logs = [write_lab_log(plant, firmware, "visual-servo", folder / "servo.mcap",
                          duration_s=trial_s, force=True),
            write_lab_log(plant, firmware, "friction-sweep", folder / "sweep.mcap", force=True),
            write_lab_log(plant, firmware, "presliding", folder / "ramps.mcap", force=True)]
    record_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    cal = calibrate_rig(logs)
    calib_s = time.perf_counter() - t0
    first_s0 = cal.value("friction.sigma0").status
    if redesign:
        # the ramps again, their peak now set from the friction just identified (the plant
        # file's [friction] over the nominal configuration), and the calibration again
        identified = parse_toml(cal.text, "plant").get("friction", {})
        ramps_fw = config_from_table(merge(fw_t, {"friction": identified}))
        logs[2] = write_lab_log(plant, ramps_fw, "presliding", folder / "ramps2.mcap",
                                force=True)
        t0 = time.perf_counter()
        cal = calibrate_rig(logs)
        calib_s = time.perf_counter() - t0
    first_s = calib_s
    refused = ""
    if bristle:
        # the bristle experiment designed from the calibration so far (-c plant.toml), and
        # the calibration again with it
        calibrated_fw = merge(fw_t, without_metadata(parse_toml(cal.text, "plant")))
        try:
            logs.append(write_lab_log(plant, config_from_table(calibrated_fw), "bristle",
                                      folder / "bristle.mcap", force=True))
        except ConfigError as err:
            refused = str(err)
        else:
            t0 = time.perf_counter()
            cal = calibrate_rig(logs)
            calib_s = time.perf_counter() - t0
    n, inside, nb, held, misses, per_key = coverage(cal, truth_values(plant_t))

    # validation: other gains, a faster circle, on the same plant
    kd = firmware.controller.kd
    val_t = merge(fw_t, {"controller": {"kd": [0.5 * kd[0], 0.5 * kd[1]]},
                         "trajectory": {"omega": 1.5 * firmware.trajectory.omega}})
    val_fw = config_from_table(val_t)
    val_log = write_lab_log(plant, val_fw, "visual-servo", folder / "val.mcap",
                            duration_s=trial_s, force=True)
    log = read_log(val_log, (S.TOPIC_ENCODER, S.TOPIC_TORQUE))
    enc = log.channel(S.TOPIC_ENCODER)
    logged_q = np.asarray(enc["q"], dtype=np.float64)
    logged_tau = np.asarray(log.channel(S.TOPIC_TORQUE)["tau"], dtype=np.float64)
    q0 = [float(logged_q[0, 0]), float(logged_q[0, 1])]
    replay_t = merge(log.rig_config_table, {"sim": {"q0": q0}})
    calibrated_t = merge(replay_t, without_metadata(parse_toml(cal.text, "plant")))
    floor_t = merge(merge(replay_t, plant_t),
                    {"sim": {"seed": int(rng.integers(1 << 30)), "q0": q0}})
    fw_replay = config_from_table(replay_t)
    fs = fw_replay.rates.control_hz
    out: dict[str, Any] = {}
    for name, table in (("nominal", replay_t), ("calibrated", calibrated_t),
                        ("floor", floor_t)):
        q, tau = replay(config_from_table(table), fw_replay, trial_s)
        gq, gt = gaps(logged_q, logged_tau, q, tau, fs)
        out[name] = {"q_mrad": (1e3 * gq).tolist(), "tau_nm": gt.tolist()}
    ratio = [out["calibrated"]["q_mrad"][j] / out["floor"]["q_mrad"][j] for j in range(2)]
    return {"plant": index, "identified": n, "inside_2se": inside, "bounds": nb,
            "bounds_held": held, "misses": misses, "per_key": per_key, "record_s": record_s,
            "calibrate_s": calib_s, "first_calibrate_s": first_s, "gaps": out,
            "ratio": ratio, "bristle_refused": refused,
            "sigma1": {"status": list(cal.value("friction.sigma1").status),
                       "note": cal.value("friction.sigma1").note},
            "sigma0_first": list(first_s0),
            "sigma0_final": list(cal.value("friction.sigma0").status)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", type=int, default=10)
    parser.add_argument("--seed", type=int, default=2027)
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--redesign", action="store_true",
                        help="record the ramps a second time, designed from the first "
                             "calibration's friction, and calibrate again")
    parser.add_argument("--no-bristle", action="store_true",
                        help="leave the bristle experiment out (σ1 not determined)")
    parser.add_argument("--json", type=Path, help="also write the results as JSON here")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.plants):
            plant_t = draw_plant(rng)
            res = run_plant(i, plant_t, Path(tmp), args.short, rng, args.redesign,
                            not args.no_bristle)
            results.append(res)
            g = res["gaps"]
            print(f"plant {i}: coverage {res['inside_2se']}/{res['identified']} within ±2σ, "
                  f"bounds {res['bounds_held']}/{res['bounds']} on their side; calibrated in "
                  f"{res['calibrate_s']:.1f} s (recorded in {res['record_s']:.1f} s"
                  + ("" if args.no_bristle else
                     f"; before the bristle sines, from three logs, in "
                     f"{res['first_calibrate_s']:.1f} s") + ")", flush=True)
            if not args.no_bristle:
                print("    σ1: " + ", ".join(res["sigma1"]["status"])
                      + (f" — {res['sigma1']['note']}" if "not determined" in
                         res["sigma1"]["status"] else "")
                      + (f"; bristle experiment refused: {res['bristle_refused']}"
                         if res["bristle_refused"] else ""))
            for name in ("nominal", "calibrated", "floor"):
                q, t = g[name]["q_mrad"], g[name]["tau_nm"]
                print(f"    {name:10s} joint gap {q[0]:8.2f} / {q[1]:8.2f} mrad   filtered "
                      f"torque gap {t[0]:.4f} / {t[1]:.4f} N·m")
            print(f"    calibrated / floor: {res['ratio'][0]:.2f} / {res['ratio'][1]:.2f}"
                  f"   nominal / floor: {g['nominal']['q_mrad'][0] / g['floor']['q_mrad'][0]:.1f}"
                  f" / {g['nominal']['q_mrad'][1] / g['floor']['q_mrad'][1]:.1f}")
            if args.redesign:
                print(f"    σ0 with the nominal ramps: {', '.join(res['sigma0_first'])}; "
                      f"with the redesigned ramps: {', '.join(res['sigma0_final'])}")
            for m in res["misses"]:
                print(f"    outside: {m}")
    n = sum(r["identified"] for r in results)
    inside = sum(r["inside_2se"] for r in results)
    nb = sum(r["bounds"] for r in results)
    held = sum(r["bounds_held"] for r in results)
    good = sum(max(r["ratio"]) <= GOAL_RATIO for r in results)
    times = [r["calibrate_s"] for r in results]
    print(f"\n{args.plants} plants (seed {args.seed}{', short' if args.short else ''}"
          f"{', no bristle experiment' if args.no_bristle else ', with the bristle experiment'}):")
    print(f"  ±2σ coverage of identified values: {inside}/{n} = {100 * inside / max(n, 1):.1f} % "
          "(goal ≥ 90 %)")
    print(f"  bounds on their stated side: {held}/{nb}")
    print("  per value: identified (within ±2σ), bounds (on their side), not determined")
    for key in results[0]["per_key"]:
        t = np.sum([r["per_key"][key] for r in results], axis=0)
        print(f"    {key:18s} {t[0]:3d} ({t[1]:3d})   {t[2]:3d} ({t[3]:3d})   {t[4]:3d}")
    print(f"  calibrated joint-angle gap ≤ {GOAL_RATIO:g}× the noise floor (both joints): "
          f"{good}/{len(results)} plants = {100 * good / len(results):.0f} % (goal ≥ 90 %)")
    print(f"  calibration time: median {np.median(times):.1f} s, max {max(times):.1f} s "
          "(goal ≤ 60 s)")
    if not args.no_bristle:
        first = [r["first_calibrate_s"] for r in results]
        print(f"  before the bristle sines (three logs): median {np.median(first):.1f} s, max "
              f"{max(first):.1f} s")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
