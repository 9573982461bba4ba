"""A branch of work in a forked process: its value, its error raised here, stopping it."""

import multiprocessing as mp
import os
import signal
import time
from pathlib import Path

import pytest

from vsctl.errors import LogError
from vsctl.outputs import atomic_output
from vsctl.processes import Forked
from vsctl.processes import ForkedError as BranchError


def Branch(name, target):  # type: ignore[no-untyped-def]
    """A branch of work as the demo runs one: ``target(send)`` in a forked process."""
    return Forked(name, lambda channel: target(channel.send))


def _first_event(branch: Forked) -> tuple[object, ...]:
    got = branch.events(wait=True)
    assert got
    return got[0]


def test_a_branch_hands_back_its_value_and_its_events_in_order():
    def target(send):  # type: ignore[no-untyped-def]
        send(("begin", "a"))
        send(("end", "a", 0.5))
        return {"answer": 42, "pid": os.getpid()}

    branch = Branch("test branch", target)
    events: list[tuple[object, ...]] = []
    try:
        value = branch.result(events.append)
    finally:
        branch.stop()
    assert value["answer"] == 42 and value["pid"] not in (None, os.getpid())
    assert events == [("begin", "a"), ("end", "a", 0.5)]
    assert branch.done and mp.active_children() == []


def test_a_branch_error_is_raised_here_as_the_same_error():
    def target(send):  # type: ignore[no-untyped-def]
        raise LogError("sweep.mcap: no /rig/encoder")

    branch = Branch("test branch", target)
    try:
        with pytest.raises(LogError, match=r"^sweep.mcap: no /rig/encoder$"):
            branch.result()
    finally:
        branch.stop()


def test_a_bug_in_a_branch_carries_the_branch_traceback():
    def target(send):  # type: ignore[no-untyped-def]
        return {}["missing"]

    branch = Branch("test branch", target)
    try:
        with pytest.raises(KeyError) as info:
            branch.result()
    finally:
        branch.stop()
    notes = "".join(getattr(info.value, "__notes__", []))
    assert "raised in the test branch process" in notes and "return {}[\"missing\"]" in notes


def _writing(path: Path, cleanup_s: float = 0.0,  # type: ignore[no-untyped-def]
             cleaned: Path | None = None):
    """A target that writes ``path`` atomically and waits; its clean-up takes ``cleanup_s``,
    then writes ``cleaned``."""
    def target(send):  # type: ignore[no-untyped-def]
        with atomic_output(path, False) as tmp:
            tmp.write_text("half")
            try:
                send(("writing",))
                time.sleep(60)
            finally:
                time.sleep(cleanup_s)
                if cleaned is not None:
                    cleaned.write_text("done")
    return target


def test_stopping_a_branch_interrupts_it_and_removes_what_it_was_writing(tmp_path: Path):
    out = tmp_path / "out.txt"
    branch = Branch("test branch", _writing(out))
    assert _first_event(branch) == ("writing",)
    assert (tmp_path / "out.txt.partial").exists()
    start = time.perf_counter()
    branch.stop()
    assert time.perf_counter() - start < 10
    assert list(tmp_path.iterdir()) == [] and mp.active_children() == []


def test_a_second_interrupt_does_not_cut_the_branch_clean_up_short(tmp_path: Path):
    out, cleaned = tmp_path / "out.txt", tmp_path / "cleaned"
    branch = Branch("test branch", _writing(out, 0.5, cleaned))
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
    def target(send):  # type: ignore[no-untyped-def]
        send(("ready",))
        time.sleep(60)

    branch = Branch("test branch", target)
    assert _first_event(branch) == ("ready",)
    assert branch.pid is not None
    os.kill(branch.pid, signal.SIGKILL)
    try:
        with pytest.raises(BranchError, match=r"^the test branch process ended without a "
                                              r"result \(exit code -9\)$"):
            branch.result()
    finally:
        branch.stop()
