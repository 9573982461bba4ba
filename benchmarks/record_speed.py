"""The recorder's cost: CPU share at real-time pace, and the sample rate it sustains.

1. ``vsctl rig serve --sim --speed 1`` in one process, ``vsctl record --rig`` in another, a 10 s
   trial: the recorder's CPU time (user + system, from the OS) over its wall time.
2. The recorder alone against a daemon that only replays pre-encoded frames of a 30 s trial as
   fast as the socket takes them (the simulated rig itself runs only ~25x real time, so it
   cannot measure a faster recorder): control ticks written per second, against 1000 Hz.
"""

from __future__ import annotations

import re
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import orjson
from trees import with_bytecode

from vsctl.config import load_config
from vsctl.record import Recorder
from vsctl.riglink import protocol as P
from vsctl.sim.log_blocks import trial_blocks

sys.path.append(str(Path(__file__).resolve().parents[1]))  # the suite's per-sample reference
# the vsctl program as the console script runs it (an earlier tree: its main)
PROGRAM = "from vsctl.cli import main as m; getattr(m, \"program\", m.main)()"
VSCTL = [sys.executable, "-c", PROGRAM]


def cpu_share(tmp: Path) -> tuple[float, float]:
    daemon = subprocess.Popen([*VSCTL, "rig", "serve", "--sim", "--port", "0", "--speed", "1"],
                              stderr=subprocess.PIPE, text=True)
    assert daemon.stderr is not None
    port = re.search(r"127\.0\.0\.1:(\d+)", daemon.stderr.readline()).group(1)  # type: ignore[union-attr]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([*VSCTL, "record", "--rig", f"127.0.0.1:{port}", "-o", str(tmp / "rt.mcap"),
                    "--duration", "10"], check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    daemon.send_signal(signal.SIGTERM)
    daemon.wait(10)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu / wall, wall


def blaster(frames: bytes, finished: bytes) -> int:
    listener = socket.create_server(("127.0.0.1", 0))

    def serve() -> None:
        conn, _ = listener.accept()
        framer = P.BlockingFramer(conn)
        framer.send(P.control({"type": "hello", "protocol": "vsctl-rig", "versions": [P.VERSION],
                               "auth": "none", "simulated": True, "nonce": "0" * 32}))
        while True:
            got = framer.recv()
            if got is None:
                continue
            msg = orjson.loads(got[1])
            reply: dict[str, object] = {"type": "reply", "id": msg.get("id"), "ok": True}
            if msg.get("cmd") == "configure":
                reply.update(trial_id="bench", ticks=30000, experiment_params={},
                             rig_config=msg["trial"]["rig_config"], publishes_state=True)
            framer.send(P.control(reply))
            if msg.get("cmd") == "start":
                conn.sendall(frames + finished)
                time.sleep(5)
                return

    threading.Thread(target=serve, daemon=True).start()
    return int(listener.getsockname()[1])


def max_rate(tmp: Path) -> tuple[float, float]:
    config = load_config()
    seq: dict[int, int] = {}
    chunks = []
    from tests.logio.per_message import trial_samples
    from tests.riglink.rigtools import sample_frame, stream_of

    for sample in trial_samples(trial_blocks(config)):
        stream = stream_of(sample)
        if stream == P.STREAM_TRUTH:
            continue
        n = seq.get(stream, 0)
        chunks.append(sample_frame(stream, n, sample))
        seq[stream] = n + 1
    finished = P.control({"type": "trial-finished", "trial_id": "bench", "reason": "complete",
                          "next_seq": {str(k): v for k, v in seq.items()}})
    port = blaster(b"".join(chunks), finished)
    start = time.perf_counter()
    result = Recorder(config, "visual-servo", 30.0, tmp / "max.mcap", rig=("127.0.0.1", port),
                      token=None, arm=True, confirm=None, force=True).run()
    wall = time.perf_counter() - start
    assert result.lost == 0, result.lost_by_stream
    return result.counts["/rig/encoder"] / wall, wall


def main() -> None:
    with_bytecode()  # the daemon and the recorder start as an install starts them
    with tempfile.TemporaryDirectory() as tmp:
        share, wall = cpu_share(Path(tmp))
        print(f"real-time recording of a 10 s trial ({wall:.1f} s): recorder CPU "
              f"{100 * share:.1f} % of one core (target < 10 %)")
        runs = sorted((max_rate(Path(tmp)) for _ in range(5)), reverse=True)
        rate, wall = runs[0]
        median = runs[len(runs) // 2][0]
        print(f"as fast as it can (best of 5, the machine is shared): 30 s trial recorded in "
              f"{wall:.2f} s = {rate:.0f} control ticks/s = {rate / 1000:.0f}x the rig's rate, "
              f"median {median / 1000:.0f}x (target >= 50x)")


if __name__ == "__main__":
    main()
