"""The recorder's checks before anything moves — branches of vsctl/record.py that no other test
reached under branch coverage (docs/testing.md, "Branch coverage"): a bad watchdog or length
refused with one line, and a rig that is not simulated started only once armed or confirmed
(the configure command is never sent otherwise)."""

from __future__ import annotations

import contextlib
import errno
import io
import socket
import threading
from pathlib import Path

import orjson
import pytest

from tests.helpers import run
from vsctl.config import load_config
from vsctl.errors import VsctlError
from vsctl.record import Recorder
from vsctl.riglink import protocol as P

HELLO = {"type": "hello", "protocol": "vsctl-rig", "versions": [P.VERSION], "auth": "none",
         "simulated": False, "rig_id": "lab arm"}


def real_rig(configure: bool = False) -> tuple[int, list[str], socket.socket]:
    """A rig that says it is not simulated: it accepts the handshake, notes each command it is
    sent, and refuses ``configure`` (so that no trial can start here) — or with ``configure``
    accepts it, and refuses every command after it (arm, start)."""
    listener = socket.create_server(("127.0.0.1", 0))
    seen: list[str] = []

    def serve() -> None:
        with contextlib.suppress(OSError, P.ConnectionLost):
            conn, _ = listener.accept()
            framer = P.BlockingFramer(conn)
            framer.send(P.control(HELLO))
            while True:  # until the recorder closes the connection (ConnectionLost)
                got = framer.recv()
                if got is None:
                    continue
                msg = orjson.loads(got[1])
                seen.append(msg["cmd"])
                ok = (msg["cmd"] in ("hello", "configure") if configure
                      else msg["cmd"] != "configure")
                framer.send(P.control({"type": "reply", "id": msg["id"], "ok": ok,
                                       "trial_id": "t-1",
                                       "error": {"type": "test", "message": "a test rig"}}))

    threading.Thread(target=serve, daemon=True).start()
    return listener.getsockname()[1], seen, listener


def recorder(tmp_path: Path, port: int, **kw: object) -> Recorder:
    args: dict[str, object] = {"token": None, "arm": False, "confirm": None, **kw}
    return Recorder(load_config(), "visual-servo", 1.0, tmp_path / "x.mcap",
                    rig=("127.0.0.1", port), **args)  # type: ignore[arg-type]


def test_a_real_rig_not_confirmed_is_refused_before_it_is_configured(tmp_path):
    port, seen, listener = real_rig()
    asked: list[str] = []

    def no(question: str) -> bool:
        asked.append(question)
        return False

    try:
        with pytest.raises(VsctlError, match=r"refusing to start the real rig at 127\.0\.0\.1:"
                                             r"\d+ without --arm"):
            recorder(tmp_path, port, confirm=no).run()
    finally:
        listener.close()
    assert asked == [f"The rig at 127.0.0.1:{port} (lab arm) is NOT simulated: start a "
                     "visual-servo trial that moves the arm?"]
    assert seen == ["hello"]  # never configured
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("how", ["confirmed", "armed"])
def test_a_real_rig_confirmed_or_armed_is_configured(tmp_path, how):
    port, seen, listener = real_rig()
    asked: list[str] = []

    def yes(question: str) -> bool:
        asked.append(question)
        return True

    kw = {"confirm": yes} if how == "confirmed" else {"arm": True, "confirm": yes}
    try:
        with pytest.raises(P.ProtocolError, match=r"the rig refused configure: a test rig"):
            recorder(tmp_path, port, **kw).run()
    finally:
        listener.close()
    assert seen == ["hello", "configure"]
    assert len(asked) == (1 if how == "confirmed" else 0)  # --arm: no question


@pytest.mark.parametrize("watchdog", ["0", "1e9", "nan"])
def test_a_watchdog_out_of_its_range_is_one_line_and_exit_2(tmp_path, capsys, watchdog):
    low, high = P.WATCHDOG_RANGE_S
    code, out, err = run(["record", "--rig", "127.0.0.1:9", "-o", str(tmp_path / "x.mcap"),
                          "--watchdog", watchdog], capsys)
    assert code == 2 and out == ""
    assert err == (f"vsctl: error: --watchdog {float(watchdog):g}: expected {low:g} to "
                   f"{high:g} s (docs/rig-protocol.md, Watchdog)\n")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("duration", [0.0, -1.0, float("inf"), float("nan")])
def test_a_length_that_is_not_a_positive_number_of_seconds_is_refused(tmp_path, duration):
    with pytest.raises(VsctlError, match=r"--duration .*: expected a positive length in s"):
        Recorder(load_config(), "visual-servo", duration, tmp_path / "x.mcap",
                 rig=("127.0.0.1", 9), token=None, arm=False, confirm=None)


class _FullDisk(io.BytesIO):
    """A stream on a disk with no space left: every write fails."""

    def write(self, data: object) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("how", ["not opened", "full at once"])
def test_an_output_that_cannot_be_written_starts_no_trial(tmp_path, how):
    port, seen, listener = real_rig(configure=True)
    streams: list[_FullDisk] = []

    def open_output(path: Path) -> io.BytesIO:
        if how == "not opened":
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        streams.append(_FullDisk())
        return streams[-1]

    why = "Permission denied" if how == "not opened" else "No space left on device"
    try:
        with pytest.raises(VsctlError) as refused:
            recorder(tmp_path, port, arm=True, open_output=open_output).run()
    finally:
        listener.close()
    assert str(refused.value) == (f"{tmp_path / 'x.mcap.partial'}: cannot be written ({why}): "
                                  "the trial was not started")
    assert seen == ["hello", "configure"]  # configured, never armed nor started
    assert [s.closed for s in streams] == ([] if how == "not opened" else [True])
    assert list(tmp_path.iterdir()) == []
