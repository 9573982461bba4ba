"""A log's encoder and torque as friction identification reads them, against answers known by
construction.

The identification's own tests reach :mod:`vsctl.analysis.friction.logdata` only through whole
simulated sweeps, where every joint is configured alike and no channel is damaged. Here a
stand-in log (the four attributes the module reads) carries constructed channels with unequal
joints, and each function is checked against a reference written out independently: the
smoothed velocity as an explicit loop of window means, the tick windows as the boolean mask
they replace, the offline velocity as scipy's ``filtfilt`` of its ``butter`` design, each error
on the one entry that breaks it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import signal

from vsctl.analysis.friction.logdata import (
    JointData,
    encoder_torque,
    joint_data,
    listed_bristle,
    listed_ramps,
)
from vsctl.errors import LogError
from vsctl.logio import schemas as S


class Channel:
    """A channel: named columns of equal length."""

    def __init__(self, **cols: Any) -> None:
        self.cols = {k: np.asarray(v) for k, v in cols.items()}

    def __len__(self) -> int:
        return len(next(iter(self.cols.values())))

    def __getitem__(self, key: str) -> Any:
        return self.cols[key]


class FakeLog:
    """What logdata reads of a TrialLog: channel(), rig_config_table, path, experiment_params."""

    def __init__(self, enc: Channel, tq: Channel, table: dict[str, Any] | None = None,
                 params: dict[str, Any] | None = None) -> None:
        self.channels = {S.TOPIC_ENCODER: enc, S.TOPIC_TORQUE: tq}
        self.rig_config_table = table if table is not None else {
            "encoder": {"cpr": 4096}, "rates": {"control_hz": 500},
            "robot": {"tau_max": [3.5, 1.25]}}
        self.path = Path("/logs/constructed.mcap")
        self.experiment_params = params if params is not None else {}

    def channel(self, topic: str, needed_for: str = "") -> Channel:
        return self.channels[topic]


N = 200
FS = 500.0


def channels(n: int = N) -> tuple[Channel, Channel]:
    t = np.arange(n) / FS
    counts = np.column_stack([np.round(300 * np.sin(7 * t)), np.round(-80 * t * t * 50)])
    tau = np.column_stack([0.3 * np.cos(5 * t), -0.1 - 0.02 * t])
    demand = tau.copy()
    return Channel(t=t, counts=counts), Channel(t=t, tau=tau, tau_demand=demand)


def log_with(**changes: Any) -> FakeLog:
    enc, tq = channels()
    for k, v in changes.items():
        (enc if k == "counts" else tq).cols[k] = v
    return FakeLog(enc, tq)


def jd(t: np.ndarray, v: np.ndarray | None = None, fs: float = FS) -> JointData:
    n = len(t)
    v = np.zeros((n, 2)) if v is None else v
    z = np.zeros((n, 2))
    log: Any = None
    return JointData(t, z, v, z, z.astype(bool), 1e-3, fs, "constructed", log)


# --- JointData ---------------------------------------------------------------------------------

def window_means(x: np.ndarray, n: int) -> np.ndarray:
    """np.convolve(x, ones(n)/n, "same") written out: the sum over n//2 ticks before and
    (n − 1)//2 after each tick, divided by n (beyond the log's ends nothing is added)."""
    out = np.empty(len(x))
    before, after = n // 2, (n - 1) // 2
    for i in range(len(x)):
        lo, hi = max(0, i - before), min(len(x), i + after + 1)
        out[i] = x[lo:hi].sum() / n
    return out


@pytest.mark.parametrize(("fs", "n"), [(500.0, 50), (1000.0, 100), (35.0, 3), (20.0, 3)])
def test_the_smoothed_velocity_is_a_0_1_s_window_mean_of_each_joint_at_least_3_ticks(fs, n):
    rng = np.random.default_rng(4)
    t = np.arange(300) / fs
    v = np.column_stack([rng.normal(0.2, 0.05, 300), rng.normal(-0.7, 0.3, 300)])
    got = jd(t, v, fs).v_avg
    assert got.shape == (300, 2)
    for j in (0, 1):
        np.testing.assert_allclose(got[:, j], window_means(v[:, j], n), rtol=1e-12, atol=1e-15)


