"""``vsctl demo``: with its friction branch in a process of its own, a failure in either branch
is one error line, an interrupt stops both; stopped or failed, in one process or two, it leaves
nothing behind (a process killed outright leaves its folder marked INCOMPLETE); its headlines
fit the trial and say what they mean."""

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
from vsctl.demo import INCOMPLETE, JOBS_ENV
from vsctl.errors import LogError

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
    """What a stopped demo left in its parent folder (nothing: it removes its own folder)."""
    return sorted(p.name for p in tmp_path.rglob("*"))


# s: a hang guard, not a speed limit (a loaded machine has taken longer than the 60–120 s these
# waits allowed to reach the friction sweep); each wait also ends as soon as what it waits for
# happens or the demo ends
HANG = 900
REMOVED = "vsctl demo: stopped before the end; removed its folder "


def test_a_failure_in_the_friction_process_is_one_error_line(
        parallel: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    monkeypatch.setattr(vsctl.sim.trial, "simulate_to_file", _failing("friction-sweep"))
    code, out, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    lines = err.splitlines()
    assert code == 2 and lines[0].startswith(REMOVED) and len(lines) == 2
    assert lines[1] == "vsctl: error: friction-sweep.mcap: the rig fell over"
    assert _leftovers(tmp_path) == []
    assert "identified" not in out and mp.active_children() == []


def test_a_failure_beside_the_friction_process_stops_it_and_leaves_nothing_half_written(
        parallel: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    monkeypatch.setattr(vsctl.sim.trial, "simulate_to_file", _failing("visual-servo"))
    code, _, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    assert code == 2 and err.splitlines()[0].startswith(REMOVED)
    assert err.splitlines()[1] == "vsctl: error: circle-sosm-friction.mcap: the rig fell over"
    assert _leftovers(tmp_path) == [] and mp.active_children() == []


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_failure_in_the_twins_phases_is_one_error_line_and_leaves_nothing(
        jobs: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    """The bristle sines are recorded among the twin's phases (beside the report when forked):
    their failure reads as in one process."""
    monkeypatch.setenv(JOBS_ENV, jobs)
    monkeypatch.setattr(vsctl.sim.trial, "simulate_to_file", _failing("bristle"))
    code, out, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    lines = err.splitlines()
    assert code == 2 and lines[0].startswith(REMOVED) and len(lines) == 2
    assert lines[1] == "vsctl: error: bristle.mcap: the rig fell over"
    assert _leftovers(tmp_path) == [] and mp.active_children() == []
    assert "validated the twin" not in out


def test_an_interrupt_here_stops_the_friction_process_as_it_writes(
        parallel: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    import vsctl.analysis.tracking

    def interrupted(tally):  # type: ignore[no-untyped-def]
        """Ctrl-C here once the other process is writing its sweep."""
        deadline = time.monotonic() + HANG
        while not list(tmp_path.rglob("friction-sweep.mcap.partial")):
            assert time.monotonic() < deadline, "the friction branch never wrote its sweep"
            time.sleep(0.005)
        raise KeyboardInterrupt

    # the first circle's tracking summary, as its trial ends
    monkeypatch.setattr(vsctl.analysis.tracking.TrackingTally, "summary", interrupted)
    code, _, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    lines = [ln for ln in err.splitlines() if ln]  # click ends the ^C line first
    assert code == 130 and lines[0].startswith(REMOVED)
    assert lines[1:] == ["vsctl: aborted"]  # click's word for Ctrl-C
    assert _leftovers(tmp_path) == [] and mp.active_children() == []


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process group from /proc")
def test_ctrl_c_at_the_terminal_stops_both_processes_and_leaves_nothing_half_written(
        tmp_path: Path):
    """SIGINT to the command's process group, as a terminal sends it, while the friction
    process writes its sweep."""
    env = {**os.environ, JOBS_ENV: "2"}
    proc = subprocess.Popen([sys.executable, "-c", "from vsctl.cli.main import program; program()",
                             "demo", "--short", "-q", "-O", str(tmp_path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + HANG
        while not list(tmp_path.rglob("friction-sweep.mcap.partial")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the friction branch never wrote its sweep"
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=HANG)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and err.splitlines()[-1] == "vsctl: aborted", err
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
    monkeypatch.setattr(vsctl.demo, "Forked", no_fork)
    monkeypatch.setattr(vsctl.sim.trial, "simulate_to_file", _failing("friction-sweep"))
    code, out, err = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    assert err.splitlines()[1:] == ["vsctl: error: friction-sweep.mcap: the rig fell over"]
    assert "checked the sliding condition" in out  # the circles first, then the friction
    assert code == 2 and _leftovers(tmp_path) == []


def test_the_reports_knob_does_not_govern_the_demo(monkeypatch: pytest.MonkeyPatch):
    import vsctl.demo
    import vsctl.processes
    from vsctl.errors import ConfigError
    from vsctl.processes import JOBS_ENV as REPORT_JOBS

    monkeypatch.setattr(vsctl.processes.os, "getloadavg", lambda: (99.0, 99.0, 99.0))
    monkeypatch.setenv(REPORT_JOBS, "2")
    monkeypatch.delenv(JOBS_ENV, raising=False)
    assert not vsctl.demo.friction_beside()  # a busy machine, whatever the report's knob
    monkeypatch.setenv(JOBS_ENV, "2")
    assert vsctl.demo.friction_beside()
    monkeypatch.setenv(REPORT_JOBS, "1")
    assert vsctl.demo.friction_beside()
    monkeypatch.setenv(JOBS_ENV, "many")
    with pytest.raises(ConfigError, match="VSCTL_DEMO_JOBS='many': expected 1"):
        vsctl.demo.friction_beside()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process group from /proc")
def test_a_demo_killed_outright_leaves_its_folder_marked_incomplete(tmp_path: Path):
    env = {**os.environ, JOBS_ENV: "1"}
    proc = subprocess.Popen([sys.executable, "-c", "from vsctl.cli.main import program; program()",
                             "demo", "--short", "-q", "-O", str(tmp_path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list(tmp_path.rglob("circle-sosm-friction.mcap*")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the demo never began its first circle"
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    (folder,) = tmp_path.iterdir()
    assert "did not finish" in (folder / INCOMPLETE).read_text("utf-8")


def test_the_short_demos_headlines_fit_its_trial_and_say_what_they_mean(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]):
    import vsctl.demo

    monkeypatch.setenv(JOBS_ENV, "1")
    monkeypatch.setattr(sys, "argv", ["/home/me/clone/.venv/bin/vsctl", "demo"])
    seen: list[str] = []

    def stop(folder, short, phases, send, lab):  # type: ignore[no-untyped-def]
        raise KeyboardInterrupt  # the circles are what is checked here

    monkeypatch.setattr(vsctl.demo, "_friction_branch", stop)
    monkeypatch.setattr(vsctl.demo, "_report", lambda *a: seen.append("report"))
    code, out, _ = run(["demo", "--short", "-q", "-O", str(tmp_path)], capsys)
    assert code == 130 and _leftovers(tmp_path) == []  # stopped in one process: no folder
    assert "last 10 s" not in out  # an 8 s circle: 6 s of tracking after the PD start
    assert out.count("over the last 3 s (the second half of the tracking)") == 2
    (compare,) = [ln for ln in out.splitlines() if "Theorem 2 against Theorem 1" in ln]
    assert "with the compensation" in compare  # the controllers' difference, in words
    (sliding,) = [ln for ln in out.splitlines() if "checked the sliding condition" in ln]
    assert "does not hold: sup |ε4| ≥ γs2 after reaching" in sliding
    assert "(joint 1)" in sliding and "as expected for the reference rig's gains" in sliding
    assert sliding.endswith("see docs/sliding.md")


def test_the_closing_hint_is_the_command_the_user_ran(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch):
    import vsctl.demo

    def no_work(folder, echo, phases, short, beside, vsctl, lab):  # type: ignore[no-untyped-def]
        echo(f"{vsctl} info {folder}/circle-sosm.mcap")
        return {}

    lines: list[str] = []
    monkeypatch.setattr(vsctl.demo, "_run", no_work)
    monkeypatch.setattr(sys, "argv", [".venv/bin/vsctl", "demo"])
    from vsctl.cli.main import invoked_as

    vsctl.demo.run_demo(tmp_path, echo=lines.append, vsctl=invoked_as())
    assert lines[0].startswith(".venv/bin/vsctl info ")
    monkeypatch.setattr(sys, "argv", ["/usr/lib/python3/pytest", "demo"])
    assert invoked_as() == "vsctl"
    assert next(p.name for p in tmp_path.iterdir()).startswith("demo-")
    assert not list(tmp_path.rglob(INCOMPLETE))


def test_the_drawn_plant_differs_from_the_nominal_configuration():
    """The demo's rig: a plant drawn per seed, within the calibration benchmark's ranges,
    under the nominal firmware — the same controller, task and experiments."""
    from vsctl.config.load import config_to_table, load_config
    from vsctl.demo import DEFAULT_SEED, Lab

    nominal = config_to_table(load_config())
    lab = Lab.draw(DEFAULT_SEED)
    firmware, plant = (config_to_table(c) for c in lab.rig([]))
    assert firmware == nominal  # what every log carries
    for table, key in (("robot", "m"), ("robot", "l"), ("robot", "inertia"), ("camera", "alpha"),
                       ("camera", "theta"), ("camera", "latency_s"), ("friction", "fc"),
                       ("friction", "sigma0")):
        assert plant[table][key] != nominal[table][key], f"{table}.{key}"
    assert 0.8 <= plant["robot"]["l"][0] / nominal["robot"]["l"][0] <= 1.2
    assert 0.85 <= plant["camera"]["alpha"] / nominal["camera"]["alpha"] <= 1.15
    assert 0.02 <= plant["camera"]["latency_s"] <= 0.06
    for table in ("controller", "trajectory", "experiments", "rates"):
        assert plant[table] == nominal[table]
    assert Lab.draw(DEFAULT_SEED).drawn == lab.drawn  # seeded: the same rig again
    assert Lab.draw(DEFAULT_SEED + 1).drawn["robot"] != lab.drawn["robot"]
    from vsctl.cli.demo import demo

    seed = next(p for p in demo.params if p.name == "seed")
    assert f"[default: {DEFAULT_SEED}]" in (seed.help or "")  # the help says the default


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_the_short_demo_calibrates_its_twin_and_validates_it_on_the_second_circle(
        jobs: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    import json

    from vsctl.config.load import config_to_table, load_config
    from vsctl.config.plant import read_plant_file
    from vsctl.logio.reader import read_log

    monkeypatch.setenv(JOBS_ENV, jobs)
    code, out, err = run(["demo", "--short", "--json", "-q", "-O", str(tmp_path)], capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["parallel"] is (jobs == "2")
    folder = Path(doc["folder"])
    plant = read_plant_file(folder / "plant.toml")
    # calibrated from the first circle, the sweep, the ramps and the bristle sines: never the
    # second circle
    assert plant.calibrated and sorted(plant.logs) == sorted(
        ["circle-sosm-friction.mcap", "friction-sweep.mcap", "presliding.mcap", "bristle.mcap"])
    # the bristle sines designed from the first calibration (its arm and friction), not from
    # the nominal configuration
    first = read_plant_file(folder / "plant-first.toml")
    assert sorted(first.logs) == sorted(
        ["circle-sosm-friction.mcap", "friction-sweep.mcap", "presliding.mcap"])
    bristle = read_log(folder / "bristle.mcap")
    assert bristle.experiment == "bristle"
    designed = bristle.rig_config_table
    first_table = config_to_table(load_config([folder / "plant-first.toml"]))
    assert designed["robot"] == first_table["robot"] != config_to_table(load_config())["robot"]
    assert designed["friction"] == first_table["friction"]
    targets = bristle.experiment_params["bristle_targets"]
    assert [t["sigma0"] for t in targets] == designed["friction"]["sigma0"]
    # σ1 from the sines: each joint identified with its error, or not determined with why
    sigma1 = doc["twin"]["calibration"]["values"]["friction.sigma1"]
    assert set(sigma1["status"]) <= {"identified", "not determined"}
    assert "identified" in sigma1["status"]  # seed 28: the sines resolve σ1 on joint 1 at least
    nominal = config_to_table(load_config())
    for name in ("circle-sosm-friction.mcap", "circle-sosm.mcap"):
        logged = read_log(folder / name).rig_config_table
        assert logged["robot"] == nominal["robot"] and logged["camera"] == nominal["camera"]
    assert doc["plant"] == {"source": "drawn", "seed": 28,
                            "drawn_by": "vsctl.calibration.draw.draw_plant"}
    twin = doc["twin"]
    assert twin["validated_on"] == "circle-sosm.mcap" and twin["plant_file"] == str(
        folder / "plant.toml")
    gaps = twin["joint_angle_gap_rms_rad"]
    for j in range(2):
        assert gaps["calibrated"][j] < gaps["nominal"][j] / 10  # the nominal plant is far off
        assert gaps["noise_floor"][j] > 0
    used = twin["predictions"]
    assert used["nominal"]["plant"]["source"] == "log"
    assert not used["nominal"]["plant"]["calibrated"]
    assert used["calibrated"]["plant"]["source"] == "file"
    assert used["calibrated"]["plant"]["calibrated"]
    assert used["calibrated"]["plant"]["name"] == "plant.toml"
    assert twin["predicts"] == used["calibrated"]["gate"]["predicts"]
    assert twin["window"] == "the servo phase (6 s)"  # an 8 s circle: no last 10 s
    ja = used["calibrated"]["gate"]["channels"]["joint_angle"]
    assert ja["gap_last"]["rms"] == gaps["calibrated"]
    assert ja["floor_last"]["rms"] == gaps["noise_floor"]
    assert set(doc["phase_s"]) >= {"rig calibration", "bristle sines", "calibration with σ1",
                                   "twin validation"}


def test_a_non_passive_identified_friction_is_not_written_and_the_demo_says_why(
        tmp_path: Path):
    """Seed 27's plant: its identified joint-2 friction with the nominal σ1 (which the
    experiments do not identify) is not passive; friction.toml is refused, as
    identify-friction refuses it, and the demo's line says why."""
    from vsctl.demo import Lab, _friction_branch, _Phases
    from vsctl.progress import task

    with task("test", 3, "phase") as bar:
        got = _friction_branch(tmp_path, True, _Phases(bar), None, Lab.draw(27))
    assert not (tmp_path / "friction.toml").exists()
    assert (tmp_path / "friction-sweep.mcap").exists()
    (line,) = [ln for ln in got.lines if "friction.toml" in ln]
    assert line.startswith("  friction.toml not written: ") and "not passive" in line
    assert line.endswith("(plant.toml, below, holds the calibrated friction)")
