"""Writer → reader round trips, damaged files, foreign files."""

import math
from pathlib import Path

import pytest

from vsctl.errors import LogError
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.writer import TrialMetadata, write_trial
from vsctl.samples import EncoderSample, Event, PixelSample, TickBlock, TorqueSample

META = TrialMetadata("pd-hold", "rig", "test-rig", {"rates": {"control_hz": 1000.0}},
                     {"note": "round trip"}, started_at_ns=1_700_000_000_000_000_000)


def _samples(n: int):  # type: ignore[no-untyped-def]
    yield Event(0.0, "info", "trial-start", "start", {"n": n})
    for k in range(n):
        t = k / 1000
        yield EncoderSample(k, t, (k, -k), (k * 1e-3, math.pi / (k + 1)), (0.1 / 3, -1e-300))
        yield TorqueSample(k, t, (0.5, -0.25), (0.5, -0.3), (1000, -500))
        if k % 33 == 0:
            yield PixelSample(k // 33, t, k + 35, (320.0, 240.0), k % 66 == 0)


def test_round_trip_preserves_every_value(tmp_path: Path):
    path = tmp_path / "rt.mcap"
    counts = write_trial(path, [TickBlock.of(_samples(500))], META, rig_toml="[rig]\nid = 'x'\n")
    log = read_log(path)
    assert log.complete and log.damage is None
    assert {t: len(c) for t, c in log.channels.items() if len(c)} == {
        t: n for t, n in counts.items() if n}
    enc = log.channel(S.TOPIC_ENCODER)
    assert enc.messages[7] == {"tick": 7, "t": 0.007, "counts": [7, -7],
                               "q": [0.007, math.pi / 8], "qd": [0.1 / 3, -1e-300]}
    assert log.channel(S.TOPIC_CAMERA)["valid"].tolist()[:2] == [True, False]
    assert log.attachments["rig.toml"].decode() == "[rig]\nid = 'x'\n"
    assert log.experiment_params == {"note": "round trip"}
    assert log.metadata["started_at"] == "2023-11-14T22:13:20Z"
    assert log.t0_ns == META.started_at_ns


def test_truncated_log_reads_up_to_its_last_complete_chunk(tmp_path: Path):
    path = tmp_path / "full.mcap"
    write_trial(path, [TickBlock.of(_samples(3000))], META)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    log = read_log(cut)
    assert not log.complete
    n = len(log.channel(S.TOPIC_ENCODER))
    assert 0 < n < 3000
    # the flush interval is 100 ms of rig time: what was kept is a prefix, gap-free
    assert log.channel(S.TOPIC_ENCODER)["tick"].tolist() == list(range(n))


@pytest.mark.parametrize("content, message", [
    (b"", "empty file"),
    (b"hello world, not mcap at all", "not an MCAP file"),
])
def test_foreign_files_are_refused_in_one_line(tmp_path: Path, content: bytes, message: str):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(LogError, match=message):
        read_log(path)


def test_missing_file_is_refused(tmp_path: Path):
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "nope.mcap")


def test_an_mcap_that_is_not_vsctl_log_is_refused(tmp_path: Path):
    from mcap.writer import Writer

    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(LogError, match="not a vsctl-log/1 file"):
        read_log(path)
