"""Text rendering of analysis results for the terminal."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # render only; importing the analyses here would slow every command down
    from vsctl.analysis.camera_fit import CameraFit
    from vsctl.analysis.friction import FrictionResult
    from vsctl.analysis.info import LogInfo
    from vsctl.analysis.sliding import Verdict
    from vsctl.analysis.torque_terms import TorqueTerms
    from vsctl.analysis.tracking import TrackingSummary
    from vsctl.analysis.velocity import Comparison
    from vsctl.replay import ClosedLoopResult, OpenLoopResult
    from vsctl.sweep.sliding_predict import Prediction, SlidingResult
    from vsctl.sweep.sliding_whatif import WhatIfTrial


def render_tracking(s: TrackingSummary, windowed: bool = False) -> str:
    """``windowed``: the summary is of a window of the trial (--from/--to), and says so."""
    conv = (f"{s.convergence_s:.2f} s after the servo start" if s.convergence_s is not None
            else "never" if s.convergence_determined
            else "not determined (the frames span less than the 0.5 s running RMS)")
    part, last = (("visual-servo part of the window", "last 10 s of the window") if windowed
                  else ("whole visual-servo part", "last 10 s"))
    return "\n".join([
        "tracking (frames against the desired image position at capture time):",
        f"  RMS pixel error        {s.rms_px:7.3f} px  ({part})",
        f"  RMS, {last:<17} {s.rms_last10_px:7.3f} px",
        f"  max, {last:<17} {s.max_last10_px:7.3f} px",
        f"  within 2 px from       {conv}",
        f"  frames used / invalid  {s.frames_used} / {s.frames_invalid}",
        f"  max |τ|                {s.max_abs_tau[0]:.3f}, {s.max_abs_tau[1]:.3f} N·m "
        f"(limits {s.tau_max[0]:g}, {s.tau_max[1]:g})",
        f"  saturated ticks        {s.saturated_ticks} ({100 * s.saturated_fraction:.2f} %)",
    ])


MAX_EVENTS = 20  # info lists the first events; --json has them all


def render_info(i: LogInfo) -> str:
    lines = [
        f"{i.path}",
        f"  format      {i.format}  (written by {i.library})",
        f"  experiment  {i.experiment}   source {i.source}   rig {i.rig_id}",
        f"  started     {i.started_at}   duration {i.duration_s:.3f} s"
        + (" (the window's)" if i.window is not None else ""),
        f"  file        {'complete' if i.complete else 'DAMAGED'}"
        + (f" — {i.damage}" if i.damage else ""),
    ]
    total = "?" if i.chunks_total is None else str(i.chunks_total)
    lines.append(f"  read        {i.chunks_read} of {total} chunks"
                 + (f", {i.chunks_skipped} skipped (outside the selection)"
                    if i.chunks_skipped else ""))
    if i.window is not None:
        lines.append(f"  window      {i.window.label()}")
    if i.selected is not None:
        lines.append(f"  topics      {', '.join(i.selected)} (--topics)")
    if i.read_note:
        lines.append(f"  note        {i.read_note}")
    lines.append("  topic                 count     rate      gaps  schema")
    for t in i.topics:
        rate = f"{t.rate_hz:8.2f} Hz" if t.rate_hz else "       — "
        lines.append(f"  {t.topic:<20} {t.count:6d}  {rate}  {t.gaps:4d}  {t.schema}")
    ev = ", ".join(f"{k} {v}" for k, v in sorted(i.events_by_level.items())) or (
        "not read (--topics)" if i.selected is not None and "/rig/events" not in i.selected
        else "none")
    lines.append(f"  events      {ev}")
    shown = i.events[:MAX_EVENTS]
    for at, level, code, text in shown:
        lines.append(f"    {at:9.3f} s  {level:<7} {code:<20} {text}")
    if len(i.events) > len(shown):
        lines.append(f"    … {len(i.events) - len(shown)} more (--json lists them all)")
    if i.tracking is not None:
        lines.append(render_tracking(i.tracking, windowed=i.window is not None))
    elif i.tracking_unavailable:
        lines.append(f"  no tracking summary: {i.tracking_unavailable}")
    if i.torque_terms is not None:
        lines.append(render_torque_terms(i.torque_terms, "torque terms"))
    elif i.torque_terms_unavailable:
        lines.append(f"  torque terms not determined: {i.torque_terms_unavailable}")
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


def render_open_loop(r: OpenLoopResult, output: Path | None) -> str:
    lines = [f"open-loop replay of {r.ticks} ticks in {r.wall_s:.2f} s",
             f"  τ sent:   max |Δ| {r.tau_max_abs_error[0]:.3g}, {r.tau_max_abs_error[1]:.3g} "
             f"N·m   RMS {r.tau_rms_error[0]:.3g}, {r.tau_rms_error[1]:.3g} N·m",
             f"  τ demand: max |Δ| {r.demand_max_abs_error[0]:.3g}, "
             f"{r.demand_max_abs_error[1]:.3g} N·m"]
    d = r.divergence
    if d is None:
        lines.append(f"  reproduces the logged torques (tolerance {r.tolerance:g} N·m)")
    else:
        st = d.state
        lines.append(f"  first divergence at tick {d.tick} (t = {d.t:.3f} s): logged "
                     f"{d.tau_logged[0]:.6g}, {d.tau_logged[1]:.6g} N·m, replayed "
                     f"{d.tau_replayed[0]:.6g}, {d.tau_replayed[1]:.6g} N·m")
        lines.append(f"  controller there: mode {st['mode']}, Ssδ {_v(st['s_sdelta'])} px/s, "
                     f"Ŝq {_v(st['sq_hat'])} rad/s, x̂s {_v(st['xs_hat'])} px")
    lines.append(render_torque_terms(r.terms, "torque terms of the replayed controller",
                                     require_reproduction=False))
    if output is not None:
        lines.append(f"  wrote {output}")
    return "\n".join(lines)


def render_torque_terms(terms: TorqueTerms, title: str, *,
                        require_reproduction: bool = True) -> str:
    """Each term's RMS and share of the demand (its projection onto it: the shares add up to
    100 %) over the visual-servo phase."""
    from vsctl.analysis.torque_terms import TERM_LABELS

    if not terms.servo.any():
        return f"  {title}: not determined (no visual-servo ticks)"
    if require_reproduction and not terms.determined:
        return (f"  {title}: not determined (open-loop replay differs from the logged demand "
                f"by {terms.reproduction_error:.3g} N·m)")
    total = terms.demand_rms()
    shares = terms.percent_shares()
    lines = [f"  {title} (visual-servo phase, RMS N·m and share of the demand: its projection "
             "Σ term·τ / Σ τ², the shares add up to 100 %):",
             f"    {'term':<9} {'joint 1':>16} {'joint 2':>16}"]
    for name, r in terms.rms().items():
        sh = shares[name]
        lines.append(f"    {name:<9} {r[0]:8.4f} {sh[0]:5.1f} %  {r[1]:8.4f} "
                     f"{sh[1]:5.1f} %   {TERM_LABELS[name]}")
    lines.append(f"    {'demand':<9} {total[0]:8.4f}          {total[1]:8.4f}")
    return "\n".join(lines)


def _v(x: list[float]) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in x) + ")"


def render_closed_loop(r: ClosedLoopResult) -> str:
    rows = [("RMS pixel error (px)", "rms_px", ".3f"),
            ("RMS, last 10 s (px)", "rms_last10_px", ".3f"),
            ("max, last 10 s (px)", "max_last10_px", ".3f"),
            ("saturated ticks", "saturated_ticks", "d")]
    a, b = r.original.as_dict(), r.replayed.as_dict()
    cells = [(name, format(a[key], spec), format(b[key], spec)) for name, key, spec in rows]
    cells.append(("max |τ| (N·m)", _v(list(r.original.max_abs_tau)),
                  _v(list(r.replayed.max_abs_tau))))
    w = max(10, *(max(len(x), len(y)) for _, x, y in cells))  # every cell fits its column
    lines = [f"closed-loop replay written to {r.output} in {r.wall_s:.1f} s",
             f"  {r.plant.describe()}",
             f"  {'':<22} {'original':>{w}} {'replayed':>{w}}"]
    lines += [f"  {name:<22} {x:>{w}} {y:>{w}}" for name, x, y in cells]
    return "\n".join(lines)


def render_friction(r: FrictionResult) -> str:
    from vsctl.analysis.friction.toml_fragment import UNITS as units

    names = {"fc": "Fc", "fs": "Fs", "vs": "vs", "sigma0": "σ0", "sigma1": "σ1",
             "sigma2": "σ2"}
    lines = []
    for j in r.joints:
        d = j.as_dict()
        lines.append(f"joint {j.joint}: {d['plateaus_used']} plateaus used, "
                     f"{d['plateaus_rejected']} rejected")
        for key in ("fc", "fs", "vs", "sigma2", "sigma0", "sigma1"):
            e = d[key]
            err, status = "", e["status"]
            if e["value"] is None:
                value = f"{'—':>10}"
            elif status == "bound":
                value = f"{'≥' if e.get('side') == 'lower' else '≤'} {e['value']:<8.4g}"
                status = f"bound ({e.get('side')})"
            else:
                value = f"{e['value']:>10.4g}"
                err = f"± {e['stderr']:.2g}" if e["stderr"] is not None else ""
            lines.append(f"  {names[key]:<3} {value} {err:<10} {units[key]:<10} {status}")
        off = d.get("torque_offset")
        if off is not None and off["status"] == "identified":
            lines.append(f"  torque offset {off['value']:+.3g} ± {off['stderr']:.2g} N·m "
                         "(common to both directions: drive offset, tilt, cogging)")
        for rej in d["rejections"]:
            lines.append(f"  rejected plateau at {rej['t_start']:.2f} s "
                         f"({rej['velocity']:+.4g} rad/s): {rej['reason']}")
        for w in d["warnings"]:
            lines.append(f"  warning: {w}")
    return "\n".join(lines)


def render_camera(f: CameraFit) -> str:
    e = f.stderr
    return "\n".join([
        f"camera fitted from {f.frames} frames (residual RMS {f.residual_rms_px:.3f} px):",
        f"  α       {f.alpha:10.3f} ± {e['alpha']:.3f} px/m",
        f"  θ       {f.theta:10.5f} ± {e['theta']:.5f} rad",
        f"  β       {f.beta[0]:10.3f} ± {e['beta_u']:.3f}, {f.beta[1]:.3f} ± {e['beta_v']:.3f} px",
        f"  latency {1e3 * f.latency_s:10.2f} ± {1e3 * e['latency_s']:.2f} ms "
        "(exposure to arrival in the torque loop)",
        f"          95 % {1e3 * f.latency_interval_s[0]:.2f}–{1e3 * f.latency_interval_s[1]:.2f}"
        f" ms (profile over {1e3 * f.latency_search_s[0]:.0f}–{1e3 * f.latency_search_s[1]:.0f}"
        f" ms; θ–latency correlation {f.latency_theta_corr:+.2f}): "
        + ("determined" if f.latency_determined else "NOT determined"),
        *(f"  warning: {w}" for w in f.warnings)])


def _s(x: float | None) -> str:
    return f"{x:.3f} s" if x is not None else "—"


def _verdict_lines(v: Verdict, label: str, late_s: float | None = None) -> list[str]:
    """``late_s``: the data is a window that starts this long after the servo start, so its
    first ticks are not the reaching phase, and the lines say so."""
    word = "HOLDS" if v.holds else "does NOT hold"
    start = "the servo start" if late_s is None else "the window start"
    lines = [
        f"{label}, γs2 = {v.gamma_s2[0]:g}, {v.gamma_s2[1]:g} px/s², ε4 resolved at "
        f"{v.cutoff_hz:g} Hz, from {v.from_s:.2f} s after {start}:",
        f"  sup |ε4|  {v.eps4_sup[0]:9.1f}, {v.eps4_sup[1]:9.1f} px/s²   (norm "
        f"{v.eps4_sup_norm:.1f})",
        f"  p99 |ε4|  {v.eps4_p99[0]:9.1f}, {v.eps4_p99[1]:9.1f} px/s²   (norm "
        f"{v.eps4_p99_norm:.1f}; the robust figure)",
        f"  margin    {v.margin[0]:9.1f}, {v.margin[1]:9.1f} px/s²   → {word}"
        + (f": {'; '.join(v.reasons)}" if v.reasons else "")
        + ("" if not v.holds or v.holds_norm else " (per axis; not in the norm form "
           "min γs2 > sup ‖ε4‖)"),
        f"  in the boundary layer (±{v.boundary_layer[0]:.2f}, ±{v.boundary_layer[1]:.2f} "
        f"px/s) after reaching: {100 * v.sliding_fraction:.0f} %",
        "  reaching: observed "
        + (_s(v.reach_observed_s) if v.reach_observed_s is not None else "never")
        + (f", eq. 34 predicts {_s(v.reach_predicted_s)} (ε4 against the sign term while "
           f"reaching {v.eps4_reaching[0]:.0f}, {v.eps4_reaching[1]:.0f} px/s²), bound "
           f"{_s(v.reach_bound_s)}" if v.holds else
           ", eq. 34 predicts nothing (the condition does not hold)"),
    ]
    if late_s is not None:
        lines[-2] = lines[-2].replace("after reaching", "after that entry")
        lines[-1] = (f"  reaching: not determined — the window starts {late_s:.3f} s after the "
                     "servo start; the verdict is judged from the window's first entry into "
                     "the boundary layer (after "
                     + (_s(v.reach_observed_s) if v.reach_observed_s is not None else "none")
                     + ")")
    return lines


def _trial_word(t: WhatIfTrial) -> str:
    v = t.verdict
    if v.holds:
        return f"{t.gamma_s2:.0f} holds (sup {v.eps4_sup[0]:.0f}, {v.eps4_sup[1]:.0f})"
    why = ("saturates" if v.saturated_fraction > 0 else
           "leaves the limits" if v.left_limits else
           f"sup {v.eps4_sup[0]:.0f}, {v.eps4_sup[1]:.0f}")
    return f"{t.gamma_s2:.0f} no ({why})"


def _prediction_lines(p: Prediction, log_sup_norm: float) -> list[str]:
    r = p.replica.verdict
    lines = [
        "prediction by what-if trials (the log's configuration"
        + (" with the fitted camera" if p.plant.kind != "file" else "")
        + (f", {', '.join(p.config_files)}" if p.config_files else "")
        + f"; SHORT trials: {p.trial_s:g} s of circle after {p.pd_init_s:g} s of PD "
        f"initialisation, a small grid; {p.trials} trials on {p.workers} workers in "
        f"{p.wall_s:.0f} s):",
        f"  {p.plant.describe()}",
        f"  replica at the log's γs2 {p.replica.gamma_s2:g}: sup ‖ε4‖ {r.eps4_sup_norm:.0f} "
        f"px/s² (the log: {log_sup_norm:.0f}), "
        + ("holds" if r.holds else "does not hold"),
    ]
    lines.append(f"  trial-to-trial spread: with other sensor noise (seed + 1) sup ‖ε4‖ "
                 f"{p.other_seed.verdict.eps4_sup_norm:.0f} against {r.eps4_sup_norm:.0f} "
                 f"(±{100 * p.spread:.0f} %)")
    if r.estimator is not None:
        e = r.estimator
        lines.append(
            f"  estimator error on the replica (against its simulated truth): ≤ "
            f"{e.error_sup[0]:.0f}, {e.error_sup[1]:.0f} px/s²; the truth through a "
            f"{e.wide_cutoff_hz:g} Hz filter: sup {e.true_sup_wide[0]:.0f}, "
            f"{e.true_sup_wide[1]:.0f} (what the {r.cutoff_hz:g} Hz resolution leaves out)")
    lines.append(f"  γs2 tried on {p.trial_s:g} s trials: "
                 + ", ".join(_trial_word(t) for t in p.search.trials))
    s = p.search
    if s.gamma_star is not None:
        lo = f", {s.below:.0f} did not" if s.below is not None else " (the lowest tried)"
        lines.append(f"  the short trials hold from γs2 = {s.gamma_star:.0f}{lo}")
    if p.confirm:
        lines.append(f"  confirmed on {p.confirm_s:g} s trials: "
                     + ", ".join(_trial_word(t) for t in p.confirm))
    if p.gamma_star is not None:
        how = (f"held on a {p.confirm_s:g} s trial" if p.confirm else
               f"held on a {p.trial_s:g} s trial, not confirmed on a longer one")
        lines.append(f"  predicted γs2: {p.gamma_star:.0f} px/s² on both axes ({how})")
    elif s.gamma_star is not None:
        lines.append(f"  predicted γs2: not determined (the short trials held from "
                     f"{s.gamma_star:.0f}, none of the confirmation trials did)")
    else:
        lines.append(f"  predicted γs2: none up to G_max = {p.gamma_max:.0f} px/s² "
                     f"({p.gamma_max_basis})")
    if not p.limits:
        lines.append("  limiting factors: not measured (--no-limits)")
    else:
        lines.append(f"  limiting factors, each toggle alone at γs2 = "
                     f"{p.limits[0].gamma_s2:g} (sup ‖ε4‖ {r.eps4_sup_norm:.0f} as "
                     "logged):")
    for x in p.limits:
        need = ""
        if x.search is not None:
            need = (f"; needs γs2 {x.search.gamma_star:.0f}" if x.search.gamma_star is not None
                    else f"; none up to {x.search.gamma_max:.0f}")
        lines.append(f"    {x.toggle:<16} sup ‖ε4‖ {x.sup_norm:7.0f} ({-100 * x.reduction:+.0f} %)"
                     f"{'' if x.significant else ', within twice the spread'}"
                     f", {'holds' if x.holds else 'does not hold'}{need} — {x.what}")
    lines.extend(f"  note: {n}" for n in p.notes)
    return lines


def render_sliding(res: SlidingResult, late_s: float | None, label: str) -> str:
    """``late_s``: the log read is a window starting this long after the servo start."""
    c = res.check
    lines = _verdict_lines(c.verdict, label, late_s)
    lines.append(f"  camera fit: α {c.camera.alpha:.2f} px/m, θ {c.camera.theta:.4f} rad, "
                 f"latency {1e3 * c.camera.latency_s:.1f} ms, residual "
                 f"{c.camera.residual_rms_px:.2f} px")
    if res.static is not None:
        lines.extend(_verdict_lines(res.static, "static check (NOT a prediction: this trial's "
                                                "ε4 against another γs2)"))
    if res.prediction is not None:
        lines.extend(_prediction_lines(res.prediction, c.verdict.eps4_sup_norm))
        g = res.suggested_gamma_s2
        lines.append(f"suggested γs2: {g:.0f} px/s² (predicted by the what-if trials above)"
                     if g is not None else
                     "suggested γs2: none (no γs2 up to G_max held on the simulated rig)")
    else:
        lines.append("prediction: not run (--no-predict); the estimator's error is measured on "
                     "the prediction's simulated replica of the log, so it is not determined "
                     "here either")
    return "\n".join(lines)
