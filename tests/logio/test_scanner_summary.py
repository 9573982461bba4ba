"""What the scanner (:mod:`vsctl.logio.scanner`) makes of a summary that lists channels and
schemas the data section never mentions. The ``mcap`` library writes a channel's and its
schema's records into the chunk of the channel's first message: a channel without messages is
in the summary only. That is a valid file, not a disagreement; a summary record the data section
does hold, and holds otherwise, still is one."""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Statistics
from mcap.writer import Writer

from tests.helpers import run
from vsctl.logio.quality import DamageWatch
from vsctl.logio.reader import read_log, scan

HEAD = struct.Struct("<BQ")


def written(n_messages: int, *, chunked: bool = True, offsets: bool = True,
            spare_schema: bool = False) -> bytes:
    """One channel /x with ``n_messages`` messages, as the mcap library writes it;
    ``spare_schema``: a second schema no channel uses."""
    f = io.BytesIO()
    w = Writer(f, use_chunking=chunked, use_summary_offsets=offsets)
    w.start()
    sid = w.register_schema("s", "jsonschema", b"{}")
    if spare_schema:
        w.register_schema("spare", "jsonschema", b'{"type": "object"}')
    cid = w.register_channel("/x", "json", sid)
    for i in range(n_messages):
        w.add_message(cid, log_time=i, data=b'{"t": 0.0}', publish_time=i, sequence=i)
    w.finish()
    return f.getvalue()


def opcodes(data: bytes) -> list[int]:
    pos, out = 8, []
    while pos + 9 <= len(data):
        op, length = HEAD.unpack_from(data, pos)
        out.append(op)
        pos += 9 + length
    return out


def where(data: bytes, opcode: int) -> tuple[int, int]:
    pos = 8
    while pos + 9 <= len(data):
        op, length = HEAD.unpack_from(data, pos)
        if op == opcode:
            return pos, length
        pos += 9 + length
    raise AssertionError(f"no record 0x{opcode:02x}")


