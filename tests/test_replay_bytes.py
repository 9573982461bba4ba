"""The bytes of an open-loop replay's output, pinned: the shipped firmware_logs/ replayed with
their own configuration (the log named by its file name, as ``vsctl replay NAME -o OUT`` run in
firmware_logs/ names it)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from vsctl.logio import read_log
from vsctl.replay import open_loop, replay_config

LOGS = Path(__file__).resolve().parents[1] / "firmware_logs"

# sha256 of the replayed trial as written before the replay became a source of blocks (one
# message at a time)
PINNED = {
    "sim-circle-sosm-friction.mcap":
        "31e158980b46fba15fe77563aef00403e6c4117eb7d3602ab5f85c4d94625f13",
    "sim-circle-sosm.mcap": "89ad6de3240d4fa83b9076b0ebcfb79a155f4437182a9aa7c6296300fcdfd5a0"}


@pytest.mark.parametrize("name", list(PINNED))
def test_an_open_loop_replays_file_keeps_its_bytes(name: str, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(LOGS)
    log = read_log(Path(name))
    out = tmp_path / "replayed.mcap"
    open_loop(log, replay_config(log), output=out)
    assert hashlib.sha256(out.read_bytes()).hexdigest() == PINNED[name]
