"""What flows from a trial's source to its sinks: :class:`TickBlock` (a block of ticks of the
one-per-tick channels as arrays, plus the block's irregular samples and the messages a rig link
delivered, :class:`Received`), and the sample records, one type per vsctl-log/1 channel.
Sources (the simulated rig's loop, the open-loop replay, the recorder's rig link) yield blocks;
:func:`pipe` hands each to every :class:`Sink` (the log writer, the running summaries).

Times are float seconds since trial start (rig clock); the log writer converts them to integer
nanoseconds in one place. Pairs are [joint 1, joint 2] or [u, v]; time is on axis 0.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

Vec2 = tuple[float, float]
Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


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


class Received(NamedTuple):
    """A message as a rig link delivered it, written as it came: its vsctl-log/1 channel
    (``topic``), rig time ``t`` (s), JSON ``data``, when it arrived (``log_time_ns``, epoch
    ns of the host clock) and the rig's ``sequence`` of it (None: its channel's next, for a
    message of the recorder's own)."""

    topic: str
    t: float
    data: bytes
    log_time_ns: int
    sequence: int | None = None


@dataclass(frozen=True)
class TickBlock:
    """Ticks ``k0 …`` of a trial: row i of every array is tick k0 + i, in the rig's order.

    ``t`` (s), ``truth`` (q, q̇, z, xs: 8 columns; None: the block's source has no truth, a
    replay of a log) and ``encoder`` (q, qd: 4) have ``rows`` rows; ``counts``, ``torque``
    (tau, tau_demand: 4), ``dac`` and the state have ``full`` ≤ rows rows (a tick that ends
    the trial at the joint limits has truth, its irregular samples and nothing more).
    ``state`` is the ``/controller/state`` record's floats (its seven pairs, then θ̂),
    ``mode`` the index of its mode string in ``modes``; both None without that channel.
    ``irregular``: the samples that are not one per tick, as (row, sample) sorted by row —
    after that row's truth (before its encoder without truth); a row ≥ ``rows`` places it
    after the block's last tick. ``received``: messages as a rig link delivered them
    (:class:`Received`), after all the rest. A block of no ticks carries samples only
    (:meth:`of`)."""

    k0: int
    t: Array
    truth: Array | None
    counts: IntArray
    encoder: Array
    torque: Array
    dac: IntArray
    state: Array | None = None
    mode: IntArray | None = None
    irregular: Sequence[tuple[int, Sample]] = ()
    modes: tuple[str, ...] = ()
    received: Sequence[Received] = ()

    @property
    def rows(self) -> int:
        return len(self.t)

    @property
    def full(self) -> int:
        return len(self.counts)

    @classmethod
    def of(cls, samples: Iterable[Sample] = (), received: Sequence[Received] = ()
           ) -> TickBlock:
        """A block of no ticks carrying ``samples``, then ``received``, in order."""
        empty, ints = np.zeros((0, 8)), np.zeros((0, 2), dtype=np.int64)
        return cls(0, np.zeros(0), empty, ints, empty[:, :4], empty[:, :4], ints,
                   irregular=[(0, sample) for sample in samples], received=received)


class Sink(Protocol):
    """What takes a trial's blocks, in order."""

    def take(self, block: TickBlock) -> None: ...


def pipe(blocks: Iterable[TickBlock], *sinks: Sink) -> None:
    """Each block of ``blocks`` to every sink, in order."""
    for block in blocks:
        for sink in sinks:
            sink.take(block)
