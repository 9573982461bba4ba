"""A drawing process started before the logs are read, when a second core is free.

``vsctl report`` spends 1.5–2 s of CPU importing matplotlib, its PDF backend and pypdf before
it can draw a page, and 3–4 s reading the logs and computing the analyses, which need none of
them. :func:`drawing_process` forks a process at once (after the modules the report's results
are made of, which both need) that imports the drawing modules and draws a throw-away page
(the fonts loaded, matplotlib's lazy imports done) while this process reads and computes;
given the report it draws it with :func:`vsctl.report.pdf.write_pdf` (which may split the
pages with a process of its own) and hands back what each page held. The process that
computes then never imports matplotlib. On a machine whose cores are busy none is
started (:func:`vsctl.processes.second_core_free`) and the report is drawn where it was
computed: there the second process would only add its own start-up (docs/report.md). The
process, its errors and its stopping: :class:`vsctl.processes.Forked`.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from vsctl.processes import JOBS_ENV, Channel, Forked, second_core_free

if TYPE_CHECKING:
    from vsctl.report.content import PageRecord, Report

__all__ = ["JOBS_ENV", "DrawingProcess", "drawing_process", "second_core_free"]


class DrawingProcess:
    """A forked process that imports the drawing modules now and draws one report later."""

    def __init__(self) -> None:
        # not a daemon: it may fork the second drawing process of write_pdf
        self._proc = Forked("report drawing", _serve, daemon=False)
        self._sent = False

    def prepare(self, modules: list[str]) -> None:
        """Have the process import ``modules`` now, while this one computes: the modules the
        report's results will be unpickled from, which the process did not inherit (the
        friction identification's, with scipy.optimize and scipy.stats: 1.7–2.7 s of CPU
        that would otherwise wait for the report)."""
        if self._sent:
            raise RuntimeError("a drawing process prepares before it draws")
        self._proc.request(("import", modules))

    def draw(self, path: Path, rep: Report) -> list[PageRecord]:
        """Draw ``rep`` into ``path`` there (:func:`vsctl.report.pdf.write_pdf`): what each
        page held, or the error the drawing raised."""
        if self._sent:
            raise RuntimeError("a drawing process draws one report")
        self._sent = True
        self._proc.request(("draw", (path, rep)))
        records: list[PageRecord] = self._proc.result()
        return records

    @property
    def exitcode(self) -> int | None:
        return self._proc.exitcode

    def close(self) -> None:
        """End the process: waited for once it has answered, else interrupted (it has
        written nothing that stays) and waited for."""
        self._proc.stop()


@contextmanager
def drawing_process() -> Iterator[DrawingProcess | None]:
    """A :class:`DrawingProcess` while a second core is free at the start, else None; ended
    when the block ends, however it ends."""
    if not second_core_free():
        yield None
        return
    # the modules a report's results are made of (numpy, numba, the analyses: this process
    # needs them anyway), imported before the fork so that the drawing process, which unpickles
    # the results, does not import them again (about 1 s of CPU)
    import vsctl.report.content  # noqa: F401

    proc = DrawingProcess()
    try:
        yield proc
    finally:
        proc.close()


def _serve(channel: Channel) -> list[PageRecord]:
    """The drawing process: imports, a throw-away page, then one report."""
    from vsctl.report import pdf

    pdf.warm_up()
    kind, msg = channel.receive()
    failed: Exception | None = None
    while kind == "import":  # modules the report will be unpickled from
        try:
            for name in msg:
                importlib.import_module(name)
        except Exception as err:  # raised when the report is asked for
            failed = failed or err
        kind, msg = channel.receive()
    if failed is not None:
        raise failed
    path, rep = msg
    return pdf.write_pdf(path, rep)
