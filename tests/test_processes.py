"""The one fork-and-pipe exchange (the report's drawing processes and the demo's branches use
it): requests there, events and the value or the error back (a bug with the process's
traceback, an unpicklable error as its text), stopping a process (what it was writing removed,
its clean-up not cut short), and the garbage collector paused and restored."""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from vsctl.errors import LogError
from vsctl.outputs import atomic_output
from vsctl.processes import Channel, Forked, ForkedError, gc_paused


def test_requests_reach_the_process_and_its_value_comes_back():
    def target(channel: Channel) -> list[int]:
        got = []
        while (msg := channel.receive()) != "done":
            got.append(msg * 2)
        return got

    proc = Forked("test", target)
    try:
        for k in (1, 2, 3):
            proc.request(k)
        proc.request("done")
        assert proc.result() == [2, 4, 6]
    finally:
        proc.stop()
    assert proc.exitcode == 0


def test_an_error_that_cannot_be_pickled_arrives_as_its_text():
    class Unpicklable(Exception):
        def __init__(self) -> None:
            super().__init__("holds a lock")
            self.lock = threading.Lock()

    def target(channel: Channel) -> None:
        raise Unpicklable()

    proc = Forked("test", target)
    try:
        with pytest.raises(RuntimeError, match=r"^Unpicklable: holds a lock \(in the test "
                                               r"process\)$"):
            proc.result()
    finally:
        proc.stop()


def test_a_request_to_a_process_that_has_failed_raises_its_error():
    def target(channel: Channel) -> None:
        raise ValueError("broken before it was asked")

    proc = Forked("test", target)
    try:
        with pytest.raises(ValueError, match="broken before it was asked"):
            proc.result()
        with pytest.raises(ValueError, match="broken before it was asked"):
            proc.request("anything")
    finally:
        proc.stop()


@pytest.mark.parametrize("enabled", [True, False])
def test_the_collector_is_paused_in_the_block_and_as_it_was_after(enabled: bool):
    was = gc.isenabled()
    try:
        (gc.enable if enabled else gc.disable)()
        with pytest.raises(KeyError), gc_paused():
            assert not gc.isenabled()
            raise KeyError("however the block ends")
        assert gc.isenabled() is enabled
    finally:
        (gc.enable if was else gc.disable)()


def test_a_process_stopped_as_it_starts_ends_quietly(capfd: pytest.CaptureFixture[str]):
    """A parent that fails at once (a report of a log that is a FIFO) stops its drawing process
    before that process has reached its work: the SIGINT pending since the fork arrives inside
    the exchange, so no KeyboardInterrupt traceback reaches the user's terminal."""
    import time

    def target(channel: Channel) -> None:
        time.sleep(5)

    for _ in range(3):
        proc = Forked("test", target)
        proc.stop()
        assert proc.exitcode == 0
    err = capfd.readouterr().err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def _first_event(branch: Forked) -> tuple[object, ...]:
    got = branch.events(wait=True)
    assert got
    return got[0]


def test_a_branch_hands_back_its_value_and_its_events_in_order():
    def target(channel: Channel) -> dict[str, int]:
        channel.send(("begin", "a"))
        channel.send(("end", "a", 0.5))
        return {"answer": 42, "pid": os.getpid()}

    branch = Forked("test branch", target)
    events: list[tuple[object, ...]] = []
    try:
        value = branch.result(events.append)
    finally:
        branch.stop()
    assert value["answer"] == 42 and value["pid"] not in (None, os.getpid())
    assert events == [("begin", "a"), ("end", "a", 0.5)]
    assert branch.done and mp.active_children() == []


def test_a_branch_error_is_raised_here_as_the_same_error():
    def target(channel: Channel) -> None:
        raise LogError("sweep.mcap: no /rig/encoder")

    branch = Forked("test branch", target)
    try:
        with pytest.raises(LogError, match=r"^sweep.mcap: no /rig/encoder$"):
            branch.result()
    finally:
        branch.stop()


def test_a_bug_in_a_branch_carries_the_branch_traceback():
    def target(channel: Channel) -> object:
        return {}["missing"]

    branch = Forked("test branch", target)
    try:
        with pytest.raises(KeyError) as info:
            branch.result()
    finally:
        branch.stop()
    notes = "".join(getattr(info.value, "__notes__", []))
    assert "raised in the test branch process" in notes and "return {}[\"missing\"]" in notes


def _writing(path: Path, cleanup_s: float = 0.0, cleaned: Path | None = None
             ) -> Callable[[Channel], None]:
    """A target that writes ``path`` atomically and waits; its clean-up takes ``cleanup_s``,
    then writes ``cleaned``."""
    def target(channel: Channel) -> None:
        with atomic_output(path, False) as tmp:
            tmp.write_text("half")
            try:
                channel.send(("writing",))
                time.sleep(60)
            finally:
                time.sleep(cleanup_s)
                if cleaned is not None:
                    cleaned.write_text("done")
    return target


def test_stopping_a_branch_interrupts_it_and_removes_what_it_was_writing(tmp_path: Path):
    out = tmp_path / "out.txt"
    branch = Forked("test branch", _writing(out))
    assert _first_event(branch) == ("writing",)
    assert (tmp_path / "out.txt.partial").exists()
    start = time.perf_counter()
    branch.stop()
    assert time.perf_counter() - start < 10
    assert list(tmp_path.iterdir()) == [] and mp.active_children() == []


def test_a_second_interrupt_does_not_cut_the_branch_clean_up_short(tmp_path: Path):
    out, cleaned = tmp_path / "out.txt", tmp_path / "cleaned"
    branch = Forked("test branch", _writing(out, 0.5, cleaned))
    assert _first_event(branch) == ("writing",)
    assert branch.pid is not None
    os.kill(branch.pid, signal.SIGINT)  # Ctrl-C: the terminal's, then the parent's
    time.sleep(0.2)
    os.kill(branch.pid, signal.SIGINT)
    try:
        with pytest.raises(KeyboardInterrupt):  # the branch says it was interrupted
            branch.result()
    finally:
        branch.stop()
    assert list(tmp_path.iterdir()) == [cleaned]


def test_a_branch_killed_without_a_word_is_one_error_line():
    def target(channel: Channel) -> None:
        channel.send(("ready",))
        time.sleep(60)

    branch = Forked("test branch", target)
    assert _first_event(branch) == ("ready",)
    assert branch.pid is not None
    os.kill(branch.pid, signal.SIGKILL)
    try:
        with pytest.raises(ForkedError, match=r"^the test branch process ended without a "
                                              r"result \(exit code -9\)$"):
            branch.result()
    finally:
        branch.stop()