def written_to(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


def test_a_channel_without_messages_is_in_the_summary_only():
    data = written(0)
    assert Opcode.CHANNEL not in opcodes(data[:where(data, Opcode.DATA_END)[0]])
    assert Opcode.CHANNEL in opcodes(data)  # the summary's copy
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None and list(summary.channels) == [1]


@pytest.mark.parametrize("n", [0, 3], ids=["no-messages", "messages"])
def test_a_valid_file_of_the_mcap_library_reads_complete(tmp_path, n):
    raw = scan(written_to(tmp_path, "x.mcap", written(n)))
    q = raw.quality
    assert q.problems == [] and q.crc_failures == [] and q.complete and q.damage() is None
    [ch] = raw.channels.values()  # the summary's channel, with the messages the file holds
    assert (ch.topic, ch.message_encoding, ch.schema_name, ch.schema_encoding,
            ch.schema_data) == ("/x", "json", "s", "jsonschema", b"{}")
    assert ch.sequence.tolist() == list(range(n))


def test_a_schema_no_channel_uses_is_no_disagreement(tmp_path):
    data = written(3, chunked=False, spare_schema=True)  # in the data section and the summary
    assert opcodes(data).count(Opcode.SCHEMA) == 4
    assert scan(written_to(tmp_path, "x.mcap", data)).quality.problems == []


def _counting(data: bytes, counts: dict[int, int]) -> bytes:
    """``data`` (written without summary offsets) with its statistics counting ``counts``
    messages per channel, the footer's summary CRC recomputed."""
    at, length = where(data, Opcode.STATISTICS)
    stats = Statistics.read(ReadDataStream(io.BytesIO(data[at + 9:at + 9 + length])))
    stats.channel_message_counts = dict(counts)
    stats.message_count = sum(counts.values())
    b = RecordBuilder()
    stats.write(b)
    out = data[:at] + b.end() + data[at + 9 + length:]
    foot, _ = where(out, Opcode.FOOTER)
    start, offsets = struct.unpack_from("<QQ", out, foot + 9)
    assert offsets == 0 and start < at
    crc = zlib.crc32(out[start:foot + 9 + 16])
    return out[:foot + 9 + 16] + struct.pack("<I", crc) + out[foot + 9 + 20:]


def test_a_channel_the_summary_counts_messages_on_that_the_data_section_lacks_is_damage(
        tmp_path):
    data = _counting(written(0, offsets=False), {1: 3})
    q = scan(written_to(tmp_path, "x.mcap", data)).quality
    assert q.problems == ["channel /x: read 0 messages, the summary counts 3"]
    assert not q.complete


def test_a_summary_schema_unlike_the_data_sections_of_its_id_is_reported(tmp_path):
    data = written(3, chunked=False, spare_schema=True)
    at = data.rindex(b'{"type": "object"}')  # the summary's copy of the spare schema
    foot, _ = where(data, Opcode.FOOTER)
    start = struct.unpack_from("<Q", data, foot + 9)[0]
    assert at > start
    bad = data[:at] + b'{"type": "thing!"}' + data[at + 18:]
    crc = zlib.crc32(bad[start:foot + 9 + 16])
    bad = bad[:foot + 9 + 16] + struct.pack("<I", crc) + bad[foot + 9 + 20:]
    assert scan(written_to(tmp_path, "x.mcap", bad)).quality.problems == [
        "schema 2 (spare) differs between the data section and the summary"]


def _vsctl_copy(src: Path, dst: Path, *, messages: bool) -> Path:
    """The vsctl-log/1 ``src`` rewritten by the mcap library: its metadata, attachments and
    every channel of its summary, with its messages or without any."""
    with open(src, "rb") as f_in, open(dst, "wb") as f_out:
        reader = make_reader(f_in)
        summary = reader.get_summary()
        assert summary is not None
        w = Writer(f_out)
        w.start(profile=reader.get_header().profile, library="mcap-test")
        for m in reader.iter_metadata():
            w.add_metadata(m.name, dict(m.metadata))
        for a in reader.iter_attachments():
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        sids = {k: w.register_schema(s.name, s.encoding, s.data)
                for k, s in summary.schemas.items()}
        cids = {k: w.register_channel(c.topic, c.message_encoding, sids[c.schema_id])
                for k, c in summary.channels.items()}
        if messages:
            for _, channel, m in reader.iter_messages(log_time_order=False):
                w.add_message(cids[channel.id], m.log_time, m.data, m.publish_time,
                              m.sequence)
        w.finish()
    return dst


@pytest.mark.parametrize("messages", [False, True], ids=["no-messages", "messages"])
def test_a_vsctl_log_of_the_mcap_library_is_complete_to_every_command(
        short_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], messages):
    log = _vsctl_copy(short_log, tmp_path / "copy.mcap", messages=messages)
    code, out, err = run(["info", str(log)], capsys)
    assert code == 0 and "damaged" not in err
    assert "  file        complete\n" in out
    code, out, err = run(["recover", str(log), "-o", str(tmp_path / "rec.mcap")], capsys)
    assert (code, err) == (0, "")
    assert out.startswith(f"{log} was complete; copied to ")
    with DamageWatch().active() as watch:
        trial = read_log(log)
    assert watch.damaged == [] and trial.quality.complete
    assert {t: len(c) for t, c in trial.channels.items()} == {
        t: len(c) if messages else 0 for t, c in read_log(short_log).channels.items()}


def test_a_summary_failing_its_crc_is_not_trusted_for_the_chunk_count(
        short_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    data = bytearray(short_log.read_bytes())
    chunks = opcodes(bytes(data)).count(Opcode.CHUNK)
    foot, _ = where(bytes(data), Opcode.FOOTER)
    data[foot + 9 + 16] ^= 1  # the footer's summary CRC, one bit off
    log = written_to(tmp_path, "summary.mcap", bytes(data))
    q = scan(log).quality
    assert (q.chunks_read, q.chunks_expected) == (chunks, None)
    code, out, err = run(["info", str(log)], capsys)
    assert code == 3
    assert err.startswith(f"vsctl: warning: {log} is damaged: 1 CRC failure (the summary "
                          f"section fails its CRC); recovered {chunks} chunks (total unknown), ")
    assert f"  read        {chunks} of ? chunks\n" in out
