"""Text of ``vsctl validate-twin``."""

from __future__ import annotations

from vsctl.calibration.twin_gate import LAST_S, GateResult, LogVerdict, Stat

_NAMES = {"joint_angle": "joint angle", "torque": "torque (filtered)", "pixel": "pixel"}
_SCALE = {"joint_angle": (1e3, "mrad"), "torque": (1.0, "N·m"), "pixel": (1.0, "px")}


def _cells(s: Stat, name: str) -> str:
    k, _ = _SCALE[name]
    return " / ".join(f"{k * v:.3g}" for v in s.rms) + "  (max " + " / ".join(
        f"{k * v:.3g}" for v in s.max) + ")"


def render_log(v: LogVerdict) -> list[str]:
    head = "predicts" if v.predicts else "does NOT predict"
    lines = [f"{v.path}: the twin {head} this log ({v.ticks} ticks, seeds "
             f"{', '.join(str(s) for s in v.seeds)})",
             f"  {'':<20} {'servo phase, from ' + format(v.servo_from_s, 'g') + ' s':<34} "
             f"{f'last {LAST_S:g} s, from {v.last_from_s:g} s':<34} ratio"]
    for c in v.channels:
        unit = _SCALE[c.channel][1]
        ratio = " / ".join(f"{r:.1f}×" for r in c.ratio)
        lines.append(f"  {_NAMES[c.channel] + ' gap, ' + unit:<20} "
                     f"{_cells(c.gap_servo, c.channel):<34} {_cells(c.gap_last, c.channel):<34} "
                     f"{ratio}")
        lines.append(f"  {'  noise floor':<20} {_cells(c.floor_servo, c.channel):<34} "
                     f"{_cells(c.floor_last, c.channel):<34}")
    lines += [f"  - {r}" for r in v.reasons]
    return lines


def render_gate(r: GateResult) -> str:
    lines = [r.plant.describe()]
    for v in r.logs:
        lines += render_log(v)
    n_ok = sum(v.predicts for v in r.logs)
    lines.append(f"verdict: the twin predicts {n_ok} of {len(r.logs)} log"
                 f"{'s' * (len(r.logs) != 1)} (rule: RMS gap over the last {LAST_S:g} s at most "
                 f"{r.factor:g}× the noise floor on every channel; torque low-passed at "
                 f"{r.torque_cutoff_hz:g} Hz, zero-phase)")
    return "\n".join(lines)
