"""A drawing process started before the logs are read, when a second core is free.

``vsctl report`` spends 1.5–2 s of CPU importing matplotlib, its PDF backend and pypdf before
it can draw a page, and 3–4 s reading the logs and computing the analyses, which need none of
them. :func:`drawing_process` forks a process at once (after the modules the report's results
are made of, which both need) that imports the drawing modules and draws a throw-away page
(the fonts loaded, matplotlib's lazy imports done) while this process reads and computes;
given the report it draws it with :func:`vsctl.report.pdf.write_pdf` (which may split the
pages with a process of its own) and hands back what each page held. The process that
computes then never imports matplotlib. On a machine whose cores are busy none is
started (:func:`second_core_free`) and the report is drawn where it was computed: there the
second process would only add its own start-up (docs/report.md).
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING

from vsctl.errors import ConfigError

if TYPE_CHECKING:
    from vsctl.report.content import PageRecord, Report


JOBS_ENV = "VSCTL_REPORT_JOBS"  # 1: draw where computed; 2: two drawing processes; unset: the rule


def second_core_free() -> bool:
    """Whether the report is drawn by other processes than the one that computes it: the
    system can fork and, unless ``VSCTL_REPORT_JOBS`` says 1 or 2, this process runs one thread
    (a fork copies no other thread, so a lock another thread holds would stay held in the
    child: a library embedding vsctl with threads draws in its own process), and the machine
    has two cores or more and a 1-minute load average of at most the cores less one."""
    forced = os.environ.get(JOBS_ENV, "")
    if forced not in ("", "1", "2"):
        raise ConfigError(f"{JOBS_ENV}={forced!r}: expected 1 (draw in one process) or 2 (in "
                          "two, whatever the load)")
    if forced == "1" or "fork" not in mp.get_all_start_methods():
        return False
    if forced == "2":
        return True
    return core_free()


def core_free() -> bool:
    """The load rule alone: this process runs one thread, and the machine has two cores or
    more and a 1-minute load average of at most the cores less one."""
    cores = os.cpu_count() or 1
    return (threading.active_count() == 1 and cores >= 2
            and os.getloadavg()[0] <= cores - 1)


class DrawingProcess:
    """A forked process that imports the drawing modules now and draws one report later."""

    def __init__(self) -> None:
        ctx = mp.get_context("fork")
        self._conn, child_end = ctx.Pipe()
        # not a daemon: it may fork the second drawing process of write_pdf
        self._proc = ctx.Process(target=_serve, args=(child_end, self._conn),
                                 name="vsctl-report-drawer")
        self._proc.start()
        child_end.close()
        self._sent = False

    def prepare(self, modules: list[str]) -> None:
        """Have the process import ``modules`` now, while this one computes: the modules the
        report's results will be unpickled from, which the process did not inherit (the
        friction identification's, with scipy.optimize and scipy.stats: 1.7–2.7 s of CPU
        that would otherwise wait for the report)."""
        if self._sent:
            raise RuntimeError("a drawing process prepares before it draws")
        self._conn.send(("import", modules))

    def draw(self, path: Path, rep: Report) -> list[PageRecord]:
        """Draw ``rep`` into ``path`` there (:func:`vsctl.report.pdf.write_pdf`): what each
        page held, or the error the drawing raised."""
        if self._sent:
            raise RuntimeError("a drawing process draws one report")
        self._sent = True
        self._conn.send(("draw", (path, rep)))
        try:
            status, got = self._conn.recv()
        except EOFError:
            raise RuntimeError("the process drawing the report ended without a result (exit "
                               f"code {self._proc.exitcode})") from None
        if status != "ok":
            raise got
        records: list[PageRecord] = got
        return records

    def close(self) -> None:
        """End the process: stopped at once if it was given nothing to draw (it has only
        imported and written nothing), else once it has answered."""
        if self._sent:
            self._proc.join(timeout=60.0)
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
        self._conn.close()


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
    except BaseException:
        if proc._sent and proc._proc.is_alive():  # interrupted while it draws
            proc._proc.terminate()
        raise
    finally:
        proc.close()


def _serve(conn: Connection, parent_end: Connection) -> None:
    """The drawing process: imports, a throw-away page, then one report."""
    parent_end.close()  # so that the parent's exit reads as the end of the pipe here
    try:
        from vsctl.report import pdf

        pdf.warm_up()
        kind, msg = conn.recv()
        failed: Exception | None = None
        while kind == "import":  # modules the report will be unpickled from
            try:
                for name in msg:
                    importlib.import_module(name)
            except Exception as err:  # answered when the report is asked for
                failed = failed or err
            kind, msg = conn.recv()
        try:
            if failed is not None:
                raise failed
            path, rep = msg
            conn.send(("ok", pdf.write_pdf(path, rep)))
        except Exception as err:  # handed to the parent, which raises it
            try:
                conn.send(("error", err))
            except Exception:  # an error that cannot be pickled: its text
                conn.send(("error", RuntimeError(f"{type(err).__name__}: {err}")))
    except (EOFError, OSError, KeyboardInterrupt):  # the parent has gone or was interrupted
        return
    finally:
        conn.close()
