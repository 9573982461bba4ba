"""The PDF: which pages a report has, drawn in order, checked, then given an outline (one
bookmark a page) and metadata (title, subject, the logs' trial ids) with pypdf."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from vsctl import __version__
from vsctl.report import friction_pages, servo_pages, summary
from vsctl.report import style as st
from vsctl.report.data import Provenance, TrialReport
from vsctl.report.friction_data import FrictionReport


@dataclass(frozen=True)
class PageRecord:
    title: str
    axes_items: list[int]  # data items of each visible axes, as checked before saving


@dataclass
class Report:
    """Everything a report shows: the trials, the friction identification (if any) and the
    lines saying which pages were left out and why."""

    title: str
    trials: list[TrialReport]
    friction: FrictionReport | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def sources(self) -> list[Provenance]:
        seen = [t.provenance for t in self.trials]
        if self.friction is not None:
            seen += [p for p in self.friction.sources if p.path not in {s.path for s in seen}]
        return seen


class EmptyAxesError(RuntimeError):
    """A page would have an axes without data: a drawing bug, never shown to a reader."""


def footer(sources: list[Provenance]) -> str:
    parts = [f"{s.log_file} · trial {s.trial_id} · config {s.config_hash}" for s in sources]
    if len(parts) > 2:
        parts = [*parts[:2], f"and {len(sources) - 2} more"]
    return "\n".join([*parts[:-1], parts[-1] + f"   |   report by vsctl {__version__}"])


def plan(rep: Report) -> list[tuple[str, Callable[[str], Figure]]]:
    """(title, draw) of every page that applies, in reading order."""
    trials = rep.trials
    servo = [t for t in trials if t.experiment == "visual-servo"]
    pages: list[tuple[str, Callable[[str], Figure]]] = []

    def add(title: str, draw: Callable[[str], Figure]) -> None:
        pages.append((title, draw))

    if servo:
        if all(t.pixels is not None for t in servo):
            add("Image plane", lambda f: servo_pages.image_plane(servo, f))
            add("Pixel error", lambda f: servo_pages.pixel_error(servo, f))
        if all(t.joints is not None for t in servo):
            add("Joint angles", lambda f: servo_pages.joints(servo, f))
            add("Torques", lambda f: servo_pages.torques(servo, f))
            add("Joint velocity", lambda f: servo_pages.velocity(servo, f))
        if all(t.internals is not None for t in servo):
            add("Controller internals", lambda f: servo_pages.internals(servo, f))
        if all(t.sliding is not None for t in servo):
            add("Sliding condition", lambda f: servo_pages.sliding(servo, f))
        if all(t.terms is not None and t.terms.determined for t in servo):
            add("Torque terms", lambda f: servo_pages.torque_terms(servo, f))
    for t in trials:
        if t.experiment == "friction-sweep" and t.joints is not None:
            add("Friction sweep over time", _bind(friction_pages.sweep_series, t, rep.friction))
        if t.hold is not None:
            add("PD hold", _bind(friction_pages.hold, t))
    fr = rep.friction
    if fr is not None and fr.joints:
        add("Static friction map", lambda f: friction_pages.static_map(fr, f))
    if fr is not None and fr.ramps:
        fitted = any(r.model is not None for r in fr.ramps)
        add("Pre-sliding fit" if fitted else "Pre-sliding ramps",
            lambda f: friction_pages.presliding(fr, f))
    return pages


def _bind(draw: Callable[..., Figure], *args: object) -> Callable[[str], Figure]:
    """A page's draw function with its data bound: called with the footer."""
    return lambda foot: draw(*args, foot)


def _check(fig: Figure, title: str) -> list[int]:
    items = [st.data_items(ax) for ax in fig.axes if ax.get_visible() and ax.axison]
    if any(n == 0 for n in items):
        raise EmptyAxesError(f"report page {title!r} has an axes without data")
    return items


def write_pdf(path: Path, rep: Report) -> list[PageRecord]:
    """Draw the summary and every page of :func:`plan` into ``path``; returns what each page
    held. Every visible axes must hold data (:class:`EmptyAxesError` otherwise)."""
    foot = footer(rep.sources)
    pages = plan(rep)
    records: list[PageRecord] = []
    with PdfPages(path) as pdf:
        fig = st.new_page(rep.title, "; ".join(f"{s.log_file} ({s.experiment}, {s.source})"
                                                for s in rep.sources), foot)
        summary.draw(fig, rep.trials, rep.friction, rep.notes)
        records.append(PageRecord("Summary", _check(fig, "Summary")))
        pdf.savefig(fig)
        plt.close(fig)
        for title, draw in pages:
            fig = draw(foot)
            try:
                records.append(PageRecord(title, _check(fig, title)))
                pdf.savefig(fig)
            finally:
                plt.close(fig)
    _outline(path, rep, [r.title for r in records])
    return records


def _outline(path: Path, rep: Report, titles: list[str]) -> None:
    from pypdf import PdfReader, PdfWriter

    writer = PdfWriter(clone_from=PdfReader(path))
    for i, title in enumerate(titles):
        writer.add_outline_item(title=title, page_number=i)
    writer.page_mode = "/UseOutlines"
    ids = "; ".join(f"{s.log_file}: {s.trial_id}" for s in rep.sources)
    writer.add_metadata({
        "/Title": rep.title, "/Author": "vsctl", "/Creator": f"vsctl {__version__}",
        "/Subject": f"{', '.join(sorted({s.experiment for s in rep.sources}))} — {ids}",
        "/Keywords": ", ".join(s.trial_id for s in rep.sources),
        "/vsctlTrialIds": ids,
        "/vsctlConfigHashes": ", ".join(s.config_hash for s in rep.sources)})
    with path.open("wb") as out:
        writer.write(out)
