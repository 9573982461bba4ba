"""``vsctl replay``: open loop reproduces the firmware; closed loop answers what-if."""

from pathlib import Path

import numpy as np
import orjson
import pytest

from tests.helpers import run
from vsctl.analysis.tracking import tracking_summary
from vsctl.errors import LogError
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.writer import TrialMetadata, write_trial
from vsctl.replay import open_loop, replay_config
from vsctl.samples import EncoderSample, TickBlock, TorqueSample


def test_open_loop_reproduces_every_logged_torque(paper_log, capsys):
    code, out, _ = run(["replay", str(paper_log), "--json"], capsys)
    assert code == 0
    doc = orjson.loads(out)
    assert doc["mode"] == "open-loop" and doc["ticks"] == 30000
    assert max(doc["tau_max_abs_error"]) <= 1e-6
    assert doc["first_divergence_tick"] is None
    assert set(doc) >= {"tau_rms_error", "wall_s"}


def test_a_changed_gain_is_found_at_the_first_diverging_tick(short_log):
    log = read_log(short_log)
    config = replay_config(log, overrides=["controller.kd=[20, 1.7]"])
    result = open_loop(log, config)
    d = result.divergence
    assert d is not None
    # Kd only acts once the visual servo starts (PD initialisation ends at 0.5 s)
    assert d.tick == round(log.config.trajectory.pd_init_s * 1000)
    assert d.state["mode"] == "visual-servo"
    assert result.tau_max_abs_error[1] > 1e-6


def test_open_loop_output_is_a_log_with_the_replayed_torques(short_log, tmp_path: Path):
    out = tmp_path / "replayed.mcap"
    log = read_log(short_log)
    open_loop(log, replay_config(log), output=out)
    rep = read_log(out)
    assert np.array_equal(rep.channel(S.TOPIC_TORQUE)["tau"], log.channel(S.TOPIC_TORQUE)["tau"])
    assert len(rep.channel(S.TOPIC_STATE)) == len(log.channel(S.TOPIC_STATE))
    for ch in rep.channels.values():
        assert np.array_equal(ch.sequence, np.arange(len(ch)))
    assert rep.experiment_params["replay"]["mode"] == "open-loop"


def test_closed_loop_reproduces_metrics_and_answers_what_if(paper_log, tmp_path, capsys):
    same = tmp_path / "same.mcap"
    code, out, _ = run(["replay", str(paper_log), "--closed-loop", "-o", str(same), "--json"],
                       capsys)
    assert code == 0
    doc = orjson.loads(out)
    orig, rep = doc["original"], doc["replayed"]
    assert abs(rep["rms_last10_px"] - orig["rms_last10_px"]) < 0.25
    assert abs(rep["rms_px"] - orig["rms_px"]) < 0.25
    weak = tmp_path / "weak.mcap"
    code, out, _ = run(["replay", str(paper_log), "--closed-loop", "-o", str(weak),
                        "--set", "controller.kd=[10,1]", "--json"], capsys)
    assert code == 0
    doc = orjson.loads(out)
    assert doc["replayed"]["max_abs_tau"] != doc["original"]["max_abs_tau"]
    weak_log = read_log(weak)
    assert weak_log.config.controller.kd == (10.0, 1.0)
    assert len(weak_log.channel(S.TOPIC_ENCODER)) == 30000
    assert tracking_summary(weak_log).rms_px != orig["rms_px"]


def _log_without_camera(path: Path, config: dict) -> Path:  # type: ignore[type-arg]
    """A rig-style visual-servo log whose firmware recorded encoders and torques only."""
    samples = [EncoderSample(k, k / 1000, (0, 0), (0.0, 0.0), (0.0, 0.0)) for k in range(10)]
    samples += [TorqueSample(k, k / 1000, (0.0, 0.0), (0.0, 0.0), (0, 0)) for k in range(10)]
    write_trial(path, [TickBlock.of(samples)], TrialMetadata("visual-servo", "rig", "lab", config))
    return path


def test_missing_camera_is_refused(short_log, tmp_path, capsys):
    path = _log_without_camera(tmp_path / "nocam.mcap", read_log(short_log).rig_config_table)
    code, _, err = run(["replay", str(path)], capsys)
    assert code == 2
    assert err.strip().endswith("the log has no /rig/camera channel, which replay (the "
                                "controller's image feedback) needs")


def test_unknown_controller_kind_is_refused(short_log, tmp_path):
    table = read_log(short_log).rig_config_table
    table = {**table, "controller": {**table["controller"], "kind": "pid-visual"}}
    path = _log_without_camera(tmp_path / "pid.mcap", table)
    with pytest.raises(LogError, match="controller kind 'pid-visual' is not implemented"):
        replay_config(read_log(path))


def test_incomplete_configuration_is_refused(tmp_path, capsys):
    path = _log_without_camera(tmp_path / "partial.mcap", {"rates": {"control_hz": 1000.0}})
    code, _, err = run(["replay", str(path)], capsys)
    assert code == 2 and "not a complete vsctl configuration" in err


def test_closed_loop_needs_an_output(short_log, capsys):
    code, _, err = run(["replay", str(short_log), "--closed-loop"], capsys)
    assert code == 2 and "-o OUT.mcap" in err


class _Collecting:
    """A live view that keeps what it is served."""

    def __init__(self) -> None:
        self.served: list[tuple[str, int, bytes]] = []

    def publish(self, topic: str, log_time_ns: int, message: bytes) -> None:
        self.served.append((topic, log_time_ns, message))


@pytest.mark.parametrize("to_file", [True, False], ids=["with -o", "live only"])
def test_a_live_replay_serves_the_messages_the_replayed_file_gets(short_log, tmp_path: Path,
                                                                  to_file: bool):
    from mcap.reader import make_reader

    log = read_log(short_log)
    out = tmp_path / "replayed.mcap"
    open_loop(log, replay_config(log), output=out)
    view = _Collecting()
    open_loop(log, replay_config(log), output=tmp_path / "again.mcap" if to_file else None,
              live=view, speed=None)  # type: ignore[arg-type]
    with open(out, "rb") as f:
        written = [(c.topic, m.log_time, m.data)
                   for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    assert view.served == written and len(written) > 3 * 3000
    assert (tmp_path / "again.mcap").exists() == to_file
