"""Random hostile input against ``vsctl-rigd`` (by default its AddressSanitizer + UBSan build):
frames of random length and kind, byte-flipped and type-swapped JSON requests (hello, configure,
resume, ...), truncated frames, all while a trial runs. Prints how many connections and frames
were sent, whether the trial completed with every sample, and whether the daemon exited cleanly
with no sanitizer report (goal: yes, yes).

Usage: python benchmarks/rigd_fuzz.py [--seconds 20] [--seed 0] [--binary PATH]
(default PATH: rigd/build/asan/vsctl-rigd, `make -C rigd asan`)
"""

from __future__ import annotations

import argparse
import contextlib
import random
import re
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import orjson

from tests.riglink.rigtools import RawClient, trial_spec
from vsctl.riglink import protocol as P

ROOT = Path(__file__).resolve().parents[1]


def mutate(rng: random.Random, value: Any, depth: int = 0) -> Any:
    """The value with some leaves replaced by values of other types."""
    choices: list[Any] = [None, True, -1, 0, 2**63, 1e308, -0.0, "", "x" * 300, [], {}, [1, "a"],
                          {"1": -5}]
    if isinstance(value, dict):
        return {k: (mutate(rng, v, depth + 1) if rng.random() < 0.3 else v)
                for k, v in value.items() if rng.random() > 0.05}
    if isinstance(value, list) and value and depth < 6:
        return [mutate(rng, v, depth + 1) if rng.random() < 0.3 else v for v in value]
    return rng.choice(choices) if rng.random() < 0.7 else value


def requests(rng: random.Random, trial_id: str, secret: str) -> bytes:
    spec = trial_spec(1.0, 2.0)
    msgs: list[dict[str, Any]] = [
        {"cmd": "configure", "trial": spec}, {"cmd": "arm"}, {"cmd": "start"},
        {"cmd": "stop"}, {"cmd": "status"}, {"cmd": "heartbeat"},
        {"cmd": "resume", "trial_id": trial_id, "secret": secret, "from": {"1": 5, "3": 0}},
        {"cmd": "hello", "version": 2}]
    msg = mutate(rng, rng.choice(msgs))
    if isinstance(msg, dict) and msg.get("cmd") in ("stop", "configure", "arm", "start"):
        msg["cmd"] = "status"  # never end the running trial ourselves: that is the owner's
    data = orjson.dumps(msg, option=orjson.OPT_NON_STR_KEYS)
    if rng.random() < 0.2:
        pos = rng.randrange(len(data))
        data = data[:pos] + bytes([rng.randrange(256)]) + data[pos + 1:]
    return data


def attack(port: int, rng: random.Random, stop: threading.Event, counts: dict[str, int],
           trial: dict[str, str]) -> None:
    while not stop.is_set():
        counts["connections"] += 1
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=2) as s:
                s.settimeout(0.2)
                handshake = rng.random() < 0.7
                if handshake:
                    s.sendall(P.control({"cmd": "hello", "id": 1, "version": 2}))
                for _ in range(rng.randrange(1, 20)):
                    r = rng.random()
                    if r < 0.6:
                        frame = P.frame(P.KIND_CONTROL,
                                        requests(rng, trial["id"], trial["secret"]))
                    elif r < 0.8:
                        n = rng.choice([0, 1, 5, 65536, 65537, 1 << 20, 2**32 - 1])
                        frame = n.to_bytes(4, "big") + bytes([rng.randrange(256)])
                        frame += rng.randbytes(min(n, rng.randrange(64)))
                    else:
                        frame = rng.randbytes(rng.randrange(1, 200))
                    s.sendall(frame)
                    counts["frames"] += 1
                    with contextlib.suppress(OSError):
                        s.recv(65536)
        except OSError:
            pass


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--binary", default=str(ROOT / "rigd" / "build" / "asan" / "vsctl-rigd"))
    args = ap.parse_args()
    proc = subprocess.Popen([args.binary, "--sim-hal", "--port", "0", "--max-connections",
                             "16"], stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    match = re.search(r"127\.0\.0\.1:(\d+)", proc.stderr.readline())
    assert match is not None
    port = int(match.group(1))
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stderr or []), daemon=True).start()
    owner = RawClient(port)
    conf = owner.start_trial(duration_s=args.seconds, watchdog_s=5.0)
    trial = {"id": conf["trial_id"], "secret": conf["secret"][:16] + "0" * 16}
    stop = threading.Event()
    counts = {"connections": 0, "frames": 0}
    attackers = [threading.Thread(target=attack, args=(port, random.Random(args.seed + i), stop,
                                                      counts, trial)) for i in range(4)]
    for t in attackers:
        t.start()
    try:
        finished = owner.read_until_finished(args.seconds + 60, heartbeat_s=0.25)
    finally:
        stop.set()
        for t in attackers:
            t.join(10)
        owner.close()
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(30)
        time.sleep(0.5)
    log = "".join(lines)
    reports = sum(log.count(r) for r in ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer",
                                         "runtime error:"))
    ticks = round(args.seconds * 1000)
    every = owner.seqs.get(P.STREAM_ENCODER) == list(range(ticks))
    print(f"{counts['connections']} hostile connections, {counts['frames']} frames in "
          f"{args.seconds:g} s; trial {finished['reason']}, every encoder sample: {every}, "
          f"dropped {finished['dropped']}; daemon exit {code}, sanitizer reports {reports}")
    if reports:
        print(log[-4000:])


if __name__ == "__main__":
    main()
