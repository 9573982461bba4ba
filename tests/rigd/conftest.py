"""The C rig side (rigd/): built once per session, its daemon run on free loopback ports.

Without a C compiler, libcjson-dev or libssl-dev these tests skip with the apt-get line that
installs them — unless VSCTL_REQUIRE_RIGD=1 (CI sets it), then they fail. VSCTL_RIGD names
another build of the daemon to test (CI: the AddressSanitizer build); every daemon must exit
cleanly on SIGTERM with no sanitizer report in its log.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RIGD = ROOT / "rigd"
APT = "apt-get install -y build-essential libcjson-dev libssl-dev"
SANITIZER_REPORTS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:")


def missing_build_deps() -> str | None:
    if shutil.which("make") is None or (shutil.which("cc") or shutil.which("gcc")) is None:
        return "make or a C compiler"
    include = Path("/usr/include")
    if not (include / "cjson" / "cJSON.h").exists():
        return "libcjson-dev"
    if not (include / "openssl" / "hmac.h").exists():
        return "libssl-dev"
    return None


@pytest.fixture(scope="session")
def rigd_binary() -> Path:
    """``make -C rigd`` once; the daemon to test (VSCTL_RIGD overrides it)."""
    missing = missing_build_deps()
    if missing is not None:
        reason = f"rigd needs {missing}: {APT}"
        if os.environ.get("VSCTL_REQUIRE_RIGD") == "1":
            pytest.fail(f"VSCTL_REQUIRE_RIGD=1 but {reason}")
        pytest.skip(reason)
    done = subprocess.run(["nice", "-n", "10", "make", "-s", "-j2", "-C", str(RIGD)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    chosen = os.environ.get("VSCTL_RIGD")
    binary = Path(chosen) if chosen else RIGD / "build" / "vsctl-rigd"
    assert binary.exists(), binary
    return binary.resolve()


class Rigd:
    """A running ``vsctl-rigd``; its log is read continuously (a full pipe would block it)."""

    def __init__(self, proc: subprocess.Popen[str], port: int) -> None:
        self.proc, self.port = proc, port
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()

    def _drain(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line)

    def join_log(self) -> None:
        self._reader.join(10)

    @property
    def log(self) -> str:
        return "".join(self.lines)


@contextlib.contextmanager
def rigd(binary: Path, *args: str) -> Iterator[Rigd]:
    """``vsctl-rigd --sim-hal`` on an ephemeral loopback port; on exit SIGTERM, and the
    daemon must stop with status 0 and no sanitizer report."""
    proc = subprocess.Popen([str(binary), "--sim-hal", "--port", "0", *args],
                            stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    line = proc.stderr.readline()
    match = re.search(r"127\.0\.0\.1:(\d+)", line)
    assert match, line
    d = Rigd(proc, int(match.group(1)))
    try:
        yield d
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            code = proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
        d.join_log()
    assert code == 0, d.log
    for report in SANITIZER_REPORTS:
        assert report not in d.log, d.log
