"""A branch of work run in a forked process beside this one (``vsctl demo``'s friction work).

:class:`Branch` forks a process at once that runs ``target(send)`` and hands back its value,
or the exception it raised, which :meth:`Branch.result` raises here: a branch's failure reads
as the same one error line it would in this process. ``send(event)`` passes what the branch
is doing (a phase begun or ended) to this process, which reads it with :meth:`Branch.events`
and alone writes to the terminal: the branch shows no progress of its own, so two processes
never write lines into one another. Whether a branch is worth a process is the caller's
question (:func:`vsctl.report.drawer.second_core_free`: a free core, a process of one thread).

Stopping: :meth:`Branch.stop` (called however the caller's block ends) interrupts the branch
as Ctrl-C would — ``SIGINT``, so that its atomic outputs (:mod:`vsctl.outputs`) remove their
temporary files as the ``KeyboardInterrupt`` unwinds — and waits for it. A Ctrl-C at the
terminal reaches both processes at once; the branch takes the first interrupt and ignores
any later one, so a second ``SIGINT`` cannot cut its clean-up short.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import pickle
import signal
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from types import FrameType
from typing import Any

from vsctl import progress
from vsctl.errors import VsctlError

Send = Callable[[tuple[Any, ...]], None]

STOP_WAIT_S = 30.0  # how long a stopped branch gets to clean up before it is terminated


class BranchError(VsctlError):
    """A branch ended without a result and without an error of its own (it was killed)."""


class Branch:
    """``target(send)`` running in a forked process (started at once)."""

    def __init__(self, name: str, target: Callable[[Send], Any]) -> None:
        self.name = name
        ctx = mp.get_context("fork")
        self._conn, child_end = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_serve, args=(child_end, self._conn, target, name),
                                 name=f"vsctl-{name}", daemon=True)
        # SIGINT blocked across the fork: the branch takes it only once its handler is set
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            self._proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        child_end.close()
        self._done = False
        self._value: Any = None
        self._error: BaseException | None = None

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def events(self, wait: bool = False) -> list[tuple[Any, ...]]:
        """The events the branch has sent since the last call (``wait``: at least one, or
        its end). The branch's error is raised here as soon as it arrives."""
        got: list[tuple[Any, ...]] = []
        while not self._done and (self._conn.poll() or (wait and not got)):
            try:
                msg: tuple[Any, ...] = self._conn.recv()
            except EOFError:
                self._done = True
                self._error = BranchError(
                    f"the {self.name} process ended without a result (exit code "
                    f"{self._exitcode()})")
                break
            if msg[0] == "event":
                got.append(msg[1])
                continue
            self._done = True
            if msg[0] == "ok":
                self._value = msg[1]
            elif msg[0] == "interrupted":  # Ctrl-C reached the branch: this process too
                self._error = KeyboardInterrupt()
            else:
                self._error = msg[1]
        if self._error is not None:
            raise self._error
        return got

    @property
    def done(self) -> bool:
        """The branch's value (or error) has arrived."""
        return self._done

    def result(self, on_event: Callable[[tuple[Any, ...]], None] | None = None) -> Any:
        """Wait for the branch's value (each event on the way to ``on_event``); its error is
        raised here."""
        while not self._done:
            for event in self.events(wait=True):
                if on_event is not None:
                    on_event(event)
        if self._error is not None:
            raise self._error
        return self._value

    def _exitcode(self) -> int | None:
        self._proc.join(timeout=STOP_WAIT_S)
        return self._proc.exitcode

    def stop(self) -> None:
        """End the process: at once if it has sent its result, else interrupted (it removes
        what it was writing) and waited for; terminated if it does not end in time."""
        if self._proc.is_alive() and not self._done and self._proc.pid is not None:
            with contextlib.suppress(ProcessLookupError):  # it has just ended
                os.kill(self._proc.pid, signal.SIGINT)
        self._proc.join(timeout=STOP_WAIT_S)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join()
        self._conn.close()


def _interrupted(signum: int, frame: FrameType | None) -> None:
    """The branch's first SIGINT: a KeyboardInterrupt; later ones are ignored, so the clean-up
    the first one started finishes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _serve(conn: Connection, parent_end: Connection, target: Callable[[Send], Any],
           name: str) -> None:
    """The branch's process: the target, silently, then its value or error."""
    signal.signal(signal.SIGINT, _interrupted)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # one pending now arrives
    parent_end.close()

    def send(event: tuple[Any, ...]) -> None:
        conn.send(("event", event))

    try:
        with progress.reporting(progress.SilentReporter()):
            value = target(send)
        conn.send(("ok", value))
    except KeyboardInterrupt:  # stopped (Ctrl-C, or the parent): its outputs are cleaned up
        with contextlib.suppress(OSError):  # the parent may have gone
            conn.send(("interrupted",))
    except BaseException as err:  # handed to the parent, which raises it
        with contextlib.suppress(OSError):
            conn.send(("error", _portable(err, name)))
    finally:
        conn.close()


def _portable(err: BaseException, name: str) -> BaseException:
    """``err`` as the parent can unpickle it: a bug (not a VsctlError) carries the branch's
    traceback as a note; an error that does not survive pickling becomes its text."""
    if not isinstance(err, VsctlError):
        err.add_note(f"raised in the {name} process:\n"
                     + "".join(traceback.format_exception(err)).rstrip())
    try:
        pickle.loads(pickle.dumps(err))
    except Exception:
        return RuntimeError(f"{type(err).__name__}: {err} (in the {name} process)")
    return err
