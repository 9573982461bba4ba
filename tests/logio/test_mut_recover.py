"""``vsctl recover``'s library function (:func:`vsctl.logio.recover.recover`) on small logs
written by the ``mcap`` package's own writer, whole and torn: what it salvages read back by
``mcap``'s reader, its counts, the last rig time computed here by hand, its exit code and its
refusals. Fast: no trial, no recorder. Written for the mutation run of the module
(docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from vsctl.errors import LogError, OutputExistsError
from vsctl.logio.recover import recover

T0 = 1_765_000_000_000_000_000
ENC, TORQUE, EVENTS = "/rig/encoder", "/rig/torque", "/rig/events"
STATE = "/controller/state"  # sorts before /rig/encoder


def log(path: Path, messages: list[tuple[str, int, int, bytes]], *, trial: bool = True,
        metadata: bool = True, chunk_size: int = 100,
        topics: tuple[str, ...] = (ENC, TORQUE, EVENTS)) -> bytes:
    """(topic, publish after T0, arrival after T0, data) written by mcap's Writer."""
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    w.start(profile="", library="rec")
    if metadata:
        w.add_metadata("vsctl.trial" if trial else "other",
                       {"format": "vsctl-log/1", "started_at": "2025-12-06T05:46:40Z"})
    sid = w.register_schema("s", "jsonschema", b"{}")
    ids = {t: w.register_channel(t, "json", sid) for t in topics}
    seq = dict.fromkeys(ids, 0)
    for topic, pub, arr, data in messages:
        w.add_message(ids[topic], log_time=T0 + arr, data=data, publish_time=T0 + pub,
                      sequence=seq[topic])
        seq[topic] += 1
    w.finish()
    path.write_bytes(buf.getvalue())
    return buf.getvalue()


# rig time of the first encoder sample 0.25 s (its publish time T0 + 2 ms); the last message of
# the trial a torque sample 0.5 s later than it: rig time 0.75 s; least latency 1 ms
TRIAL = [(ENC, 2_000_000, 4_000_000, b'{"tick":250,"t":0.25}'),
         (TORQUE, 2_000_000, 3_000_000, b'{"tick":250,"t":0.25}'),
         (ENC, 3_000_000, 5_000_000, b'{"tick":251,"t":0.251}'),
         (EVENTS, 100_000_000, 105_000_000, b'{"t":0.348}'),
         (ENC, 400_000_000, 409_000_000, b'{"tick":648,"t":0.648}'),
         (TORQUE, 502_000_000, 510_000_000, b'{"tick":750,"t":0.75}')]


def test_a_whole_log_is_copied_with_its_clock_mapped(tmp_path: Path):
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    log(src, TRIAL)
    r = recover(src, out)
    assert (r.output, r.complete, r.exit_code, r.damage) == (out, True, 0, None)
    assert r.messages == {ENC: 3, TORQUE: 2, EVENTS: 1}
    assert r.last_rig_time_s == pytest.approx(0.75, abs=1e-12)
    got = [(c.topic, m.log_time - T0, m.publish_time - T0, m.data) for _, c, m in
           make_reader(io.BytesIO(out.read_bytes()), validate_crcs=True).iter_messages(
               log_time_order=False)]
    # in log-time order, every publish time moved by the least latency (1 ms)
    assert got == [(t, a, p + 1_000_000, d) for t, p, a, d in
                   sorted(TRIAL, key=lambda m: m[2])]
    with pytest.raises(OutputExistsError, match="exists; pass --force"):  # needs force
        recover(src, out)
    before = out.read_bytes()
    assert recover(src, out, force=True).exit_code == 0
    assert out.read_bytes() == before


def test_a_torn_log_up_to_its_last_complete_chunk(tmp_path: Path):
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    data = log(src, TRIAL, chunk_size=10)  # a chunk per message
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None and len(summary.chunk_indexes) == len(TRIAL)
    fourth = summary.chunk_indexes[3]
    src.write_bytes(data[:fourth.chunk_start_offset + fourth.chunk_length // 2])
    r = recover(src, out)
    assert (r.complete, r.exit_code) == (False, 3)
    assert r.damage is not None
    kept = sum(r.messages.values())
    assert kept == 3 and r.messages == {ENC: 2, TORQUE: 1, EVENTS: 0}
    got = [(c.topic, m.data) for _, c, m in make_reader(io.BytesIO(out.read_bytes()),
                                                        validate_crcs=True).iter_messages()]
    assert got == [(t, d) for t, _, _, d in sorted(TRIAL[:kept], key=lambda m: m[2])]
    last = max(p for _, p, _, _ in TRIAL[:kept])
    assert r.last_rig_time_s == pytest.approx((last - 2_000_000) / 1e9 + 0.25, abs=1e-12)


def test_no_rig_time_without_encoder_samples(tmp_path: Path):
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    log(src, [m for m in TRIAL if m[0] != ENC])
    r = recover(src, out)
    assert (r.last_rig_time_s, r.messages, r.exit_code) == (None, {ENC: 0, TORQUE: 2,
                                                                 EVENTS: 1}, 0)


def test_refused_before_anything_is_written(tmp_path: Path):
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    log(src, TRIAL, trial=False)
    with pytest.raises(LogError, match=r"in\.mcap: not a vsctl-log/1 file \(no vsctl\.trial "
                       r"metadata\); nothing written to .*out\.mcap$"):
        recover(src, out)
    assert not out.exists()
    log(src, [], metadata=False)
    with pytest.raises(LogError, match=r"in\.mcap: nothing recoverable \(no complete chunk, "
                       r"no metadata\)$"):
        recover(src, out)
    log(src, TRIAL, metadata=False)  # messages but no trial record
    with pytest.raises(LogError, match="not a vsctl-log/1 file"):
        recover(src, out)
    assert not out.exists()


def test_the_rig_time_is_the_encoders_not_another_channels(tmp_path: Path):
    """A channel before the encoder (in the file and by name) whose first sample is at another
    rig time: the last rig time is still counted from the encoder's first sample."""
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    state = [(STATE, 1_000_000, 2_000_000, b'{"tick":249,"t":0.9}')]
    log(src, state + TRIAL, topics=(STATE, ENC, TORQUE, EVENTS))
    r = recover(src, out)
    assert r.last_rig_time_s == pytest.approx(0.75, abs=1e-12)
    log(src, state + [m for m in TRIAL if m[0] != ENC], topics=(STATE, ENC, TORQUE, EVENTS))
    assert recover(src, out, force=True).last_rig_time_s is None
