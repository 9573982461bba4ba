"""The rig link over real TCP sockets on loopback: daemon subprocess, recorder subprocess."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pytest

from tests.helpers import run
from tests.riglink.rigtools import (
    SHORT,
    VSCTL,
    CuttingProxy,
    assert_gap_free,
    busy_loops,
    daemon,
    daemon_in_process,
    record_cmd,
    rig_status,
    wait_running,
)
from vsctl.config import load_config
from vsctl.errors import VsctlError
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.reader import scan
from vsctl.record import Recorder
from vsctl.riglink import protocol as P
from vsctl.samples import TickBlock

# the recorder's patience with the rig's answers (the handshake of its first and every
# connection, the replies to its commands): a daemon starved by a loaded machine answers
# late, which these tests are not about (the default 3 s handshake is
# test_an_unreachable_rig_is_one_line_not_a_hang's)
PATIENT = ("--connect-timeout", "60", "--reply-timeout", "60")


def wait_written(partial: Path, ticks: int, recorder: subprocess.Popen[bytes],
                 timeout_s: float = 120.0) -> None:
    """Until the ``recorder``'s ``partial`` file holds ``ticks`` encoder samples in complete
    chunks (what recover salvages): the recorder's own progress, which on a loaded machine
    lags the rig's. An AssertionError with its output at once when it exits first."""
    deadline = time.monotonic() + timeout_s
    n = 0
    while time.monotonic() < deadline:
        if recorder.poll() is not None:
            out, err = recorder.communicate()
            raise AssertionError(f"the recorder exited ({recorder.returncode}) with {n} "
                                 f"encoder samples written: {out!r} {err!r}")
        with contextlib.suppress(FileNotFoundError, VsctlError):  # not yet, or torn mid-write
            n = sum(len(ch) for ch in scan(partial).channels.values()
                    if ch.topic == S.TOPIC_ENCODER)
            if n >= ticks:
                return
        time.sleep(0.05)
    raise AssertionError(f"{partial}: {n} encoder samples written within {timeout_s} s, "
                         f"not {ticks}")


def error_lines(stderr: str) -> int:
    """Lines of the ``vsctl:`` kind (progress lines aside), checking the last is one: an error
    (exit 2) or an incomplete recording (exit 1)."""
    assert stderr.splitlines()[-1].startswith(("vsctl: error: ", "vsctl: incomplete: ")), stderr
    return sum(1 for line in stderr.splitlines() if line.startswith("vsctl:"))


def test_a_3_s_trial_at_full_speed_has_every_sample(tmp_path: Path):
    out = tmp_path / "trial.mcap"
    with daemon("--speed", "max") as rig:
        port = rig.port
        before = time.time_ns()
        done = subprocess.run(record_cmd(port, out, "--duration", "3"), capture_output=True,
                              text=True, timeout=120)
        after = time.time_ns()
    assert done.returncode == 0, done.stderr
    assert "no samples lost" in done.stdout
    assert_gap_free(out, 3000, 90)
    log = read_log(out)
    assert log.source == "sim" and log.truth_record is not None
    # log_time is the host's receive time, publish_time the rig's sample time, 1 ms apart
    # (how far the rig runs ahead of the clock at --speed max depends on the machine's load)
    enc = log.channel(S.TOPIC_ENCODER)
    assert np.all(np.diff(enc.log_time) >= 0)
    assert before < enc.log_time[0] and enc.log_time[-1] < after
    assert np.all(np.diff(enc.publish_time) == 1_000_000)


