"""The rig clock's remap (:mod:`vsctl.logio.clock`) on small logs written by the ``mcap``
package's own writer (arrival times that are not the rig's, channels sharing a schema, ties
in log time across channels), read back by ``mcap``'s readers and checked against the shift,
the order and the 100 ms chunks computed here by hand. Fast: no trial, no recorder. Written
for the mutation run of the module (docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from vsctl.errors import LogError
from vsctl.logio import clock
from vsctl.logio.clock import CHUNK_NS, clock_shift_ns, remap_rig_clock, write_remapped
from vsctl.logio.reader import scan

from .test_mut_mcap_sink import message_indexes
from .test_mut_writer import chunked

T0 = 1_765_000_000_000_000_000
STARTED = "2025-12-06T05:46:40Z"  # T0 (1 765 000 000 s after the epoch), by hand
TOPICS = ("/rig/encoder", "/rig/torque", "/rig/events")
# (channel index, publish time after T0, arrival after T0, sequence, data): the rig clock
# runs ahead, so most arrive 3–9 ms after they were sampled; the least latency is 2.5 ms
MESSAGES = [
    (0, 0, 3_000_000, 0, b'{"tick":0}'), (1, 0, 3_000_000, 0, b'{"tick":0,"x":1}'),
    (2, 500_000, 3_000_000, 0, b'{"t":0.0005}'),  # the same arrival on three channels
    (0, 1_000_000, 9_000_000, 1, b'{"tick":1}'), (1, 1_000_000, 4_000_000, 1, b'{"tick":1}'),
    (0, 2_000_000, 4_500_000, 2, b'{"tick":2}'),  # the least latency: 2.5 ms
    (0, 50_000_000, 103_000_000, 3, b'{"tick":50}'),  # exactly 100 ms after the first chunk's
    (1, 50_000_000, 102_999_999, 2, b'{"tick":50}'),  # one ns before it
    (2, 60_000_000, 150_000_000, 5, b'{"t":0.06}'),
    (0, 200_000_000, 203_000_000, 4, b'{"tick":200}'),
    (1, 201_000_000, 204_000_001, 3, b'{"tick":201}'),
]


def mcap_log(path: Path, messages: list[tuple[int, int, int, int, bytes]] = MESSAGES, *,
             trial: dict[str, str] | None = None, chunk_size: int = 80) -> None:
    """A log as another writer wrote it: small chunks, in arrival order per chunk."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start(profile="prof", library="rec 2")
        w.add_metadata("vsctl.trial", trial if trial is not None else
                       {"format": "vsctl-log/1", "started_at": STARTED, "rig_id": "r"})
        w.add_metadata("vsctl.other", {"started_at": STARTED})
        w.add_attachment(5, 6, "rig.toml", "text/plain", b"a = 1\n")
        w.add_attachment(5, 6, "notes.bin", "text/plain", b"\x00\x01")
        shared = w.register_schema("vsctl.Tick", "jsonschema", b'{"type":"object"}')
        other = w.register_schema("vsctl.Event", "jsonschema", b"{}")
        ids = [w.register_channel(TOPICS[0], "json", shared),
               w.register_channel(TOPICS[1], "json", shared),
               w.register_channel(TOPICS[2], "json", other)]
        for ch, pub, arr, seq, data in sorted(messages, key=lambda m: m[2]):
            w.add_message(ids[ch], log_time=T0 + arr, data=data, publish_time=T0 + pub,
                          sequence=seq)
        w.finish()


def read(data: bytes) -> list[tuple[str, int, int, int, bytes]]:
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    return [(c.topic, m.log_time, m.publish_time, m.sequence, m.data)
            for _, c, m in reader.iter_messages(log_time_order=False)]


def test_the_shift_is_the_least_arrival_minus_publish(tmp_path: Path):
    path = tmp_path / "a.mcap"
    mcap_log(path)
    assert clock_shift_ns(scan(path)) == 2_500_000 == min(a - p for _, p, a, _, _ in MESSAGES)
    early = [*MESSAGES, (1, 300_000_000, 299_000_000, 9, b"{}")]  # arrived 1 ms "before"
    mcap_log(path, early)
    assert clock_shift_ns(scan(path)) == -1_000_000
    mcap_log(path, [m for m in MESSAGES if m[0] == 0])  # two channels without messages
    assert clock_shift_ns(scan(path)) == 2_500_000
    mcap_log(path, [])
    assert clock_shift_ns(scan(path)) == 0


