"""The PDF: which pages a report has, drawn in order, checked, then given an outline (one
bookmark a page) and metadata (title, subject, the logs' trial ids) with pypdf."""

from __future__ import annotations

import os
import struct
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from vsctl import __version__
from vsctl.processes import Channel, Forked, gc_paused, second_core_free
from vsctl.report import bristle_page, friction_pages, servo_pages, summary, ticks, twin_page
from vsctl.report import style as st
from vsctl.report.content import PageRecord, Report
from vsctl.report.data import Provenance, TrialReport

Page = tuple[str, Callable[[str], Figure]]  # title, and its drawing given the footer
Drawn = list[tuple[int, PageRecord]]  # (page number, what it held) of each page of one PDF


class EmptyAxesError(RuntimeError):
    """A page would have an axes without data: a drawing bug, never shown to a reader."""


def footer(sources: list[Provenance]) -> str:
    """Every log of the report by name: the first two with trial and configuration, the
    others on one line (their trial ids are in the PDF's metadata)."""
    parts = [f"{s.log_file} · trial {s.trial_id} · config {s.config_hash}" for s in sources]
    if len(parts) > 2:
        parts = [*parts[:2], "also " + ", ".join(f"{s.log_file} (config {s.config_hash})"
                                                 for s in sources[2:])]
    return "\n".join([*parts[:-1], parts[-1] + f"   |   report by vsctl {__version__}"])


# the visual-servo pages in reading order: title, drawing, whether a trial has its data (a
# page is drawn when every visual-servo trial has)
SERVO_PAGES: tuple[tuple[str, Callable[..., Figure], Callable[[TrialReport], bool]], ...] = (
    ("Image plane", servo_pages.image_plane, lambda t: t.pixels is not None),
    ("Pixel error", servo_pages.pixel_error, lambda t: t.pixels is not None),
    ("Joint angles", servo_pages.joints, lambda t: t.joints is not None),
    ("Torques", servo_pages.torques, lambda t: t.joints is not None),
    ("Joint velocity", servo_pages.velocity, lambda t: t.joints is not None),
    ("Velocity reversals", servo_pages.reversals,
     lambda t: t.reversals is not None and t.reversals.count > 0),
    ("Controller internals", servo_pages.internals, lambda t: t.internals is not None),
    ("Sliding condition", servo_pages.sliding, lambda t: t.sliding is not None),
    ("Sliding variables", servo_pages.sliding_variables, lambda t: t.phase is not None),
    ("Torque terms", servo_pages.torque_terms,
     lambda t: t.terms is not None and t.terms.determined),
)


def _check(fig: Figure, title: str) -> list[int]:
    items = [st.data_items(ax) for ax in fig.axes if ax.get_visible() and ax.axison]
    if any(n == 0 for n in items):
        raise EmptyAxesError(f"report page {title!r} has an axes without data")
    return items


def _summary(rep: Report, foot: str) -> Figure:
    fig = st.new_page(rep.title, "; ".join(f"{s.log_file} ({s.experiment}, {s.source})"
                                            for s in rep.sources), foot)
    summary.draw(fig, rep.trials, rep.friction, rep.notes)
    return fig


def pages_of(rep: Report) -> list[Page]:
    """(title, draw) of every page that applies, in reading order, the summary first."""
    pages: list[Page] = []

    def add(title: str, draw: Callable[..., Figure], *data: object) -> None:
        pages.append((title, lambda foot: draw(*data, foot)))

    add("Summary", _summary, rep)
    servo = [t for t in rep.trials if t.experiment == "visual-servo"]
    for title, draw, has_data in SERVO_PAGES:
        if servo and all(has_data(t) for t in servo):
            add(title, draw, servo)
    if any(t.friction_compare is not None for t in servo):
        add("Friction compensation", servo_pages.friction_compensation, servo)
    if rep.twin:
        add("Twin", twin_page.twin, rep.twin)
    for t in rep.trials:
        if t.experiment == "friction-sweep" and t.joints is not None:
            add("Friction sweep over time", friction_pages.sweep_series, t, rep.friction)
        if t.hold is not None:
            add("PD hold", friction_pages.hold, t)
    fr = rep.friction
    if fr is not None and fr.joints:
        add("Static friction map", friction_pages.static_map, fr)
    if fr is not None and fr.ramps:
        fitted = any(r.model is not None for r in fr.ramps)
        add("Pre-sliding fit" if fitted else "Pre-sliding ramps", friction_pages.presliding, fr)
    if fr is not None and fr.bristle:
        fitted = any(b.model is not None for b in fr.bristle)
        add("Bristle fit" if fitted else "Bristle sines", bristle_page.bristle, fr)
    return pages


