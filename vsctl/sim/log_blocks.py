"""The simulated rig as a source: a trial's :class:`~vsctl.samples.TickBlock` stream — the
trial-start event, then per block of the compiled loop (:func:`vsctl.sim.rig.simulate`) its
one-per-tick channels as arrays and, at their tick in the rig's order, the samples that are not
one per tick (camera frames with the invalid-frame event, the controller's events, the
joint-limit (angle or speed) and the edge-triggered saturation event), then the trial-end event.
"""

from __future__ import annotations

from collections.abc import Generator

import numpy as np
from numpy.typing import NDArray

from vsctl.config.schema import RigConfig
from vsctl.control import sosm
from vsctl.control import sosm_kernel as K
from vsctl.control.trial import TrialController, VisualServo
from vsctl.samples import PixelSample, Sample, TickBlock
from vsctl.sim.rig import (
    BLOCK_TICKS,
    Block,
    Vec2,
    invalid_frame_event,
    joint_limit_event,
    joint_speed_event,
    saturation_event,
    simulate,
    trial_end_event,
    trial_start_event,
)

# the order of a tick's irregular messages (after its truth)
_FRAMES, _CONTROLLER, _LIMIT, _SATURATION = 0, 1, 2, 3


def controller_state(o: NDArray[np.float64], n_theta: int
                     ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A block's ``/controller/state`` floats (its seven pairs, then θ̂: one row a tick) and
    mode indexes (into :data:`vsctl.control.sosm.MODES`) from the controller's outputs
    (slots ``K.O_*``, one row a tick)."""
    state = np.concatenate((o[:, K.O_XSD:K.O_XR_DOT + 2], o[:, K.O_THETA:K.O_THETA + n_theta]),
                           axis=1)
    return state, o[:, K.O_MODE].astype(np.int64)


def tick_block(b: Block, irregular: list[tuple[int, Sample]]) -> TickBlock:
    """The loop's block as sinks take it, with its ``irregular`` samples."""
    state = mode = None
    if b.controller is not None:
        state, mode = controller_state(b.controller, b.n_theta)
    return TickBlock(b.k0, b.t, b.truth, b.counts, b.encoder, b.torque, b.dac, state, mode,
                     irregular, sosm.MODES if state is not None else ())


def irregular_samples(b: Block, tau_max: Vec2, qd_max: Vec2, flags: list[bool]
                      ) -> list[tuple[int, Sample]]:
    """The block's samples that are not one per tick, as (row, sample) in the rig's order.
    ``flags``: saturated at the last tick, the last frame was invalid (carried across blocks,
    updated)."""
    keyed: list[tuple[int, int, int, Sample]] = []
    t = b.t.tolist()
    for n, fr in enumerate(b.frames.tolist()):
        row = int(fr[6]) - b.k0
        valid = fr[5] != 0.0
        keyed.append((row, _FRAMES, 2 * n, PixelSample(int(fr[0]), fr[1], int(fr[2]),
                                                       (fr[3], fr[4]), valid)))
        if not valid and not flags[1]:
            keyed.append((row, _FRAMES, 2 * n + 1, invalid_frame_event(t[row], int(fr[0]))))
        flags[1] = not valid
    for n, (row, event) in enumerate(b.events):
        keyed.append((row, _CONTROLLER, n, event))
    if b.limit:
        q, qd = b.encoder[b.ticks, :2].tolist(), b.encoder[b.ticks, 2:4].tolist()
        stop = (joint_speed_event(t[b.ticks], q, qd, qd_max) if b.over_speed
                else joint_limit_event(t[b.ticks], q))
        keyed.append((b.ticks, _LIMIT, 0, stop))
    demand = b.torque[:, 2:4]
    sat = (np.abs(demand[:, 0]) > tau_max[0]) | (np.abs(demand[:, 1]) > tau_max[1])
    if len(sat):
        starts = np.flatnonzero(sat & ~np.concatenate(([flags[0]], sat[:-1])))
        for row in starts.tolist():
            keyed.append((row, _SATURATION, 0, saturation_event(t[row],
                                                                demand[row].tolist(), tau_max)))
        flags[0] = bool(sat[-1])
    keyed.sort(key=lambda m: m[:3])
    return [(row, sample) for row, _, _, sample in keyed]


def trial_blocks(config: RigConfig, duration_s: float | None = None,
                 controller: TrialController | None = None, *,
                 block_ticks: int = BLOCK_TICKS) -> Generator[TickBlock, None, None]:
    """Simulate a trial (:func:`vsctl.sim.rig.simulate`, blocks of ``block_ticks``) and yield
    its blocks: the start event alone, the loop's blocks, the end event alone."""
    ctrl = VisualServo(config) if controller is None else controller
    duration = ctrl.duration if duration_s is None else duration_s
    fs = config.rates.control_hz
    n_ticks = round(duration * fs)
    yield TickBlock.of([trial_start_event(config, ctrl, duration, n_ticks)])
    flags = [False, False]
    done, limit, over_speed = 0, False, False
    for b in simulate(config, duration, ctrl, block_ticks=block_ticks):
        irregular = irregular_samples(b, config.robot.tau_max, config.robot.qd_max, flags)
        irregular += [(len(b.t), frame) for frame in b.undelivered]
        yield tick_block(b, irregular)
        done, limit, over_speed = b.k0 + b.ticks, b.limit, b.over_speed
    yield TickBlock.of([trial_end_event(done if limit else None, n_ticks, fs,
                                        over_speed=over_speed)])

