"""A selective read (``--topics``, ``--from/--to``) of a log whose summary cannot be trusted
reads the whole file linearly and cuts it to the selection, with the same messages as through
an intact summary's chunk index — branches of logio/index.py no other test reached under branch
coverage (docs/testing.md, "Branch coverage")."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from mcap.opcode import Opcode

from vsctl.logio.reader import scan
from vsctl.logio.select import Selection, parse_time

from .test_cov_scanner import resealed, where

SELECT = Selection(("/rig/encoder", "/rig/torque"), parse_time("--from", "1.0"),
                   parse_time("--to", "2.0"))


def _footer(data: bytes) -> int:
    return where(data, Opcode.FOOTER)[0]


def _crc_zero(data: bytes) -> bytes:
    out = bytearray(data)
    struct.pack_into("<I", out, _footer(data) + 9 + 16, 0)  # "not computed": not trusted
    return bytes(out)


def _no_summary_start(data: bytes) -> bytes:
    out = bytearray(data)
    struct.pack_into("<Q", out, _footer(data) + 9, 0)
    return bytes(out)


def _wrong_chunk_count(data: bytes) -> bytes:
    out = bytearray(data)
    at, _ = where(data, Opcode.STATISTICS)
    (count,) = struct.unpack_from("<I", out, at + 9 + 22)
    struct.pack_into("<I", out, at + 9 + 22, count + 1)
    return resealed(bytes(out))


def _footer_cut(data: bytes) -> bytes:
    return data[:-8 - 29] + data[-8 - 28:]  # a footer one byte short, the magic after it


@pytest.mark.parametrize("alter", [_crc_zero, _no_summary_start, _wrong_chunk_count,
                                   _footer_cut])
def test_a_summary_not_trusted_gives_the_selection_by_a_linear_read(short_log, tmp_path: Path,
                                                                    alter):
    intact = scan(short_log, select=SELECT)
    assert intact.quality.selection_note != ("the file has no intact summary: every chunk "
                                             "read, then cut to the selection")
    path = tmp_path / "altered.mcap"
    path.write_bytes(alter(short_log.read_bytes()))
    got = scan(path, select=SELECT)
    assert got.quality.selection_note == ("the file has no intact summary: every chunk read, "
                                          "then cut to the selection")
    topics = {c.topic: c for c in got.channels.values() if len(c)}
    want = {c.topic: c for c in intact.channels.values() if len(c)}
    assert set(topics) == set(want) == {"/rig/encoder", "/rig/torque"}
    assert got.selected == intact.selected == frozenset(want)
    for t in want:
        assert topics[t].sequence.tolist() == want[t].sequence.tolist()
        assert topics[t].data == want[t].data
        assert 900 <= len(want[t]) <= 1001  # one second of 1 kHz samples
