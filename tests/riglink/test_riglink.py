"""The rig link over real TCP sockets on loopback: daemon subprocess, recorder subprocess."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import orjson
import pytest

from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.record import Recorder
from vsctl.riglink import protocol as P
from vsctl.riglink.client import RigClient

VSCTL = [sys.executable, "-c", "from vsctl.cli.main import main; main()"]
SHORT = ["--set", "trajectory.pd_init_s=0.5"]


@contextlib.contextmanager
def daemon(*args: str) -> Iterator[tuple[int, subprocess.Popen[str]]]:
    """``vsctl rig serve --sim`` on an ephemeral loopback port."""
    proc = subprocess.Popen([*VSCTL, "rig", "serve", "--sim", "--port", "0", *args],
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        match = re.search(r"127\.0\.0\.1:(\d+)", line)
        assert match, line
        yield int(match.group(1)), proc
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()


def rig_status(port: int) -> dict[str, object]:
    client = RigClient("127.0.0.1", port, None, on_data=lambda *a: None,
                       on_control=lambda m: None)
    try:
        return client.request({"cmd": "status"})
    finally:
        client.close()


def wait_running(port: int, rig_time: float, timeout_s: float = 60.0) -> None:
    """Until the daemon's trial is running and past ``rig_time`` (on a loaded machine the
    recorder's start-up alone can take seconds)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        status = rig_status(port)
        if status["state"] == "running" and float(status["rig_time"]) >= rig_time:  # type: ignore[arg-type]
            return
        time.sleep(0.05)
    raise AssertionError(f"the trial did not reach rig time {rig_time} s: {status}")


def record_cmd(port: int, out: Path, *extra: str) -> list[str]:
    return [*VSCTL, "record", "--rig", f"127.0.0.1:{port}", "-o", str(out), *SHORT, *extra]


def assert_gap_free(path: Path, ticks: int, frames: int) -> None:
    log = read_log(path)
    assert log.complete
    for topic in (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_STATE):
        ch = log.channel(topic)
        assert len(ch) == ticks, topic
        assert np.array_equal(ch.sequence, np.arange(ticks))
        assert np.array_equal(ch["tick"], np.arange(ticks))
    cam = log.channel(S.TOPIC_CAMERA)
    assert len(cam) == frames and np.array_equal(cam.sequence, np.arange(frames))


def test_a_5_s_trial_has_every_sample(tmp_path: Path):
    out = tmp_path / "trial.mcap"
    with daemon("--speed", "max") as (port, _):
        before = time.time_ns()
        done = subprocess.run(record_cmd(port, out, "--duration", "5"), capture_output=True,
                              text=True, timeout=120)
        after = time.time_ns()
    assert done.returncode == 0, done.stderr
    assert "no samples lost" in done.stdout
    assert_gap_free(out, 5000, 150)
    log = read_log(out)
    assert log.source == "sim" and log.truth_record is not None
    # log_time is the host's receive time, publish_time the rig's sample time, 1 ms apart
    # (how far the rig runs ahead of the clock at --speed max depends on the machine's load)
    enc = log.channel(S.TOPIC_ENCODER)
    assert np.all(np.diff(enc.log_time) >= 0)
    assert before < enc.log_time[0] and enc.log_time[-1] < after
    assert np.all(np.diff(enc.publish_time) == 1_000_000)


