"""The linear reader on MCAP files written by the ``mcap`` library and then altered record by
record: each alteration is reported as damage, none passes silently — branches no other test
reached under branch coverage (docs/testing.md, "Branch coverage")."""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import pytest
from mcap.opcode import Opcode
from mcap.writer import Writer

from vsctl.errors import LogError
from vsctl.logio.reader import scan

HEAD = struct.Struct("<BQ")
MAGIC = b"\x89MCAP0\r\n"


def written(chunked: bool) -> bytes:
    """Three messages on one channel, as the mcap library writes them."""
    f = io.BytesIO()
    w = Writer(f, use_chunking=chunked)
    w.start()
    sid = w.register_schema("s", "jsonschema", b"{}")
    cid = w.register_channel("/x", "json", sid)
    for i in range(3):
        w.add_message(cid, log_time=i, data=b'{"t": 0.0}', publish_time=i, sequence=i)
    w.finish()
    return f.getvalue()


def where(data: bytes, opcode: int, nth: int = 0) -> tuple[int, int]:
    """(start, length of body) of the nth top-level record of this opcode."""
    pos, seen = 8, 0
    while pos + 9 <= len(data):
        op, length = HEAD.unpack_from(data, pos)
        if op == opcode:
            if seen == nth:
                return pos, length
            seen += 1
        pos += 9 + length
    raise AssertionError(f"no record 0x{opcode:02x} #{nth}")


def resealed(data: bytes) -> bytes:
    """The summary CRC of the footer recomputed (the data changed before or inside it)."""
    at, _ = where(data, Opcode.FOOTER)
    start = struct.unpack_from("<Q", data, at + 9)[0]
    crc = zlib.crc32(data[start:at + 9 + 16])
    return data[:at + 9 + 16] + struct.pack("<I", crc) + data[at + 9 + 20:]


def inserted(data: bytes, at: int, record: bytes) -> bytes:
    """``record`` inserted at byte ``at`` of the data section, the footer's offsets moved."""
    out = bytearray(data[:at] + record + data[at:])
    foot, _ = where(bytes(out), Opcode.FOOTER)
    start, offsets = struct.unpack_from("<QQ", out, foot + 9)
    struct.pack_into("<QQ", out, foot + 9, start + len(record), offsets + len(record))
    return resealed(bytes(out))


def record(opcode: int, body: bytes) -> bytes:
    return HEAD.pack(opcode, len(body)) + body


def problems(tmp_path: Path, data: bytes) -> list[str]:
    path = tmp_path / "altered.mcap"
    path.write_bytes(data)
    return scan(path).quality.problems


@pytest.mark.parametrize("chunked", [True, False], ids=["chunked", "unchunked"])
def test_the_unaltered_files_read_complete(tmp_path, chunked):
    path = tmp_path / "intact.mcap"
    path.write_bytes(written(chunked))
    raw = scan(path)
    assert raw.quality.complete and raw.quality.problems == []
    [ch] = raw.channels.values()
    assert ch.topic == "/x" and ch.sequence.tolist() == [0, 1, 2]


def test_a_file_whose_first_record_is_not_a_header_is_not_a_log(tmp_path):
    data = written(False)
    at, length = where(data, Opcode.HEADER)
    path = tmp_path / "headless.mcap"
    path.write_bytes(MAGIC + data[at + 9 + length:])
    with pytest.raises(LogError, match=r"headless\.mcap: not an MCAP file \(no header record\)"):
        scan(path)


def test_a_message_outside_chunks_on_an_undeclared_channel_is_reported(tmp_path):
    data = written(False)
    at, _ = where(data, Opcode.DATA_END)
    stray = record(Opcode.MESSAGE, struct.pack("<HIQQ", 9, 0, 5, 5) + b"{}")
    assert problems(tmp_path, inserted(data, at, stray)) == [
        f"a message on unknown channel 9 at byte {at}"]


def test_a_second_header_is_reported(tmp_path):
    data = written(False)
    at, length = where(data, Opcode.HEADER)
    assert problems(tmp_path, inserted(data, at + 9 + length, data[at:at + 9 + length])) == [
        f"a second header record at byte {at + 9 + length}"]


def test_an_attachment_too_short_to_hold_its_crc_is_reported(tmp_path):
    data = written(False)
    at, _ = where(data, Opcode.DATA_END)
    assert problems(tmp_path, inserted(data, at, record(Opcode.ATTACHMENT, b"ab"))) == [
        f"an unreadable attachment record at byte {at} (error)"]


def test_a_record_of_an_unknown_opcode_is_reported(tmp_path):
    data = written(False)
    at, _ = where(data, Opcode.DATA_END)
    assert problems(tmp_path, inserted(data, at, record(0x7F, b"xyz"))) == [
        f"a record of unknown opcode 0x7f at byte {at}"]


def test_a_chunk_after_the_data_section_is_reported(tmp_path):
    data = written(True)
    at, length = where(data, Opcode.CHUNK)
    chunk = data[at:at + 9 + length]
    foot, _ = where(data, Opcode.FOOTER)
    # the footer's summary start and CRC left as they were: the summary moves on, unchecked
    moved = bytearray(data[:foot] + chunk + data[foot:])
    struct.pack_into("<I", moved, foot + len(chunk) + 9 + 16, 0)
    got = problems(tmp_path, bytes(moved))
    assert got[0] == f"a chunk after the data section at byte {foot}"


def test_a_file_that_does_not_end_with_the_magic_after_its_footer_is_reported(tmp_path):
    data = written(False)
    assert problems(tmp_path, data[:-8] + b"\x00" * 8) == [
        "the file does not end with the MCAP magic after its footer"]


def test_a_summary_counting_other_chunks_than_it_indexes_is_reported(tmp_path):
    data = bytearray(written(True))
    at, _ = where(bytes(data), Opcode.STATISTICS)
    struct.pack_into("<I", data, at + 9 + 22, 2)  # chunk_count, after the message, schema,
    assert problems(tmp_path, resealed(bytes(data))) == [  # channel, attachment, metadata counts
        "the summary indexes 1 chunks but counts 2"]


def test_a_summary_channel_unlike_the_data_sections_is_reported(tmp_path):
    data = written(False)
    at, length = where(data, Opcode.CHANNEL, nth=1)  # the summary's copy
    body = data[at:at + 9 + length].replace(b"/x", b"/y")
    altered = resealed(data[:at] + body + data[at + 9 + length:])
    assert problems(tmp_path, altered) == [
        "channel 1 (/y) differs between the data section and the summary"]