def test_joint_data_is_frozen_so_its_cached_smoothed_velocity_cannot_go_stale():
    d = jd(np.arange(10) * 0.01)
    _ = d.v_avg
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.v = np.ones((10, 2))  # type: ignore[misc]


def test_times_with_equal_neighbours_are_sorted_and_one_step_back_is_not():
    assert jd(np.array([0.0, 0.1, 0.1, 0.2])).t_sorted
    assert not jd(np.array([0.0, 0.2, 0.1, 0.3])).t_sorted


@pytest.mark.parametrize("t", [
    np.arange(40) * 0.01,  # sorted
    np.r_[np.arange(20) * 0.01, np.arange(20) * 0.01],  # two passes: not sorted
    np.r_[0.0, 0.05, 0.05, 0.05, np.arange(4, 30) * 0.0125],  # sorted, with ties
])
@pytest.mark.parametrize(("t0", "t1"), [(0.05, 0.1), (0.0, 0.39), (0.049, 0.051), (0.1, 0.05),
                                        (-1.0, 0.0), (0.39, 2.0), (0.5, 0.6)])
@pytest.mark.parametrize("closed", [True, False])
def test_the_ticks_of_a_window_are_the_mask_s_indices(t, t0, t1, closed):
    upper = t <= t1 if closed else t < t1
    want = np.nonzero((t >= t0) & upper)[0]
    got = jd(t).ticks(t0, t1, closed)
    assert got.dtype.kind == "i"
    np.testing.assert_array_equal(got, want)


def test_a_window_s_ends_on_a_tick_count_in_closed_and_only_its_start_open():
    t = np.arange(10) * 0.5
    d = jd(t)
    assert d.ticks(1.0, 2.0).tolist() == [2, 3, 4]
    assert d.ticks(1.0, 2.0, closed=False).tolist() == [2, 3]
    assert d.ticks(2.0, 1.0).tolist() == []


# --- encoder_torque and joint_data -----------------------------------------------------------

def test_encoder_and_torque_are_read_with_their_configuration():
    log = log_with()
    e = encoder_torque(log, "the test")  # type: ignore[arg-type]
    enc, tq = log.channels[S.TOPIC_ENCODER], log.channels[S.TOPIC_TORQUE]
    np.testing.assert_array_equal(e.t, enc["t"])
    np.testing.assert_array_equal(e.counts, enc["counts"])
    np.testing.assert_array_equal(e.tau, tq["tau"])
    np.testing.assert_array_equal(e.demand, tq["tau_demand"])
    assert e.cpr == 4096 and isinstance(e.cpr, int)
    assert e.fs == 500.0 and isinstance(e.fs, float)
    assert not e.saturated.any()


def test_saturation_is_a_demand_at_its_own_joint_s_limit_either_sign():
    enc, tq = channels(6)
    # joint 1 limit 3.5, joint 2 limit 1.25 (unequal: a joint mixed up shows)
    tq.cols["tau_demand"] = np.array([
        [3.5, 0.0], [-3.5, -1.25], [3.5 * (1 - 2e-9), 1.25 * (1 - 0.5e-9)],
        [1.25, 3.5 * (1 - 1e-10)], [-4.0, 1.3], [0.0, -1.25 * (1 - 2e-9)]])
    e = encoder_torque(FakeLog(enc, tq), "x")  # type: ignore[arg-type]
    assert e.saturated.tolist() == [[True, False], [True, True], [False, True],
                                    [False, True], [True, True], [False, False]]


