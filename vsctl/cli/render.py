"""Text rendering of analysis results for the terminal."""

from __future__ import annotations

from vsctl.analysis.info import LogInfo
from vsctl.analysis.tracking import TrackingSummary
from vsctl.analysis.velocity import Comparison
from vsctl.cli.common import fmt


def render_tracking(s: TrackingSummary) -> str:
    conv = fmt(s.convergence_s, ".2f", "s") if s.convergence_s is not None else "never"
    return "\n".join([
        "tracking (frames against the desired image position at capture time):",
        f"  RMS pixel error        {s.rms_px:7.3f} px  (whole visual-servo part)",
        f"  RMS, last 10 s         {s.rms_last10_px:7.3f} px",
        f"  max, last 10 s         {s.max_last10_px:7.3f} px",
        f"  within 2 px from       {conv}",
        f"  frames used / invalid  {s.frames_used} / {s.frames_invalid}",
        f"  max |τ|                {s.max_abs_tau[0]:.3f}, {s.max_abs_tau[1]:.3f} N·m "
        f"(limits {s.tau_max[0]:g}, {s.tau_max[1]:g})",
        f"  saturated ticks        {s.saturated_ticks} ({100 * s.saturated_fraction:.2f} %)",
    ])


def render_info(i: LogInfo) -> str:
    lines = [
        f"{i.path}",
        f"  format      {i.format}  (written by {i.library})",
        f"  experiment  {i.experiment}   source {i.source}   rig {i.rig_id}",
        f"  started     {i.started_at}   duration {i.duration_s:.3f} s",
        f"  file        {'complete' if i.complete else 'INCOMPLETE (no footer)'}"
        + (f" — read stopped at: {i.damage}" if i.damage else ""),
        "  topic                 count     rate      gaps  schema",
    ]
    for t in i.topics:
        rate = f"{t.rate_hz:8.2f} Hz" if t.rate_hz else "       — "
        lines.append(f"  {t.topic:<20} {t.count:6d}  {rate}  {t.gaps:4d}  {t.schema}")
    ev = ", ".join(f"{k} {v}" for k, v in sorted(i.events_by_level.items())) or "none"
    lines.append(f"  events      {ev}")
    if i.tracking is not None:
        lines.append(render_tracking(i.tracking))
    elif i.tracking_unavailable:
        lines.append(f"  no tracking summary: {i.tracking_unavailable}")
    return "\n".join(lines)


def render_velocity_comparison(c: Comparison) -> str:
    lines = [f"velocity estimators against the {c.reference} ({c.ticks} ticks; rad/s, ms)",
             f"  {'method':<11} {'RMS vs logged qd':>20} {'RMS vs ' + c.reference:>20} "
             f"{'noise, const. speed':>20} {'lag':>14}"]

    def pair(p: tuple[float | None, float | None] | None, spec: str) -> str:
        if p is None:
            return "—"
        return ", ".join("—" if x is None else format(x, spec) for x in p)

    for s in c.scores:
        lines.append(f"  {s.method:<11} {pair(s.rms_vs_logged, '.2e'):>20} "
                     f"{pair(s.rms_vs_reference, '.2e'):>20} "
                     f"{pair(s.noise_constant_speed, '.2e'):>20} {pair(s.lag_ms, '.2f'):>14}")
    if c.reference != "truth":
        lines.append(f"  (no true velocity in this log: {c.reference} is the reference)")
    return "\n".join(lines)
