"""A read that does not end exactly at the closing magic is damage: bytes appended after a log's
end (one zero byte, 100 bytes, 1 MiB of random data, a whole Message record) get every reading
command's one warning and exit 3, as every other container mutation does."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.opcode import Opcode

from tests.helpers import run
from vsctl.logio import read_log


def _message_record() -> bytes:
    body = struct.pack("<HIQQ", 1, 7, 10**9, 10**9) + b'{"tick": 0}'
    return struct.pack("<BQ", Opcode.MESSAGE, len(body)) + body


TAILS = {
    "one zero byte": b"\x00",
    "100 bytes": bytes(range(100)),
    "1 MiB random": np.random.default_rng(30).bytes(1 << 20),
    "a message record": _message_record(),
}


@pytest.fixture(scope="module", params=sorted(TAILS))
def appended(request: pytest.FixtureRequest, short_log: Path,
             tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    out = tmp_path_factory.mktemp("appended") / "log.mcap"
    data = short_log.read_bytes()
    out.write_bytes(data + TAILS[request.param])
    return out, len(TAILS[request.param])


def _says(extra: int) -> str:
    return f"{extra} byte{'s' if extra != 1 else ''} after the closing magic"


def test_the_reader_names_the_bytes_after_the_closing_magic(appended: tuple[Path, int]):
    path, extra = appended
    log = read_log(path)
    assert not log.complete
    damage = log.quality.damage()
    assert damage is not None and _says(extra) in damage


@pytest.mark.parametrize("args", [["info"], ["replay"], ["velocity"],
                                  ["export", "-O", "{tmp}/tables"]], ids=lambda a: a[0])
def test_a_reading_command_warns_once_and_exits_3(args: list[str], appended: tuple[Path, int],
                                                  tmp_path: Path, capsys):
    path, extra = appended
    code, _out, err = run([*[a.format(tmp=tmp_path) for a in args], str(path)], capsys)
    warnings = [line for line in err.splitlines() if line.startswith("vsctl: warning:")]
    assert len(warnings) == 1, err
    assert warnings[0].startswith(f"vsctl: warning: {path} is damaged: ")
    assert _says(extra) in warnings[0]
    assert "Traceback" not in err
    assert code == 3, err


def test_report_warns_and_exits_3_on_a_log_with_bytes_after_its_end(short_log: Path,
                                                                   tmp_path: Path, capsys):
    path = tmp_path / "tail.mcap"
    path.write_bytes(short_log.read_bytes() + b"\x00")
    code, _out, err = run(["report", "-o", str(tmp_path / "r.pdf"), str(path)], capsys)
    assert "1 byte after the closing magic" in err and code == 3, err


def test_a_selective_read_finds_the_bytes_after_the_end_too(appended: tuple[Path, int],
                                                            capsys):
    path, extra = appended
    code, _out, err = run(["info", "--topics", "/rig/encoder", "--from", "0.5", str(path)],
                          capsys)
    assert _says(extra) in err and code == 3, err
