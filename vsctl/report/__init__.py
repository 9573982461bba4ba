"""PDF reports of trials: :func:`make_report`."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from vsctl import progress
from vsctl.logio.reader import TrialLog
from vsctl.outputs import atomic_output, check_output


@dataclass(frozen=True)
class ReportResult:
    path: Path
    pages: list[str]
    wall_s: float


def make_report(logs: list[TrialLog], out: Path, *, force: bool = False) -> ReportResult:
    """Compute every analysis for ``logs`` (one, or two to compare), then draw the PDF
    atomically: a failure leaves no PDF behind."""
    from vsctl.report.data import trial_report  # matplotlib is imported only for reports
    from vsctl.report.pages import write_pdf

    check_output(out, force)
    start = time.perf_counter()
    labels = [log.path.stem for log in logs]
    if len(labels) == 2 and labels[0] == labels[1]:
        labels = [f"{labels[0]} (1)", f"{labels[1]} (2)"]
    reps = [trial_report(log, label) for log, label in
            progress.tracked(zip(logs, labels, strict=True), "analysing", len(logs), "trial")]
    with (atomic_output(out, force, suffix=".partial.pdf") as tmp,
          progress.task("drawing the report", None, "")):
        pages = write_pdf(tmp, reps)
    return ReportResult(out, pages, time.perf_counter() - start)
