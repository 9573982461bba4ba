"""Damaged logs are noticed: every CRC checked, torn chunks skipped, decoding bugs not hidden."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard
from mcap.opcode import Opcode

from vsctl.errors import LogError
from vsctl.logio import scanner
from vsctl.logio.chunks import ChunkDamage, Part, read_chunk
from vsctl.logio.quality import DamageWatch
from vsctl.logio.reader import read_log, scan
from vsctl.logio.writer import write_trial
from vsctl.samples import TickBlock

from .test_roundtrip import META, _samples

HEAD = struct.Struct("<BQ")


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, length) of every top-level record of an MCAP file."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = HEAD.unpack_from(data, pos)
        out.append((op, pos, length))
        pos += 9 + length
        if op == Opcode.FOOTER:
            break
    return out


def messages(path: Path) -> dict[str, list[tuple[int, int, int, bytes]]]:
    return {ch.topic: list(zip(ch.sequence, ch.log_time, ch.publish_time, ch.data, strict=True))
            for ch in scan(path).channels.values()}


def damaged_copy(src: Path, dst: Path, at: int, xor: int = 0x01) -> Path:
    data = bytearray(src.read_bytes())
    data[at] ^= xor
    dst.write_bytes(bytes(data))
    return dst


def test_an_intact_log_reads_as_complete_with_every_chunk(short_log):
    q = scan(short_log).quality
    assert q.complete and q.footer and not q.crc_failures and not q.problems
    assert q.chunks_expected is not None and q.chunks_read == q.chunks_expected > 10


def test_a_chunk_whose_crc_is_wrong_is_skipped_and_reported(short_log, tmp_path):
    data = short_log.read_bytes()
    chunks = [(pos, n) for op, pos, n in records(data) if op == Opcode.CHUNK]
    pos = chunks[len(chunks) // 2][0]
    bad = damaged_copy(short_log, tmp_path / "crc.mcap", pos + 9 + 24)  # uncompressed_crc
    log = read_log(bad)
    assert not log.complete
    assert log.quality.chunks_read == len(chunks) - 1 == log.quality.chunks_expected - 1
    # the chunk, and (since the writer carries it) the data section's CRC over its bytes
    assert log.quality.crc_failures == [f"chunk at byte {pos} fails its CRC",
                                        "the data section fails its CRC"]
    assert "2 CRC failures" in (log.damage or "")
    # the chunk's messages are missing, the rest kept
    full, got = read_log(short_log), log
    assert 0 < len(got.channel("/rig/encoder")) < len(full.channel("/rig/encoder"))


def test_a_corrupted_summary_crc_is_damage(short_log, tmp_path):
    data = short_log.read_bytes()
    footer = next(pos for op, pos, _ in records(data) if op == Opcode.FOOTER)
    bad = damaged_copy(short_log, tmp_path / "summary.mcap", footer + 9 + 16)
    q = scan(bad).quality
    assert not q.complete
    assert q.crc_failures == ["the summary section fails its CRC"]


def test_a_corrupted_attachment_is_damage(tmp_path):
    path = tmp_path / "with-toml.mcap"
    write_trial(path, [TickBlock.of(_samples(50))], META, rig_toml="[rates]\ncontrol_hz = 1000.0\n")
    assert read_log(path).attachments["rig.toml"].startswith(b"[rates]")
    pos, n = next((pos, n) for op, pos, n in records(path.read_bytes())
              if op == Opcode.ATTACHMENT)
    bad = damaged_copy(path, tmp_path / "att.mcap", pos + 9 + n - 10)  # inside the TOML text
    q = scan(bad).quality
    assert q.crc_failures == [f"attachment at byte {pos} fails its CRC",
                              "the data section fails its CRC"]
    assert "rig.toml" not in scan(bad).attachments


def test_no_random_bit_flip_alters_a_message_silently(short_log, tmp_path):
    data = short_log.read_bytes()
    original = messages(short_log)
    rng = np.random.default_rng(17)
    chunk_bytes = [i for op, pos, n in records(data) if op == Opcode.CHUNK
                   for i in (pos + 9 + 40 + int(rng.integers(0, n - 40)),)]
    positions = [int(p) for p in rng.integers(8, len(data), 40)] + chunk_bytes[:40]
    altered_but_complete, noticed = [], 0
    for k, at in enumerate(positions):
        bad = damaged_copy(short_log, tmp_path / f"flip{k}.mcap", at, 1 << int(rng.integers(8)))
        try:
            raw = scan(bad)
        except LogError:
            noticed += 1  # refused in one line
            continue
        if not raw.quality.complete:
            noticed += 1
            continue
        got = {ch.topic: list(zip(ch.sequence, ch.log_time, ch.publish_time, ch.data,
                                  strict=True)) for ch in raw.channels.values()}
        if got != original:
            altered_but_complete.append(at)
    assert altered_but_complete == []
    assert noticed >= 40  # every flip inside chunk data at least


def test_a_truncated_log_says_how_much_it_recovered(short_log, tmp_path):
    data = short_log.read_bytes()
    cut = tmp_path / "half.mcap"
    cut.write_bytes(data[: len(data) // 2])
    q = scan(cut).quality
    assert not q.footer and not q.complete and q.chunks_read > 0
    assert q.chunks_expected is None
    warning = q.warning()
    assert warning.startswith(f"{cut} is damaged: read stopped at byte ")
    assert f"recovered {q.chunks_read} chunks" in warning
    assert f"{q.messages_read} messages" in warning


def test_damaged_reads_are_told_to_a_watch_once(short_log, tmp_path):
    data = short_log.read_bytes()
    cut = tmp_path / "half.mcap"
    cut.write_bytes(data[: len(data) // 2])
    seen = []
    with DamageWatch(seen.append).active() as watch:
        read_log(short_log)
        read_log(cut)
        read_log(cut)
    assert [q.path for q in watch.damaged] == [str(cut)] and len(seen) == 1
    read_log(cut)  # no longer watched
    assert len(seen) == 1


def _chunk(records_bytes: bytes) -> bytes:
    """A Chunk record body holding ``records_bytes``, with a correct CRC."""
    comp = zstandard.compress(records_bytes)
    return (struct.pack("<QQQI", 0, 0, len(records_bytes), zlib.crc32(records_bytes))
            + struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", len(comp)) + comp)


def _message(channel: int, data: bytes, length: int | None = None) -> bytes:
    n = 22 + len(data) if length is None else length
    return struct.pack("<BQHIQQ", Opcode.MESSAGE, n, channel, 0, 1, 1) + data


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("bad, what", [
    (_message(0, b'{"t":1}', length=22 + 7 + 5), "running past its end"),
    (_message(0, b"", length=10) + b"\0" * 10, "shorter than a message header"),
    (b"\x05\x01", "cut off"),
])
def test_a_chunk_record_with_a_wrong_length_is_damage_and_keeps_nothing(bad, what, compiled):
    parts: dict[int, list[Part]] = {0: []}
    body = _chunk(_message(0, b'{"t":0}') + bad)
    with pytest.raises(ChunkDamage, match=what) as err:
        read_chunk(body, None, parts, lambda s: None, lambda c: None, compiled)
    assert not err.value.crc
    assert parts[0] == []  # the good message before the bad one is not kept


@pytest.mark.parametrize("compiled", [False, True])
def test_a_well_framed_chunk_is_read_whole(compiled):
    parts: dict[int, list[Part]] = {0: []}
    body = _chunk(_message(0, b'{"t":0}') + _message(0, b'{"t":1}'))
    assert read_chunk(body, None, parts, lambda s: None, lambda c: None, compiled) == 2
    (part,) = parts[0]
    assert [part.payload(i) for i in range(len(part))] == [b'{"t":0}', b'{"t":1}']


def test_a_decoding_bug_is_a_bug_not_a_partial_read(short_log, monkeypatch):
    def broken(*args: object) -> int:
        raise TypeError("a bug in the decoder")

    monkeypatch.setattr(scanner, "read_chunk", broken)
    with pytest.raises(TypeError, match="a bug in the decoder"):
        scan(short_log)


def test_the_data_section_crc_is_checked_when_the_writer_wrote_one(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "with-data-crc.mcap"
    with open(path, "wb") as f:
        w = Writer(f, enable_data_crcs=True)
        w.start()
        w.add_metadata("vsctl.trial", {"format": "vsctl-log/1", "rig_config": '{"a": 1}'})
        sid = w.register_schema("s", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, log_time=1, data=b'{"t": 0.0}', publish_time=1)
        w.finish()
    assert scan(path).quality.complete
    data = path.read_bytes()
    at = data.index(b'{"a": 1}') + 6  # the 1 inside the metadata's JSON text: still valid JSON
    bad = damaged_copy(path, tmp_path / "meta-flip.mcap", at, 0x01)
    raw = scan(bad)
    assert raw.metadata["vsctl.trial"]["rig_config"] == '{"a": 0}'  # altered, yet readable
    assert raw.quality.crc_failures == ["the data section fails its CRC"]
