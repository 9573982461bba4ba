"""The bytes of an open-loop replay's output, pinned: the shipped firmware_logs/ replayed with
their own configuration (the log named by its file name, as ``vsctl replay NAME -o OUT`` run in
firmware_logs/ names it).

Every channel's messages (JSON, log and publish time, sequence) are those the replay wrote
message by message, sorted by their time stamps, before it became a source of blocks; the
file's order across channels is now the rig's — each camera frame and event before the encoder
sample of the tick it reached the controller at, as the simulated rig wrote the log — so the
file as a whole (its chunks) is new, and pinned as such."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from mcap.reader import make_reader

from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.replay import open_loop, replay_config

LOGS = Path(__file__).resolve().parents[1] / "firmware_logs"

# sha256 of each channel's messages (log time, publish time, sequence, length, JSON; in
# order) as the replay wrote them one by one, and of the file as written from blocks (its
# rig_config metadata with [experiments.bristle], the configuration's since main at cf79852;
# re-pinned when the event schema's `level` got its description: the channels' digests
# above did not change)
CHANNELS = {
    "sim-circle-sosm-friction.mcap": {
        S.TOPIC_STATE: "ea1ddb3a3d9e6e183bf6054ebeae48411bc80bdbc44029e73ad8b6012142e47e",
        S.TOPIC_CAMERA: "06aa6e7746b614ad79e2f9b3f826467cee430d7d8e3cdc7149c8404da9eced32",
        S.TOPIC_ENCODER: "bcdac4218e7e5e285df164befda90ccbf083539017951c56e366f7174203ddb2",
        S.TOPIC_EVENTS: "9fc11ba2888faf3b662f243b846467ed90f8ade9efec92db9bcb07d9f8759c36",
        S.TOPIC_TORQUE: "667bbb99a1f65f9c2a52b9161390cfe6f600a5751ad37beeb51a35b993c3c009"},
    "sim-circle-sosm.mcap": {
        S.TOPIC_STATE: "589bab855f07215f270add7d9041790346cb6cc79683572434caf61a8704c7fe",
        S.TOPIC_CAMERA: "e9207316160c6e073f259fbafe708cf256d4d3904c751a07b4d8a30e7b62c10b",
        S.TOPIC_ENCODER: "f306569dc7dd2cbf60c711e711775eb043683b2e4c541b4ec0710df2d346083a",
        S.TOPIC_EVENTS: "cf36c3c7a901b4fd2c98c1b12aaaedf901db2397ff3103930b7e8f337cd0ddb6",
        S.TOPIC_TORQUE: "bcf1aff43fe07fbefcf4bbec9144e038f88259855b8a0dc1aa11812c0fc71497"},
}
FILES = {
    "sim-circle-sosm-friction.mcap":
        "f0bf4c6a8c2977d98eb920f03432c194ea774d89a0b15d96b69238f9454cdad1",
    "sim-circle-sosm.mcap": "839edeaeebff02e5050718a0f9ed7a3842435489252dd2e8b8c3190fa33d4727",
}


def _messages(path: Path) -> list[tuple[str, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time.to_bytes(8, "little") + m.publish_time.to_bytes(8, "little")
                 + m.sequence.to_bytes(4, "little") + len(m.data).to_bytes(4, "little")
                 + m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]


@pytest.mark.parametrize("name", list(FILES))
def test_an_open_loop_replays_file_keeps_its_messages_in_the_rigs_order(
        name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(LOGS)
    log = read_log(Path(name))
    out = tmp_path / "replayed.mcap"
    open_loop(log, replay_config(log), output=out)
    replayed = _messages(out)
    digests: dict[str, hashlib._Hash] = {}
    for topic, record in replayed:
        digests.setdefault(topic, hashlib.sha256()).update(record)
    assert {t: d.hexdigest() for t, d in digests.items()} == CHANNELS[name]
    # the order of the log's own messages, its truth left out (the replayed torque and state
    # are where the log's were)
    original = [t for t, _ in _messages(LOGS / name) if t != S.TOPIC_TRUTH]
    assert [t for t, _ in replayed] == original
    assert hashlib.sha256(out.read_bytes()).hexdigest() == FILES[name]
