"""Random hostile input against ``vsctl-rigd`` (by default its AddressSanitizer + UBSan build):
frames of random length and kind, byte-flipped and type-swapped JSON requests (hello, configure,
resume, ...), truncated frames, while a trial runs; then, the trial over, mutated configures
(random types and values in the configuration table) for a third of that time. Prints how many
connections and frames were sent, whether the trial completed with every sample, and whether
the daemon exited cleanly with no sanitizer report (goal: yes, yes).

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


def requests(rng: random.Random, trial_id: str, secret: str, configure_only: bool) -> bytes:
    """A mutated request. During the trial every command is sent (a connection that does not
    own the trial cannot arm, start or stop it, and configure is refused while it runs);
    afterwards only configures, so that mutated configurations reach the firmware's parser."""
    spec = trial_spec(1.0, 2.0)
    msgs: list[dict[str, Any]] = [
        {"cmd": "configure", "trial": spec}, {"cmd": "arm"}, {"cmd": "start"},
        {"cmd": "stop"}, {"cmd": "status"}, {"cmd": "heartbeat"},
        {"cmd": "resume", "trial_id": trial_id, "secret": secret, "from": {"1": 5, "3": 0}},
        {"cmd": "hello", "version": 2}]
    msg = mutate(rng, rng.choice(msgs) if not configure_only else msgs[0])
    if configure_only and isinstance(msg, dict):
        msg["cmd"] = "configure"
    data = orjson.dumps(msg, option=orjson.OPT_NON_STR_KEYS)
    if rng.random() < 0.2:
        pos = rng.randrange(len(data))
        data = data[:pos] + bytes([rng.randrange(256)]) + data[pos + 1:]
    return data


def attack(port: int, rng: random.Random, stop: threading.Event, counts: dict[str, int],
           trial: dict[str, str], configure_only: threading.Event) -> None:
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
                                        requests(rng, trial["id"], trial["secret"],
                                                 configure_only.is_set()))
                    elif r < 0.8:
                        n = rng.choice([0, 1, 5, 65536, 65537, 1 << 20, 2**32 - 1])
                        frame = n.to_bytes(4, "big") + bytes([rng.randrange(256)])
                        frame += rng.randbytes(min(n, rng.randrange(64)))
                    else:
                        frame = rng.randbytes(rng.randrange(1, 200))
                    s.sendall(frame)
                    counts["frames"] += 1
                    with contextlib.suppress(OSError):
                        reply = s.recv(65536)
                        if b'"secret"' in reply and configure_only.is_set():
                            counts["accepted"] += 1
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
    stop, configure_only = threading.Event(), threading.Event()
    counts = {"connections": 0, "frames": 0, "accepted": 0}
    attackers = [threading.Thread(target=attack, args=(port, random.Random(args.seed + i), stop,
                                                      counts, trial, configure_only))
                 for i in range(4)]
    for t in attackers:
        t.start()
    try:
        finished = owner.read_until_finished(args.seconds + 60, heartbeat_s=0.25)
        during = dict(counts)
        configure_only.set()  # then mutated configurations, with no trial running
        time.sleep(args.seconds / 3)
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
    print(f"during the trial {during['connections']} hostile connections, {during['frames']} "
          f"frames in {args.seconds:g} s; trial {finished['reason']}, every encoder sample: "
          f"{every}, dropped {finished['dropped']}; then "
          f"{counts['frames'] - during['frames']} frames of mutated configures in "
          f"{args.seconds / 3:g} s ({counts['accepted']} accepted); daemon exit {code}, "
          f"sanitizer reports {reports}")
    if reports:
        print(log[-4000:])


if __name__ == "__main__":
    main()
