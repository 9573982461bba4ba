"""sim/log_blocks.py on blocks built by hand (no loop run): the controller's state columns
against the output slots written out, the block handed to sinks, each irregular sample at its
row and in the rig's order (frames and their invalid-frame event once a run, the controller's
events, the joint-limit or speed stop, the edge-triggered saturation against each joint's own
limit), the flags carried from block to block, and the trial's stream from start to end event
with the loop replaced by a stand-in yielding these blocks. Unequal values per joint."""

from __future__ import annotations

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control import sosm
from vsctl.samples import Event, PixelSample
from vsctl.sim import log_blocks as lb
from vsctl.sim.rig import Block

TAU_MAX = (2.0, 1.0)
QD_MAX = (3.0, 4.0)


def block(k0: int = 100, ticks: int = 4, *, limit: bool = False, over_speed: bool = False,
          demand: list[tuple[float, float]] | None = None,
          frames: list[list[float]] | None = None,
          events: list[tuple[int, Event]] | None = None,
          controller: np.ndarray | None = None, undelivered: list[PixelSample] | None = None
          ) -> Block:
    rows = ticks + (1 if limit else 0)
    t = (k0 + np.arange(rows)) * 0.125  # exact in binary
    encoder = np.array([[0.25 * i + 0.5, -0.5 * i - 0.75, 1.5 + i, -2.5 - i]
                        for i in range(rows)])
    torque = np.zeros((ticks, 4))
    if demand is not None:
        torque[:, 2:4] = np.array(demand)
    return Block(k0, ticks, limit, over_speed, t, np.arange(rows * 8.0).reshape(rows, 8),
                 np.arange(ticks * 2).reshape(ticks, 2), encoder, torque,
                 np.arange(ticks * 2).reshape(ticks, 2) + 7, controller, 3,
                 np.array(frames if frames else np.zeros((0, 7)), dtype=np.float64),
                 events or [], undelivered or [])


def test_the_controller_state_is_its_seven_pairs_then_theta_and_the_mode_an_index():
    o = np.arange(3 * 40, dtype=np.float64).reshape(3, 40)
    o[:, 2] = [0.0, 1.0, 1.0]
    state, mode = lb.controller_state(o, 3)
    assert state.shape == (3, 17)
    # slots 3 … 16 (xsd, xsd_dot, xs_hat, xs_dot, sd, sq, xr_dot), then θ̂ from slot 25
    assert state.tolist() == [[*o[i, 3:17], *o[i, 25:28]] for i in range(3)]
    assert mode.dtype == np.int64 and mode.tolist() == [0, 1, 1]


def test_a_block_reaches_the_sinks_with_its_arrays_and_with_or_without_the_state():
    o = np.arange(4 * 40, dtype=np.float64).reshape(4, 40)
    o[:, 2] = 1.0
    b = block(controller=o)
    irregular = [(1, Event(12.625, "info", "x", "y"))]
    tb = lb.tick_block(b, irregular)
    assert tb.k0 == 100 and tb.t is b.t and tb.truth is b.truth and tb.counts is b.counts
    assert tb.encoder is b.encoder and tb.torque is b.torque and tb.dac is b.dac
    assert tb.irregular is irregular and tb.modes == sosm.MODES
    assert tb.state is not None and tb.state.shape == (4, 17) and tb.state[2, 0] == o[2, 3]
    assert tb.state[1, 16] == o[1, 27]  # the third θ̂ of n_theta = 3
    assert tb.mode is not None and tb.mode.tolist() == [1, 1, 1, 1]
    plain = lb.tick_block(block(), [])
    assert plain.state is None and plain.mode is None and plain.modes == ()


def frame(n: int, tick: int, valid: bool) -> list[float]:
    return [float(n), 0.0333 * n, float(tick - 2), 300.5 + n, 200.25 - n, float(valid),
            float(tick)]


