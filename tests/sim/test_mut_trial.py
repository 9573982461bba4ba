"""simulate_to_file (vsctl.sim.trial) on short trials: the topics a controller's log holds, the
progress it reports (per block, and to its end after a stop at the joint limits), the
tracking tally of a visual servo only, the experiment's parameters with and without a plant
record, the live view paced at real time by default, an existing output kept without
``force``, and the result's fields. Trials of 0.2–0.3 s: seconds with the JIT off (the
mutation runs, docs/testing.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, cast

import pytest

from vsctl import progress
from vsctl.config import load_config
from vsctl.control.trial import make_controller
from vsctl.errors import OutputExistsError
from vsctl.live import server
from vsctl.live.server import LiveView
from vsctl.logio import schemas as S
from vsctl.logio.reader import read_log
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.trial import SIM_TOPICS, TrialProgress, sim_topics, simulate_to_file

# short moves: the speed limits raised so that the rig's speed stop does not end them
SHORT = ["trajectory.pd_init_s=0.1", "experiments.move_s=0.1", "robot.qd_max=[20.0, 20.0]"]


class _Bar:
    """A progress task that keeps what it was told."""

    def __init__(self) -> None:
        self.steps: list[float] = []
        self.closed: list[bool] = []

    def advance(self, n: float = 1) -> None:
        self.steps.append(n)

    def describe(self, text: str) -> None:
        pass

    def set_total(self, total: float) -> None:
        pass

    def close(self, ok: bool) -> None:
        self.closed.append(ok)


class _Reporter:
    def __init__(self) -> None:
        self.tasks: list[tuple[str, float | None, str, _Bar]] = []

    def start(self, label: str, total: float | None, unit: str) -> _Bar:
        bar = _Bar()
        self.tasks.append((label, total, unit, bar))
        return bar


def test_a_log_holds_the_controllers_state_only_when_the_controller_publishes_it():
    config = load_config(overrides=SHORT)
    assert sim_topics(make_controller(config, "visual-servo")) == SIM_TOPICS
    assert S.TOPIC_STATE in SIM_TOPICS
    assert sim_topics(make_controller(config, "pd-hold")) == tuple(
        t for t in SIM_TOPICS if t != S.TOPIC_STATE)


def test_the_progress_advances_by_each_blocks_seconds_and_skips_empty_blocks():
    config = load_config(overrides=SHORT)
    bar = _Bar()
    tp = TrialProgress(bar, 500.0)  # the blocks' rows read at another rate: 2 ms a row
    assert tp.done == 0.0
    for block in trial_blocks(config, 0.25, make_controller(config, "pd-hold"),
                              block_ticks=100):
        tp.take(block)
    assert bar.steps == [0.2, 0.2, 0.1]  # 100, 100, 50 rows; the start and end blocks none
    assert tp.done == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize(("overrides", "advanced"), [
    ([], [0.25, 0.0]),
    (["robot.q_min=[-2.6, 0.95]", "experiments.pd_hold.pose=[-0.2, 1.0]",
      "experiments.friction_sweep.pose=[0.0, 1.0]"], None),
])
def test_the_progress_reaches_the_trials_duration_even_after_a_stop_at_the_limits(
        tmp_path: Path, overrides: list[str], advanced: list[float] | None) -> None:
    """One block: the bar gets the trial's 0.25 s, or the ticks run before the stop then the
    rest of the duration."""
    config = load_config(overrides=[*SHORT, *overrides])
    reporter = _Reporter()
    with progress.reporting(cast(progress.Reporter, reporter)):
        result = simulate_to_file(config, tmp_path / "t.mcap", duration_s=0.25)
    ((label, total, unit, bar),) = reporter.tasks
    assert (label, total, unit, bar.closed) == ("simulating visual-servo", 0.25, "s", [True])
    assert result.duration_s == 0.25
    if advanced is not None:
        assert bar.steps == advanced
    else:
        ran, rest = bar.steps
        assert 0.0 < ran < 0.1 and ran + rest == pytest.approx(0.25, abs=1e-12)
        assert result.counts[S.TOPIC_ENCODER] < 100


def test_only_a_visual_servo_has_a_tracking_tally(tmp_path: Path) -> None:
    config = load_config(overrides=SHORT)
    hold = simulate_to_file(config, tmp_path / "hold.mcap", duration_s=0.2,
                            experiment="pd-hold")
    assert hold.tally is None and hold.tracking() is None
    servo = simulate_to_file(config, tmp_path / "servo.mcap", duration_s=0.2)
    assert servo.tally is not None
    summary = servo.tracking()
    assert summary is not None and summary == servo.tally.summary()


def test_the_experiments_parameters_hold_the_duration_and_the_plant_record_when_given(
        tmp_path: Path) -> None:
    config = load_config(overrides=SHORT)
    plain = simulate_to_file(config, tmp_path / "a.mcap", duration_s=0.2, experiment="pd-hold")
    params = read_log(plain.path).experiment_params
    assert params == {"pose": list(config.experiments.pd_hold.pose), "duration_s": 0.2}
    record: dict[str, Any] = {"source": "a plant file", "sigma0": [1.0, 2.0]}
    given = simulate_to_file(config, tmp_path / "b.mcap", duration_s=0.2,
                             experiment="pd-hold", plant_record=record)
    assert read_log(given.path).experiment_params == {**params, "plant": record}


def test_an_existing_output_is_kept_without_force_and_replaced_with_it(tmp_path: Path) -> None:
    config = load_config(overrides=SHORT)
    out = tmp_path / "t.mcap"
    out.write_bytes(b"recorded")
    with pytest.raises(OutputExistsError, match="exists; pass --force"):
        simulate_to_file(config, out, duration_s=0.2, experiment="pd-hold")
    assert out.read_bytes() == b"recorded"
    simulate_to_file(config, out, duration_s=0.2, experiment="pd-hold", force=True)
    assert read_log(out).experiment == "pd-hold"


def test_the_result_holds_its_counts_and_its_wall_time_and_is_frozen(tmp_path: Path) -> None:
    import time

    config = load_config(overrides=SHORT)
    start = time.perf_counter()
    result = simulate_to_file(config, tmp_path / "t.mcap", duration_s=0.2,
                              experiment="pd-hold", keep=(S.TOPIC_ENCODER,))
    wall = time.perf_counter() - start
    assert 0.0 < result.wall_s <= wall
    assert result.counts[S.TOPIC_ENCODER] == 200
    assert result.log is not None and set(result.log.channels) == {S.TOPIC_ENCODER}
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.wall_s = 0.0  # type: ignore[misc]


class _Clock:
    """perf_counter and sleep of a clock that moves only when slept on."""

    def __init__(self) -> None:
        self.now = 100.0

    def perf_counter(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.now += s


class _View:
    def __init__(self) -> None:
        self.times: list[int] = []

    def publish(self, topic: str, log_time_ns: int, message: object) -> None:
        self.times.append(log_time_ns)


def test_the_live_view_gets_every_message_paced_at_real_time_by_default(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    clock = _Clock()
    monkeypatch.setattr(server, "time", clock)
    view = _View()
    config = load_config(overrides=SHORT)
    result = simulate_to_file(config, tmp_path / "t.mcap", duration_s=0.2,
                              experiment="pd-hold", live=cast(LiveView, view))
    assert len(view.times) == sum(result.counts.values())
    span = (max(view.times) - min(view.times)) / 1e9
    assert 0.19 < span < 0.21
    assert clock.now - 100.0 == pytest.approx(span, abs=2e-3)  # slept the trial's span


def test_the_progress_never_moves_back_when_the_ticks_round_past_the_duration(
        tmp_path: Path) -> None:
    """0.2496 s is round(249.6) = 250 ticks: the bar gets the 0.25 s the ticks ran, then
    nothing (not −0.4 ms to land on the duration)."""
    reporter = _Reporter()
    with progress.reporting(cast(progress.Reporter, reporter)):
        simulate_to_file(load_config(overrides=SHORT), tmp_path / "t.mcap", duration_s=0.2496,
                         experiment="pd-hold")
    ((_, total, _, bar),) = reporter.tasks
    assert total == 0.2496 and bar.steps == [0.25, 0.0]
