"""What the rig-link tests share: a daemon subprocess, a raw protocol client, load, proxies."""

from __future__ import annotations

import contextlib
import itertools
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from vsctl.config import load_config
from vsctl.config.load import config_to_table
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.riglink import protocol as P
from vsctl.riglink.client import RigClient
from vsctl.samples import (
    ControllerStateSample,
    EncoderSample,
    Event,
    PixelSample,
    Sample,
    TorqueSample,
    TruthSample,
)

VSCTL = [sys.executable, "-c", "from vsctl.cli.main import program; program()"]
SHORT = ["--set", "trajectory.pd_init_s=0.5"]

_STREAM_OF: dict[type, int] = {
    EncoderSample: P.STREAM_ENCODER, TorqueSample: P.STREAM_TORQUE, PixelSample: P.STREAM_CAMERA,
    ControllerStateSample: P.STREAM_STATE, Event: P.STREAM_EVENTS, TruthSample: P.STREAM_TRUTH}


def stream_of(sample: Sample) -> int:
    """The rig-link stream a sample travels on."""
    return _STREAM_OF[type(sample)]


def sample_frame(stream: int, seq: int, s: Sample) -> bytes:
    """One sample's frame, built field by field from the layouts of docs/rig-protocol.md
    ("Samples"): the reference the block encoder's frames are checked against."""
    if isinstance(s, EncoderSample):
        kind, body = 2, struct.pack("<Id2i2d2d", s.tick, s.t, *s.counts, *s.q, *s.qd)
    elif isinstance(s, TorqueSample):
        kind, body = 2, struct.pack("<Id2d2d2i", s.tick, s.t, *s.tau, *s.tau_demand, *s.dac)
    elif isinstance(s, PixelSample):
        kind, body = 2, struct.pack("<IdI2dB", s.frame, s.t, s.tick, *s.xs, int(s.valid))
    else:
        kind, body = 3, orjson.dumps(s._asdict())
    payload = struct.pack("<BI", stream, seq) + body
    return struct.pack(">IB", len(payload) + 1, kind) + payload


class Daemon:
    """``vsctl rig serve --sim`` in a subprocess; its log is read continuously (a full pipe
    would block the daemon) and kept in ``lines``."""

    def __init__(self, proc: subprocess.Popen[str], port: int) -> None:
        self.proc, self.port = proc, port
        self.lines: list[str] = []
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line)

    @property
    def log(self) -> str:
        return "".join(self.lines)


