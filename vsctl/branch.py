"""A branch of work run in a forked process beside this one (``vsctl demo``'s friction work).

:class:`Branch` is a :class:`vsctl.processes.Forked` whose target is ``target(send)``:
``send(event)`` passes what the branch is doing (a phase begun or ended) to this process, which
reads it with :meth:`Branch.events` and alone writes to the terminal; :meth:`Branch.result`
hands back the branch's value or raises its error, and :meth:`Branch.stop` interrupts it as
Ctrl-C would (the exchange, the errors and the stopping: :mod:`vsctl.processes`). Whether a
branch is worth a process is the caller's question (:func:`vsctl.processes.second_core_free`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from vsctl.processes import Forked, ForkedError

Send = Callable[[tuple[Any, ...]], None]

BranchError = ForkedError  # a branch ended without a result and without an error of its own


class Branch(Forked):
    """``target(send)`` running in a forked process (started at once)."""

    def __init__(self, name: str, target: Callable[[Send], Any]) -> None:
        super().__init__(name, lambda channel: target(channel.send))