def _draw_pages(path: Path, pages: list[Page], foot: str, numbers: Iterable[int] | None = None
                ) -> Drawn:
    """Draw the pages ``numbers`` gives (default: all), in that order, into one PDF at
    ``path``: (page number, what it held) of each. Each page is checked before it is saved,
    in the report's style (:func:`vsctl.report.style.report_style`) with the garbage
    collector paused (matplotlib makes tens of thousands of objects a page, few to free)."""
    drawn: Drawn = []
    with gc_paused(), st.report_style(), PdfPages(path) as pdf:
        for n in range(len(pages)) if numbers is None else numbers:
            title, draw = pages[n]
            fig = draw(foot)
            drawn.append((n, PageRecord(title, _check(fig, title))))
            ticks.prepare(fig)
            pdf.savefig(fig)
    return drawn


def drawing_jobs(n_pages: int) -> int:
    """Processes that draw a report's pages: two for four pages or more where a second core
    is free (:func:`vsctl.processes.second_core_free`), else one."""
    return 2 if n_pages >= 4 and second_core_free() else 1


def warm_up() -> None:
    """Draw a throw-away page into memory: the fonts loaded and cached, matplotlib's lazy
    imports done, pypdf imported (a drawing process started early does this while the report
    is computed, :mod:`vsctl.report.drawer`). Changes no page drawn later."""
    import io

    import pypdf  # noqa: F401  (the pages are put together with it)

    with st.report_style(), PdfPages(io.BytesIO()) as pdf:
        fig = st.new_page("warm-up", "θ̂ ·", "warm-up")
        ax = fig.add_subplot(1, 1, 1)
        ax.plot([0.0, 1.0], [0.0, 1.0])
        ax.set_xlabel("t (s)")
        st.legend_above(fig, ax.get_lines())
        ticks.prepare(fig)
        pdf.savefig(fig)


def write_pdf(path: Path, rep: Report, jobs: int | None = None,
              timings: dict[str, float] | None = None) -> list[PageRecord]:
    """Draw every page of :func:`pages_of` into ``path``; returns what each page
    held. Every visible axes must hold data (:class:`EmptyAxesError` otherwise). With ``jobs``
    = 2 (the default when a second core is free, :func:`drawing_jobs`) two processes draw
    (:func:`_draw_two`); the pages are the same either way. ``timings``, if given, receives the
    seconds spent drawing (``draw``) and putting the pages together (``write``)."""
    foot = footer(rep.sources)
    pages = pages_of(rep)
    jobs = drawing_jobs(len(pages)) if jobs is None else jobs
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="vsctl-report-") as tmp:
        parts = [Path(tmp) / "part1.pdf", Path(tmp) / "part2.pdf"]
        if jobs > 1:
            drawn = _draw_two(parts, pages, foot)
        else:
            drawn = [_draw_pages(parts[0], pages, foot)]
        done = time.perf_counter()
        by_number = dict(page for part in drawn for page in part)
        records = [by_number[n] for n in range(len(pages))]
        _outline(parts, drawn, path, rep, [r.title for r in records])
    if timings is not None:
        timings.update(draw=done - start, write=time.perf_counter() - done)
    return records


