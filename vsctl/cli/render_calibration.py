"""Text rendering of a calibration (``vsctl calibrate-rig``)."""

from __future__ import annotations

import math

from vsctl.calibration.calibrate import Calibration
from vsctl.calibration.values import BOUND, IDENTIFIED, CalValue


def _element(v: CalValue, i: int) -> str:
    x, se, status = v.value[i], v.se[i], v.status[i]
    if status == IDENTIFIED:
        return f"{x:.5g} ± {se:.2g}"
    if status == BOUND:
        return f"{'≥' if (v.side and v.side[i] == 'lower') else '≤'} {x:.5g}"
    return "—" if not math.isfinite(x) else f"{x:.5g}"


def render_calibration(c: Calibration) -> str:
    lines = [f"calibrated from {len(c.logs)} logs in {c.wall_s:.1f} s "
             f"({c.camera.frames} frames, residual {c.camera.residual_rms_px:.2f} px RMS; "
             f"torque residual {c.base.residual_rms_nm[0]:.3g} / "
             f"{c.base.residual_rms_nm[1]:.3g} N·m RMS)"]
    for v in c.values:
        elems = "   ".join(f"{_element(v, i)} ({v.status[i]})" for i in range(len(v.value)))
        lines.append(f"  {v.key:22s} {elems}  {v.unit}")
    scale = c.value("camera.alpha").note
    lines.append(f"  scale: {scale}")
    lines += [f"  warning: {w}" for w in c.warnings]
    return "\n".join(lines)