def test_a_cut_connection_resumes_with_nothing_lost(tmp_path: Path):
    out = tmp_path / "cut.mcap"
    with daemon("--speed", "1") as rig:
        port = rig.port
        proxy = CuttingProxy(port)
        try:
            # the rig's watchdog is not what this test is about: 10 s for the reconnection
            # rather than 2 s, which a starved daemon's handshake alone can take
            rec = subprocess.Popen(record_cmd(proxy.port, out, "--duration", "2.5", *PATIENT,
                                              "--watchdog", "10"),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            wait_running(port, 1.2, recorder=rec)
            proxy.cut()
            stdout, stderr = rec.communicate(timeout=60)
        finally:
            proxy.close()
    assert rec.returncode == 0, stderr
    assert proxy.connections == 2
    assert "1 reconnect, no samples lost" in stdout
    assert_gap_free(out, 2500, 75)
    codes = [e["code"] for e in read_log(out).events()]
    assert "connection-lost" in codes and "resumed" in codes


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_finishes_a_complete_readable_file_and_says_it_was_interrupted(
        tmp_path: Path, sig: signal.Signals):
    out = tmp_path / "int.mcap"
    with daemon("--speed", "1") as rig:
        port = rig.port
        rec = subprocess.Popen(record_cmd(port, out, "--duration", "20", *PATIENT),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_running(port, 1.5, recorder=rec)
        rec.send_signal(sig)
        stdout, stderr = rec.communicate(timeout=30)
    assert rec.returncode == 1, stderr
    assert "(interrupted," in stdout
    assert error_lines(stderr) == 1
    assert stderr.splitlines()[-1].startswith(f"vsctl: incomplete: interrupted by {sig.name}: the "
                                              "trial was stopped on the rig at rig time ")
    assert "planned ticks never produced" in stderr and str(out) in stderr
    log = read_log(out)
    assert log.complete
    n = len(log.channel(S.TOPIC_ENCODER))
    assert 500 < n < 20000
    assert np.array_equal(log.channel(S.TOPIC_ENCODER).sequence, np.arange(n))
    assert "stopped" in [e["code"] for e in log.events()]


def test_sigkill_leaves_a_file_recover_salvages(tmp_path: Path):
    out = tmp_path / "killed.mcap"
    with daemon("--speed", "1") as rig:
        port = rig.port
        rec = subprocess.Popen(record_cmd(port, out, "--duration", "20", *PATIENT),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        partial = out.with_name(out.name + ".partial")
        wait_written(partial, 1000, rec)  # a second of the trial on disk, however far the rig is
        rec.kill()
        rec.wait(10)
        # where the rig was at the kill: ask it (a fresh session)
        rig_time = float(rig_status(port)["rig_time"])
    assert partial.exists() and not out.exists()
    fixed = tmp_path / "fixed.mcap"
    done = subprocess.run([*VSCTL, "recover", str(partial), "-o", str(fixed)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 3, done.stderr  # data lost: the file had no footer
    log = read_log(fixed)
    assert log.complete
    enc = log.channel(S.TOPIC_ENCODER)
    # what the recorder had received, flushed every 100 ms of rig time: how far it lagged the
    # rig at the kill depends on the machine's load (benchmarks/fault_injection.py measures it)
    assert 0.5 <= float(enc["t"][-1]) <= rig_time
    assert np.array_equal(enc.sequence, np.arange(len(enc)))
    assert "salvaged" in done.stdout


def test_wrong_token_is_refused(tmp_path: Path):
    secret = tmp_path / "token"
    secret.write_text("correct horse battery staple")
    wrong = tmp_path / "wrong"
    wrong.write_text("incorrect horse battery staple")
    with daemon("--token-file", str(secret)) as rig:
        port = rig.port
        bad = subprocess.run(record_cmd(port, tmp_path / "a.mcap", "--token-file", str(wrong),
                                        "--duration", "1"), capture_output=True, text=True,
                             timeout=60)
        missing = subprocess.run(record_cmd(port, tmp_path / "b.mcap", "--duration", "1"),
                                 capture_output=True, text=True, timeout=60)
        good = subprocess.run(record_cmd(port, tmp_path / "c.mcap", "--token-file",
                                         str(secret), "--duration", "1"),
                              capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip() == ("vsctl: error: the rig refused hello: authentication failed: "
                                  "wrong or missing token (auth-failed)")
    assert missing.returncode == 2
    assert missing.stderr.strip() == ("vsctl: error: the rig requires authentication: pass "
                                      "--token-file")
    assert good.returncode == 0, good.stderr
    assert not (tmp_path / "a.mcap").exists()


def test_wrong_protocol_version_is_refused():
    with daemon() as rig:
        port = rig.port
        sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        framer = P.BlockingFramer(sock)
        hello = framer.recv()
        assert hello is not None and orjson.loads(hello[1])["versions"] == [2]
        framer.send(P.control({"cmd": "hello", "version": 1, "id": 1}))
        reply = framer.recv()
        sock.close()
    assert reply is not None
    doc = orjson.loads(reply[1])
    assert doc["ok"] is False and doc["error"]["type"] == "unsupported-version"


def fake_rig(hello: dict[str, object], answer: bool = True,
             hold: threading.Event | None = None) -> tuple[int, socket.socket]:
    """A listener that sends ``hello`` and accepts the handshake (or says nothing, keeping the
    connection open until ``hold`` is set)."""
    listener = socket.create_server(("127.0.0.1", 0))

    def serve() -> None:
        with contextlib.suppress(OSError, P.ConnectionLost):
            conn, _ = listener.accept()
            if not answer:
                (hold or threading.Event()).wait(600)
                conn.close()
                return
            framer = P.BlockingFramer(conn)
            framer.send(P.control(hello))
            got = framer.recv()
            if got:
                rid = orjson.loads(got[1]).get("id")
                framer.send(P.control({"type": "reply", "id": rid, "ok": True}))
            time.sleep(2)

    threading.Thread(target=serve, daemon=True).start()
    return listener.getsockname()[1], listener


def test_a_client_of_another_version_gets_a_clear_line(tmp_path: Path):
    port, listener = fake_rig({"type": "hello", "protocol": "vsctl-rig", "versions": [1],
                               "auth": "none"})
    done = subprocess.run(record_cmd(port, tmp_path / "x.mcap", "--duration", "1"),
                          capture_output=True, text=True, timeout=60)
    listener.close()
    assert done.returncode == 2
    assert done.stderr.strip() == ("vsctl: error: the rig speaks vsctl-rig versions [1], this "
                                   "vsctl speaks 2")


def test_a_non_simulated_rig_needs_arm(tmp_path: Path):
    port, listener = fake_rig({"type": "hello", "protocol": "vsctl-rig", "versions": [2],
                               "auth": "none", "simulated": False, "rig_id": "lab arm"})
    done = subprocess.run(record_cmd(port, tmp_path / "x.mcap", "--duration", "1"),
                          capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    listener.close()
    assert done.returncode == 2
    assert "refusing to start the real rig" in done.stderr and "--arm" in done.stderr


def test_an_unreachable_rig_is_one_line_not_a_hang(tmp_path: Path):
    closed = socket.create_server(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()
    # The timeouts of these runs only stop a hang: a loaded machine may take long to start
    # vsctl, so no wall-clock limit stands for "not a hang". The silent rig keeps the
    # connection open until the recorder has finished, so only the recorder's own handshake
    # timeout can end its wait (a recorder that waits for the peer runs into the 300 s).
    done = subprocess.run(record_cmd(port, tmp_path / "x.mcap"), capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "cannot connect to the rig" in done.stderr
    hold = threading.Event()
    silent, listener = fake_rig({}, answer=False, hold=hold)
    try:
        start = time.monotonic()
        done = subprocess.run(record_cmd(silent, tmp_path / "y.mcap"), capture_output=True,
                              text=True, timeout=300)
        waited = time.monotonic() - start
    finally:
        hold.set()
        listener.close()
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    said = re.search(r"did not reply within ([0-9.]+) s", done.stderr)
    assert said, done.stderr
    assert waited >= float(said[1])  # it waited its timeout out before giving up


def test_the_connect_timeout_is_the_recorders_wait_for_the_handshake(tmp_path: Path):
    hold = threading.Event()
    silent, listener = fake_rig({}, answer=False, hold=hold)
    try:
        start = time.monotonic()
        done = subprocess.run(record_cmd(silent, tmp_path / "y.mcap", "--connect-timeout",
                                         "0.5"), capture_output=True, text=True, timeout=300)
        waited = time.monotonic() - start
    finally:
        hold.set()
        listener.close()
    assert done.returncode == 2, done.stderr
    assert done.stderr == (f"vsctl: error: the rig at 127.0.0.1:{silent} did not reply within "
                           "0.5 s\n")
    assert waited >= 0.5


def test_the_reply_timeout_is_the_recorders_wait_for_a_commands_reply(tmp_path: Path):
    # a rig that completes the handshake and never replies to configure (it holds the
    # connection 2 s more)
    port, listener = fake_rig({"type": "hello", "protocol": "vsctl-rig", "versions": [2],
                               "auth": "none", "simulated": False, "rig_id": "lab arm"})
    try:
        done = subprocess.run(record_cmd(port, tmp_path / "x.mcap", "--arm",
                                         "--reply-timeout", "0.5"),
                              capture_output=True, text=True, timeout=300)
    finally:
        listener.close()
    assert done.returncode == 2, done.stderr
    assert re.fullmatch(rf"vsctl: error: the rig at 127\.0\.0\.1:{port} did not reply within "
                        r"0\.[45][0-9]* s\n", done.stderr), done.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("option", ["--connect-timeout", "--reply-timeout"])
@pytest.mark.parametrize("value", ["0", "nan", "601"])
def test_a_timeout_out_of_range_is_one_line_and_exit_2(
        option: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    code, _, err = run(["record", "-o", str(tmp_path / "x.mcap"), option, value], capsys)
    assert (code, err) == (2, f"vsctl: error: {option} {float(value):g}: expected 0.1 to "
                              "600 s\n")
    assert list(tmp_path.iterdir()) == []


def test_a_non_loopback_rig_needs_a_token(tmp_path: Path):
    with pytest.raises(P.ProtocolError, match="needs --token-file"):
        Recorder(load_config(), "visual-servo", 1.0, tmp_path / "x.mcap", rig=("10.0.0.1", 1),
                 token=None, arm=True, confirm=None).run()


def test_serve_refuses_a_non_loopback_address_without_a_token():
    done = subprocess.run([*VSCTL, "rig", "serve", "--sim", "--host", "0.0.0.0"],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2 and "needs --token-file" in done.stderr
    assert done.stderr.count("\n") == 1


def test_record_without_rig_uses_the_built_in_simulated_rig(tmp_path: Path):
    out = tmp_path / "local.mcap"
    env = {**os.environ}
    done = subprocess.run([*VSCTL, "record", "-o", str(out), "--duration", "2", "--speed",
                           "max", *SHORT], capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 0, done.stderr
    assert_gap_free(out, 2000, 60)


def test_an_invalid_trial_is_refused_before_anything_moves(tmp_path: Path):
    with daemon() as rig:
        port = rig.port
        done = subprocess.run(record_cmd(port, tmp_path / "x.mcap", "--set",
                                         "controller.kd=[-1, 2]"), capture_output=True,
                              text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == ("vsctl: error: config key controller.kd[0]: got -1, "
                                   "expected a positive number (N·m·s/rad)")


def test_a_trial_completes_on_a_loaded_machine_with_a_slow_set_up(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch):
    # the trial runs apart from the network and the watchdog hears the client's heartbeats,
    # not the daemon's own stalls: two busy loops per core and 1 s more of trial set-up
    from vsctl.riglink import runner

    set_up = runner.trial_blocks

    def slow_set_up(*args: Any, **kwargs: Any) -> Iterator[TickBlock]:
        time.sleep(1.0)
        yield from set_up(*args, **kwargs)

    monkeypatch.setattr(runner, "trial_blocks", slow_set_up)
    out = tmp_path / "loaded.mcap"
    with daemon_in_process(speed="max") as port, busy_loops(2):
        done = subprocess.run(record_cmd(port, out, "--duration", "1"), capture_output=True,
                              text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "(complete," in done.stdout and "no samples lost" in done.stdout
    assert_gap_free(out, 1000, 30)


def test_record_refuses_to_destroy_a_partial_file_recover_needs(tmp_path: Path):
    out = tmp_path / "t.mcap"
    partial = tmp_path / "t.mcap.partial"
    partial.write_bytes(b"what an interrupted recording left")
    done = subprocess.run([*VSCTL, "record", "-o", str(out), "--duration", "1", *SHORT],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1
    assert done.stderr.startswith(f"vsctl: error: {partial}: exists")
    assert f"vsctl recover {partial}" in done.stderr and "--force" in done.stderr
    assert partial.read_bytes() == b"what an interrupted recording left"


def test_a_blackholed_link_ends_in_the_watchdog_and_the_recorder_says_so(tmp_path: Path):
    # the link stays up but carries nothing: the recorder's inactivity deadline notices, it
    # reconnects and resumes; meanwhile the rig's watchdog ended the trial with zero torque
    # (a 3 s watchdog: the recorder's heartbeats, 4 a second, starved for 1 s on a loaded
    # machine ended the trial before the blackhole; 10 s of trial, so that it outlasts the
    # blackhole and the watchdog however late the blackhole comes)
    out = tmp_path / "hole.mcap"
    with daemon("--speed", "1") as rig:
        proxy = CuttingProxy(rig.port)
        try:
            rec = subprocess.Popen(record_cmd(proxy.port, out, "--duration", "10",
                                              "--watchdog", "3", *PATIENT),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            wait_running(rig.port, 1.0, recorder=rec)
            proxy.blackhole()
            stdout, stderr = rec.communicate(timeout=60)
        finally:
            proxy.close()
    assert rec.returncode == 1, stderr
    assert "(watchdog," in stdout and "1 reconnect," in stdout
    assert error_lines(stderr) == 1
    assert stderr.splitlines()[-1].startswith(
        "vsctl: incomplete: the rig's watchdog ended the trial (no request from this recorder "
        "for 3 s; torque zeroed) at rig time ")
    log = read_log(out)
    n = len(log.channel(S.TOPIC_ENCODER))
    assert 1000 <= n < 10000
    assert f"{10000 - n} of 10000 planned ticks never produced" in stderr
    assert "samples lost" not in stderr  # everything the rig produced arrived
    assert np.array_equal(log.channel(S.TOPIC_ENCODER).sequence, np.arange(n))
    codes = [e["code"] for e in log.events()]
    assert {"connection-lost", "resumed", "watchdog", "recording-end"} <= set(codes)


def test_a_link_that_stays_down_keeps_what_arrived_and_says_so(tmp_path: Path):
    out = tmp_path / "down.mcap"
    with daemon("--speed", "1") as rig:
        proxy = CuttingProxy(rig.port)
        try:
            rec = subprocess.Popen(record_cmd(proxy.port, out, "--duration", "6",
                                              "--watchdog", "1"),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            wait_running(rig.port, 1.0, recorder=rec)
            proxy.refuse = True
            proxy.cut()
            stdout, stderr = rec.communicate(timeout=60)
            status = rig_status(rig.port)
        finally:
            proxy.close()
    assert rec.returncode == 1, stderr
    assert "(link-lost," in stdout
    assert error_lines(stderr) == 1
    assert stderr.splitlines()[-1].startswith(
        "vsctl: incomplete: the link to the rig was lost and not regained within 6 s at rig time ")
    assert "the rig did not say how many of the 6000 planned ticks it produced" in stderr
    assert status["state"] == "finished" and status["reason"] == "watchdog"
    assert status["torque"] == [0.0, 0.0]
    log = read_log(out)
    assert log.complete
    n = len(log.channel(S.TOPIC_ENCODER))
    assert n >= 100 and f"keeps the {n} ticks that arrived" in stderr
    assert "link-lost" in [e["code"] for e in log.events()]
