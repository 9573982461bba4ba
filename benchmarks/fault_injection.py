"""Faults on the rig link, on loopback: what each costs and what the recorder says.

Every scenario runs ``vsctl rig serve --sim --speed 1`` and ``vsctl record --rig --json`` (a
6 s visual-servo trial, the default 2 s watchdog) in subprocesses, through a forwarding proxy
that can cut the link. It prints, per scenario: the recorder's exit code and reason, the ticks
planned / produced by the rig / in the kept file, samples lost in transit (produced by the rig,
never received), whether the stderr line named the outcome, and tracebacks in any log.

- cut N s: at rig time 2 s the proxy drops the connection and refuses new ones for N s;
- KILL / TERM / INT: the signal to the recorder at rig time 2 s (after KILL, ``vsctl recover``
  salvages the ``.partial``; "lost" is then the ticks the rig had produced at the kill that
  the salvaged file lacks — the recorder's lag and its unflushed last 100 ms);
- slow client: a hand-driven client that sends heartbeats but reads nothing for 3 s, then reads;
- hijack: while a recording runs, another connection tries ``resume`` without the trial's
  secret and with a guessed one, and ``stop``;
- partial frames: 150 connections each announce a frame of 1 MiB and send 64 KiB of it; the
  daemon's resident memory before, while they are open, and after they closed.

Run: python benchmarks/fault_injection.py  (about 3 minutes on an idle 2-core machine)
"""

from __future__ import annotations

import contextlib
import itertools
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import orjson

from vsctl.config import load_config
from vsctl.config.load import config_to_table
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.riglink import protocol as P

# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
VSCTL = [sys.executable, "-c", PROGRAM]
SHORT = ["--set", "trajectory.pd_init_s=0.5"]
DURATION = 6.0


class Rig:
    def __init__(self) -> None:
        self.proc = subprocess.Popen([*VSCTL, "rig", "serve", "--sim", "--port", "0"],
                                     stderr=subprocess.PIPE, text=True)
        assert self.proc.stderr is not None
        found = re.search(r"127\.0\.0\.1:(\d+)", self.proc.stderr.readline())
        assert found, "the daemon did not start"
        self.port = int(found.group(1))
        self.lines: list[str] = []
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        assert self.proc.stderr is not None
        self.lines.extend(self.proc.stderr)

    def close(self) -> str:
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(20)
        time.sleep(0.1)
        return "".join(self.lines)


class Client:
    """A raw protocol session; nothing is read unless asked."""

    def __init__(self, port: int, rcvbuf: int | None = None) -> None:
        self.sock = socket.socket()
        if rcvbuf:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(10)
        self.sock.connect(("127.0.0.1", port))
        self.framer = P.BlockingFramer(self.sock)
        self.ids = itertools.count(1)
        self.seqs: dict[int, int] = {}  # stream -> samples received
        self.gaps = 0
        self.finished: dict[str, Any] | None = None
        self.next_control()
        self.request({"cmd": "hello", "version": P.VERSION})

    def send(self, msg: dict[str, Any]) -> int:
        rid = next(self.ids)
        self.framer.send(P.control({**msg, "id": rid}))
        return rid

    def next_control(self, budget_s: float = 1e9) -> dict[str, Any]:
        """The next control message; TimeoutError after ``budget_s`` of data only."""
        deadline = time.monotonic() + budget_s
        while True:
            if time.monotonic() > deadline:
                raise TimeoutError
            got = self.framer.recv()
            if got is None:
                raise TimeoutError
            kind, payload = got
            if kind == P.KIND_CONTROL:
                msg = dict(orjson.loads(payload))
                if msg.get("type") == "trial-finished":
                    self.finished = msg
                return msg
            stream, seq, _, _, _ = P.decode_record(kind, payload)
            if seq != self.seqs.get(stream, 0):
                self.gaps += 1
            self.seqs[stream] = seq + 1

    def request(self, msg: dict[str, Any]) -> dict[str, Any]:
        rid = self.send(msg)
        while True:
            reply = self.next_control()
            if reply.get("type") == "reply" and reply.get("id") == rid:
                return reply


