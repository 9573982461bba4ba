"""A log's encoder and torque as the arrays friction identification works on."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.velocity import offline

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointData:
    t: Array  # (T,) s
    q: Array  # (T, 2) rad, from counts
    v: Array  # (T, 2) rad/s, offline zero-phase velocity
    tau: Array  # (T, 2) N·m, sent
    saturated: NDArray[np.bool_]  # (T, 2)
    delta: float  # rad per encoder count
    fs: float  # control rate, Hz
    source: str
    log: TrialLog

    @cached_property
    def v_avg(self) -> Array:
        """The offline velocity's 0.1 s moving average (T, 2): steady enough to tell a plateau
        and a reversal from quantisation dither."""
        n = max(3, int(0.1 * self.fs))
        kernel = np.ones(n) / n
        return np.column_stack([np.convolve(self.v[:, j], kernel, mode="same")
                                for j in range(self.v.shape[1])])

    @cached_property
    def t_sorted(self) -> bool:
        """The tick times never decrease (as a log read in sequence order has them)."""
        return bool(np.all(np.diff(self.t) >= 0))

    def ticks(self, t0: float, t1: float, closed: bool = True) -> NDArray[np.intp]:
        """Indices of the ticks with t0 ≤ t ≤ t1 (t < t1 unless ``closed``), ascending: the
        ``np.nonzero`` of that mask, found by bisection when the times are sorted (a plateau
        or ramp window of a long sweep would otherwise compare every tick of the log)."""
        if not self.t_sorted:
            upper = self.t <= t1 if closed else self.t < t1
            return np.nonzero((self.t >= t0) & upper)[0]
        lo = int(np.searchsorted(self.t, t0, side="left"))
        hi = int(np.searchsorted(self.t, t1, side="right" if closed else "left"))
        return np.arange(lo, max(lo, hi))


@dataclass(frozen=True)
class EncoderTorque:
    """A log's encoder counts and torques, checked: what every joint-space fit reads."""

    t: Array  # (T,) s
    counts: Array  # (T, 2) encoder counts
    tau: Array  # (T, 2) N·m, sent
    demand: Array  # (T, 2) N·m, before saturation
    saturated: NDArray[np.bool_]  # (T, 2): the demand at the torque limit
    cpr: int  # encoder counts a revolution
    fs: float  # control rate, Hz


def encoder_torque(log: TrialLog, needed_for: str) -> EncoderTorque:
    """The encoder and torque channels of ``log`` with the configuration keys they need; one
    LogError naming ``needed_for`` when a channel, a key or a finite sample is missing."""
    enc = log.channel(S.TOPIC_ENCODER, needed_for)
    tq = log.channel(S.TOPIC_TORQUE, needed_for)
    table = log.rig_config_table
    try:
        cpr = int(table["encoder"]["cpr"])
        fs = float(table["rates"]["control_hz"])
        tau_max = np.asarray(table["robot"]["tau_max"], dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        raise LogError(f"{log.path}: rig_config lacks encoder.cpr, rates.control_hz or "
                       f"robot.tau_max, which {needed_for} needs") from None
    if len(enc) != len(tq):
        raise LogError(f"{log.path}: /rig/encoder ({len(enc)}) and /rig/torque ({len(tq)}) "
                       "have different sample counts")
    counts = np.asarray(enc["counts"], dtype=np.float64)
    tau = np.asarray(tq["tau"], dtype=np.float64)
    demand = np.asarray(tq["tau_demand"], dtype=np.float64)
    if not (np.isfinite(counts).all() and np.isfinite(tau).all()):
        raise LogError(f"{log.path}: NaN samples in /rig/encoder or /rig/torque")
    return EncoderTorque(np.asarray(enc["t"], dtype=np.float64), counts, tau, demand,
                         np.abs(demand) >= tau_max * (1 - 1e-9), cpr, fs)


def joint_data(log: TrialLog) -> JointData:
    d = encoder_torque(log, "friction identification")
    delta = 2 * math.pi / d.cpr
    q = d.counts * delta
    v = offline.zero_phase(q, d.fs)
    return JointData(d.t, q, v, d.tau, d.saturated, delta, d.fs, str(log.path), log)


def listed_ramps(log: TrialLog, joint: int, key: str = "ramps"
                 ) -> list[tuple[float, float]] | None:
    """(t_start, t_end) of the entries of ``joint`` (0-based) in the log's experiment_params
    list ``key``: the pre-sliding ramps, the sweep's ``plateaus``, the ``bristle_steps``;
    None without that list."""
    raw = log.experiment_params.get(key)
    if not isinstance(raw, list):
        return None
    try:
        return [(float(x["t_start"]), float(x["t_end"])) for x in raw
                if int(x["joint"]) == joint + 1]
    except (KeyError, TypeError, ValueError):
        raise LogError(f"{log.path}: experiment_params.{key} entries need joint, t_start "
                       "and t_end") from None


def listed_bristle(log: TrialLog, joint: int) -> list[float] | None:
    """The bristle experiment's step edges of ``joint`` (0-based) listed in the log: each
    sine's start and the last one's end (trial time, s), or None without them."""
    steps = listed_ramps(log, joint, "bristle_steps")
    if not steps:
        return None
    return [a for a, _ in steps] + [steps[-1][1]]
