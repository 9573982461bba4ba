"""``vsctl demo`` with its friction branch in a process of its own: a failure in either branch
is one error line, an interrupt stops both, and neither leaves a half-written output."""

import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import vsctl.sim.trial
from tests.helpers import run
from vsctl.errors import LogError
from vsctl.report.drawer import JOBS_ENV

REAL_SIMULATE = vsctl.sim.trial.simulate_to_file


@pytest.fixture
def parallel(monkeypatch: pytest.MonkeyPatch) -> None:
    """The friction branch forked, whatever the load."""
    monkeypatch.setenv(JOBS_ENV, "2")


def _failing(experiment: str):  # type: ignore[no-untyped-def]
    def simulate(config, out, **kwargs):  # type: ignore[no-untyped-def]
        if kwargs.get("experiment", "visual-servo") == experiment:
            raise LogError(f"{out.name}: the rig fell over")
        return REAL_SIMULATE(config, out, **kwargs)
    return simulate


def _leftovers(tmp_path: Path) -> list[str]:
    """Files a demo left half-written."""
    return sorted(p.name for p in tmp_path.rglob("*") if "partial" in p.name)


def test_a_failure_in_the_friction_process_is_one_error_line(
        parallel: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    monkeypatch.setattr(vsctl.sim.trial, "simulate_to_file", _failing("friction-sweep"))
    code, out, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    assert (code, err) == (2, "vsctl: error: friction-sweep.mcap: the rig fell over\n")
    folder = next(tmp_path.iterdir())
    assert not (folder / "report.pdf").exists() and _leftovers(tmp_path) == []
    assert "identified" not in out and mp.active_children() == []


def test_a_failure_beside_the_friction_process_stops_it_and_leaves_nothing_half_written(
        parallel: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    monkeypatch.setattr(vsctl.sim.trial, "simulate_to_file", _failing("visual-servo"))
    code, _, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    assert (code, err) == (2, "vsctl: error: circle-sosm-friction.mcap: the rig fell over\n")
    assert _leftovers(tmp_path) == [] and mp.active_children() == []
    folder = next(tmp_path.iterdir())
    assert not (folder / "friction.toml").exists()  # stopped before it identified


def test_an_interrupt_here_stops_the_friction_process_as_it_writes(
        parallel: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    import vsctl.analysis.tracking

    def interrupted(tally):  # type: ignore[no-untyped-def]
        """Ctrl-C here once the other process is writing its sweep."""
        deadline = time.monotonic() + 60
        while not list(tmp_path.rglob("friction-sweep.mcap.partial")):
            assert time.monotonic() < deadline, "the friction branch never wrote its sweep"
            time.sleep(0.005)
        raise KeyboardInterrupt

    # the first circle's tracking summary, as its trial ends
    monkeypatch.setattr(vsctl.analysis.tracking.TrackingTally, "summary", interrupted)
    code, _, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    assert (code, err.strip()) == (130, "vsctl: aborted")  # click's word for Ctrl-C
    assert _leftovers(tmp_path) == [] and mp.active_children() == []
    assert not list(tmp_path.rglob("friction-sweep.mcap"))


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process group from /proc")
def test_ctrl_c_at_the_terminal_stops_both_processes_and_leaves_nothing_half_written(
        tmp_path: Path):
    """SIGINT to the command's process group, as a terminal sends it, while the friction
    process writes its sweep."""
    env = {**os.environ, JOBS_ENV: "2"}
    proc = subprocess.Popen([sys.executable, "-c", "from vsctl.cli.main import main; main()",
                             "demo", "--short", "-q", "-O", str(tmp_path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list(tmp_path.rglob("friction-sweep.mcap.partial")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the friction branch never wrote its sweep"
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert (proc.returncode, err.strip()) == (130, "vsctl: aborted")
    assert _leftovers(tmp_path) == []
    left = [p for p in _group(proc.pid) if _state(p) != "Z"]  # zombies: exited, unreaped
    assert left == [], f"processes of the demo's group still running: {left}"


def _group(pgid: int) -> list[int]:
    """The processes of process group ``pgid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid:
                found.append(int(entry.name))
    return found


def _state(pid: int) -> str:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "gone"


def test_on_a_busy_machine_the_demo_runs_in_one_process(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture[str]):
    import vsctl.demo

    def no_fork(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("forked a branch on a busy machine")

    monkeypatch.setenv(JOBS_ENV, "1")
    monkeypatch.setattr(vsctl.demo, "Branch", no_fork)
    monkeypatch.setattr(vsctl.sim.trial, "simulate_to_file", _failing("friction-sweep"))
    code, out, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    assert (code, err) == (2, "vsctl: error: friction-sweep.mcap: the rig fell over\n")
    assert "checked the sliding condition" in out  # the circles first, then the friction
    folder = next(tmp_path.iterdir())
    assert {p.name for p in folder.iterdir()} == {"circle-sosm-friction.mcap",
                                                  "circle-sosm.mcap"}
