"""The command line at its seam (CliRunner) and the installed ``vsctl`` end to end."""

import shutil
import subprocess
import sys
from pathlib import Path

import orjson
import pytest
from click.testing import CliRunner

from vsctl.cli.main import cli, main

HANG = 900  # s: a subprocess still running then has hung (see its use)


def run(args: list[str]) -> tuple[int, str, str]:
    """Run ``main`` like the console script: exit code, stdout, stderr."""
    runner = CliRunner()
    result = runner.invoke(cli, args, standalone_mode=False, catch_exceptions=True)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        from vsctl.errors import VsctlError
        if isinstance(result.exception, VsctlError):
            return result.exception.exit_code, result.stdout, f"vsctl: error: {result.exception}"
        raise result.exception
    return result.exit_code, result.stdout, result.stderr


def vsctl_exe() -> list[str]:
    exe = shutil.which("vsctl", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-c", "from vsctl.cli.main import program; program()"]


def test_main_turns_errors_into_one_line_and_exit_code(capsys, tmp_path: Path):
    with pytest.raises(SystemExit) as exit_info:
        main(["info", str(tmp_path / "missing.mcap")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err == f"vsctl: error: {tmp_path / 'missing.mcap'}: no such file\n"


def test_bad_set_value_exits_2_without_traceback(capsys, tmp_path: Path):
    with pytest.raises(SystemExit) as exit_info:
        main(["simulate", "-o", str(tmp_path / "x.mcap"), "--set", "robot.m=[-1,2]"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.strip() == "vsctl: error: config key robot.m[0]: got -1, expected a positive " \
                          "number (kg)"
    assert not (tmp_path / "x.mcap").exists()


def test_info_json_reports_counts_and_tracking(short_log):
    code, out, _ = run(["info", str(short_log), "--json"])
    assert code == 0
    doc = orjson.loads(out)
    assert doc["format"] == "vsctl-log/1"
    assert doc["topics"]["/rig/encoder"]["count"] == 3000
    assert doc["topics"]["/rig/encoder"]["gaps"] == 0
    assert abs(doc["topics"]["/rig/encoder"]["rate_hz"] - 1000.0) < 1e-6
    assert doc["tracking"]["frames_used"] > 0


def test_installed_vsctl_simulates_and_refuses_to_overwrite(tmp_path: Path):
    out = tmp_path / "trial.mcap"
    cmd = vsctl_exe()
    # a hang guard, not a speed limit: a fresh process loads (or compiles) the kernels, which
    # on a loaded machine has taken longer than the 120 s this used to allow
    done = subprocess.run([*cmd, "simulate", "--duration", "1", "--set",
                           "trajectory.pd_init_s=0.5", "-o", str(out), "--json"],
                          capture_output=True, text=True, timeout=HANG)
    assert done.returncode == 0, done.stderr
    doc = orjson.loads(done.stdout)
    assert doc["counts"]["/rig/encoder"] == 1000
    assert out.exists() and not out.with_name(out.name + ".partial").exists()
    again = subprocess.run([*cmd, "simulate", "--duration", "1", "--set",
                            "trajectory.pd_init_s=0.5", "-o", str(out)],
                           capture_output=True, text=True, timeout=HANG)
    assert again.returncode == 2
    assert again.stderr.strip() == f"vsctl: error: {out}: exists; pass --force to overwrite it"
    assert "Traceback" not in again.stderr


def test_installed_vsctl_info_on_a_foreign_file(tmp_path: Path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89PNG not a log")
    done = subprocess.run([*vsctl_exe(), "info", str(junk)], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2
    assert done.stderr.startswith("vsctl: error: ") and done.stderr.count("\n") == 1
