"""Text rendering of ``vsctl check-sliding`` results."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # render only
    from vsctl.analysis.sliding import Verdict
    from vsctl.sweep.sliding_predict import Prediction, SlidingResult
    from vsctl.sweep.sliding_whatif import WhatIfTrial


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


def render_sliding(res: SlidingResult, late_s: float | None = None,
                   label: str = "sliding condition on the trial") -> str:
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
