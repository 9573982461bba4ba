"""The paper's scenario under each design choice the controller leaves open.

Prints, per variant of the shipped defaults: RMS pixel error over the visual-servo part and the
last 10 s, the max over the last 10 s, the RMS error within ±0.5 s of joint velocity reversals,
the tick-to-tick RMS change of torque (smoothness) and the max torque. The figures go into
docs/controller.md.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from vsctl.analysis.tracking import reversal_errors, tracking_summary
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.sim.trial import simulate_to_file

VARIANTS: list[tuple[str, list[str]]] = [
    ("shipped defaults (sosm-friction, calibrated flow, predict)", []),
    ("sosm (Theorem 1)", ["controller.kind=sosm"]),
    ("visual_flow = jacobian (estimates only)", ["controller.visual_flow=jacobian"]),
    ("visual_flow = frame-difference", ["controller.visual_flow=frame-difference"]),
    ("image_position = hold", ["controller.image_position=hold"]),
    ("paper's γs1 = 0.1", ["controller.gamma_s1=[0.1,0.1]"]),
    ("paper's γs1 = 0.1, paper's Γ = 0.001 everywhere, jacobian flow",
     ["controller.gamma_s1=[0.1,0.1]", "controller.gamma_f=[0.001]",
      "controller.visual_flow=jacobian"]),
    ("exact estimates (calibrated camera and links)",
     ["estimates.alpha=800", "estimates.theta=0.1", "estimates.l=[0.4,0.3]"]),
]


def main() -> None:
    only = sys.argv[1:]
    print(f"{'variant':<64} {'RMS':>6} {'last10':>6} {'max10':>6} {'rev':>6} {'revpk':>6} "
          f"{'dτ1':>6} {'dτ2':>6} {'max τ1':>6} {'sat':>4}")
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, overrides) in enumerate(VARIANTS):
            if only and str(i) not in only:
                continue
            path = Path(tmp) / f"v{i}.mcap"
            simulate_to_file(load_config(overrides=overrides), path)
            log = read_log(path)
            s = tracking_summary(log)
            tau = log.channel(S.TOPIC_TORQUE)["tau"]
            servo = log.channel(S.TOPIC_TORQUE)["t"] >= log.config.trajectory.pd_init_s
            dtau = np.sqrt(np.mean(np.diff(tau[servo], axis=0) ** 2, axis=0))
            rev = reversal_errors(log)
            print(f"{name:<64} {s.rms_px:6.2f} {s.rms_last10_px:6.2f} {s.max_last10_px:6.2f} "
                  f"{rev.rms_px:6.2f} {rev.mean_peak_px:6.2f} {dtau[0]:6.3f} {dtau[1]:6.3f} "
                  f"{s.max_abs_tau[0]:6.2f} {s.saturated_ticks:4d}", flush=True)
    print("pixel errors in px, torques in N·m; rev = RMS within ±0.5 s of joint velocity "
          "reversals, revpk = mean of each reversal's peak; dτ = RMS tick-to-tick torque change")


if __name__ == "__main__":
    main()
