"""The C daemon does not run the bristle experiment: recording one from it fails with one line."""

from __future__ import annotations

import subprocess
from pathlib import Path

from tests.rigd.conftest import rigd
from tests.riglink.rigtools import record_cmd


def test_recording_a_bristle_trial_from_the_c_rig_is_one_line_exit_2(rigd_binary: Path,
                                                                    tmp_path: Path) -> None:
    out = tmp_path / "bristle.mcap"
    with rigd(rigd_binary) as daemon:
        done = subprocess.run(record_cmd(daemon.port, out, "--experiment", "bristle"),
                              capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "vsctl: error: the rig refused configure: experiment 'bristle': expected one of "
        "visual-servo, friction-sweep, presliding, pd-hold (invalid-trial)"]
    assert not out.exists()
