"""What only the C daemon has: its refusal to serve beyond loopback without a token, and a
resume buffer sized by --buffer-s. The protocol both daemons speak is checked once, against
both, in tests/riglink/test_conformance.py."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

from tests.rigd.conftest import rigd
from tests.riglink.rigtools import RawClient
from vsctl.riglink import protocol as P


def test_without_a_token_the_daemon_serves_loopback_only(rigd_binary: Path):
    done = subprocess.run([str(rigd_binary), "--sim-hal", "--host", "0.0.0.0", "--port", "0"],
                          capture_output=True, text=True, timeout=10)
    assert done.returncode == 2
    assert "non-loopback address needs a token" in done.stderr


def test_a_client_too_slow_for_the_buffer_loses_the_oldest_samples_counted_never_a_tick(
        rigd_binary: Path):
    """With a 0.3 s resume buffer and a client that reads nothing for 3.5 s, the 3 s trial
    still ends on time and complete; the client gets the newest samples and the count of the
    rest (what it could not hold: 1 MiB in the daemon's send buffer, the kernel's 256 KiB)."""
    with rigd(rigd_binary, "--buffer-s", "0.3") as small:
        client = RawClient(small.port, rcvbuf=4096)
        watcher = RawClient(small.port)
        try:
            client.start_trial(duration_s=3.0, watchdog_s=2.0)
            started = time.monotonic()
            ended_after = None
            for _ in range(14):  # the client heartbeats but reads nothing; another watches
                client.send({"cmd": "heartbeat"})
                time.sleep(0.25)
                if ended_after is None and watcher.request({"cmd": "status"})["state"] \
                        == "finished":
                    ended_after = time.monotonic() - started
            after = watcher.request({"cmd": "status"})
            finished = client.read_until_finished(30, heartbeat_s=0.25)
        finally:
            client.close()
            watcher.close()
    assert after["state"] == "finished" and after["reason"] == "complete"
    assert ended_after is not None and ended_after < 3.0 + 1.5  # on time, not held up
    assert finished["reason"] == "complete" and finished["next_seq"]["1"] == 3000
    encoder = client.seqs[P.STREAM_ENCODER]
    assert encoder[-1] == 2999 and len(encoder) < 3000  # the newest arrived, the oldest lost
    assert encoder == sorted(set(encoder))
    received = sum(len(v) for v in client.seqs.values())
    produced = sum(finished["next_seq"].values())
    assert finished["dropped"] == produced - received > 0


def test_a_token_file_that_is_a_fifo_is_refused_not_waited_on(rigd_binary: Path,
                                                              tmp_path: Path):
    fifo = tmp_path / "token"
    os.mkfifo(fifo)
    done = subprocess.run([str(rigd_binary), "--sim-hal", "--port", "0", "--token-file",
                           str(fifo)], capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert done.stderr == (f"vsctl-rigd: error: --token-file {fifo}: not a regular file (a "
                           "named pipe (FIFO))\n")