def test_the_remapped_log_in_log_time_order_in_100_ms_chunks(tmp_path: Path):
    path = tmp_path / "a.mcap"
    mcap_log(path)
    raw = scan(path)
    buf = io.BytesIO()
    write_remapped(raw, buf, 2_500_000)
    data = buf.getvalue()
    # by log time, then channel, then the channel's own order; publish times moved
    order = sorted(range(len(MESSAGES)), key=lambda i: (MESSAGES[i][2], MESSAGES[i][0], i))
    want = [(TOPICS[MESSAGES[i][0]], T0 + MESSAGES[i][2], T0 + MESSAGES[i][1] + 2_500_000,
             MESSAGES[i][3], MESSAGES[i][4]) for i in order]
    assert read(data) == want
    # a chunk: from its first message, everything logged less than 100 ms after it
    sizes, first = [], None
    for _, log, _, _, _ in want:
        if first is None or log >= first + CHUNK_NS:
            sizes.append(0)
            first = log
        sizes[-1] += 1
    assert sizes == [7, 2, 2]  # both later chunks opened by a message exactly 100 ms on
    assert [len(c) for c in chunked(data)] == sizes
    # the message indexes (which mcap's readers do not use) point at each chunk's messages
    assert [[(c, log - T0) for c, log, _ in chunk] for chunk in message_indexes(data)] == [
        [(MESSAGES[i][0], MESSAGES[i][2]) for i in order[a:a + n]]
        for a, n in zip([0, 7, 9], sizes, strict=True)]
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    header = reader.get_header()
    assert (header.profile, header.library) == ("prof", "rec 2")
    meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta == {"vsctl.trial": {"format": "vsctl-log/1",
                                    "started_at": "2025-12-06T05:46:40.002500Z", "rig_id": "r"},
                    "vsctl.other": {"started_at": STARTED}}  # only the trial's start moves
    att = [(a.name, a.media_type, a.data, a.create_time, a.log_time)
           for a in reader.iter_attachments()]
    assert att == [("rig.toml", "application/toml", b"a = 1\n", 0, 0),
                   ("notes.bin", "application/octet-stream", b"\x00\x01", 0, 0)]
    summary = reader.get_summary()
    assert summary is not None
    # the two channels of one schema keep sharing it
    assert [(s.id, s.name, s.encoding, s.data) for s in summary.schemas.values()] == [
        (1, "vsctl.Tick", "jsonschema", b'{"type":"object"}'), (2, "vsctl.Event", "jsonschema",
                                                                 b"{}")]
    assert [(c.id, c.topic, c.message_encoding, c.schema_id) for c in
            summary.channels.values()] == [(0, TOPICS[0], "json", 1), (1, TOPICS[1], "json", 1),
                                           (2, TOPICS[2], "json", 2)]


def test_a_negative_shift_and_the_trials_start_moved_back(tmp_path: Path):
    path = tmp_path / "a.mcap"
    mcap_log(path, trial={"started_at": "2025-12-06T05:46:40.25Z"})
    buf = io.BytesIO()
    write_remapped(scan(path), buf, -250_001_000)
    reader = make_reader(io.BytesIO(buf.getvalue()))
    (trial, _) = [m.metadata for m in reader.iter_metadata()]
    assert trial == {"started_at": "2025-12-06T05:46:39.999999Z"}
    assert [m[2] for m in read(buf.getvalue())][:2] == [T0 - 250_001_000, T0 - 250_001_000]


@pytest.mark.parametrize("trial", [{"started_at": "yesterday"}, {"rig_id": "r"}])
def test_a_start_that_is_not_a_time_or_none_is_kept(tmp_path: Path, trial: dict[str, str]):
    path = tmp_path / "a.mcap"
    mcap_log(path, trial=trial)
    buf = io.BytesIO()
    write_remapped(scan(path), buf, 7)
    (got, _) = [m.metadata for m in make_reader(io.BytesIO(buf.getvalue())).iter_metadata()]
    assert got == trial


def test_no_shift_keeps_the_start_as_written(tmp_path: Path):
    path = tmp_path / "a.mcap"
    mcap_log(path, trial={"started_at": "2025-12-06T05:46:40.000Z"})  # not as vsctl writes it
    buf = io.BytesIO()
    write_remapped(scan(path), buf, 0)
    (got, _) = [m.metadata for m in make_reader(io.BytesIO(buf.getvalue())).iter_metadata()]
    assert got == {"started_at": "2025-12-06T05:46:40.000Z"}
    assert [m[2] - T0 for m in read(buf.getvalue())] == [
        MESSAGES[i][1] for i in sorted(range(len(MESSAGES)),
                                       key=lambda i: (MESSAGES[i][2], MESSAGES[i][0], i))]


def test_remap_in_place_and_a_damaged_log_left_as_it_is(tmp_path: Path):
    path = tmp_path / "a.mcap"
    mcap_log(path)
    assert remap_rig_clock(path) == 2_500_000
    assert [p.name for p in tmp_path.iterdir()] == ["a.mcap"]
    got = read(path.read_bytes())
    assert min(log - pub for _, log, pub, _, _ in got) == 0
    assert [log - T0 for _, log, _, _, _ in got] == sorted(a for _, _, a, _, _ in MESSAGES)
    assert remap_rig_clock(path) == 0  # mapped already
    mcap_log(path)
    torn = path.read_bytes()[:-40]
    path.write_bytes(torn)
    assert remap_rig_clock(path) == 0
    assert path.read_bytes() == torn


def test_a_remap_that_cannot_write_keeps_the_log(tmp_path: Path, monkeypatch):
    path = tmp_path / "a.mcap"
    mcap_log(path)
    before = path.read_bytes()

    def full(*args: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(clock, "write_remapped", full)
    with pytest.raises(LogError, match=r"a\.mcap: the recorded log is complete but could not "
                       r"be rewritten with its rig clock mapped \(No space left on device\); "
                       r"`vsctl recover .*a\.mcap` does it"):
        remap_rig_clock(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.mcap"]


def test_a_log_of_raw_rig_time_mapped_onto_the_epoch(tmp_path: Path):
    """Publish times in rig time from 0 (a recorder that did not map them): the shift is
    then the epoch time of the start, 1.765e18 ns, and the trial's start moves by all of it."""
    path = tmp_path / "a.mcap"
    mcap_log(path, trial={"started_at": "1970-01-01T00:00:00Z"})
    shift = T0 + 2_500_000  # as if every publish time had been logged T0 earlier
    buf = io.BytesIO()
    write_remapped(scan(path), buf, shift)
    (got, _) = [m.metadata for m in make_reader(io.BytesIO(buf.getvalue())).iter_metadata()]
    assert got == {"started_at": "2025-12-06T05:46:40.002500Z"}
