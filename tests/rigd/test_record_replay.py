"""`vsctl record` against the C daemon and its reference firmware on the simulated HAL, and
`vsctl replay` of what it recorded: the C firmware is a second implementation of the
controller, and replay must reproduce its torques (docs/rig-side.md)."""

from __future__ import annotations

import math
import signal
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import orjson
import pytest

from tests.rigd.conftest import Rigd, rigd
from tests.riglink.rigtools import (
    VSCTL,
    CuttingProxy,
    RawClient,
    record_cmd,
    trial_spec,
    wait_running,
)
from vsctl.config import load_config
from vsctl.config.load import config_to_table
from vsctl.control.experiments import friction_sweep_plan, presliding_plan
from vsctl.control.trial import measured_start
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.record import Recorder
from vsctl.replay import open_loop, replay_config
from vsctl.velocity.rig import rig_filter, rig_velocity

REPLAY_TOLERANCE_NM = 1e-9  # documented in docs/rig-side.md; measured: 0 (bit for bit)


@pytest.fixture(scope="module")
def daemon(rigd_binary: Path) -> Iterator[Rigd]:
    with rigd(rigd_binary) as d:
        yield d


@pytest.fixture(scope="module")
def recorded(daemon: Rigd, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2.5 s visual-servo trial (0.5 s of PD initialisation) recorded from the C rig."""
    out = tmp_path_factory.mktemp("rigd") / "c-rig.mcap"
    done = subprocess.run(record_cmd(daemon.port, out, "--duration", "2.5"),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr + daemon.log
    assert "no samples lost" in done.stdout
    return out


def assert_every_sample(path: Path, ticks: int) -> None:
    log = read_log(path)
    assert log.complete
    for topic in (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_STATE, S.TOPIC_TRUTH):
        ch = log.channel(topic)
        assert len(ch) == ticks, topic
        assert np.array_equal(ch.sequence, np.arange(ticks)), topic
        assert np.array_equal(ch["tick"], np.arange(ticks)), topic
    cam = log.channel(S.TOPIC_CAMERA)
    assert len(cam) >= ticks // 1000 * 30 - 1
    assert np.array_equal(cam.sequence, np.arange(len(cam)))


def test_vsctl_record_gets_every_sample_of_the_c_rig(recorded: Path):
    assert_every_sample(recorded, 2500)
    log = read_log(recorded)
    assert log.source == "sim" and log.truth_record is not None
    codes = [e["code"] for e in log.events()]
    assert codes[0] == "trial-start" and "trial-end" in codes
    state = log.channel(S.TOPIC_STATE)
    assert list(state["mode"][:400]) == ["pd-init"] * 400
    assert state["mode"][-1] == "visual-servo"


def test_the_c_rig_serves_the_visual_servo_it_was_asked_for(recorded: Path):
    """The arm follows the circle: the tracking of the C rig is that of vsctl's rig (same model,
    other noise): the error shrinks while the servo runs."""
    log = read_log(recorded)
    cam = log.channel(S.TOPIC_CAMERA)
    state = log.channel(S.TOPIC_STATE)
    servo = np.asarray(state["mode"]) == "visual-servo"
    err = np.linalg.norm(np.asarray(state["xs_hat"], dtype=float)[servo]
                         - np.asarray(state["xsd"], dtype=float)[servo], axis=1)
    assert err[-200:].mean() < 0.5 * err[:200].mean()
    assert np.all(np.asarray(cam["valid"]))


def test_vsctl_replay_reproduces_the_c_firmware_torques(recorded: Path):
    done = subprocess.run([*VSCTL, "replay", str(recorded), "--json",
                           "--tolerance", str(REPLAY_TOLERANCE_NM)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    result = orjson.loads(done.stdout)
    assert result["ticks"] == 2500
    assert result["first_divergence_tick"] is None
    assert max(result["tau_max_abs_error"]) <= REPLAY_TOLERANCE_NM
    assert max(result["tau_demand_max_abs_error"]) <= REPLAY_TOLERANCE_NM


def test_replay_of_the_c_log_with_other_gains_diverges(recorded: Path):
    """The comparison can fail: another Kd is not what the C firmware computed (from the end
    of the PD initialisation on)."""
    log = read_log(recorded)
    result = open_loop(log, replay_config(log, overrides=["controller.kd=[19,1.65]"]))
    assert result.divergence is not None and result.divergence.tick >= 500


def test_the_rig_velocity_follows_the_firmware_contract(recorded: Path):
    """qd recomputed offline from the counts (docs/log-format.md) is the logged qd."""
    log = read_log(recorded)
    config = load_config()
    enc = log.channel(S.TOPIC_ENCODER)
    q = np.asarray(enc["counts"], dtype=float) * (2 * np.pi / config.encoder.cpr)
    vf = config.velocity_filter
    qd = rig_velocity(rig_filter(vf.order, vf.cutoff_hz, config.rates.control_hz), q)
    assert np.abs(qd - np.asarray(enc["qd"], dtype=float)).max() <= 1e-9


def test_a_cut_connection_resumes_with_nothing_lost(daemon: Rigd, tmp_path: Path):
    out = tmp_path / "cut.mcap"
    proxy = CuttingProxy(daemon.port)
    try:
        rec = subprocess.Popen(record_cmd(proxy.port, out, "--duration", "2.5"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_running(daemon.port, 1.0)
        proxy.cut()
        stdout, stderr = rec.communicate(timeout=60)
    finally:
        proxy.close()
    assert rec.returncode == 0, stderr + daemon.log
    assert proxy.connections == 2
    assert "1 reconnect, no samples lost" in stdout
    assert_every_sample(out, 2500)
    codes = [e["code"] for e in read_log(out).events()]
    assert "connection-lost" in codes and "resumed" in codes
    assert "resumed" in daemon.log


def test_the_friction_sweep_plan_is_vsctls(daemon: Rigd):
    """The C firmware plans the sweep as vsctl does: the same plateaus, to rounding."""
    config = load_config()
    want = friction_sweep_plan(config, measured_start(config)).record()["plateaus"]
    client = RawClient(daemon.port)
    try:
        reply = client.request({"cmd": "configure", "trial": {
            "experiment": "friction-sweep", "watchdog_s": 2.0,
            "rig_config": config_to_table(config)}})
    finally:
        client.close()
    assert reply["ok"], reply
    got = reply["experiment_params"]["plateaus"]
    assert len(got) == len(want) == 56
    for g, w in zip(got, want, strict=True):
        assert g["joint"] == w["joint"]
        for key in ("velocity", "t_start", "t_end"):
            assert g[key] == pytest.approx(w[key], rel=1e-12, abs=1e-12)
    assert reply["ticks"] == round(reply["experiment_params"]["duration_s"] * 1000)


def test_the_configuration_comes_back_bit_for_bit(daemon: Rigd):
    """`rig_config` in the configure reply is the rig's configuration to the last bit (what the
    log keeps and replay runs): cJSON's own printer would round 0.1 + 1 ulp to 0.1."""
    spec = trial_spec(1.0, 2.0)
    odd = math.nextafter(0.1, 1.0)
    spec["rig_config"]["camera"]["theta"] = odd
    spec["rig_config"]["sim"]["q0"] = [math.nextafter(-0.2, 0.0), 1.0]
    client = RawClient(daemon.port)
    try:
        reply = client.request({"cmd": "configure", "trial": spec})
    finally:
        client.close()
    assert reply["ok"], reply
    assert reply["rig_config"] == spec["rig_config"]
    assert reply["truth"]["camera"]["theta"] == odd


