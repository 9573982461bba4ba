"""``vsctl record`` when samples go missing in transit: counted, reported, exit status 3.

Every other rig-link test loses nothing (a cut connection resumes and the rig re-sends), so the
recorder's gap count was never exercised. A proxy between the recorder and the simulated daemon
drops chosen sample frames of the rig's stream: some in the middle of the encoder and camera
streams (the recorder sees the sequence jump) and the last two encoder samples (only the rig's
``trial-finished`` says they existed).
"""

from __future__ import annotations

import struct
import subprocess
from pathlib import Path

import numpy as np

from tests.riglink.rigtools import CuttingProxy, daemon, record_cmd
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.riglink import protocol as P

HEAD = struct.Struct(">IB")  # frame: length (kind + payload), kind
SAMPLE = struct.Struct("<BI")  # a sample's payload starts with stream, sequence


class FrameDropper:
    """A proxy's hook on the rig's stream (one connection): passes its frames on except the
    samples in ``drop`` ({stream: sequences}), which it keeps in ``dropped``."""

    def __init__(self, drop: dict[int, set[int]]) -> None:
        self.drop = drop
        self.dropped: dict[int, list[int]] = {s: [] for s in drop}
        self.buf = b""

    def __call__(self, data: bytes) -> bytes:
        self.buf += data
        out = bytearray()
        while len(self.buf) >= HEAD.size:
            length, kind = HEAD.unpack_from(self.buf)
            end = 4 + length
            if len(self.buf) < end:
                break
            whole, self.buf = self.buf[:end], self.buf[end:]
            if kind in (P.KIND_BINARY, P.KIND_JSON):
                stream, seq = SAMPLE.unpack_from(whole, HEAD.size)
                if seq in self.drop.get(stream, ()):
                    self.dropped[stream].append(seq)
                    continue
            out += whole
        return bytes(out)


def test_samples_missing_mid_stream_and_at_the_end_are_counted_and_exit_3(tmp_path: Path):
    out = tmp_path / "lossy.mcap"
    middle = set(range(700, 705))
    tail = {2498, 2499}
    with daemon("--speed", "max") as rig:
        dropper = FrameDropper({P.STREAM_ENCODER: middle | tail, P.STREAM_CAMERA: {20}})
        proxy = CuttingProxy(rig.port, from_rig=dropper)
        try:
            done = subprocess.run(record_cmd(proxy.port, out, "--duration", "2.5"),
                                  capture_output=True, text=True, timeout=120)
        finally:
            proxy.close()
    assert sorted(dropper.dropped[P.STREAM_ENCODER]) == sorted(middle | tail)
    assert dropper.dropped[P.STREAM_CAMERA] == [20]
    assert done.returncode == 3, done.stderr
    assert "no samples lost" not in done.stdout
    assert "8 samples LOST (encoder 7, camera 1)" in done.stdout, done.stdout
    log = read_log(out)
    assert log.complete
    enc = log.channel(S.TOPIC_ENCODER)
    expected = np.setdiff1d(np.arange(2500), sorted(middle | tail))
    np.testing.assert_array_equal(enc.sequence, expected)
    np.testing.assert_array_equal(enc["tick"], expected)
    cam = log.channel(S.TOPIC_CAMERA)
    np.testing.assert_array_equal(cam.sequence, np.setdiff1d(np.arange(75), [20]))
    for topic in (S.TOPIC_TORQUE, S.TOPIC_STATE):  # nothing else is missing or counted
        np.testing.assert_array_equal(log.channel(topic).sequence, np.arange(2500))
    lost = [e for e in log.events() if e.get("code") == "samples-lost"]
    texts = sorted(e["text"] for e in lost)
    assert texts == ["1 camera samples lost (sequence 20–20)",
                     "2 encoder samples lost at the end",
                     "5 encoder samples lost (sequence 700–704)"], texts
