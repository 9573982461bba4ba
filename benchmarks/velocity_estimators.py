"""Velocity estimators against the true velocity, on the rigs they were tuned on and on rigs
they were not.

Tuned: the paper's circle (30 s) and a friction sweep (9 speeds) on the reference rig — the
fixed defaults (q_c = 0.02, 20 Hz, 61 ms) and the dwell variance of the quantised Kalman
measurements (4·Δ²/12) were chosen on these. Unseen: six simulated rigs with other inertia,
friction, encoder resolution and trajectory speed (configuration changes of the simulated
rig), chosen before any estimator was run on them and never used to choose anything.

Per rig and estimator: the RMS error against /sim/truth (both joints), and the ratio rig
estimate error / estimator error — with the fixed settings and with the settings chosen from
the log (``--settings log``, the default). Also ``kalman-cell-ml``: the former cell
measurements (R = Δ²/12 every tick) with q_c by maximum likelihood, which separates what the
measurement model and what the likelihood contribute. Then the minimum and median ratio over
the unseen rigs, against the goal of 3×, and the time to choose the settings.

    python benchmarks/velocity_estimators.py [--quick]   (--quick: three unseen rigs, no sweep)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from vsctl.analysis.velocity import (
    METHODS,
    Estimators,
    SettingsRequest,
    compare,
    encoder_data,
    true_velocity,
)
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file
from vsctl.velocity import offline
from vsctl.velocity import settings as vs

# Reference rig: inertia [0.296, 0.0153] kg·m², fc [0.35, 0.15], fs [0.5, 0.22] N·m,
# cpr 8192, circle ω 0.628 rad/s, radius 0.1 m (vsctl/config/reference_rig.toml).
TUNED = [
    ("paper circle 30 s", "visual-servo", []),
    ("friction sweep, 9 speeds", "friction-sweep", ["experiments.friction_sweep.speeds=9"]),
]
UNSEEN = [
    ("cpr 1024, inertia ×1.5, ω 0.9", "visual-servo",
     ["encoder.cpr=1024", "robot.inertia=[0.444,0.02295]", "trajectory.omega=0.9",
      "trajectory.duration_s=15", "sim.seed=11"]),
    ("cpr 65536, inertia ×0.6, friction ×1.5, ω 0.4", "visual-servo",
     ["encoder.cpr=65536", "robot.inertia=[0.1776,0.00918]", "friction.fc=[0.525,0.225]",
      "friction.fs=[0.75,0.33]", "trajectory.omega=0.4", "trajectory.duration_s=15",
      "sim.seed=12"]),
    ("cpr 4096, friction ×0.5, ω 1.26, r 0.12 m", "visual-servo",
     ["encoder.cpr=4096", "friction.fc=[0.175,0.075]", "friction.fs=[0.25,0.11]",
      "trajectory.omega=1.26", "trajectory.radius=0.12", "trajectory.duration_s=15",
      "sim.seed=13"]),
    ("cpr 8192, inertia ×2.5, friction ×2, ω 0.5, r 0.07 m", "visual-servo",
     ["robot.inertia=[0.74,0.03825]", "friction.fc=[0.7,0.3]", "friction.fs=[1.0,0.44]",
      "trajectory.omega=0.5", "trajectory.radius=0.07", "trajectory.duration_s=15",
      "sim.seed=14"]),
    ("sweep: cpr 4096, inertia ×1.3, friction ×1.5, 5 speeds", "friction-sweep",
     ["encoder.cpr=4096", "robot.inertia=[0.3848,0.01989]", "friction.fc=[0.525,0.225]",
      "friction.fs=[0.75,0.33]", "experiments.friction_sweep.speeds=5", "sim.seed=15"]),
    ("cpr 2048, inertia ×0.7, ω 1.5", "visual-servo",
     ["encoder.cpr=2048", "robot.inertia=[0.2072,0.01071]", "trajectory.omega=1.5",
      "trajectory.duration_s=15", "sim.seed=16"]),
]
QUICK = (0, 2, 5)
ROWS = (*METHODS[1:], "kalman-cell-ml")


def _both(rms: tuple[float, float]) -> float:
    return float(np.hypot(*rms) / np.sqrt(2))


def slow_share(path: Path) -> tuple[float, float]:
    """Of the log-chosen Kalman estimate's squared error, the share at speeds below one count
    per 20 ticks, and the share of the time spent there (both joints)."""
    log = read_log(path)
    d = encoder_data(log)
    truth = true_velocity(log, d.tick)
    assert truth is not None
    v = Estimators(d).velocity("kalman")
    keep = (d.t >= d.t[0] + 0.5)[:, None] & np.ones((1, 2), dtype=bool)
    slow = keep & (np.abs(truth) < (2 * np.pi / d.cpr) * d.fs / 20)
    e2 = (v - truth) ** 2
    return float(e2[slow].sum() / e2[keep].sum()), float(slow.sum() / keep.sum())


def cell_ml_error(path: Path) -> float:
    """RMS error (both joints) of the former cell measurements with q_c by maximum likelihood."""
    log = read_log(path)
    d = encoder_data(log)
    truth = true_velocity(log, d.tick)
    assert truth is not None
    quantum = 2 * np.pi / d.cpr
    z_h_r = [(np.ascontiguousarray(d.q[:, j]), np.zeros(len(d.q)),
              np.full(len(d.q), quantum**2 / 12)) for j in range(2)]
    v = np.empty_like(d.q)
    for j, (z, h, r) in enumerate(z_h_r):
        nll = [offline.negative_log_likelihood(z, h, r, d.fs, 10.0**g) for g in vs.LOG10_Q_GRID]
        q_c = 10.0 ** vs.LOG10_Q_GRID[int(np.argmin(nll))]
        v[:, j] = offline.smoothed_velocity(z, h, r, d.fs, q_c)
    keep = d.t >= d.t[0] + 0.5
    return float(np.sqrt(np.mean((v - truth)[keep] ** 2)))


def measure(name: str, experiment: str, overrides: list[str], tmp: Path) -> dict[str, object]:
    path = tmp / "t.mcap"
    t0 = time.perf_counter()
    simulate_to_file(load_config(overrides=overrides), path, experiment=experiment, force=True,
                     speed=None)
    sim_s = time.perf_counter() - t0
    out: dict[str, object] = {"name": name, "sim_s": sim_s}
    for mode, request in (("fixed", SettingsRequest(fixed=True)), ("log", SettingsRequest())):
        log = read_log(path)
        t0 = time.perf_counter()
        est = Estimators(encoder_data(log), request)
        for m in METHODS:
            est.velocity(m)
        out[f"{mode}_s"] = time.perf_counter() - t0
        c = compare(log, request=request)
        scores = {s.method: s for s in c.scores}
        out[mode] = {m: _both(s.rms_vs_reference) for m, s in scores.items()
                     if s.rms_vs_reference is not None}
        out[f"{mode}_settings"] = c.settings
        out[f"{mode}_lag"] = max(abs(x) for m, s in scores.items() if m != "rig"
                                 for x in (s.lag_ms or ()))
        out["ticks"] = c.ticks
    log_scores = out["log"]
    assert isinstance(log_scores, dict)
    log_scores["kalman-cell-ml"] = cell_ml_error(path)
    out["slow"] = slow_share(path)
    return out


def show(r: dict[str, object]) -> None:
    fixed, log = r["fixed"], r["log"]
    assert isinstance(fixed, dict) and isinstance(log, dict)
    rig = fixed["rig"]
    print(f"\n{r['name']}: {r['ticks']} ticks (simulated in {r['sim_s']:.1f} s); estimators "
          f"of all methods {r['fixed_s']:.2f} s fixed, {r['log_s']:.2f} s log-chosen")
    print(f"  {'method':<15} {'RMS fixed':>10} {'RMS log':>10} {'rig/fixed':>10} {'rig/log':>8}"
          "  (rad/s, both joints)")
    print(f"  {'rig':<15} {rig:10.2e}")
    for m in ROWS:
        f = fixed.get(m)
        fs = f"{f:10.2e}" if f is not None else f"{'—':>10}"
        fr = f"{rig / f:10.2f}" if f is not None else f"{'—':>10}"
        print(f"  {m:<15} {fs} {log[m]:10.2e} {fr} {rig / log[m]:8.2f}")
    ls = r["log_settings"]
    assert isinstance(ls, dict)
    k, zp, sg = ls["kalman"], ls["zero-phase"], ls["savgol"]
    print(f"  chosen: Δ = {k['quantum']['rad']:.3g} rad, q_c = "
          + ", ".join(f"{x:.3g}" for x in k["accel_psd"]["value"])
          + " (rad/s²)²/Hz, cutoff " + ", ".join(f"{x:.3g}" for x in zp["cutoff_hz"]["value"])
          + " Hz, window " + ", ".join(f"{1e3 * x:.0f}" for x in sg["window_s"]["value"])
          + " ms")
    print(f"  largest |lag| of the offline estimators: {r['fixed_lag']:.2f} ms fixed, "
          f"{r['log_lag']:.2f} ms log-chosen")
    err, when = r["slow"]  # type: ignore[misc]
    print(f"  below one count per 20 ticks: {100 * when:.0f} % of the time, {100 * err:.0f} % "
          "of the log-chosen Kalman estimate's squared error")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    unseen = [UNSEEN[i] for i in QUICK] if args.quick else UNSEEN
    tuned = TUNED[:1] if args.quick else TUNED
    with tempfile.TemporaryDirectory() as tmp:
        print("== rigs the settings were tuned on")
        for spec in tuned:
            show(measure(*spec, Path(tmp)))
        print("\n== rigs nobody tuned for")
        results = []
        for spec in unseen:
            results.append(measure(*spec, Path(tmp)))
            show(results[-1])
    print(f"\n== ratio rig error / estimator error over the {len(results)} unseen rigs "
          "(goal ≥ 3)")
    print(f"  {'method':<15} {'fixed min':>10} {'median':>7} {'log min':>8} {'median':>7}")
    for m in ROWS:
        ratios = {}
        for mode in ("fixed", "log"):
            rs = []
            for r in results:
                scores = r[mode]
                rig = r["fixed"]["rig"]  # type: ignore[index]
                assert isinstance(scores, dict)
                if m in scores:
                    rs.append(rig / scores[m])
            ratios[mode] = rs
        f = ratios["fixed"]
        fpart = f"{min(f):10.2f} {np.median(f):7.2f}" if f else f"{'—':>10} {'—':>7}"
        lg = ratios["log"]
        print(f"  {m:<15} {fpart} {min(lg):8.2f} {np.median(lg):7.2f}")


if __name__ == "__main__":
    main()
