"""The Python API as a user's notebook calls it (vsctl.api, docs/python-api.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vsctl import api
from vsctl.errors import ConfigError, LogError

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE_LOG = ROOT / "firmware_logs" / "sim-circle-sosm-friction.mcap"


def test_a_log_reads_into_numpy_columns_and_a_pandas_table() -> None:
    log = api.read_log(FIRMWARE_LOG, topics=["/rig/encoder", "/rig/events"])
    assert log.complete and log.experiment == "visual-servo"
    enc = log.channel("/rig/encoder")
    q = enc["q"]
    assert q.shape == (len(enc), 2) and q.dtype == np.float64
    frame = enc.frame()
    assert {"t", "q_1", "q_2", "log_time_ns"} <= set(frame.columns)
    np.testing.assert_array_equal(frame["q_2"].to_numpy(), q[:, 1])
    assert "/rig/torque" not in log.channels  # only the topics asked for
    assert log.events()[0]["code"] == "trial-start"
    assert log.config.controller.kind == "sosm-friction"


def test_the_configuration_is_the_reference_rig_with_overrides_and_files(tmp_path: Path) -> None:
    cfg = api.load_config(overrides=["controller.kd=[10, 1]"])
    assert cfg.controller.kd == (10.0, 1.0)
    assert cfg.robot.m == (6.72, 2.03)  # the shipped reference rig underneath
    extra = tmp_path / "rig.toml"
    extra.write_text("[robot]\nm = [7.0, 2.5]\n")
    assert api.load_config([extra]).robot.m == (7.0, 2.5)
    with pytest.raises(ConfigError, match="kd"):
        api.load_config(overrides=["controller.kd=[-1, 1]"])


def test_replay_of_a_firmware_log_reproduces_its_torques() -> None:
    result = api.replay_open_loop(api.read_log(FIRMWARE_LOG))
    assert result.divergence is None
    assert max(result.tau_max_abs_error) == 0.0
    assert result.ticks == 30_000


def test_simulate_then_read_then_check(tmp_path: Path) -> None:
    out = tmp_path / "trial.mcap"
    cfg = api.load_config(overrides=["trajectory.pd_init_s=0.5"])
    result = api.simulate(out, cfg, duration_s=3.0)
    assert result.path == out and out.stat().st_size > 0
    summary = result.tracking()
    assert summary is not None and summary.frames_used > 0
    with pytest.raises(Exception, match="exists"):
        api.simulate(out, cfg, duration_s=3.0)  # an existing output needs force
    log = api.read_log(out)
    assert len(log.channel("/rig/encoder")) == 3000
    check = api.check_sliding(log)
    assert isinstance(check.verdict.holds, bool)
    assert api.replay_open_loop(log).divergence is None


def test_a_missing_log_is_one_log_error(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="no such file"):
        api.read_log(tmp_path / "missing.mcap")


def test_the_api_is_reachable_from_the_package() -> None:
    import vsctl

    for name in api.__all__:
        assert getattr(vsctl, name) is getattr(api, name)


def test_no_api_name_shadows_a_vsctl_module() -> None:
    """``from vsctl import replay`` must import the module vsctl/replay.py, not an API function
    that the package's lazy ``__getattr__`` would hand back first."""
    import pkgutil

    import vsctl

    modules = {m.name for m in pkgutil.iter_modules(vsctl.__path__)}
    assert "replay" in modules
    assert not modules & set(api.__all__)