# drawing cost of a page kind relative to the joint angles page (benchmarks/report_pages.py
# measures them); other pages 1.0. Only the order matters: the two drawing processes take the
# dearest page left, whichever is free first (:class:`PageQueue`)
PAGE_COST = {"Summary": 1.4, "Image plane": 0.95, "Pixel error": 0.9, "Joint angles": 1.0,
             "Torques": 0.9, "Joint velocity": 0.95, "Velocity reversals": 1.8,
             "Controller internals": 1.6, "Sliding condition": 0.85, "Sliding variables": 1.0,
             "Torque terms": 1.9, "Friction compensation": 1.95}


def dearest_first(titles: list[str]) -> list[int]:
    """Page numbers by their :data:`PAGE_COST`, the dearest first (ties in reading order)."""
    return sorted(range(len(titles)), key=lambda i: (-PAGE_COST.get(titles[i], 1.0), i))


class PageQueue:
    """Page numbers shared by processes forked after it is made: each :meth:`take` hands the
    next number to whichever process asks first, so two processes drawing from one queue,
    dearest page first, end within about the cheapest page of each other whatever the pages
    cost on this machine. The numbers are written into a pipe before the fork, two bytes
    each; a read of two bytes from a pipe is atomic, so no number is taken twice, and the pipe
    reads as ended once all are taken. A queue holds what a pipe does before it is read: a
    report's pages, not tens of thousands."""

    def __init__(self, numbers: list[int]) -> None:
        self._read, write = os.pipe()
        try:
            os.write(write, b"".join(struct.pack("<H", n) for n in numbers))
        finally:
            os.close(write)  # all written: the pipe ends when the last number is read

    def take(self) -> Iterator[int]:
        """The numbers this process takes, one at a time, until none is left."""
        while got := os.read(self._read, 2):
            yield struct.unpack("<H", got)[0]

    def close(self) -> None:
        os.close(self._read)


def _draw_two(parts: list[Path], pages: list[Page], foot: str) -> list[Drawn]:
    """The pages drawn here into ``parts[0]`` and by a forked process into ``parts[1]``, each
    taking the dearest page left from one :class:`PageQueue`: what each part holds, in the
    order its pages were drawn (a part without pages is not written)."""
    queue = PageQueue(dearest_first([title for title, _ in pages]))

    def draw_theirs(channel: Channel) -> Drawn:
        return _draw_pages(parts[1], pages, foot, queue.take())

    try:
        other = Forked("second report drawing", draw_theirs)
        try:
            own = _draw_pages(parts[0], pages, foot, queue.take())
            theirs: Drawn = other.result()
        finally:
            other.stop()
    finally:
        queue.close()
    return [own, theirs]


def _outline(parts: list[Path], drawn: list[Drawn], path: Path, rep: Report,
             titles: list[str]) -> None:
    """Write ``path`` from the pages of ``parts`` (``drawn[k]``: the pages of ``parts[k]``)
    in reading order, with one bookmark a page and the report's metadata over the first
    part's (matplotlib's producer and creation date)."""
    from pypdf import PageObject, PdfReader, PdfWriter

    placed: dict[int, PageObject] = {}
    drawn_info: dict[str, object] = {}
    for part, numbers in zip(parts, drawn, strict=False):  # one part when one process drew
        if numbers:
            reader = PdfReader(part)
            placed.update({n: reader.pages[j] for j, (n, _) in enumerate(numbers)})
            drawn_info = drawn_info or dict(reader.metadata or {})
    writer = PdfWriter()
    for n in sorted(placed):
        writer.add_page(placed[n])
    for i, title in enumerate(titles):
        writer.add_outline_item(title=title, page_number=i)
    writer.page_mode = "/UseOutlines"
    ids = "; ".join(f"{s.log_file}: {s.trial_id}" for s in rep.sources)
    writer.add_metadata({
        **drawn_info,
        "/Title": rep.title, "/Author": "vsctl", "/Creator": f"vsctl {__version__}",
        "/Subject": f"{', '.join(sorted({s.experiment for s in rep.sources}))} — {ids}",
        "/Keywords": ", ".join(s.trial_id for s in rep.sources),
        "/vsctlTrialIds": ids,
        "/vsctlConfigHashes": ", ".join(s.config_hash for s in rep.sources)})
    with path.open("wb") as out:
        writer.write(out)
