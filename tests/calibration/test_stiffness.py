"""The plant file's σ0 where the ramps bound it only (vsctl.calibration.stiffness): chosen by
closed-loop replay of the visual-servo trial."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vsctl.analysis.twin_gate import GATE_TOPICS
from vsctl.calibration import stiffness
from vsctl.calibration.draw import draw_plant
from vsctl.calibration.lab_logs import write_lab_log
from vsctl.calibration.plant_file import plant_text
from vsctl.config.load import config_from_table, config_to_table, load_config, merge
from vsctl.logio.reader import read_log

DEMO_SEED = 28  # `vsctl demo`'s default plant: joint 2's bristles deflect 2.7 counts at Fs
DELTA = 2 * math.pi / 8192
TRIAL_S = 12.0


def plant_tables(drawn: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The drawn plant as plant-file tables (its [sim] noise seed left out)."""
    return {"robot": dict(drawn["robot"]), "friction": dict(drawn["friction"]),
            "camera": dict(drawn["camera"]),
            "sim": {k: v for k, v in drawn["sim"].items() if k != "seed"}}


def text_of(plant: dict[str, dict[str, Any]]) -> str:
    return plant_text(plant, [], [])


@pytest.fixture(scope="module")
def servo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """A visual-servo trial on the demo's default plant, logged with the nominal
    configuration."""
    firmware = load_config()
    drawn = draw_plant(np.random.default_rng(DEMO_SEED))
    plant = config_from_table(merge(config_to_table(firmware), drawn))
    out = tmp_path_factory.mktemp("servo") / "circle.mcap"
    write_lab_log(plant, firmware, "visual-servo", out, duration_s=TRIAL_S)
    return out, drawn


def test_the_true_plant_replays_the_torque_closer_than_a_softer_sigma0(servo):
    path, drawn = servo
    log = read_log(path, GATE_TOPICS)
    true = plant_tables(drawn)
    soft = plant_tables(drawn)
    soft["friction"]["sigma0"] = [drawn["friction"]["sigma0"][0], 40.0]  # the nominal
    assert (stiffness.replay_torque_gap(log, text_of(true), 1)
            < 0.8 * stiffness.replay_torque_gap(log, text_of(soft), 1))


def test_a_bounded_sigma0_is_chosen_stiffer_than_the_nominal(servo):
    path, drawn = servo
    log = read_log(path, GATE_TOPICS)
    plant = plant_tables(drawn)
    plant["friction"]["sigma0"] = [drawn["friction"]["sigma0"][0], 40.0]  # bound-raised nominal
    fs = drawn["friction"]["fs"][1]
    s0, note = stiffness.choose_sigma0(log, plant, 1, 17.2, fs, DELTA, text_of)
    true = drawn["friction"]["sigma0"][1]
    # the candidates are Fs/(n·Δ), n = 0.5 … 12 counts, and 40: within a factor 2 of the truth
    assert true / 2 <= s0 <= 2 * true
    assert s0 in [40.0, *(fs / (n * DELTA) for n in stiffness.SPANS)]
    assert "bound σ0 only (≥ 17.2)" in note and "40 → " in note
    assert plant["friction"]["sigma0"][1] == 40.0  # the caller's plant is not changed


def test_candidates_below_the_bound_are_not_tried(servo, monkeypatch):
    path, drawn = servo
    log = read_log(path, GATE_TOPICS)
    tried: list[float] = []

    def gap(_log: Any, text: str, joint: int) -> float:
        s0 = float(text.split("sigma0 = [")[1].split("]")[0].split(",")[joint])
        tried.append(s0)
        return abs(math.log(s0 / 100.0))  # least at σ0 = 100

    monkeypatch.setattr(stiffness, "replay_torque_gap", gap)
    plant = plant_tables(drawn)
    fs = 0.36
    bound = fs / (2.5 * DELTA)
    s0, _ = stiffness.choose_sigma0(log, plant, 1, bound, fs, DELTA, text_of)
    assert min(tried) == pytest.approx(min(plant["friction"]["sigma0"][1], fs / (2 * DELTA)))
    assert all(t > bound for t in tried if t != plant["friction"]["sigma0"][1])
    assert s0 == min(tried, key=lambda t: abs(math.log(t / 100.0)))
