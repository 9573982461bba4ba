"""Every file vsctl reads — configurations (-c), token files, logs — is checked to be a regular
file before a byte is read and without blocking: a FIFO, a device or a directory gets one line
and exit 2, never a wait for a writer that does not come."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from tests.riglink.rigtools import VSCTL


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "pipe"
    os.mkfifo(path)
    return path


def _vsctl(*args: str) -> subprocess.CompletedProcess[str]:
    """The installed CLI in a subprocess: a read that blocks fails the test by its timeout."""
    return subprocess.run([*VSCTL, *args], capture_output=True, text=True, timeout=60)


def _one_error_line(done: subprocess.CompletedProcess[str], *words: str) -> None:
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vsctl: error: "), done.stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_open_regular_refuses_a_fifo_a_device_and_a_directory_without_blocking(
        fifo: Path, tmp_path: Path):
    from vsctl.inputs import NotRegularFile, open_regular

    for path, kind in ((fifo, "a named pipe (FIFO)"), (Path("/dev/null"), "a character device"),
                       (tmp_path, "a directory")):
        with pytest.raises(NotRegularFile) as err:
            open_regular(path)
        assert err.value.kind == kind
    regular = tmp_path / "f"
    regular.write_bytes(b"x")
    with open_regular(regular) as stream:
        assert stream.read() == b"x"


@pytest.mark.parametrize("kind", ["fifo", "device", "directory"])
def test_a_configuration_that_is_not_a_regular_file_is_refused(kind: str, fifo: Path,
                                                               tmp_path: Path):
    path = {"fifo": fifo, "device": Path("/dev/null"), "directory": tmp_path}[kind]
    done = _vsctl("simulate", "-c", str(path), "--duration", "0.1", "-o",
                  str(tmp_path / "out.mcap"))
    _one_error_line(done, str(path))  # click refuses the directory itself
    assert not (tmp_path / "out.mcap").exists()


@pytest.mark.parametrize("command", [["record", "--rig", "127.0.0.1:9", "-o", "{tmp}/r.mcap"],
                                     ["rig", "serve", "--sim", "--port", "0"]],
                         ids=["record", "rig-serve"])
def test_a_token_file_that_is_a_fifo_is_refused(command: list[str], fifo: Path,
                                                tmp_path: Path):
    argv = [a.format(tmp=tmp_path) for a in command]
    done = _vsctl(*argv, "--token-file", str(fifo))
    _one_error_line(done, f"--token-file {fifo}", "FIFO")


@pytest.mark.parametrize("command", [["info"], ["replay"], ["velocity"],
                                     ["export", "-O", "{tmp}/tables"],
                                     ["report", "-o", "{tmp}/r.pdf"]], ids=lambda c: c[0])
def test_a_log_that_is_a_fifo_is_refused(command: list[str], fifo: Path, tmp_path: Path):
    argv = [a.format(tmp=tmp_path) for a in command]
    done = _vsctl(*argv, str(fifo))
    _one_error_line(done, str(fifo), "FIFO")
