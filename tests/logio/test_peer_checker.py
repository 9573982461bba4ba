"""An independent MCAP checker (``pymcap-cli doctor``) finds every log the suite writes clean —
0 errors, 0 warnings: simulated, recorded through either daemon, recovered. A recorded log maps
the rig clock by the whole trial's arrivals, so no message is logged before it was published,
and its chunks' log times rise monotonically."""

from __future__ import annotations

import collections
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import orjson
import pytest

from tests.rigd.conftest import rigd, rigd_binary  # noqa: F401 - rigd_binary is a fixture
from tests.riglink.rigtools import daemon, record_cmd
from vsctl.logio import read_log
from vsctl.logio.recover import recover

# the test extra's checker, beside the interpreter running the suite (or on PATH)
_BESIDE = Path(sys.executable).parent / "pymcap-cli"
DOCTOR = str(_BESIDE) if _BESIDE.exists() else shutil.which("pymcap-cli") or "pymcap-cli"


def doctor(path: Path) -> collections.Counter[tuple[str, str]]:
    """(severity, code) of every finding ``pymcap-cli doctor`` reports on ``path``."""
    done = subprocess.run([DOCTOR, "doctor", "--format", "jsonl", str(path)],
                          capture_output=True, text=True, timeout=300)
    found: collections.Counter[tuple[str, str]] = collections.Counter()
    for line in done.stdout.splitlines():
        record = orjson.loads(line)
        if record.get("type") == "finding":
            found[(record["severity"], record["code"])] += 1
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr)
    return found


def assert_clean(path: Path) -> collections.Counter[tuple[str, str]]:
    found = doctor(path)
    bad = {k: n for k, n in found.items() if k[0] in ("error", "warning")}
    assert bad == {}, bad
    return found


@pytest.fixture(scope="module", params=["python", "rigd"])
def recorded(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
             ) -> Iterator[Path]:
    """A 3 s trial recorded through ``vsctl rig serve --sim`` or ``vsctl-rigd``."""
    out = tmp_path_factory.mktemp("recorded") / f"{request.param}.mcap"
    if request.param == "python":
        context = daemon()
    else:
        context = rigd(request.getfixturevalue("rigd_binary"))
    with context as rig:
        done = subprocess.run(record_cmd(rig.port, out, "--duration", "3"), capture_output=True,
                              text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    yield out


def test_a_simulated_log_is_clean(short_log: Path):
    assert_clean(short_log)


def test_a_recorded_log_is_clean_and_in_log_time_order(recorded: Path):
    found = assert_clean(recorded)
    assert found[("info", "NON_MONOTONIC_LOG_TIME")] == 0, found


def test_a_recorded_log_maps_the_rig_clock_by_the_whole_trials_arrivals(recorded: Path):
    log = read_log(recorded)
    lead = np.concatenate([ch.log_time - ch.publish_time for ch in log.channels.values()])
    # no message logged before it was published; the earliest arrival sets the mapping
    assert lead.min() == 0
    # and the mapping is one clock: publish time minus rig time is the same for every sample
    enc = log.channel("/rig/encoder")
    zero = enc.publish_time - np.round(np.asarray(enc["t"]) * 1e9).astype(np.int64)
    assert zero.max() - zero.min() <= 1


def _recovered(log: Path, tmp_path: Path) -> Path:
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap.partial"
    cut.write_bytes(data[: len(data) * 6 // 10])  # as a killed recorder leaves it
    result = recover(cut, tmp_path / "recovered.mcap")
    assert not result.complete
    return tmp_path / "recovered.mcap"


def test_a_recovered_simulated_log_is_clean(short_log: Path, tmp_path: Path):
    found = assert_clean(_recovered(short_log, tmp_path))
    assert found[("info", "NON_MONOTONIC_LOG_TIME")] == 0, found


def test_a_recovered_recorded_log_is_clean(recorded: Path, tmp_path: Path):
    found = assert_clean(_recovered(recorded, tmp_path))
    assert found[("info", "NON_MONOTONIC_LOG_TIME")] == 0, found


def test_a_remap_that_cannot_write_keeps_the_recorded_log_and_says_so(recorded: Path,
                                                                     tmp_path: Path,
                                                                     monkeypatch):
    import errno

    from vsctl.errors import LogError
    from vsctl.logio import clock

    log = tmp_path / "t.mcap.partial"
    log.write_bytes(recorded.read_bytes())

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(clock, "write_remapped", full)
    with pytest.raises(LogError, match=r"complete but could not be rewritten .*No space left "
                                       r"on device.*vsctl recover"):
        clock.remap_rig_clock(log)
    assert log.read_bytes() == recorded.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.mcap.partial"]
