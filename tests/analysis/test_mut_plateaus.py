"""The sweep's plateaus found, measured and kept, against answers known by construction.

tests/analysis/test_plateaus.py runs each rejection rule; the identification's own tests reach
the search for plateaus (:func:`detect_plateaus`), the distance from the last reversal and the
direction filter only through whole sweeps. Here each is checked on constructed joint data:
a smoothed velocity set tick by tick (``v_avg``, which :class:`JointData` caches — given here
instead of computed, so that a rule's edge can be hit exactly), angles that are exact lines
or a V, a velocity ramp of known slope, and each rule's threshold exactly.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from vsctl.analysis.friction.logdata import JointData
from vsctl.analysis.friction.plateaus import (
    MIN_PLATEAU_COUNTS,
    STICK_FRACTION,
    detect_plateaus,
    distance_from_reversal,
    measure_all,
    measure_plateau,
)

FS = 1000.0
N = 3000
T = np.arange(N) / FS
DELTA = 2 * math.pi / 8192
V = 0.2


def data(q2: np.ndarray, v2: np.ndarray, tau2: np.ndarray | None = None,
         v_avg2: np.ndarray | None = None, delta: float = DELTA, source: str = "constructed"
         ) -> JointData:
    """Joint 2 as given; joint 1 moving on its own (0.35 rad/s, another torque), so that a
    joint mixed up shows."""
    q = np.column_stack([0.35 * T - 1.0, q2])
    v = np.column_stack([np.full(N, 0.35), v2])
    tau = np.column_stack([np.full(N, -0.4), 0.2 + 0.01 * T if tau2 is None else tau2])
    log: Any = None  # the plateau functions read the arrays only
    d = JointData(T, q, v, tau, np.zeros((N, 2), dtype=bool), delta, FS, source, log)
    if v_avg2 is not None:  # the cached smoothed velocity, given (cached_property's slot)
        d.__dict__["v_avg"] = np.column_stack([np.full(N, 0.35), v_avg2])
    return d


def found(v_avg2: np.ndarray, min_s: float = 0.4, rel_tol: float = 0.125
          ) -> list[tuple[int, float, float]]:
    return detect_plateaus(data(np.zeros(N), v_avg2, v_avg2=v_avg2), 1, min_s, rel_tol)


def stretches() -> np.ndarray:
    """0.25 rad/s over ticks 500–1499 (one step of it exactly 1/8 higher), −0.1 over
    1800–2199 (0.35 s of steps: short), 0.5 from 2400 to the end."""
    v = np.zeros(N)
    v[500:1500] = 0.25
    v[1000:1050] = 0.28125  # 0.25·(1 + 0.125): exactly at rel_tol
    v[1800:2200] = -0.1
    v[2400:] = 0.5
    return v


def test_plateaus_are_found_from_their_first_to_their_last_step_and_to_the_log_s_end():
    assert found(stretches()) == [(1, 0.5, 1.45), (1, 2.4, 2.95)]


def test_by_default_a_plateau_lasts_0_4_s_within_8_percent():
    v = stretches()
    v[1000:1050] = 0.26  # 4 % off: within
    d = data(np.zeros(N), v, v_avg2=v)
    assert detect_plateaus(d, 1) == [(1, 0.5, 1.45), (1, 2.4, 2.95)]
    v[1000:1050] = 0.28  # 12 % off: beyond (and what follows it, 1.05–1.45, under 0.4 s)
    v[1800:2250] = -0.1  # now 0.4 s from its first step to its last
    d = data(np.zeros(N), v, v_avg2=v)
    assert detect_plateaus(d, 1) == [(1, 0.5, 0.95), (1, 1.8, 2.2), (1, 2.4, 2.95)]


def test_a_step_exactly_rel_tol_off_the_reference_stays_and_one_past_it_splits():
    v = stretches()
    v[1000:1050] = math.nextafter(0.28125, 1.0)
    assert found(v) == [(1, 0.5, 0.95), (1, 1.0, 1.45), (1, 2.4, 2.95)]


def test_a_plateau_exactly_min_s_long_is_kept():
    shortest = float(T[2150] - T[1800])  # the −0.1 stretch, its first step to its last
    assert found(stretches(), min_s=shortest) == [(1, 0.5, 1.45), (1, 1.8, 2.15),
                                                  (1, 2.4, 2.95)]
    assert found(stretches(), min_s=math.nextafter(shortest, 1.0)) == [(1, 0.5, 1.45),
                                                                        (1, 2.4, 2.95)]


def test_moving_means_faster_than_two_counts_a_second():
    assert found(np.full(N, 2 * DELTA)) == []
    assert found(np.full(N, -math.nextafter(2 * DELTA, 1.0))) == [(1, 0.0, 2.95)]


def test_a_reversal_ends_a_plateau_even_within_the_tolerance():
    v = np.where(T < 1.5, 0.25, -0.25)
    assert found(v, rel_tol=3.0) == [(1, 0.0, 1.45), (1, 1.5, 2.95)]


def test_the_search_steps_by_a_twentieth_of_a_second_or_by_one_tick():
    d = data(np.zeros(N), np.zeros(N), v_avg2=np.where(T >= 1.013, 0.25, 0.0))
    assert detect_plateaus(d, 1, 0.4, 0.125) == [(1, 1.05, 2.95)]  # steps of 50 ticks
    slow = JointData(np.arange(60) / 20.0, d.q[::50], d.v[::50], d.tau[::50],
                     d.saturated[::50], DELTA, 20.0, "20 Hz", d.log)  # int(0.05·20) = 1 tick
    slow.__dict__["v_avg"] = np.column_stack([np.full(60, 0.35),
                                              np.where(np.arange(60) >= 7, 0.25, 0.0)])
    assert detect_plateaus(slow, 1, 0.4, 0.125) == [(1, 0.35, 2.95)]


# --- one plateau measured -------------------------------------------------------------------


def trapezoid_mean(x: np.ndarray, edge: int) -> float:
    """The weighted mean with weights (k + ½)/edge rising over the first ``edge`` ticks,
    1 between, falling over the last ``edge``."""
    w = np.ones(len(x))
    for k in range(edge):
        w[k] = w[len(x) - 1 - k] = (k + 0.5) / edge
    return float(np.sum(w * x) / np.sum(w))


@pytest.mark.parametrize("t1,edge", [(2.5, 160), (0.556, 5)])  # 1601 ticks, 45 ticks
def test_the_acceleration_is_a_velocity_ramp_s_slope_and_the_torque_its_trapezoid_mean(
        t1: float, edge: int):
    slope = 0.03  # rad/s²
    tau = 0.2 + 0.05 * (T - 1.3) ** 2 + 0.01 * np.sin(40 * T)
    d = data(V * T - 0.3, V + slope * T, tau, delta=1e-6)
    p = measure_plateau(d, 1, 0.5, t1)
    idx = d.ticks(p.t_start, p.t_end)
    assert max(5, len(idx) // 10) == edge
    assert p.accel == pytest.approx(slope, rel=1e-9)
    assert p.torque == pytest.approx(trapezoid_mean(tau[idx], edge), rel=1e-12)


def test_a_slow_plateau_is_measured_only_after_the_settle_distance():
    speed = 0.01  # rad/s: 12 counts take 1.2 s, more than 20 % of the window
    d = data(speed * T - 0.3, np.full(N, speed), delta=1e-3)
    p = measure_plateau(d, 1, 0.5, 2.9, settle_counts=12)
    # the first tick at least 12 mrad past the window's first (tick 500, q exactly linear)
    first = 500 + next(k for k in range(N) if abs(d.q[500 + k, 1] - d.q[500, 1]) >= 12e-3)
    assert 1699 <= first <= 1701
    assert p.t_start == T[first]
    p20 = measure_plateau(d, 1, 0.5, 2.9, settle_counts=1)  # 1 mrad: the 20 % rule
    assert p20.t_start == pytest.approx(0.5 + 0.2 * 2.4, abs=1e-12)


def test_exactly_ten_ticks_are_measured_and_nine_are_too_few():
    d = data(V * T - 0.3, np.full(N, V))
    ten = measure_plateau(d, 1, 0.9885, 1.0, settle_counts=0)
    assert len(d.ticks(ten.t_start, ten.t_end)) == 10
    assert ten.rejected is not None and ten.rejected.startswith("travels")  # 2 counts
    assert ten.velocity == pytest.approx(V, rel=1e-9)
    nine = measure_plateau(d, 1, 0.99, 1.0, settle_counts=0)
    assert nine.rejected == "shorter than 10 ticks"
    assert nine.velocity == nine.torque == nine.accel == nine.counts == 0.0


def test_a_plateau_of_exactly_ten_counts_is_used_and_of_nine_is_not():
    delta = 2.0**-12  # counts × delta exact
    rate = 6.25  # counts a second
    d = data(delta * np.floor(rate * T), np.full(N, rate * delta), delta=delta)
    ten = measure_plateau(d, 1, 0.5, 2.5, settle_counts=0)  # ticks 0.9 … 2.5: 5 → 15
    assert MIN_PLATEAU_COUNTS == 10
    assert ten.counts == 10.0 and ten.rejected is None
    nine = measure_plateau(d, 1, 0.5, 2.35, settle_counts=0)  # 0.87 … 2.35: 5 → 14
    assert nine.counts == 9.0
    assert nine.rejected == "travels 9.0 encoder counts (< 10)"


def test_stopped_on_exactly_five_percent_of_its_ticks_is_not_yet_stick_slip():
    d = data(V * T - 0.3, np.full(N, V))
    p = measure_plateau(d, 1, 0.5, 2.499)
    idx = d.ticks(p.t_start, p.t_end)
    assert len(idx) == 1600
    v = np.full(N, V)
    v[idx[100:100 + 80]] = 0.0  # 80 of 1600 = 0.05 exactly
    assert STICK_FRACTION == 0.05
    assert measure_plateau(data(V * T - 0.3, v), 1, 0.5, 2.499).rejected is None
    v[idx[180]] = 0.1 * V  # one more below 0.2·v
    assert measure_plateau(data(V * T - 0.3, v), 1, 0.5, 2.499).rejected == (
        "stick-slip: the joint stops or reverses within the plateau")


# --- the last reversal and the direction ----------------------------------------------------


def v_shape(sign: float, back: float = 1.0) -> JointData:
    """The joint moves at −sign·back·V until t = 1 s, then at sign·V: a V-shaped angle whose
    turning point is at t = 1 s, q = 0.1."""
    before = T < 1.0
    q = 0.1 + sign * V * np.where(before, back * (1.0 - T), T - 1.0)
    v = sign * V * np.where(before, -back, 1.0)
    return data(q, v)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_distance_from_reversal_is_the_way_travelled_since_the_turning_point(sign: float):
    d = v_shape(sign)
    p = measure_plateau(d, 1, 1.2, 2.8)
    assert p.t_start == pytest.approx(1.52)
    k = int(d.ticks(p.t_start, p.t_end)[0])
    assert p.from_reversal == pytest.approx(abs(d.q[k, 1] - 0.1), rel=1e-12)
    assert p.from_reversal == pytest.approx(V * (T[k] - 1.0), rel=1e-9)
    assert distance_from_reversal(d, 1, k, sign * V) == p.from_reversal
    # seen from joint 1, which never turned: no reversal
    assert distance_from_reversal(d, 0, k, 0.35) is None


def test_a_turn_slower_than_a_quarter_of_the_speed_is_no_reversal():
    k = 1520
    assert distance_from_reversal(v_shape(1.0, back=0.2), 1, k, V) is None
    slow_turn = distance_from_reversal(v_shape(1.0, back=0.3), 1, k, V)
    assert slow_turn == pytest.approx(0.52 * V, rel=1e-9)
    # exactly a quarter: not faster than it, so no reversal
    edge = v_shape(1.0, back=0.3)
    edge.__dict__["v_avg"] = np.column_stack([np.full(N, 0.35),
                                              np.where(T < 1.0, -0.25 * V, V)])
    assert distance_from_reversal(edge, 1, k, V) is None
    edge.__dict__["v_avg"][999, 1] = math.nextafter(-0.25 * V, -1.0)
    assert distance_from_reversal(edge, 1, k, V) == pytest.approx(0.52 * V, rel=1e-9)


def test_the_plateaus_of_every_span_are_measured_in_order_and_filtered_by_direction():
    a, b = v_shape(1.0), v_shape(-1.0)
    spans = [(a, [(0.1, 0.9), (1.2, 2.8)]), (b, [(1.3, 2.9)])]
    every = measure_all(spans, 1, "both", 100.0)
    assert every == [measure_plateau(a, 1, 0.1, 0.9, 100.0), measure_plateau(a, 1, 1.2, 2.8, 100.0),
                     measure_plateau(b, 1, 1.3, 2.9, 100.0)]
    assert [math.copysign(1, p.velocity) for p in every] == [-1, 1, -1]
    assert every[0].t_start != measure_plateau(a, 1, 0.1, 0.9).t_start  # settle 100 used
    assert measure_all(spans, 1, "positive", 100.0) == [every[1]]
    assert measure_all(spans, 1, "negative", 100.0) == [every[0], every[2]]


def test_at_its_own_turning_point_the_joint_is_no_distance_past_it():
    assert distance_from_reversal(v_shape(1.0), 1, 1000, V) == 0.0  # q[1000] is the minimum
    assert distance_from_reversal(v_shape(-1.0), 1, 1000, -V) == 0.0


def square(low: float, high: float) -> JointData:
    """Joint 2 at exactly 0.25 rad/s (ticks of 1/1024 s, angles multiples of 2⁻¹²: all exact),
    its offline velocity alternating low·0.25, high·0.25 tick by tick."""
    t = np.arange(N) / 1024.0
    q = np.column_stack([0.35 * t, 0.25 * t])
    v = np.column_stack([np.full(N, 0.35), np.where(np.arange(N) % 2 == 0, high, low) * 0.25])
    tau = np.column_stack([np.full(N, -0.4), np.full(N, 0.2)])
    log: Any = None
    return JointData(t, q, v, tau, np.zeros((N, 2), dtype=bool), DELTA, 1024.0, "square", log)


def test_a_velocity_std_of_exactly_a_quarter_of_the_speed_is_still_steady():
    d = square(0.75, 1.25)  # std exactly 0.0625 = 0.25 · 0.25
    p = measure_plateau(d, 1, 0.5, 2.5 - 1 / 1024)  # an even number of ticks
    idx = d.ticks(p.t_start, p.t_end)
    assert p.velocity == 0.25 and len(idx) % 2 == 0
    assert np.std(d.v[idx, 1]) == 0.0625
    assert p.rejected is None
    wide = measure_plateau(square(0.4, 1.6), 1, 0.5, 2.5)  # 60 %
    assert wide.rejected == "not at steady speed (velocity std 60 % of the mean)"