def status(port: int) -> dict[str, Any]:
    c = Client(port)
    try:
        return c.request({"cmd": "status"})
    finally:
        c.sock.close()


def wait_rig_time(port: int, t: float) -> float:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        st = status(port)
        if st["state"] == "running" and st["rig_time"] >= t:
            return float(st["rig_time"])
        time.sleep(0.05)
    raise RuntimeError("the trial did not start")


class Proxy:
    def __init__(self, target: int) -> None:
        self.target = target
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.live: list[socket.socket] = []
        self.refuse = False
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
            self.live = [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    @staticmethod
    def _pipe(a: socket.socket, b: socket.socket) -> None:
        with contextlib.suppress(OSError):
            while data := a.recv(65536):
                b.sendall(data)
        for s in (a, b):
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            s.close()

    def cut(self) -> None:
        for s in self.live:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            s.close()


def recorder(port: int, out: Path) -> subprocess.Popen[str]:
    return subprocess.Popen([*VSCTL, "record", "--rig", f"127.0.0.1:{port}", "-o", str(out),
                             "--duration", str(DURATION), "--json", *SHORT],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def outcome(rec: subprocess.Popen[str], timeout: float = 120) -> dict[str, Any]:
    stdout, stderr = rec.communicate(timeout=timeout)
    row: dict[str, Any] = {"exit": rec.returncode, "stderr": stderr}
    with contextlib.suppress(orjson.JSONDecodeError):
        row.update(orjson.loads(stdout))
    return row


def scenario_cut(tmp: Path, seconds: float) -> dict[str, Any]:
    rig = Rig()
    proxy = Proxy(rig.port)
    rec = recorder(proxy.port, tmp / f"cut{seconds}.mcap")
    wait_rig_time(rig.port, 2.0)
    proxy.refuse = True
    proxy.cut()
    time.sleep(seconds)
    proxy.refuse = False
    row = outcome(rec)
    row["daemon_log"] = rig.close()
    return row


def scenario_signal(tmp: Path, sig: signal.Signals) -> dict[str, Any]:
    rig = Rig()
    out = tmp / f"{sig.name}.mcap"
    rec = recorder(rig.port, out)
    wait_rig_time(rig.port, 2.0)
    rec.send_signal(sig)
    if sig != signal.SIGKILL:
        row = outcome(rec)
        row["daemon_log"] = rig.close()
        return row
    rec.wait(20)
    at_kill = status(rig.port)["next_seq"][str(P.STREAM_ENCODER)]
    fixed = tmp / "fixed.mcap"
    done = subprocess.run([*VSCTL, "recover", str(out) + ".partial", "-o", str(fixed)],
                          capture_output=True, text=True, timeout=120)
    salvaged = len(read_log(fixed).channel(S.TOPIC_ENCODER))
    row = {"exit": rec.returncode, "reason": f"killed; recover exit {done.returncode}",
           "planned_ticks": round(DURATION * 1000), "produced_ticks": at_kill,
           "received_ticks": salvaged, "lost": at_kill - salvaged,
           "stderr": done.stderr, "daemon_log": rig.close()}
    return row


def trial(duration_s: float) -> dict[str, Any]:
    config = load_config(overrides=["trajectory.pd_init_s=0.5"])
    return {"experiment": "visual-servo", "duration_s": duration_s, "watchdog_s": 2.0,
            "rig_config": config_to_table(config)}


def scenario_slow(tmp: Path) -> dict[str, Any]:
    rig = Rig()
    c = Client(rig.port, rcvbuf=8192)
    conf = c.request({"cmd": "configure", "trial": trial(DURATION)})
    c.request({"cmd": "arm"})
    c.request({"cmd": "start"})
    t0 = time.monotonic()
    while time.monotonic() - t0 < 3.0:  # heartbeats, no reading
        c.send({"cmd": "heartbeat"})
        time.sleep(0.2)
    c.sock.settimeout(0.05)
    last = 0.0
    while c.finished is None:
        if time.monotonic() - last > 0.25:
            c.send({"cmd": "heartbeat"})
            last = time.monotonic()
        with contextlib.suppress(TimeoutError):
            c.next_control(budget_s=0.05)
    produced = sum(v for k, v in c.finished["next_seq"].items() if int(k) != P.STREAM_EVENTS)
    received = sum(v for k, v in c.seqs.items() if k != P.STREAM_EVENTS)
    c.sock.close()
    return {"exit": "-", "reason": c.finished["reason"], "planned_ticks": conf["ticks"],
            "produced_ticks": c.finished["next_seq"][str(P.STREAM_ENCODER)],
            "received_ticks": c.seqs.get(P.STREAM_ENCODER, 0), "lost": produced - received,
            "stderr": "", "daemon_log": rig.close()}


def scenario_hijack(tmp: Path) -> dict[str, Any]:
    rig = Rig()
    rec = recorder(rig.port, tmp / "hijack.mcap")
    wait_rig_time(rig.port, 1.0)
    thief = Client(rig.port)
    trial_id = status(rig.port)["trial_id"]
    refused = []
    for extra in ({}, {"secret": "0" * 32}):
        reply = thief.request({"cmd": "resume", "trial_id": trial_id, "from": {}, **extra})
        refused.append(reply["ok"] is False)
    refused.append(thief.request({"cmd": "stop"})["ok"] is False)
    thief.sock.close()
    row = outcome(rec)
    row["reason"] = f"{row.get('reason')}; {sum(refused)} of 3 takeovers refused"
    row["daemon_log"] = rig.close()
    return row


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


def scenario_partial_frames() -> str:
    rig = Rig()
    time.sleep(0.5)
    before = rss_mb(rig.proc.pid)
    socks = []
    for _ in range(150):
        s = socket.create_connection(("127.0.0.1", rig.port), timeout=5)
        s.sendall((1 << 20).to_bytes(4, "big") + bytes([P.KIND_CONTROL]))
        with contextlib.suppress(OSError):
            s.sendall(b"x" * (1 << 16))
        socks.append(s)
    time.sleep(1.0)
    during = rss_mb(rig.proc.pid)
    for s in socks:
        s.close()
    time.sleep(1.0)
    after = rss_mb(rig.proc.pid)
    log = rig.close()
    return (f"partial frames: daemon RSS {before:.0f} MB before, {during:.0f} MB with 150 "
            f"connections announcing 1 MiB frames, {after:.0f} MB after they closed; "
            f"tracebacks {log.count('Traceback')}")


def main() -> None:
    rows: list[tuple[str, dict[str, Any]]] = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for seconds in (0.5, 1.0, 2.0, 5.0):
            rows.append((f"cut {seconds:g} s", scenario_cut(tmp, seconds)))
        for sig in (signal.SIGKILL, signal.SIGTERM, signal.SIGINT):
            rows.append((sig.name, scenario_signal(tmp, sig)))
        rows.append(("slow client", scenario_slow(tmp)))
        rows.append(("hijack", scenario_hijack(tmp)))
    print(f"{'scenario':<12} {'exit':>4}  {'reason':<38} {'planned':>7} {'produced':>8} "
          f"{'in file':>7} {'lost':>5}  {'said':<4} {'tracebacks':>10}  watchdog fired")
    for name, r in rows:
        lines = r["stderr"].splitlines()
        said = "yes" if lines and lines[-1].startswith("vsctl: error:") else "—"
        fired = re.search(r"watchdog, (no request for [\d.]+ s \([\d.]+ s of it)",
                          r["daemon_log"])
        when = fired.group(1) + " stalled)" if fired else "—"
        tracebacks = r["stderr"].count("Traceback") + r["daemon_log"].count("Traceback")
        produced = r.get("produced_ticks")
        made = "?" if produced is None else str(produced)
        print(f"{name:<12} {r['exit']!s:>4}  {r.get('reason', '?')!s:<38} "
              f"{r.get('planned_ticks', '?')!s:>7} {made:>8} "
              f"{r.get('received_ticks', '?')!s:>7} {r.get('lost', '?')!s:>5}  {said:<4} "
              f"{tracebacks:>10}  {when}")
    print(scenario_partial_frames())


if __name__ == "__main__":
    main()