def test_a_demand_exactly_at_the_limit_s_tolerance_is_saturated():
    enc, tq = channels(2)
    edge = np.array([3.5, 1.25]) * (1 - 1e-9)  # the threshold itself, as the module computes it
    tq.cols["tau_demand"] = np.array([edge, -np.nextafter(edge, 0.0)])
    e = encoder_torque(FakeLog(enc, tq), "x")  # type: ignore[arg-type]
    assert e.saturated.tolist() == [[True, True], [False, False]]


@pytest.mark.parametrize("table", [
    {"rates": {"control_hz": 500}, "robot": {"tau_max": [1, 1]}},
    {"encoder": {"cpr": 4096}, "robot": {"tau_max": [1, 1]}},
    {"encoder": {"cpr": 4096}, "rates": {"control_hz": 500}},
    {"encoder": {"cpr": "many"}, "rates": {"control_hz": 500}, "robot": {"tau_max": [1, 1]}},
    {"encoder": {"cpr": 4096}, "rates": {"control_hz": None}, "robot": {"tau_max": [1, 1]}},
    {"encoder": {"cpr": 4096}, "rates": {"control_hz": 500}, "robot": {"tau_max": ["a", 1]}},
])
def test_a_missing_or_bad_configuration_key_is_one_log_error_naming_the_need(table):
    enc, tq = channels()
    with pytest.raises(LogError, match=r"constructed\.mcap: rig_config lacks encoder\.cpr, "
                                       r"rates\.control_hz or robot\.tau_max, which the "
                                       r"friction fit needs"):
        encoder_torque(FakeLog(enc, tq, table), "the friction fit")  # type: ignore[arg-type]


def test_channels_of_different_lengths_are_refused():
    enc, _ = channels(N)
    _, tq = channels(N - 1)
    with pytest.raises(LogError, match=r"/rig/encoder \(200\) and /rig/torque \(199\) have "
                                       "different sample counts"):
        encoder_torque(FakeLog(enc, tq), "x")  # type: ignore[arg-type]


@pytest.mark.parametrize("which", ["counts", "tau"])
def test_a_nan_sample_in_either_channel_is_refused(which):
    enc, tq = channels()
    ch = enc if which == "counts" else tq
    bad = np.array(ch[which], dtype=np.float64)
    bad[17, 1] = math.nan
    ch.cols[which] = bad
    with pytest.raises(LogError, match="NaN samples in /rig/encoder or /rig/torque"):
        encoder_torque(FakeLog(enc, tq), "x")  # type: ignore[arg-type]


def test_a_nan_demand_alone_is_no_error():
    enc, tq = channels()
    tq.cols["tau_demand"] = np.full((N, 2), math.nan)
    assert not encoder_torque(FakeLog(enc, tq), "x").saturated.any()  # type: ignore[arg-type]