class CuttingProxy:
    """Forwards loopback TCP to the daemon; ``cut()`` closes the live connection."""

    def __init__(self, target: int) -> None:
        self.target = target
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.live: list[socket.socket] = []
        self.connections = 0
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self.listener.accept()
            except OSError:
                return
            upstream = socket.create_connection(("127.0.0.1", self.target))
            self.connections += 1
            self.live = [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    @staticmethod
    def _pipe(a: socket.socket, b: socket.socket) -> None:
        try:
            while data := a.recv(65536):
                b.sendall(data)
        except OSError:
            pass
        finally:
            for s in (a, b):
                with contextlib.suppress(OSError):
                    s.shutdown(socket.SHUT_RDWR)
                s.close()

    def cut(self) -> None:
        for s in self.live:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            s.close()

    def close(self) -> None:
        self.listener.close()


def test_a_cut_connection_resumes_with_nothing_lost(tmp_path: Path):
    out = tmp_path / "cut.mcap"
    with daemon("--speed", "1") as (port, _):
        proxy = CuttingProxy(port)
        try:
            rec = subprocess.Popen(record_cmd(proxy.port, out, "--duration", "2.5"),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            wait_running(port, 1.2)
            proxy.cut()
            stdout, stderr = rec.communicate(timeout=60)
        finally:
            proxy.close()
    assert rec.returncode == 0, stderr
    assert proxy.connections == 2
    assert "1 reconnects, no samples lost" in stdout
    assert_gap_free(out, 2500, 75)
    codes = [e["code"] for e in read_log(out).events()]
    assert "connection-lost" in codes and "resumed" in codes


def test_sigint_finishes_a_complete_readable_file(tmp_path: Path):
    out = tmp_path / "int.mcap"
    with daemon("--speed", "1") as (port, _):
        rec = subprocess.Popen(record_cmd(port, out, "--duration", "20"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_running(port, 1.5)
        rec.send_signal(signal.SIGINT)
        stdout, stderr = rec.communicate(timeout=30)
    assert rec.returncode == 0, stderr
    assert "interrupted" in stdout
    log = read_log(out)
    assert log.complete
    n = len(log.channel(S.TOPIC_ENCODER))
    assert 500 < n < 20000
    assert np.array_equal(log.channel(S.TOPIC_ENCODER).sequence, np.arange(n))
    assert "stopped" in [e["code"] for e in log.events()]


def test_sigkill_leaves_a_file_recover_salvages(tmp_path: Path):
    out = tmp_path / "killed.mcap"
    with daemon("--speed", "1") as (port, _):
        rec = subprocess.Popen(record_cmd(port, out, "--duration", "20"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        wait_running(port, 2.0)
        rec.kill()
        rec.wait(10)
        # where the rig was at the kill: ask it (a fresh session)
        status = RigClient("127.0.0.1", port, None, on_data=lambda *a: None,
                           on_control=lambda m: None)
        rig_time = float(status.request({"cmd": "status"})["rig_time"])
        status.close()
    partial = out.with_name(out.name + ".partial")
    assert partial.exists() and not out.exists()
    fixed = tmp_path / "fixed.mcap"
    done = subprocess.run([*VSCTL, "recover", str(partial), "-o", str(fixed)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 3, done.stderr  # data lost: the file had no footer
    log = read_log(fixed)
    assert log.complete
    last = float(log.channel(S.TOPIC_ENCODER)["t"][-1])
    # flushed every 100 ms of rig time; the status query came a few ms after the kill
    assert last >= rig_time - 0.1 - 0.05
    assert "salvaged" in done.stdout


def test_wrong_token_is_refused(tmp_path: Path):
    secret = tmp_path / "token"
    secret.write_text("correct horse battery staple")
    wrong = tmp_path / "wrong"
    wrong.write_text("incorrect horse battery staple")
    with daemon("--token-file", str(secret)) as (port, _):
        bad = subprocess.run(record_cmd(port, tmp_path / "a.mcap", "--token-file", str(wrong),
                                        "--duration", "1"), capture_output=True, text=True,
                             timeout=60)
        missing = subprocess.run(record_cmd(port, tmp_path / "b.mcap", "--duration", "1"),
                                 capture_output=True, text=True, timeout=60)
        good = subprocess.run(record_cmd(port, tmp_path / "c.mcap", "--token-file",
                                         str(secret), "--duration", "1", "--speed", "max"),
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
    with daemon() as (port, _):
        sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        framer = P.BlockingFramer.over(sock)
        hello = framer.recv()
        assert hello is not None and orjson.loads(hello[1])["versions"] == [1]
        framer.send(P.control({"cmd": "hello", "version": 2, "id": 1}))
        reply = framer.recv()
        sock.close()
    assert reply is not None
    doc = orjson.loads(reply[1])
    assert doc["ok"] is False and doc["error"]["type"] == "unsupported-version"


def fake_rig(hello: dict[str, object], answer: bool = True) -> tuple[int, socket.socket]:
    """A listener that sends ``hello`` and accepts the handshake (or says nothing)."""
    listener = socket.create_server(("127.0.0.1", 0))

    def serve() -> None:
        with contextlib.suppress(OSError, P.ConnectionLost):
            conn, _ = listener.accept()
            if not answer:
                time.sleep(10)
                return
            framer = P.BlockingFramer.over(conn)
            framer.send(P.control(hello))
            got = framer.recv()
            if got:
                rid = orjson.loads(got[1]).get("id")
                framer.send(P.control({"type": "reply", "id": rid, "ok": True}))
            time.sleep(2)

    threading.Thread(target=serve, daemon=True).start()
    return listener.getsockname()[1], listener


def test_a_client_of_another_version_gets_a_clear_line(tmp_path: Path):
    port, listener = fake_rig({"type": "hello", "protocol": "vsctl-rig", "versions": [2],
                               "auth": "none"})
    done = subprocess.run(record_cmd(port, tmp_path / "x.mcap", "--duration", "1"),
                          capture_output=True, text=True, timeout=60)
    listener.close()
    assert done.returncode == 2
    assert done.stderr.strip() == ("vsctl: error: the rig speaks vsctl-rig versions [2], this "
                                   "vsctl speaks 1")


def test_a_non_simulated_rig_needs_arm(tmp_path: Path):
    port, listener = fake_rig({"type": "hello", "protocol": "vsctl-rig", "versions": [1],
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
    start = time.monotonic()
    done = subprocess.run(record_cmd(port, tmp_path / "x.mcap"), capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "cannot connect to the rig" in done.stderr
    silent, listener = fake_rig({}, answer=False)
    done = subprocess.run(record_cmd(silent, tmp_path / "y.mcap"), capture_output=True,
                          text=True, timeout=60)
    listener.close()
    assert done.returncode == 2 and "did not reply within" in done.stderr
    assert time.monotonic() - start < 20


def test_a_non_loopback_rig_needs_a_token(tmp_path: Path):
    with pytest.raises(P.ProtocolError, match="needs --token-file"):
        Recorder(load_config(), "visual-servo", 1.0, tmp_path / "x.mcap", rig=("10.0.0.1", 1),
                 token=None, arm=True, confirm=None).run()


def test_serve_refuses_a_non_loopback_address_without_a_token():
    done = subprocess.run([*VSCTL, "rig", "serve", "--sim", "--host", "0.0.0.0"],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2 and "needs --token-file" in done.stderr


def test_record_without_rig_uses_the_built_in_simulated_rig(tmp_path: Path):
    out = tmp_path / "local.mcap"
    env = {**os.environ}
    done = subprocess.run([*VSCTL, "record", "-o", str(out), "--duration", "2", "--speed",
                           "max", *SHORT], capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 0, done.stderr
    assert_gap_free(out, 2000, 60)


def test_an_invalid_trial_is_refused_before_anything_moves(tmp_path: Path):
    with daemon() as (port, _):
        done = subprocess.run(record_cmd(port, tmp_path / "x.mcap", "--set",
                                         "controller.kd=[-1, 2]"), capture_output=True,
                              text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == ("vsctl: error: config key controller.kd[0]: got -1, "
                                   "expected a positive number (N·m·s/rad)")


@contextlib.contextmanager
def busy_loops(per_core: int) -> Iterator[None]:
    """``per_core`` CPU-bound processes per core, for the duration of the block."""
    n = per_core * (os.cpu_count() or 1)
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for proc in procs:
            proc.kill()
        for proc in procs:
            proc.wait(10)


def test_a_trial_completes_on_a_loaded_machine_with_a_slow_set_up(tmp_path: Path):
    # the trial runs apart from the network and the watchdog hears the client's heartbeats,
    # not the daemon's own stalls: two busy loops per core and 1 s more of trial set-up
    out = tmp_path / "loaded.mcap"
    env = {**os.environ, "VSCTL_TEST_SETUP_STALL_S": "1.0"}
    with busy_loops(2):
        done = subprocess.run([*VSCTL, "record", "-o", str(out), "--duration", "1", "--speed",
                               "max", *SHORT], capture_output=True, text=True, timeout=300,
                              env=env)
    assert done.returncode == 0, done.stderr
    assert "(complete," in done.stdout and "no samples lost" in done.stdout
    assert_gap_free(out, 1000, 30)
