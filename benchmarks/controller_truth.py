"""What each part of Theorem 2 does on the simulated reference rig (issue #13's figures).

Three tables, each a set of 30 s paper-scenario trials (PD initialisation, then the circle):

1. the viscous term σ12·q̇r of eqs. 36–38 (``controller.viscous_regressor``), off and on, at the
   shipped γs1 and at Table I's γs1 = 0.1, with σ̂12 at the end against the true σ1 + σ2;
2. the rigid-body adaptation over Γ and the adaptation laws: distance of Θ̂b to the true θb at
   the end, RMS of the Yr Θ̂b term, tracking, and whether the trial diverged;
3. the friction block over ξf and Γf (and γs1), against Theorem 1 (``sosm``): tracking, the
   error around joint-velocity reversals (where friction acts), and Θ̂f at the end.

Run: ``python benchmarks/controller_truth.py [1|2|3 ...] [--json OUT]`` (all tables by
default; trials run two at a time). The figures go into docs/controller.md.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from vsctl.analysis.tracking import reversal_errors, tracking_summary
from vsctl.config import load_config
from vsctl.config.params import arm_params_from_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.models.arm import base_parameters
from vsctl.replay import torque_terms
from vsctl.sim.trial import simulate_to_file

VISCOUS = [
    ("eq. 40 as printed (shipped)", []),
    ("+ σ12·q̇r, γv = 0.5", ["controller.viscous_regressor=true"]),
    ("γs1 = 0.1 [Table I]", ["controller.gamma_s1=[0.1,0.1]"]),
    ("γs1 = 0.1, + σ12·q̇r", ["controller.gamma_s1=[0.1,0.1]",
                              "controller.viscous_regressor=true"]),
]
LAWS = [("gradient", []), ("normalized ν=1", ["controller.adaptation_law=normalized"]),
        ("σ-mod σ=0.1", ["controller.adaptation_law=sigma-modification",
                         "controller.adaptation_sigma=0.1"])]
ADAPTATION = [(f"Γ = {g:g}, {law}", [f"controller.gamma=[{g}]", *extra])
              for g in (0.001, 0.1, 1.0, 10.0) for law, extra in LAWS]
FRICTION = [
    ("sosm (Theorem 1)", ["controller.kind=sosm"]),
    ("sosm, γs1 = 0.1", ["controller.kind=sosm", "controller.gamma_s1=[0.1,0.1]"]),
    *[(f"ξf = {xi:g}, Γf = {gf:g}", [f"controller.xi_f={xi}", f"controller.gamma_f=[{gf}]"])
      for xi in (3.0, 30.0, 100.0) for gf in (0.05, 0.5)],
    ("ξf = 100, Γf = 0.05, γs1 = 0.1", ["controller.xi_f=100.0", "controller.gamma_f=[0.05]",
                                        "controller.gamma_s1=[0.1,0.1]"]),
]
TABLES = {"1": ("viscous term σ12·q̇r (eqs. 36–38)", VISCOUS),
          "2": ("rigid-body adaptation Θ̂b (eq. 26/44) over Γ and laws", ADAPTATION),
          "3": ("friction block Θ̂f (eq. 39/44) over ξf, Γf", FRICTION)}


def run_case(overrides: list[str]) -> dict[str, Any]:
    """One 30 s paper trial with ``overrides``: its figures as a dict."""
    config = load_config(overrides=overrides)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "trial.mcap"
        simulate_to_file(config, path)
        log = read_log(path)
        events = {e["code"] for e in log.events()}
        s = tracking_summary(log)
        st = log.channel(S.TOPIC_STATE)
        theta = np.asarray(st["theta_hat"][-1], dtype=np.float64)
        rev = reversal_errors(log)
        terms = torque_terms(log, config)
    true_b = np.asarray(base_parameters(arm_params_from_config(config.robot)))
    p = len(true_b)
    rms = terms.rms()
    diverged = (not np.isfinite(theta).all() or "joint-limit" in events
                or s.saturated_ticks > 0 or not math.isfinite(s.max_last10_px)
                or s.max_last10_px > 50.0)
    out: dict[str, Any] = {
        "rms_px": s.rms_px, "rms_last10_px": s.rms_last10_px, "max_last10_px": s.max_last10_px,
        "saturated_ticks": s.saturated_ticks, "diverged": bool(diverged),
        "reversal_rms_px": rev.rms_px, "reversal_peak_px": rev.mean_peak_px,
        "theta_b": theta[:p].tolist(), "theta_b_true": true_b.tolist(),
        "theta_b_rel_distance": float(np.linalg.norm(theta[:p] - true_b)
                                      / np.linalg.norm(true_b)),
        "rms_terms_nm": {k: list(v) for k, v in rms.items()},
    }
    c = config.controller
    if c.kind == "sosm-friction":
        out["theta_f"] = theta[p:p + 4].tolist()
        if c.viscous_regressor:
            f = config.friction
            out["sigma12"] = theta[p + 4:p + 6].tolist()
            out["sigma12_true"] = [f.sigma1[0] + f.sigma2[0], f.sigma1[1] + f.sigma2[1]]
    return out


def _print_table(key: str, rows: list[tuple[str, dict[str, Any]]]) -> None:
    title, _ = TABLES[key]
    print(f"\n{key}. {title}")
    print(f"  {'case':<34} {'RMS':>6} {'last10':>6} {'max10':>6} {'rev':>6} {'revpk':>6} "
          f"{'sat':>4} {'div':>4}  extra")
    for name, r in rows:
        if key == "1":
            extra = ("σ̂12 = " + ", ".join(f"{v:.3f}" for v in r["sigma12"])
                     + " (true " + ", ".join(f"{v:.3f}" for v in r["sigma12_true"]) + ")"
                     if "sigma12" in r else "")
        elif key == "2":
            extra = (f"|Θ̂b − θb|/|θb| = {r['theta_b_rel_distance']:.3f}  Θ̂b = "
                     + ", ".join(f"{v:.3g}" for v in r["theta_b"])
                     + f"  RMS Yr Θ̂b = {r['rms_terms_nm']['rigid'][0]:.2g}, "
                     f"{r['rms_terms_nm']['rigid'][1]:.2g} N·m")
        else:
            extra = ("Θ̂f = " + ", ".join(f"{v:.3g}" for v in r["theta_f"])
                     + f"  RMS Yf Θ̂f = {r['rms_terms_nm']['friction'][0]:.3f}, "
                     f"{r['rms_terms_nm']['friction'][1]:.3f} N·m" if "theta_f" in r else "")
        print(f"  {name:<34} {r['rms_px']:6.2f} {r['rms_last10_px']:6.2f} "
              f"{r['max_last10_px']:6.2f} {r['reversal_rms_px']:6.2f} "
              f"{r['reversal_peak_px']:6.2f} {r['saturated_ticks']:4d} "
              f"{'yes' if r['diverged'] else 'no':>4}  {extra}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tables", nargs="*", help="1, 2 and/or 3 (default: all)")
    ap.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    args.tables = args.tables or sorted(TABLES)
    if set(args.tables) - set(TABLES):
        ap.error(f"tables: expected some of {', '.join(sorted(TABLES))}")
    print("30 s paper trials on the simulated reference rig; pixel errors in px, torques N·m;\n"
          "rev = RMS error within ±0.5 s of joint-velocity reversals, revpk = mean peak there;\n"
          "div = diverged (saturation, joint limit, non-finite Θ̂ or > 50 px in the last 10 s)")
    results: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    with ProcessPoolExecutor(args.workers) as pool:
        futures = {key: [(name, pool.submit(run_case, ov)) for name, ov in TABLES[key][1]]
                   for key in args.tables}
        for key in args.tables:
            results[key] = [(name, f.result()) for name, f in futures[key]]
            _print_table(key, results[key])
    if args.json:
        args.json.write_text(json.dumps({k: dict(v) for k, v in results.items()}, indent=1))


if __name__ == "__main__":
    main()