def test_frames_are_pixel_samples_at_their_delivery_row_and_an_invalid_run_warned_once():
    flags = [False, False]
    b = block(frames=[frame(5, 101, True), frame(6, 102, False), frame(7, 103, False)])
    out = lb.irregular_samples(b, TAU_MAX, QD_MAX, flags)
    assert out == [
        (1, PixelSample(5, 0.0333 * 5, 99, (305.5, 195.25), True)),
        (2, PixelSample(6, 0.0333 * 6, 100, (306.5, 194.25), False)),
        (2, Event(12.75, "warning", "invalid-frame", "landmark not found in frame 6",
                  {"frame": 6})),
        (3, PixelSample(7, 0.0333 * 7, 101, (307.5, 193.25), False)),
    ]
    assert isinstance(out[0][1].frame, int) and isinstance(out[0][1].tick, int)
    assert flags == [False, True]
    # the run goes on in the next block: no new warning; a valid frame ends it
    nxt = block(k0=104, frames=[frame(8, 104, False), frame(9, 105, True),
                                frame(10, 106, False)])
    out = lb.irregular_samples(nxt, TAU_MAX, QD_MAX, flags)
    assert [s.code if isinstance(s, Event) else s.frame for _, s in out] == [8, 9, 10,
                                                                             "invalid-frame"]
    assert out[-1] == (2, Event(13.25, "warning", "invalid-frame",
                                "landmark not found in frame 10", {"frame": 10}))
    assert flags == [False, True]
    lb.irregular_samples(block(k0=108, frames=[frame(11, 108, True)]), TAU_MAX, QD_MAX, flags)
    assert flags == [False, False]


def test_a_rows_samples_come_frames_then_controller_events_then_the_stop_then_saturation():
    flags = [False, False]
    ev_a, ev_b = Event(12.875, "info", "a", "a"), Event(12.875, "info", "b", "b")
    early = Event(12.625, "info", "early", "early")
    b = block(ticks=3, limit=True, demand=[(0.0, 0.0), (0.0, 0.0), (2.5, 0.0)],
              frames=[frame(1, 102, False), frame(2, 103, True)],
              events=[(2, ev_b), (1, early), (2, ev_a)])
    out = lb.irregular_samples(b, TAU_MAX, QD_MAX, flags)
    kinds = [(row, s.code if isinstance(s, Event) else f"frame{s.frame}") for row, s in out]
    assert kinds == [(1, "early"), (2, "frame1"), (2, "invalid-frame"), (2, "b"), (2, "a"),
                     (2, "saturation"), (3, "frame2"), (3, "joint-limit")]
    # the stop at row `ticks`: the angles of its extra encoder row
    stop = out[-1][1]
    assert stop == Event(12.875, "error", "joint-limit",
                         "joint limit reached: torque zeroed, trial ended",
                         {"q": [1.25, -2.25]})


def test_a_speed_stop_carries_the_rows_speeds_and_the_speed_limits():
    b = block(ticks=2, limit=True, over_speed=True)
    out = lb.irregular_samples(b, TAU_MAX, QD_MAX, [False, False])
    assert out == [(2, Event(12.75, "error", "joint-limit",
                             "joint speed limit reached (the rig's velocity beyond "
                             "robot.qd_max): torque zeroed, trial ended",
                             {"q": [1.0, -1.75], "qd": [3.5, -4.5], "qd_max": [3.0, 4.0]}))]


def test_saturation_is_raised_where_a_demand_passes_its_own_joints_limit_once_a_run():
    flags = [False, False]
    # joint 2's limit is 1.0, joint 1's 2.0: 1.5 on joint 2 saturates, on joint 1 it does not;
    # exactly at a limit is not beyond it
    demand = [(1.5, 0.0), (0.0, 1.5), (0.0, -1.2), (2.0, 1.0), (-2.0, -1.0), (-2.01, 0.0)]
    b = block(ticks=6, demand=demand)
    out = lb.irregular_samples(b, TAU_MAX, QD_MAX, flags)
    assert out == [
        (1, Event(12.625, "warning", "saturation", "torque demand beyond the limit",
                  {"tau_demand": [0.0, 1.5], "tau_max": [2.0, 1.0]})),
        (5, Event(13.125, "warning", "saturation", "torque demand beyond the limit",
                  {"tau_demand": [-2.01, 0.0], "tau_max": [2.0, 1.0]})),
    ]
    assert flags == [True, False]  # saturated at the last tick: carried
    # the run goes on into the next block: no new event until it ends and starts again
    nxt = block(k0=106, ticks=3, demand=[(0.0, -1.1), (0.0, 0.0), (2.2, 0.0)])
    out = lb.irregular_samples(nxt, TAU_MAX, QD_MAX, flags)
    assert [row for row, _ in out] == [2]
    assert flags == [True, False]
    lb.irregular_samples(block(k0=109, ticks=1, demand=[(0.0, 0.0)]), TAU_MAX, QD_MAX, flags)
    assert flags == [False, False]
    # a block of no complete tick (a stop on its first) leaves the flag as it was
    flags = [True, False]
    lb.irregular_samples(block(ticks=0, limit=True), TAU_MAX, QD_MAX, flags)
    assert flags == [True, False]


