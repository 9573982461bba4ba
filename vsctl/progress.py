"""Progress of long work: the library reports it, the command line shows it.

Library code that runs for more than about a second reports through :func:`task`, which costs
nothing when no one is watching (library calls, tests, ``-q``)::

    with progress.task("simulating", total=n_ticks, unit="tick") as bar:
        for chunk in chunks:
            ...
            bar.advance(len(chunk))

The command line installs a reporter for the length of a command (:func:`reporting`,
:func:`reporter_for`; what each shows: docs/cli.md, Progress).
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any, Protocol, TextIO, TypeVar

T = TypeVar("T")


class Task(Protocol):
    def advance(self, n: float = 1) -> None:
        """``n`` more units done."""

    def describe(self, text: str) -> None:
        """What is being done now (a phase name), shown beside the bar."""

    def set_total(self, total: float) -> None:
        """The total became known (or changed)."""


class Reporter(Protocol):
    def start(self, label: str, total: float | None, unit: str) -> _Handle:
        """A new task of ``total`` units (None: unknown)."""


class _Handle(Task, Protocol):
    def close(self, ok: bool) -> None:
        """The task ended: normally (``ok``) or by an exception."""


class SilentReporter:
    """Shows nothing (the default, and ``-q``): each task it starts is itself, doing nothing."""

    def start(self, label: str, total: float | None, unit: str) -> _Handle:
        return self

    def advance(self, n: float = 1) -> None:
        pass

    def describe(self, text: str) -> None:
        pass

    def set_total(self, total: float) -> None:
        pass

    def close(self, ok: bool) -> None:
        pass


class _Bar:
    def __init__(self, label: str, total: float | None, unit: str, stream: TextIO) -> None:
        from tqdm import tqdm  # imported only when a bar is shown

        if total is not None:
            shape = None  # tqdm's bar: done/total, elapsed<left, rate
        elif unit:
            shape = "{desc}: {n_fmt} {unit} [{elapsed}]"  # a count, no end known
        else:
            shape = "{desc} …"  # one step of unknown length (it is not updated)
        self.bar: Any = tqdm(total=total, desc=label, unit=unit, unit_scale=unit in ("s", "tick"),
                             file=stream, leave=False, dynamic_ncols=True, mininterval=0.2,
                             bar_format=shape)
        self.label = label

    def advance(self, n: float = 1) -> None:
        self.bar.update(n)

    def describe(self, text: str) -> None:
        self.bar.set_description_str(f"{self.label}: {text}" if text else self.label)

    def set_total(self, total: float) -> None:
        self.bar.total = total
        self.bar.bar_format = None
        self.bar.refresh()

    def close(self, ok: bool) -> None:
        self.bar.close()


class BarReporter:
    """A tqdm bar per task on a terminal: done / total, rate and ETA."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream

    def start(self, label: str, total: float | None, unit: str) -> _Handle:
        return _Bar(label, total, unit, self.stream or sys.stderr)


class _Lines:
    def __init__(self, label: str, total: float | None, unit: str, stream: TextIO,
                 verbose: bool) -> None:
        self.label, self.total, self.unit = label, total, unit
        self.stream, self.verbose = stream, verbose
        self.done = 0.0
        self.next_tenth = 1
        self.start = time.perf_counter()

    def _line(self, text: str) -> None:
        self.stream.write(f"{self.label}: {text}\n")
        self.stream.flush()

    def advance(self, n: float = 1) -> None:
        self.done += n
        if self.verbose and self.total:
            while self.next_tenth <= 10 and self.done >= self.total * self.next_tenth / 10:
                self._line(f"{10 * self.next_tenth} % ({self.done:g} / "
                           f"{count(self.total, self.unit)}, "
                           f"{time.perf_counter() - self.start:.1f} s)")
                self.next_tenth += 1

    def describe(self, text: str) -> None:
        if self.verbose:
            self._line(text)

    def set_total(self, total: float) -> None:
        self.total = total

    def close(self, ok: bool) -> None:
        elapsed = time.perf_counter() - self.start
        if not ok or (elapsed < 1.0 and not self.verbose):
            return
        if not self.unit:
            self._line(f"done in {elapsed:.1f} s")
        elif self.unit == "s":  # trial seconds: the rate is the speed against real time
            rate = f", {self.done / elapsed:.3g}× real time" if elapsed > 0 else ""
            self._line(f"{self.done:g} s of trial in {elapsed:.1f} s{rate}")
        else:
            rate = (f", {self.done / elapsed:.4g} {plural(2, self.unit)}/s"
                    if elapsed > 0 and self.done >= RATE_FROM else "")
            self._line(f"{count(self.done, self.unit)} in {elapsed:.1f} s{rate}")


RATE_FROM = 10  # below this many units a rate says nothing the count and the time do not


def plural(n: float, unit: str) -> str:
    """``unit`` as English counts ``n`` of it: "1 phase", "8 phases", "2 logs"; symbols and
    tqdm's "it" are invariant."""
    if n == 1 or unit in ("s", "it", "px", "Hz", "B"):
        return unit
    return unit + ("es" if unit.endswith(("s", "x", "ch", "sh")) else "s")


def count(n: float, unit: str) -> str:
    """``n`` and its unit in English: "8 phases", "1 log", "2.5 s"."""
    return f"{n:g} {plural(n, unit)}"


class LineReporter:
    """Plain lines for logs and pipes: one when a task that took over a second ends; with
    ``verbose`` also each phase and every 10 %."""

    def __init__(self, stream: TextIO | None = None, *, verbose: bool = False) -> None:
        self.stream = stream
        self.verbose = verbose

    def start(self, label: str, total: float | None, unit: str) -> _Handle:
        return _Lines(label, total, unit, self.stream or sys.stderr, self.verbose)


_current: Reporter = SilentReporter()


def reporter_for(*, quiet: bool, verbose: bool, tty: bool | None = None) -> Reporter:
    """The reporter for a command's ``-q``/``-v`` and whether stderr is a terminal."""
    if quiet:
        return SilentReporter()
    if tty is None:
        tty = sys.stderr.isatty()
    return BarReporter() if tty else LineReporter(verbose=verbose)


def current() -> Reporter:
    """The reporter that shows the library's progress now."""
    return _current


@contextlib.contextmanager
def reporting(reporter: Reporter) -> Iterator[Reporter]:
    """Show the library's progress with ``reporter`` inside the block."""
    global _current
    previous, _current = _current, reporter
    try:
        yield reporter
    finally:
        _current = previous


@contextlib.contextmanager
def task(label: str, total: float | None = None, unit: str = "it") -> Iterator[Task]:
    """Report a unit of long work to whoever is watching (see the module's docstring)."""
    handle = _current.start(label, total, unit)
    try:
        yield handle
    except BaseException:
        handle.close(ok=False)
        raise
    handle.close(ok=True)


def tracked(items: Iterable[T], label: str, total: float | None, unit: str = "it"
            ) -> Iterator[T]:
    """Yield ``items``, reporting one unit each as the task ``label``."""
    with task(label, total, unit) as bar:
        for item in items:
            yield item
            bar.advance()
