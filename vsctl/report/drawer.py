"""A drawing process started before the logs are read, when a second core is free
(:func:`vsctl.processes.second_core_free`): forked at once, it imports the drawing modules and
draws a throw-away page while this process reads and computes, then draws the report with
:func:`vsctl.report.pdf.write_pdf` and hands back what each page held, so the process that
computes never imports matplotlib. On a busy machine none is started and the report is drawn
where it was computed (docs/report.md). The process, its errors and its stopping:
:class:`vsctl.processes.Forked`.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from vsctl.processes import Channel, Forked, second_core_free

if TYPE_CHECKING:
    from vsctl.report.content import PageRecord, Report


class DrawingProcess(Forked):
    """A forked process that imports the drawing modules now and draws one report later (a
    request after the report: :class:`vsctl.processes.ForkedError`); ended by :meth:`stop`."""

    def __init__(self) -> None:
        # not a daemon: it may fork the second drawing process of write_pdf
        super().__init__("report drawing", _serve, daemon=False)

    def prepare(self, modules: list[str]) -> None:
        """Have the process import ``modules`` now, while this one computes: the modules the
        report's results will be unpickled from, which the process did not inherit (the
        friction identification's, with scipy.optimize and scipy.stats)."""
        self.request(("import", modules))

    def draw(self, path: Path, rep: Report) -> list[PageRecord]:
        """Draw ``rep`` into ``path`` there (:func:`vsctl.report.pdf.write_pdf`): what each
        page held, or the error the drawing raised."""
        self.request(("draw", (path, rep)))
        records: list[PageRecord] = self.result()
        return records


@contextmanager
def drawing_process() -> Iterator[DrawingProcess | None]:
    """A :class:`DrawingProcess` while a second core is free at the start, else None; ended
    when the block ends, however it ends."""
    if not second_core_free():
        yield None
        return
    # the modules a report's results are made of (this process needs them anyway), imported
    # before the fork so that the drawing process, which unpickles the results, inherits them
    import vsctl.report.content  # noqa: F401

    proc = DrawingProcess()
    try:
        yield proc
    finally:
        proc.stop()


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
