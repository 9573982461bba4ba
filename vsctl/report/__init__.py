"""PDF reports of trials: :func:`make_report`.

What a report holds depends on its logs: one visual-servo trial, or two compared; friction
experiments (friction-sweep, presliding and bristle logs, identified together); or one pd-hold
trial.
Every analysis is computed first (:mod:`vsctl.report.data`, :mod:`vsctl.report.friction_data`),
then the pages are drawn from the results (:mod:`vsctl.report.pdf`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from vsctl import progress
from vsctl.errors import VsctlError
from vsctl.logio.reader import TrialLog
from vsctl.outputs import atomic_output, check_output

if TYPE_CHECKING:
    from vsctl.analysis.friction import FrictionResult
    from vsctl.analysis.sliding import SlidingCheck
    from vsctl.analysis.torque_terms import TorqueTerms
    from vsctl.calibration.twin_gate import TwinComparison
    from vsctl.report.content import PageRecord, Report
    from vsctl.report.data import TrialReport
    from vsctl.report.drawer import DrawingProcess
    from vsctl.report.friction_data import FrictionReport

FRICTION_EXPERIMENTS = ("friction-sweep", "presliding", "bristle")


class ReportError(VsctlError):
    """The logs given cannot make one report."""


@dataclass(frozen=True)
class ReportResult:
    path: Path
    pages: list[str]
    wall_s: float
    records: list[PageRecord]  # what each page held, as checked before it was saved
    content: Report  # every result the report shows


@dataclass(frozen=True)
class Computed:
    """Results the caller has computed already (``vsctl demo``): the report shows them and
    does not compute them again. Keys of ``sliding`` and ``terms`` are the logs' paths;
    ``terms`` are the torque terms of an open-loop replay of that log with its own
    configuration (:attr:`vsctl.replay.OpenLoopResult.terms`)."""

    sliding: Mapping[Path, SlidingCheck] | None = None
    terms: Mapping[Path, TorqueTerms] | None = None
    friction: FrictionResult | None = None
    friction_logs: Sequence[TrialLog] = ()


def _labels(logs: Sequence[TrialLog]) -> list[str]:
    labels = [log.path.stem + (f" [{log.window.from_s:g}–{log.window.to_s:g} s]"
                               if log.window is not None else "") for log in logs]
    if len(set(labels)) < len(labels):
        labels = [f"{label} ({i + 1})" for i, label in enumerate(labels)]
    return labels


def _window_notes(label: str, log: TrialLog) -> list[str]:
    """What a --from/--to window means for the report's rows (each note ≤ 170 characters,
    what the summary page shows of a note)."""
    w = log.window
    if w is None:
        return []
    notes = [f"{label}: only {w.from_s:.3f}–{w.to_s:.3f} s of the {w.trial_end_s:.3f} s trial "
             "read: every figure and row is of this window ('whole servo phase', 'last 10 s': "
             "the window's)"]
    if log.experiment == "visual-servo" and w.from_s > log.config.trajectory.pd_init_s:
        notes.append(f"{label}: the window starts after the servo start: 'reaching' is the "
                     "window's first entry into the boundary layer, not the reaching phase")
    return notes


def kind_of(logs: Sequence[TrialLog]) -> str:
    """``servo``, ``friction`` or ``hold``, or a :class:`ReportError` for a mix."""
    exps = [log.experiment for log in logs]
    if all(e == "visual-servo" for e in exps) and len(exps) <= 2:
        return "servo"
    if all(e in FRICTION_EXPERIMENTS for e in exps):
        return "friction"
    if exps == ["pd-hold"]:
        return "hold"
    raise ReportError(f"cannot report {', '.join(exps)} together: give one or two "
                      "visual-servo logs (two are compared), friction-sweep, presliding and "
                      "bristle logs (identified together), or one pd-hold log")


def build(logs: Sequence[TrialLog], computed: Computed | None = None,
          twin_plant: Path | None = None) -> Report:
    """Every result the report shows; ``twin_plant``: a plant file, each visual-servo log
    gated on it for the twin page (:func:`vsctl.calibration.twin_gate.twin_comparison`)."""
    from vsctl.report.content import Report
    from vsctl.report.data import trial_report

    computed = computed or Computed()
    kind = kind_of(logs)
    if kind == "friction" and any(log.window is not None for log in logs):
        raise ReportError("friction-sweep, presliding and bristle logs are identified from the "
                          "whole experiment: --from/--to apply to visual-servo and pd-hold "
                          "reports")
    trials = [trial_report(log, label, sliding=(computed.sliding or {}).get(log.path),
                           terms=(computed.terms or {}).get(log.path))
              for log, label in progress.tracked(zip(logs, _labels(logs), strict=True),
                                                 "analysing", len(logs), "trial")]
    notes = [n for t, log in zip(trials, logs, strict=True) for n in _window_notes(t.label, log)]
    notes += [n for t in trials for n in t.notes]
    friction = None
    if kind == "friction":
        friction = _friction(logs, None)
    elif computed.friction is not None:
        friction = _friction(computed.friction_logs, computed.friction)
    if friction is not None:
        notes += friction.notes
    notes += _friction_models(trials, friction)
    if kind == "servo" and friction is None:
        notes.append("no friction pages: the report's logs hold no friction experiment")
    if kind != "servo":
        notes.append(f"no image-plane, pixel-error, controller or sliding pages: a {kind} "
                     "experiment has no visual servoing")
    titles = {"servo": "Visual-servo trial" if len(logs) == 1 else "Visual-servo comparison",
              "friction": "Friction identification", "hold": "PD hold"}
    return Report(titles[kind], trials, friction, notes,
                  _twin(logs, trials, twin_plant) if twin_plant is not None else [])


def _twin(logs: Sequence[TrialLog], trials: Sequence[TrialReport], plant: Path
          ) -> list[TwinComparison]:
    """The twin page's data: each log gated on the plant file."""
    from vsctl.calibration.twin_gate import twin_comparison

    if kind_of(logs) != "servo" or any(log.window is not None for log in logs):
        raise ReportError("--twin gates whole visual-servo trials: give one or two "
                          "visual-servo logs without --from/--to")
    return [twin_comparison(log, plant, t.label) for log, t in zip(logs, trials, strict=True)]