@contextlib.contextmanager
def daemon(*args: str) -> Iterator[Daemon]:
    """``vsctl rig serve --sim`` on an ephemeral loopback port."""
    proc = subprocess.Popen([*VSCTL, "rig", "serve", "--sim", "--port", "0", *args],
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        match = re.search(r"127\.0\.0\.1:(\d+)", line)
        assert match, line
        yield Daemon(proc, int(match.group(1)))
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


@contextlib.contextmanager
def daemon_in_process(**options: Any) -> Iterator[int]:
    """A :class:`SimRigDaemon` built with ``options`` (e.g. ``speed``), served by this
    process in a thread of its own; yields its port."""
    import asyncio

    from vsctl.riglink.server import SimRigDaemon

    rig = SimRigDaemon(port=0, **options)
    loop = asyncio.new_event_loop()
    started = threading.Event()
    stop = asyncio.Event()

    async def serve() -> None:
        await rig.start()
        started.set()
        await stop.wait()
        await rig.close()

    thread = threading.Thread(target=loop.run_until_complete, args=(serve(),), daemon=True)
    thread.start()
    assert started.wait(60), "the in-process daemon did not start"
    try:
        yield rig.port
    finally:
        loop.call_soon_threadsafe(stop.set)
        thread.join(30)
        loop.close()


STATUS_TIMEOUT_S = 60.0  # a daemon starved by a loaded machine answers a new session late


def rig_status(port: int) -> dict[str, Any]:
    client = RigClient("127.0.0.1", port, None, timeout_s=STATUS_TIMEOUT_S,
                       on_data=lambda *a: None, on_control=lambda m: None)
    try:
        return client.request({"cmd": "status"})
    finally:
        client.close()


def wait_running(port: int, rig_time: float, timeout_s: float = 60.0,
                 recorder: subprocess.Popen[Any] | None = None) -> None:
    """Until the daemon's trial is running and past ``rig_time`` (on a loaded machine the
    recorder's start-up alone can take seconds); an AssertionError with its output at once
    when ``recorder`` (the process starting the trial) exits first."""
    deadline = time.monotonic() + timeout_s
    status: dict[str, Any] = {}
    while time.monotonic() < deadline:
        if recorder is not None and recorder.poll() is not None:
            out, err = recorder.communicate()
            raise AssertionError(f"the recorder exited ({recorder.returncode}) before the "
                                 f"trial reached rig time {rig_time} s: {out!r} {err!r}")
        status = rig_status(port)
        if status["state"] == "running" and float(status["rig_time"]) >= rig_time:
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


def trial_spec(duration_s: float, watchdog_s: float) -> dict[str, Any]:
    config = load_config(overrides=["trajectory.pd_init_s=0.5"])
    return {"experiment": "visual-servo", "duration_s": duration_s,
            "watchdog_s": watchdog_s, "rig_config": config_to_table(config)}


class RawClient:
    """A protocol session driven by hand: nothing is read or sent unless the test says so.
    ``rcvbuf`` shrinks the socket's receive buffer, so a client that does not read makes the
    daemon's send buffer fill up quickly."""

    def __init__(self, port: int, rcvbuf: int | None = None, hello: bool = True) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf is not None:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(10)
        self.sock.connect(("127.0.0.1", port))
        self.framer = P.BlockingFramer(self.sock)
        self.ids = itertools.count(1)
        self.seqs: dict[int, list[int]] = {}
        self.events: list[dict[str, Any]] = []
        self.torque_t: list[float] = []
        self.rig_time = 0.0
        self.finished: dict[str, Any] | None = None
        self.hello = self.next_control()
        if hello:
            reply = self.request({"cmd": "hello", "version": P.VERSION})
            assert reply["ok"], reply

    def close(self) -> None:
        self.sock.close()

    def send(self, msg: dict[str, Any]) -> int:
        rid = next(self.ids)
        self.framer.send(P.control({**msg, "id": rid}))
        return rid

    def next_control(self, timeout_s: float = 10.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = self.framer.recv()
            if got is None:
                continue
            kind, payload = got
            if kind == P.KIND_CONTROL:
                msg = dict(orjson.loads(payload))
                if msg.get("type") == "trial-finished":
                    self.finished = msg
                return msg
            stream, seq, t, obj, _ = P.decode_record(kind, payload)
            self.seqs.setdefault(stream, []).append(seq)
            self.rig_time = max(self.rig_time, t)
            if stream == P.STREAM_EVENTS:
                self.events.append(obj)
            elif stream == P.STREAM_TORQUE:
                self.torque_t.append(t)
        raise AssertionError(f"no control message within {timeout_s} s")

    def request(self, msg: dict[str, Any], timeout_s: float = 10.0) -> dict[str, Any]:
        rid = self.send(msg)
        deadline = time.monotonic() + timeout_s
        while True:
            reply = self.next_control(max(0.1, deadline - time.monotonic()))
            if reply.get("type") == "reply" and reply.get("id") == rid:
                return reply

    def start_trial(self, duration_s: float, watchdog_s: float) -> dict[str, Any]:
        conf = self.request({"cmd": "configure", "trial": trial_spec(duration_s, watchdog_s)})
        assert conf["ok"], conf
        assert self.request({"cmd": "arm"})["ok"]
        assert self.request({"cmd": "start"})["ok"]
        return conf

    def read_until_finished(self, timeout_s: float, heartbeat_s: float | None = None
                            ) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        last = 0.0
        self.sock.settimeout(0.05)
        while self.finished is None:
            now = time.monotonic()
            assert now < deadline, f"trial not finished within {timeout_s} s"
            if heartbeat_s is not None and now - last >= heartbeat_s:
                self.send({"cmd": "heartbeat"})
                last = now
            with contextlib.suppress(AssertionError):
                self.next_control(0.05)
        return self.finished


# --- the protocol's contract, checked the same way against either daemon ------------------

def check_the_watchdog_ends_the_trial(owner: RawClient, status: Callable[[], dict[str, Any]],
                                      finish: Callable[[], None], slack_s: float) -> None:
    """Heartbeat a 20 s trial (watchdog 0.5 s) for 0.6 s of rig time, then go on reading but
    send nothing: the watchdog ends the trial with zero torque, once, within 0.5 s plus
    ``slack_s`` (the daemon's reaction under load), and no torque is commanded after it."""
    try:
        owner.start_trial(duration_s=20, watchdog_s=0.5)
        while owner.rig_time < 0.6:  # reading and heartbeating: the trial runs
            owner.request({"cmd": "heartbeat"})
        last_request = time.monotonic()  # before the daemon gets it: silence is not shorter
        running = owner.request({"cmd": "status"})
        assert running["state"] == "running" and running["torque"] != [0.0, 0.0]
        owner.sock.settimeout(0.05)
        while owner.finished is None:  # still reading, no request any more
            assert time.monotonic() - last_request < 5, "the watchdog never fired"
            with contextlib.suppress(AssertionError):  # nothing within 0.05 s
                owner.next_control(0.05)
        silent = time.monotonic() - last_request
    finally:
        finish()
    assert owner.finished["reason"] == "watchdog"
    assert 0.5 <= silent < 0.5 + slack_s
    after = status()
    assert after["state"] == "finished" and after["reason"] == "watchdog"
    assert after["torque"] == [0.0, 0.0]
    watchdog = [e for e in owner.events if e["code"] == "watchdog"]
    assert len(watchdog) == 1 and watchdog[0]["level"] == "error"
    end = [e for e in owner.events if e["code"] == "trial-end"]
    assert end[-1]["data"] == {"reason": "watchdog", "tau": [0.0, 0.0]}
    assert max(owner.torque_t) <= watchdog[0]["t"]  # no torque command after it


def check_connections_beyond_the_cap_are_refused(port: int, cap: int) -> None:
    """With ``cap`` connections held open, one more gets a "busy" hello and is closed."""
    # each held connection waits for the server's greeting, so all ``cap`` are accepted (not
    # merely queued in the listen backlog) before the extra one connects, however slow the server
    held = [RawClient(port, hello=False) for _ in range(cap)]
    try:
        assert all("ok" not in h.hello for h in held), [h.hello for h in held]
        extra = RawClient(port, hello=False)
        assert extra.hello["ok"] is False and extra.hello["error"]["type"] == "busy"
        extra.close()
    finally:
        for h in held:
            h.close()
    deadline = time.monotonic() + 10  # until the server has seen the closes and serves again
    while True:
        probe = RawClient(port, hello=False)
        probe.close()
        if "ok" not in probe.hello or time.monotonic() > deadline:
            break
        time.sleep(0.05)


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


class CuttingProxy:
    """Forwards loopback TCP to the daemon. ``cut()`` closes the live connection;
    ``blackhole()`` keeps it open but forwards nothing more on it; ``refuse`` turns new
    connections away; ``from_rig`` (given) is handed every piece of the rig's stream and
    forwards what it returns (a hook that drops frames)."""

    def __init__(self, target: int, from_rig: Callable[[bytes], bytes] | None = None) -> None:
        self.target = target
        self.from_rig = from_rig
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.live: list[socket.socket] = []
        self.connections = 0
        self.refuse = False
        self.holes: set[int] = set()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self.listener.accept()
            except OSError:
                return
            if self.refuse:
                client.close()
                continue
            upstream = socket.create_connection(("127.0.0.1", self.target))
            self.connections += 1
            self.live = [client, upstream]
            n = self.connections
            for a, b, hook in ((client, upstream, None), (upstream, client, self.from_rig)):
                threading.Thread(target=self._pipe, args=(a, b, n, hook), daemon=True).start()

    def _pipe(self, a: socket.socket, b: socket.socket, n: int,
              hook: Callable[[bytes], bytes] | None) -> None:
        try:
            while data := a.recv(65536):
                if hook is not None:
                    data = hook(data)
                if n not in self.holes and data:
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

    def blackhole(self) -> None:
        self.holes.add(self.connections)

    def close(self) -> None:
        self.listener.close()