def test_the_presliding_ramps_are_vsctls(daemon: Rigd):
    config = load_config()
    want = presliding_plan(config, measured_start(config)).record()
    client = RawClient(daemon.port)
    try:
        reply = client.request({"cmd": "configure", "trial": {
            "experiment": "presliding", "watchdog_s": 2.0,
            "rig_config": config_to_table(config)}})
    finally:
        client.close()
    assert reply["ok"], reply
    got = reply["experiment_params"]
    assert got["ramp_s"] == want["ramp_s"]
    assert [{k: pytest.approx(v, rel=1e-12) for k, v in r.items()} for r in want["ramps"]] \
        == got["ramps"]


def test_a_friction_sweep_records_from_the_c_rig(daemon: Rigd, tmp_path: Path):
    """The first 2.5 s of the sweep (the move to its pose), recorded in-process by vsctl's
    recorder: PID on the plan's reference."""
    out = tmp_path / "sweep.mcap"
    config = load_config()
    result = Recorder(config, "friction-sweep", 2.5, out, rig=("127.0.0.1", daemon.port),
                      token=None, arm=False, confirm=None).run()
    assert result.reason == "complete" and result.lost == 0, daemon.log
    log = read_log(out)
    assert log.experiment == "friction-sweep"
    enc = log.channel(S.TOPIC_ENCODER)
    assert len(enc) == 2500
    q = np.asarray(enc["q"], dtype=float)
    pose = config.experiments.friction_sweep.pose
    assert np.abs(q[-1] - np.asarray(pose)).max() < 0.02  # moved to the pose in move_s = 2 s


def test_a_daemon_shutdown_ends_the_trial_and_the_recorder_says_so(rigd_binary: Path,
                                                                   tmp_path: Path):
    out = tmp_path / "shutdown.mcap"
    with rigd(rigd_binary) as d:
        rec = subprocess.Popen(record_cmd(d.port, out, "--duration", "20"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_running(d.port, 0.8)
        d.proc.send_signal(signal.SIGTERM)
        _, stderr = rec.communicate(timeout=60)
    assert rec.returncode == 1, stderr
    assert "the rig daemon shut down during the trial" in stderr.splitlines()[-1]
    log = read_log(out)
    codes = [e["code"] for e in log.events()]
    assert "stopped" in codes and "trial-end" in codes
    n = len(log.channel(S.TOPIC_ENCODER))
    assert 800 <= n < 20000
    assert np.array_equal(log.channel(S.TOPIC_ENCODER).sequence, np.arange(n))
