"""The one fork-and-pipe exchange (the report's drawing processes and the demo's branch use
it): requests there, the value or the error back, an unpicklable error as its text, and the
garbage collector paused and restored."""

from __future__ import annotations

import gc
import threading

import pytest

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


def test_a_process_killed_without_a_word_is_a_forked_error():
    def target(channel: Channel) -> None:
        import os
        import signal

        os.kill(os.getpid(), signal.SIGKILL)

    proc = Forked("test", target)
    try:
        with pytest.raises(ForkedError, match=r"exit code -9"):
            proc.result()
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
