"""``--topics GLOB[,GLOB…]`` and ``--from/--to TIME``: what a reading command reads of a log.

One decorator for the five reading commands (info, export, report, velocity, check-sliding),
so they agree: it turns the three options into one ``select`` argument, a
:class:`vsctl.logio.select.Selection` (None when none was given). The rules — what a TIME may
be, the window inside the trial — live in :mod:`vsctl.logio.select`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import click

F = TypeVar("F", bound=Callable[..., Any])

TIME_HELP = ("seconds from the trial start, or start, end, pd-end (end of the PD "
             "initialisation) or an event code of the log (its first occurrence), with an "
             "optional +S/-S offset, e.g. end-10")


def select_options(func: F) -> F:
    """Add ``--topics``, ``--from`` and ``--to``; the command receives ``select``."""

    @functools.wraps(func)
    def run(*args: Any, topics: tuple[str, ...], time_from: str | None, time_to: str | None,
            **kwargs: Any) -> Any:
        select = None
        if topics or time_from is not None or time_to is not None:
            from vsctl.logio.select import selection

            select = selection(topics, time_from, time_to)
        return func(*args, select=select, **kwargs)

    run = click.option("--to", "time_to", metavar="TIME",
                       help=f"Read up to this rig time (inclusive): {TIME_HELP}. "
                            "Default: the trial's end.")(run)
    run = click.option("--from", "time_from", metavar="TIME",
                       help=f"Read from this rig time (inclusive): {TIME_HELP}. Default: the "
                            "trial's start.")(run)
    run = click.option("--topics", "topics", multiple=True, metavar="GLOB[,GLOB…]",
                       help="Read only the channels whose topic matches (shell globs, e.g. "
                            "'/rig/*'); comma-separated or repeated. Default: all.")(run)
    return run  # type: ignore[return-value]