def _friction_models(trials: Sequence[TrialReport], friction: FrictionReport | None
                     ) -> list[str]:
    """A trial with friction compensation but no true friction (a rig log) is compared with the
    identified map, when friction was identified alongside; else a line says why it is not."""
    from vsctl.report.data import model_friction
    from vsctl.report.friction_data import static_parameters

    maps = static_parameters(friction) if friction is not None else {}
    notes = []
    for t in trials:
        if t.experiment != "visual-servo" or t.friction_compare is not None:
            continue
        if t.terms is None or not t.terms.determined or not t.terms.terms["friction"].any():
            continue
        t.friction_compare = model_friction(t, maps)
        if t.friction_compare is None:
            notes.append(f"{t.label}: no friction-compensation page: no true friction (not a "
                         "simulated log) and no friction map identified for both joints")
    return notes


def _friction(logs: Sequence[TrialLog], result: FrictionResult | None) -> FrictionReport:
    """The friction pages' data: the identification ``result`` the caller made from
    ``logs``, or (None) identified from ``logs`` here. The identification is imported only
    here: it loads scipy.optimize and scipy.stats."""
    from vsctl.analysis.friction import identify
    from vsctl.report.friction_data import friction_report

    if result is not None:
        return friction_report(result, list(logs))
    try:
        return friction_report(identify(list(logs)), list(logs))
    except VsctlError as err:
        return friction_report(None, list(logs), f"friction not identified: {err}")


def make_report(logs: Sequence[TrialLog], out: Path, *, force: bool = False,
                computed: Computed | None = None, drawer: DrawingProcess | None = None,
                twin_plant: Path | None = None) -> ReportResult:
    """Compute every analysis for ``logs``, then draw the PDF atomically: a failure leaves no
    PDF behind. ``drawer``: a drawing process started before the logs were read
    (:func:`vsctl.report.drawer.drawing_process`), which draws it; else it is drawn here."""
    check_output(out, force)
    start = time.perf_counter()
    if drawer is not None and (kind_of(logs) == "friction"
                               or (computed is not None and computed.friction is not None)):
        drawer.prepare(["vsctl.analysis.friction"])  # the friction pages' classes
    rep = build(logs, computed, twin_plant)
    with (atomic_output(out, force, suffix=".partial.pdf") as tmp,
          progress.task("drawing the report", None, "")):
        if drawer is not None:
            records = drawer.draw(tmp, rep)
        else:
            from vsctl.report.pdf import write_pdf  # matplotlib is imported only to draw

            records = write_pdf(tmp, rep)
    return ReportResult(out, [r.title for r in records], time.perf_counter() - start, records,
                        rep)