def test_joint_data_is_the_counts_in_radians_and_scipy_s_zero_phase_velocity():
    log = log_with()
    d = joint_data(log)  # type: ignore[arg-type]
    counts = log.channels[S.TOPIC_ENCODER]["counts"]
    delta = 2 * math.pi / 4096
    assert d.delta == delta and d.fs == 500.0
    np.testing.assert_allclose(d.q, counts * delta, rtol=1e-15)
    b, a = signal.butter(2, 20.0, fs=500.0)
    want = signal.filtfilt(b, a, np.gradient(counts * delta, 1 / 500.0, axis=0), axis=0,
                           padtype="odd", padlen=3 * max(len(a), len(b)))
    np.testing.assert_allclose(d.v, want, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(d.tau, log.channels[S.TOPIC_TORQUE]["tau"])
    np.testing.assert_array_equal(d.t, log.channels[S.TOPIC_ENCODER]["t"])
    assert d.source == "/logs/constructed.mcap" and d.log is log
    assert d.saturated.shape == (N, 2) and not d.saturated.any()


# --- the experiment's listed windows -----------------------------------------------------------

def params_log(params: dict[str, Any]) -> Any:
    enc, tq = channels(4)
    return FakeLog(enc, tq, params=params)


def test_listed_plateaus_are_the_joint_s_own_with_their_times():
    log = params_log({"plateaus": [{"joint": 2, "t_start": 1, "t_end": "2.5"},
                                   {"joint": 1, "t_start": 3.0, "t_end": 4.0}]})
    assert listed_ramps(log, 1, "plateaus") == [(1.0, 2.5)]
    assert listed_ramps(log, 0, "plateaus") == [(3.0, 4.0)]
    assert listed_ramps(params_log({"plateaus": []}), 0, "plateaus") == []


@pytest.mark.parametrize("params", [{}, {"plateaus": None}, {"plateaus": {"joint": 1}}])
def test_no_plateau_list_is_none(params):
    assert listed_ramps(params_log(params), 0, "plateaus") is None
    assert listed_ramps(params_log(params), 0) is None
    assert listed_bristle(params_log(params), 0) is None


@pytest.mark.parametrize("entry", [{"t_start": 1, "t_end": 2}, {"joint": 1, "t_end": 2},
                                   {"joint": 1, "t_start": 1}, {"joint": "x", "t_start": 1,
                                                                "t_end": 2}, 3])
def test_a_bad_listed_entry_is_one_log_error(entry):
    for key, f, what in (("plateaus", lambda lg: listed_ramps(lg, 0, "plateaus"), "plateaus"),
                         ("ramps", lambda lg: listed_ramps(lg, 0), "ramps"),
                         ("bristle_steps", lambda lg: listed_bristle(lg, 0), "bristle_steps")):
        log = params_log({key: [entry]})
        with pytest.raises(LogError, match=rf"constructed\.mcap: experiment_params\.{what} "
                                           "entries need joint, t_start and t_end"):
            f(log)


def test_listed_ramps_are_the_joint_s_own():
    log = params_log({"ramps": [{"joint": 2, "t_start": 0.5, "t_end": 1.5},
                                {"joint": 1, "t_start": "4", "t_end": 5},
                                {"joint": 2, "t_start": 6, "t_end": 7}]})
    assert listed_ramps(log, 0) == [(4.0, 5.0)]
    assert listed_ramps(log, 1) == [(0.5, 1.5), (6.0, 7.0)]
    assert listed_ramps(params_log({"ramps": [{"joint": 2, "t_start": 0, "t_end": 1}]}), 0) \
        == []


def test_listed_bristle_steps_are_each_sine_s_start_and_the_last_one_s_end():
    log = params_log({"bristle_steps": [{"joint": 1, "t_start": 0.0, "t_end": 2.0},
                                        {"joint": 2, "t_start": 10.0, "t_end": 11.0},
                                        {"joint": 1, "t_start": 2.0, "t_end": 4.5},
                                        {"joint": 2, "t_start": 11.0, "t_end": "12.25"},
                                        {"joint": 1, "t_start": 4.5, "t_end": 5.75}]})
    assert listed_bristle(log, 0) == [0.0, 2.0, 4.5, 5.75]
    assert listed_bristle(log, 1) == [10.0, 11.0, 12.25]
    assert listed_bristle(params_log({"bristle_steps": [
        {"joint": 2, "t_start": 0.0, "t_end": 1.0}]}), 0) is None
    assert listed_bristle(params_log({"bristle_steps": []}), 1) is None


def test_identify_friction_refuses_a_ramp_without_its_joint_in_one_line(short_log, tmp_path,
                                                                          capsys):
    from tests.coverage_logs import rewrite_log
    from tests.helpers import run

    def meta(name: str, values: dict[str, str]) -> dict[str, str]:
        if name == "vsctl.trial":
            values["experiment_params"] = json.dumps(
                {"ramps": [{"joint": 1, "t_start": 0.5, "t_end": 1.0},
                           {"t_start": 1.5, "t_end": 2.0}]})
        return values

    log = rewrite_log(short_log, tmp_path / "ramps.mcap", meta=meta)
    assert run(["identify-friction", str(log)], capsys) == (
        2, "", f"vsctl: error: {log}: experiment_params.ramps entries need joint, t_start and "
               "t_end\n")
