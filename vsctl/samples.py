"""Sample records, one type per vsctl-log/1 channel, as the rig (real or simulated) produces them.

Times are float seconds since trial start (rig clock); the log writer converts them to integer
nanoseconds in one place. Pairs are [joint 1, joint 2] or [u, v].
"""

from __future__ import annotations

from typing import Any, NamedTuple

Vec2 = tuple[float, float]


class EncoderSample(NamedTuple):
    tick: int
    t: float
    counts: tuple[int, int]
    q: Vec2
    qd: Vec2  # the rig's velocity estimate


class TorqueSample(NamedTuple):
    tick: int
    t: float
    tau: Vec2  # after saturation and DAC quantisation
    tau_demand: Vec2
    dac: tuple[int, int]


class PixelSample(NamedTuple):
    frame: int
    t: float  # capture time
    tick: int  # control tick at which the frame reached the controller
    xs: Vec2
    valid: bool


class ControllerStateSample(NamedTuple):
    tick: int
    t: float
    mode: str
    xsd: Vec2
    xsd_dot: Vec2
    xs_hat: Vec2
    xs_dot_hat: Vec2
    s_sdelta: Vec2
    sq_hat: Vec2
    xr_dot: Vec2
    theta_hat: tuple[float, ...]


class TruthSample(NamedTuple):
    """Simulated rigs only (channel /sim/truth): the true plant state at the encoder instant."""

    tick: int
    t: float
    q: Vec2
    qd: Vec2
    z: Vec2
    xs: Vec2  # true (unrounded, noise-free) landmark image position, px


class Event(NamedTuple):
    t: float
    level: str  # info, warning, error
    code: str
    text: str
    data: dict[str, Any] | None = None


Sample = EncoderSample | TorqueSample | PixelSample | ControllerStateSample | TruthSample | Event
