"""Work in a second process: whether it is worth one (:func:`second_core_free`), the forked
process and its exchange (:class:`Forked`: events from it, requests to it, its value or its
error raised here as it would be raised there; :meth:`Forked.stop` interrupts it as Ctrl-C
would), and the garbage collector paused around work that makes many objects
(:func:`gc_paused`). The forked process shows no progress: this one alone writes to the
terminal.
"""

from __future__ import annotations

import contextlib
import gc
import multiprocessing as mp
import os
import pickle
import signal
import threading
import traceback
from collections.abc import Callable, Iterator
from types import FrameType
from typing import TYPE_CHECKING, Any

from vsctl import progress
from vsctl.errors import ConfigError, VsctlError

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

JOBS_ENV = "VSCTL_REPORT_JOBS"  # 1: one process; 2: two, whatever the load; unset: the rule
STOP_WAIT_S = 30.0  # how long a stopped process gets to clean up before it is terminated


class ForkedError(VsctlError):
    """A forked process ended without a result and without an error of its own (killed)."""


def second_core_free() -> bool:
    """Whether the report's work is worth a second process: :func:`worth_forking` by
    ``VSCTL_REPORT_JOBS`` (docs/report.md)."""
    return worth_forking(JOBS_ENV, "draw in one process", "in two, whatever the load")


def worth_forking(env: str, one: str, two: str) -> bool:
    """Whether to fork: never where the system cannot; else by the knob ``env`` (1: no, 2: yes,
    whatever the load; ``one`` and ``two`` say what each means in its error) or, unset, by the
    load rule: this process runs one thread (a fork copies no other thread, so a lock one holds
    would stay held in the child), and the machine has two cores or more and a 1-minute load
    average of at most the cores less one."""
    forced = os.environ.get(env, "")
    if forced not in ("", "1", "2"):
        raise ConfigError(f"{env}={forced!r}: expected 1 ({one}) or 2 ({two})")
    if forced == "1" or "fork" not in mp.get_all_start_methods():
        return False
    cores = os.cpu_count() or 1
    return forced == "2" or (threading.active_count() == 1 and cores >= 2
                             and os.getloadavg()[0] <= cores - 1)


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off during the block (the process's: for its other
    threads too), as it was after: for work that makes many objects holding few cycles
    (decoding a log's messages, drawing a report page), where the collector's passes cost more
    than they free. Cycles made meanwhile are collected once it runs again."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


class Channel:
    """The forked process's end of the pipe, as its target sees it."""

    def __init__(self, conn: Connection) -> None:
        self._conn = conn

    def send(self, event: Any) -> None:
        """Pass ``event`` (picklable) to the parent, which reads it with :meth:`Forked.events`."""
        self._conn.send(("event", event))

    def receive(self) -> Any:
        """The parent's next request (:meth:`Forked.request`), waited for; ``EOFError`` if the
        parent has gone."""
        return self._conn.recv()


class Forked:
    """``target(channel)`` running in a forked process named ``name`` (started at once).
    ``daemon``: ended with this process (a daemon cannot fork a process of its own)."""

    def __init__(self, name: str, target: Callable[[Channel], Any], *,
                 daemon: bool = True) -> None:
        self.name = name
        ctx = mp.get_context("fork")
        self._conn, child_end = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child_end, self._conn, target, name),
                                 name=f"vsctl-{name}", daemon=daemon)
        # SIGINT blocked across the fork: the process takes it only once its handler is set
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

    @property
    def exitcode(self) -> int | None:
        return self._proc.exitcode

    @property
    def done(self) -> bool:
        """The process's value (or error) has arrived."""
        return self._done

    def request(self, message: Any) -> None:
        """Send ``message`` (picklable) to the process (:meth:`Channel.receive`). If it has
        ended already, its error (or its end without one) is raised here."""
        if not self._done:
            with contextlib.suppress(OSError):  # its end closed: its answer, if any, is in the pipe
                self._conn.send(message)
                return
        self.result()
        raise ForkedError(f"the {self.name} process has ended: it takes no more requests")

    def events(self, wait: bool = False) -> list[Any]:
        """The events the process has sent since the last call (``wait``: at least one, or
        its end). Its error is raised here as soon as it arrives."""
        got: list[Any] = []
        while not self._done and (self._conn.poll() or (wait and not got)):
            try:
                msg: tuple[Any, ...] = self._conn.recv()
            except EOFError:
                self._done = True
                self._proc.join(timeout=STOP_WAIT_S)
                self._error = ForkedError(f"the {self.name} process ended without a result "
                                          f"(exit code {self._proc.exitcode})")
                break
            if msg[0] == "event":
                got.append(msg[1])
                continue
            self._done = True
            if msg[0] == "ok":
                self._value = msg[1]
            else:
                self._error = msg[1]
        if self._error is not None:
            raise self._error
        return got

    def result(self, on_event: Callable[[Any], None] | None = None) -> Any:
        """Wait for the process's value (each event on the way to ``on_event``); its error is
        raised here."""
        while True:
            for event in self.events(wait=True):  # once it is done: none, or its error raised
                if on_event is not None:
                    on_event(event)
            if self._done:
                return self._value

    def stop(self) -> None:
        """End the process: waited for if it has sent its result, else interrupted (it removes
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
    """The forked process's first SIGINT: a KeyboardInterrupt; later ones are ignored, so the
    clean-up the first one started finishes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _serve(conn: Connection, parent_end: Connection, target: Callable[[Channel], Any],
           name: str) -> None:
    """The forked process: the target, silently, then its value or error."""
    signal.signal(signal.SIGINT, _interrupted)
    parent_end.close()  # so that the parent's end reads as the end of the pipe here
    try:
        # one pending now arrives, inside the try: a process stopped as it starts (the parent
        # failed at once) ends quietly instead of printing a KeyboardInterrupt traceback
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        with progress.reporting(progress.SilentReporter()):
            value = target(Channel(conn))
        conn.send(("ok", value))
    except BaseException as err:  # handed to the parent, which raises it
        with contextlib.suppress(OSError):  # the parent may have gone
            conn.send(("error", _portable(err, name)))
    finally:
        conn.close()


def _portable(err: BaseException, name: str) -> BaseException:
    """``err`` as the parent can unpickle it: a bug (neither a VsctlError nor the
    KeyboardInterrupt of a stop, by Ctrl-C or the parent) carries the process's traceback as a
    note; an error that does not survive pickling becomes its text."""
    if not isinstance(err, (VsctlError, KeyboardInterrupt)):
        err.add_note(f"raised in the {name} process:\n"
                     + "".join(traceback.format_exception(err)).rstrip())
    try:
        pickle.loads(pickle.dumps(err))
    except Exception:
        return RuntimeError(f"{type(err).__name__}: {err} (in the {name} process)")
    return err