def test_a_trial_is_its_start_event_its_blocks_with_the_undelivered_frames_and_its_end(
        monkeypatch):
    config = load_config(overrides=["robot.tau_max=[2.0, 1.0]", "robot.qd_max=[3.0, 4.0]"])
    late = PixelSample(12, 0.39, 402, (1.0, 2.0), True)
    blocks = [block(k0=0, ticks=4, demand=[(0.0, 1.5)] * 4, frames=[frame(1, 2, True)]),
              block(k0=4, ticks=4, demand=[(0.0, 1.5), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)],
                    undelivered=[late])]
    seen = {}

    def fake(cfg, duration, ctrl, *, block_ticks):
        seen.update(cfg=cfg, duration=duration, ctrl=ctrl, block_ticks=block_ticks)
        yield from blocks

    monkeypatch.setattr(lb, "simulate", fake)
    out = list(lb.trial_blocks(config, 0.008, block_ticks=4))
    assert seen["cfg"] is config and seen["duration"] == 0.008 and seen["block_ticks"] == 4
    assert seen["ctrl"].experiment == "visual-servo"
    assert len(out) == 4
    start = out[0].irregular
    assert len(start) == 1 and start[0][1].code == "trial-start"
    assert start[0][1].data == {"ticks": 8, "experiment": "visual-servo"}
    first, second = out[1].irregular, out[2].irregular
    assert [s.code if isinstance(s, Event) else "frame" for _, s in first] == ["saturation",
                                                                              "frame"]
    assert second == [(4, late)]  # the saturation ran on: no event; the late frame after all
    assert out[1].k0 == 0 and out[2].k0 == 4
    end = out[3].irregular
    assert end == [(0, Event(8 * (1.0 / 1000.0), "info", "trial-end", "trial complete",
                             {"ticks": 8}))]


@pytest.mark.parametrize("over_speed", [False, True])
def test_a_trial_stopped_at_a_limit_ends_with_the_stops_tick(monkeypatch, over_speed):
    config = load_config()
    blocks = [block(k0=0, ticks=5), block(k0=5, ticks=2, limit=True, over_speed=over_speed)]
    monkeypatch.setattr(lb, "simulate", lambda *a, **k: iter(blocks))
    out = list(lb.trial_blocks(config, 0.02))
    which = "speed limits" if over_speed else "limits"
    assert out[-1].irregular == [(0, Event(7 * (1.0 / 1000.0), "info", "trial-end",
                                           f"trial ended at the joint {which} after 7 of 20 "
                                           "ticks", {"ticks": 7, "planned_ticks": 20}))]
    assert out[2].irregular[-1][1].code == "joint-limit"


def test_a_trial_of_a_given_controller_lasts_that_controllers_duration(monkeypatch):
    config = load_config()
    ctrl = lb.VisualServo(config)
    monkeypatch.setattr(lb, "simulate", lambda *a, **k: iter(()))
    out = list(lb.trial_blocks(config, controller=ctrl))
    n = round(ctrl.duration * config.rates.control_hz)
    assert out[0].irregular[0][1].data == {"ticks": n, "experiment": "visual-servo"}
    assert out[-1].irregular[0][1].data == {"ticks": n}


def test_frames_delivered_on_one_tick_keep_their_order_with_each_warning_after_its_frame():
    b = block(frames=[frame(6, 102, False), frame(7, 102, True), frame(8, 102, False),
                      frame(9, 102, False)])
    out = lb.irregular_samples(b, TAU_MAX, QD_MAX, [False, False])
    assert [(row, s.data["frame"] if isinstance(s, Event) else s.frame) for row, s in out] == [
        (2, 6), (2, 6), (2, 7), (2, 8), (2, 8), (2, 9)]
    assert [isinstance(s, Event) for _, s in out] == [False, True, False, False, True, False]


def test_controller_events_on_the_stop_tick_come_before_the_stop():
    # the controller's events are computed over every row, the stop's row too (a plateau
    # starting on the tick the rig stops at)
    ev0, ev1 = Event(12.75, "info", "plateau-start", "a"), Event(12.75, "info", "ramp-start", "b")
    b = block(ticks=2, limit=True, events=[(2, ev0), (2, ev1)])
    out = lb.irregular_samples(b, TAU_MAX, QD_MAX, [False, False])
    assert [s.code for _, s in out] == ["plateau-start", "ramp-start", "joint-limit"]
    assert [row for row, _ in out] == [2, 2, 2]
