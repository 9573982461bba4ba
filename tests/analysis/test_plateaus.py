"""A friction sweep's plateaus measured and each rejection rule run, on constructed joint data.

The shipped sweep's plateaus are all steady, so no test of the identification ever ran the rule
that rejects a plateau not at steady speed, nor the stick-slip one on a real plateau. Here joint
2 moves at a known speed (its angle exactly v·t), joint 1 stands still, and the offline velocity
``v`` is made steady, unsteady, stopping or saturated at will.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from vsctl.analysis.friction.logdata import JointData
from vsctl.analysis.friction.plateaus import MAX_REL_STD, STICK_FRACTION, measure_plateau

FS = 1000.0
DELTA = 2 * math.pi / 8192
N = 3000
T = np.arange(N) / FS
V = 0.2  # rad/s, joint 2


def joint_data(v2: np.ndarray, saturated: np.ndarray | None = None, speed: float = V
               ) -> JointData:
    q = np.column_stack([np.full(N, 0.1), speed * T - 0.3])
    v = np.column_stack([np.zeros(N), v2])
    tau = np.column_stack([np.full(N, 0.05), 0.2 + 0.01 * np.sin(T)])
    sat = np.zeros((N, 2), dtype=bool) if saturated is None else saturated
    log: Any = None  # measure_plateau reads the arrays only
    return JointData(T, q, v, tau, sat, DELTA, FS, "constructed", log)


def wobble(rel_std: float, speed: float = V) -> np.ndarray:
    """speed with a 7 Hz sinusoid of std rel_std·speed (a whole number of periods)."""
    return speed + rel_std * speed * math.sqrt(2) * np.sin(2 * math.pi * 7.0 * T)


def test_a_steady_plateau_is_used_and_measured_from_its_position_change():
    p = measure_plateau(joint_data(wobble(0.1)), 1, 0.5, 2.5)
    assert p.rejected is None and p.joint == 2
    assert p.velocity == pytest.approx(V, rel=1e-9)  # from q, not from the wobbling v
    # the start skipped: 20 % of the window (0.4 s, 80 mrad ≫ 24 counts)
    assert p.t_start == pytest.approx(0.9) and p.t_end == 2.5
    assert p.counts == pytest.approx(V * (2.5 - 0.9) / DELTA, rel=1e-3)
    assert p.torque == pytest.approx(0.2 + 0.01 * np.mean(np.sin(T[900:2501])), abs=1e-3)


@pytest.mark.parametrize("speed", [V, -V])
def test_a_plateau_whose_speed_wanders_is_rejected_as_not_steady(speed: float):
    assert MAX_REL_STD == 0.25
    rejected = measure_plateau(joint_data(wobble(0.27, speed), speed=speed), 1, 0.5, 2.5)
    assert rejected.rejected == "not at steady speed (velocity std 27 % of the mean)"
    assert rejected.velocity == pytest.approx(speed, rel=1e-9)
    kept = measure_plateau(joint_data(wobble(0.23, speed), speed=speed), 1, 0.5, 2.5)
    assert kept.rejected is None


def test_a_plateau_that_stops_on_more_than_five_percent_of_its_ticks_is_stick_slip():
    assert STICK_FRACTION == 0.05

    def stopping(share: float) -> np.ndarray:
        v = np.full(N, V)
        window = np.arange(900, 2501)
        v[window[: round(share * len(window))]] = 0.0  # stopped (< 0.2·|v|)
        return v

    p = measure_plateau(joint_data(stopping(0.07)), 1, 0.5, 2.5)
    assert p.rejected == "stick-slip: the joint stops or reverses within the plateau"
    assert measure_plateau(joint_data(stopping(0.03)), 1, 0.5, 2.5).rejected is None


def test_saturation_of_this_joint_rejects_the_plateau_and_of_the_other_does_not():
    sat = np.zeros((N, 2), dtype=bool)
    sat[2000, 0] = True  # joint 1 saturated: not this plateau's business
    assert measure_plateau(joint_data(np.full(N, V), sat), 1, 0.5, 2.5).rejected is None
    sat[2000, 1] = True
    p = measure_plateau(joint_data(np.full(N, V), sat), 1, 0.5, 2.5)
    assert p.rejected == "torque saturated"
    sat[2000, 1] = False
    sat[600, 1] = True  # in the skipped start: not measured, not rejected
    assert measure_plateau(joint_data(np.full(N, V), sat), 1, 0.5, 2.5).rejected is None


def test_too_few_counts_and_too_few_ticks_are_rejected():
    slow = 8 * DELTA / 1.6  # 8 counts over the measured 1.6 s
    p = measure_plateau(joint_data(np.full(N, slow), speed=slow), 1, 0.5, 2.5, settle_counts=0)
    assert p.rejected == f"travels {p.counts:.1f} encoder counts (< 10)"
    assert 7.5 < p.counts < 8.5
    # never travels the settle distance: nothing is left to measure
    p = measure_plateau(joint_data(np.full(N, slow), speed=slow), 1, 0.5, 2.5)
    assert p.rejected == "shorter than 10 ticks"
