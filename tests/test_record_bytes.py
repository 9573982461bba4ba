"""The bytes ``vsctl record`` writes, pinned: a fake rig in a thread streams the frames of a
simulated trial (truth, state, events, encoder, torque, camera; some frames dropped, so the
recorder counts and logs the gaps) with the host clock stepping 1 µs a call; the file as
written while the trial ran (the clock remap left out) and the file after the remap."""

from __future__ import annotations

import hashlib
import itertools
import socket
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pytest

import vsctl.record
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.record import Recorder
from vsctl.riglink import protocol as P
from vsctl.sim.log_blocks import trial_blocks

OVERRIDES = ["trajectory.pd_init_s=0.5"]
DROP = {P.STREAM_ENCODER: {300, 301, 302, 1498, 1499}, P.STREAM_CAMERA: {7},
        P.STREAM_STATE: {900}}
# sha256 of the recorded file as main's recorder wrote it one message at a time, before its
# samples went to the writer in blocks (main at cf79852, whose configuration holds
# [experiments.bristle]; the same test with the same code before that gave the same bytes as
# the blocks did then): as written (no remap), and remapped
PINNED_WRITTEN = "6d10839e48ed829ea9f62a3595e304743fd322db2b8a136c22932e5729108950"
PINNED_REMAPPED = "e58b829f9ae4a0666d9c49b3fdeae95606f70e9ebb2e42ac6d5ebd85cac6fbf7"


def _frames() -> tuple[bytes, dict[int, int]]:
    """The rig's frames of a 1.5 s trial (the DROP ones left out) and its next sequences."""
    encoder = P.BlockEncoder()
    chunks = []
    for block in trial_blocks(load_config(overrides=OVERRIDES), 1.5):
        frames = encoder.encode(block)
        start = np.concatenate(([0], frames.end[:-1]))
        for stream, seq, a, b in zip(frames.stream.tolist(), frames.seq.tolist(),
                                     start.tolist(), frames.end.tolist(), strict=True):
            if seq not in DROP.get(stream, ()):
                chunks.append(frames.data[a:b])
    return b"".join(chunks), encoder.seq


def _fake_rig(frames: bytes, next_seq: dict[int, int]) -> int:
    """A loopback rig that answers every command and streams ``frames`` on start."""
    listener = socket.create_server(("127.0.0.1", 0))
    config = load_config(overrides=OVERRIDES)

    def serve() -> None:
        conn, _ = listener.accept()
        framer = P.BlockingFramer(conn)
        framer.send(P.control({"type": "hello", "protocol": "vsctl-rig",
                               "versions": [P.VERSION], "auth": "none", "simulated": True,
                               "nonce": "0" * 32}))
        while True:
            got = framer.recv()
            if got is None:
                continue
            msg = orjson.loads(got[1])
            reply: dict[str, Any] = {"type": "reply", "id": msg.get("id"), "ok": True}
            if msg.get("cmd") == "configure":
                reply.update(trial_id="pinned", ticks=1500, experiment_params={"k": 1},
                             rig_config=msg["trial"]["rig_config"], publishes_state=True,
                             truth={"plant": "pinned", "fs": config.rates.control_hz})
            framer.send(P.control(reply))
            if msg.get("cmd") == "start":
                conn.sendall(frames + P.control({
                    "type": "trial-finished", "trial_id": "pinned", "reason": "complete",
                    "next_seq": {str(k): v for k, v in next_seq.items()}}))
                time.sleep(2)
                conn.close()
                return

    threading.Thread(target=serve, daemon=True).start()
    return int(listener.getsockname()[1])


def _record(out: Path, monkeypatch: pytest.MonkeyPatch, remap: bool) -> Recorder:
    frames, next_seq = _frames()
    port = _fake_rig(frames, next_seq)
    clock = itertools.count(1_765_000_000_000_000_000, 1000)
    if not remap:
        monkeypatch.setattr(vsctl.record, "remap_rig_clock", lambda path: 0)
    monkeypatch.setattr(time, "time_ns", lambda: next(clock))
    recorder = Recorder(load_config(overrides=OVERRIDES), "visual-servo", 1.5, out,
                        rig=("127.0.0.1", port), token=None, arm=True, confirm=None,
                        rig_toml="[rig]\n")
    result = recorder.run()
    monkeypatch.undo()
    assert result.reason == "complete" and result.exit_code == 3
    assert result.lost_by_stream == {"encoder": 5, "camera": 1, "state": 1}
    return recorder


@pytest.mark.parametrize("remap", [False, True], ids=["as written", "remapped"])
def test_a_recorded_trial_keeps_its_bytes(remap: bool, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "rec.mcap"
    _record(out, monkeypatch, remap)
    log = read_log(out)
    assert log.complete and len(log.channel(S.TOPIC_ENCODER)) == 1495
    digest = hashlib.sha256(out.read_bytes()).hexdigest()
    assert digest == (PINNED_REMAPPED if remap else PINNED_WRITTEN)
