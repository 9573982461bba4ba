"""Every reading command tells the user when its input log is damaged: one warning line, exit 3."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from mcap.opcode import Opcode

from tests.helpers import run

from .test_damage import damaged_copy, records


@pytest.fixture(scope="module")
def crc_damaged(short_log: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The short log with one chunk in its middle failing its CRC."""
    data = short_log.read_bytes()
    chunks = [pos for op, pos, _ in records(data) if op == Opcode.CHUNK]
    out = tmp_path_factory.mktemp("damaged") / "crc.mcap"
    return damaged_copy(short_log, out, chunks[len(chunks) // 2] + 9 + 24)


@pytest.fixture(scope="module")
def truncated(short_log: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The short log cut at 60 % of its bytes, as a killed recorder leaves it."""
    data = short_log.read_bytes()
    out = tmp_path_factory.mktemp("damaged") / "cut.mcap"
    out.write_bytes(data[: len(data) * 6 // 10])
    return out


def _one_warning(err: str, path: Path) -> str:
    warnings = [line for line in err.splitlines() if line.startswith("vsctl: warning:")]
    assert len(warnings) == 1, err
    assert warnings[0].startswith(f"vsctl: warning: {path} is damaged: ")
    assert "Traceback" not in err
    return warnings[0]


@pytest.mark.parametrize("args", [
    ["info"], ["replay"], ["velocity"], ["check-sliding"], ["calibrate-camera"],
    ["export", "-O", "{tmp}/tables"], ["report", "-o", "{tmp}/r.pdf"],
    ["batch", "info", "--workers", "1", "-o", "{tmp}/b.csv"],
], ids=lambda a: a[0] if a[0] != "batch" else "batch-info")
def test_a_reading_command_on_a_cut_log_warns_once_and_exits_3(args, truncated, tmp_path,
                                                               capsys):
    argv = [a.format(tmp=tmp_path) for a in args]
    code, _out, err = run([*argv, str(truncated)], capsys)
    line = _one_warning(err, truncated)
    assert "read stopped at byte" in line and "results cover only what was read" in line
    assert code == 3


@pytest.mark.parametrize("args, code", [
    (["info"], 3), (["check-sliding"], 3), (["calibrate-camera"], 3),
    (["export", "-O", "{tmp}/tables"], 3),
    # a chunk missing in the middle is a gap these refuse, after the warning
    (["replay"], 2), (["velocity"], 2), (["identify-friction"], 2),
], ids=lambda a: a[0] if isinstance(a, list) else str(a))
def test_a_reading_command_on_a_log_with_a_bad_crc_warns_once(args, code, crc_damaged,
                                                              tmp_path, capsys):
    argv = [a.format(tmp=tmp_path) for a in args]
    got, _out, err = run([*argv, str(crc_damaged)], capsys)
    line = _one_warning(err, crc_damaged)
    # the chunk's own CRC and the data section's, which covers its bytes too
    assert "2 CRC failures" in line and "fails its CRC" in line
    assert got == code, err


def test_replay_of_a_half_log_does_not_only_say_it_reproduces(short_log, tmp_path, capsys):
    half = tmp_path / "half.mcap"
    data = short_log.read_bytes()
    half.write_bytes(data[: len(data) // 2])  # a 50 %-cut log
    code, out, err = run(["replay", str(half)], capsys)
    line = _one_warning(err, half)
    assert "read stopped at byte" in line
    assert code == 3
    assert "reproduces" in out  # what was read does reproduce; the warning says it is part


def test_an_intact_log_gets_no_warning(short_log, capsys):
    code, _out, err = run(["info", str(short_log)], capsys)
    assert code == 0 and "warning" not in err


def test_records_helper_walks_to_the_footer(short_log):
    ops = [op for op, _, _ in records(short_log.read_bytes())]
    assert ops[0] == Opcode.HEADER and ops[-1] == Opcode.FOOTER
    assert struct.calcsize("<BQ") == 9
