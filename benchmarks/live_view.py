"""Does the live view cost the recorder? CPU and timing of `vsctl record` with and without
``--live`` and a subscribed Foxglove WebSocket client, at real time and at ``--speed max``.

Each case records a short trial from the built-in simulated rig in a child process and reports
its CPU (user + sys, s), the wall time, and the recorder's tick timing: the lateness of each
encoder sample, log time (received) − publish time (rig clock), as median, p99 and max (ms), and
the p99 of the interval between consecutive samples (ms). At real time the lateness spread is the
jitter the recorder adds; at --speed max it shows how far behind the recorder runs.

Run: ``python benchmarks/live_view.py [--duration 5] [--runs 2]`` (needs vsctl[live] and the
websockets package).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import resource
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from vsctl.logio import read_log
from vsctl.logio import schemas as S

# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
VSCTL = [sys.executable, "-c", PROGRAM]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _client(url: str, stop: threading.Event, counts: list[int]) -> None:
    import orjson
    import websockets

    deadline = time.monotonic() + 60
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1",
                                                             "foxglove.websocket.v1"],
                                          max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)
    async with ws:
        subscribed = False
        while not stop.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.2)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                return  # the recording ended and its server closed
            if isinstance(frame, str):
                msg = orjson.loads(frame)
                if msg.get("op") == "advertise" and not subscribed:
                    await ws.send(orjson.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]})
                        .decode())
                    subscribed = True
            else:
                counts[0] += 1


def run_case(duration: float, speed: str, live: bool) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "trial.mcap"
        port = _free_port()
        args = [*VSCTL, "record", "-q", "--duration", str(duration), "--speed", speed,
                "--set", "trajectory.pd_init_s=0.5", "-o", str(out)]
        if live:
            args += ["--live", str(port)]
        stop, counts = threading.Event(), [0]
        client = None
        if live:
            client = threading.Thread(target=lambda: asyncio.run(
                _client(f"ws://127.0.0.1:{port}", stop, counts)))
            client.start()
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run(args, capture_output=True, text=True, env=os.environ)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        stop.set()
        if client is not None:
            client.join()
        if done.returncode != 0:
            raise SystemExit(f"record failed: {done.stderr.strip()}")
        enc = read_log(out).channel(S.TOPIC_ENCODER)
        late = (np.asarray(enc.log_time, dtype=np.int64)
                - np.asarray(enc.publish_time, dtype=np.int64)) / 1e6
        late -= late.min()
        gaps = np.diff(np.asarray(enc.log_time, dtype=np.int64)) / 1e6
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return {"cpu_s": cpu, "wall_s": wall, "late_median_ms": float(np.median(late)),
                "late_p99_ms": float(np.percentile(late, 99)), "late_max_ms": float(late.max()),
                "gap_p99_ms": float(np.percentile(gaps, 99)), "received": float(counts[0]),
                "samples": float(len(enc))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--runs", type=int, default=2, help="runs per case; the medians print")
    args = ap.parse_args()
    print(f"vsctl record, {args.duration:g} s trials from the built-in simulated rig, "
          f"median of {args.runs} runs per case")
    print(f"  {'case':<28} {'CPU s':>6} {'wall s':>7} {'late med':>9} {'late p99':>9} "
          f"{'late max':>9} {'gap p99':>8} {'client msgs':>12}")
    base: dict[str, float] = {}
    for speed in ("1", "max"):
        for live in (False, True):
            runs = [run_case(args.duration, speed, live) for _ in range(args.runs)]
            med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
            name = f"--speed {speed}, " + ("--live + client" if live else "no live view")
            ratio = ""
            if live:
                ratio = f"  CPU ×{med['cpu_s'] / base['cpu_s']:.2f}"
            else:
                base = med
            print(f"  {name:<28} {med['cpu_s']:6.2f} {med['wall_s']:7.2f} "
                  f"{med['late_median_ms']:9.2f} {med['late_p99_ms']:9.2f} "
                  f"{med['late_max_ms']:9.1f} {med['gap_p99_ms']:8.2f} "
                  f"{int(med['received']):>12d}{ratio}", flush=True)
    print("late = log time − publish time of each encoder sample, less its minimum (ms); "
          "gap = interval between received samples")


if __name__ == "__main__":
    main()
