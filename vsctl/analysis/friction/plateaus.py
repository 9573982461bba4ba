"""Constant-velocity plateaus of a friction sweep: found, measured, and used or rejected.

Each plateau gives a velocity from its position change (encoder counts, not the rig's lagged
``qd``), a torque mean weighted so that its inertial part is J times the mean acceleration
measured from the offline velocity at its ends (:func:`trapezoid`), and the distance from the
joint's last turning point (for the bristle transient, :class:`.static_fit.Transient`).
Rejected, each with its reason: too few encoder counts, saturated torque, stick-slip (the
velocity stops or reverses), not at steady speed.
"""

from __future__ import annotations

import math

import numpy as np

from vsctl.analysis.friction.logdata import Array, JointData
from vsctl.analysis.friction.result import PlateauResult

MIN_PLATEAU_COUNTS = 10
SETTLE_COUNTS = 24  # ≈ 4 bristle distance constants Fs/σ0 of ~6 counts (docs/friction.md)
STICK_FRACTION = 0.05  # share of a plateau stopped or reversed that makes it stick-slip
MAX_REL_STD = 0.25  # velocity std / mean beyond which a plateau is not at steady speed


def detect_plateaus(d: JointData, joint: int, min_s: float = 0.4,
                    rel_tol: float = 0.08) -> list[tuple[int, float, float]]:
    """Constant-speed stretches found in the data: the offline velocity stays within
    ±rel_tol of its running median for at least min_s, while moving."""
    vm = d.v_avg[:, joint]
    moving = np.abs(vm) > 2 * d.delta  # more than 2 counts a second
    out: list[tuple[int, float, float]] = []
    i = 0
    T = len(vm)
    step = max(1, int(0.05 * d.fs))
    while i < T:
        if not moving[i]:
            i += step
            continue
        j = i
        ref = vm[i]
        while j + step < T and moving[j + step] and abs(vm[j + step] - ref) <= rel_tol * abs(
                ref) and math.copysign(1, vm[j + step]) == math.copysign(1, ref):
            j += step
        if d.t[j] - d.t[i] >= min_s:
            out.append((joint, float(d.t[i]), float(d.t[j])))
            i = j + step
        else:
            i += step
    return out


def measure_plateau(d: JointData, joint: int, t0: float, t1: float,
                    settle_counts: float = SETTLE_COUNTS) -> PlateauResult:
    """Velocity, torque and acceleration of one plateau, and whether to use it.

    Its start is skipped: 20 % of its time, and at least until the joint has travelled
    ``settle_counts`` — LuGre bristles settle over a distance (≈ Fs/σ0, a few counts), not a
    time, so a slow plateau entered from the opposite direction still has its friction building
    up long after the velocity is steady."""
    t_skip = t0 + 0.2 * (t1 - t0)
    span = d.ticks(t0, t1)
    if len(span):
        q = d.q[span, joint]
        moved = np.abs(q - q[0]) >= settle_counts * d.delta
        if moved.any():
            t_skip = max(t_skip, float(d.t[span[int(np.argmax(moved))]]))
        else:
            t_skip = t1
    t0 = t_skip
    idx = d.ticks(t0, t1)
    if len(idx) < 10:
        return PlateauResult(joint + 1, t0, t1, 0.0, 0.0, 0.0, 0.0, "shorter than 10 ticks",
                             d.source)
    q = d.q[idx, joint]
    T = d.t[idx[-1]] - d.t[idx[0]]
    dq = q[-1] - q[0]
    vel = dq / T
    counts = abs(dq) / d.delta
    # velocity averaged over each end's 10 %; the torque averaged with the trapezoid those two
    # averages imply, so that its inertial part is exactly J times this mean acceleration
    edge = max(5, len(idx) // 10)
    weights = trapezoid(len(idx), edge)
    tau = float(np.average(d.tau[idx, joint], weights=weights))
    acc = float((d.v[idx[-edge:], joint].mean() - d.v[idx[:edge], joint].mean())
                / (d.t[idx[-edge:]].mean() - d.t[idx[:edge]].mean()))
    vv = d.v[idx, joint]
    reason = None
    if counts < MIN_PLATEAU_COUNTS:
        reason = f"travels {counts:.1f} encoder counts (< {MIN_PLATEAU_COUNTS})"
    elif d.saturated[idx, joint].any():
        reason = "torque saturated"
    elif np.mean(vv * math.copysign(1.0, vel) < 0.2 * abs(vel)) > STICK_FRACTION:
        reason = "stick-slip: the joint stops or reverses within the plateau"
    elif np.std(vv) > MAX_REL_STD * abs(vel):
        reason = (f"not at steady speed (velocity std {100 * np.std(vv) / abs(vel):.0f} % "
                  "of the mean)")
    return PlateauResult(joint + 1, t0, t1, float(vel), tau, acc, float(counts), reason,
                         d.source, distance_from_reversal(d, joint, int(idx[0]), vel))


def trapezoid(n: int, edge: int) -> Array:
    """Weights w, rising over the first ``edge`` ticks, flat, falling over the last, with
    Σ w·a·dt = (trapezoidal mean of the velocity over the last ``edge`` ticks) − (the same over
    the first): the torque mean weighted by w holds J times the end-averaged acceleration."""
    ramp = (np.arange(edge) + 0.5) / edge
    w = np.ones(n)
    w[:edge] = ramp
    w[n - edge:] = ramp[::-1]
    return w


def distance_from_reversal(d: JointData, joint: int, k: int, vel: float) -> float | None:
    """How far the joint is at tick k past its last turning point: the extreme position since
    it last moved the other way (faster than a quarter of |vel|). None when it never did."""
    sign = math.copysign(1.0, vel)
    last = last_below(d.v_avg[:, joint], sign, -0.25 * abs(vel), k)
    if last is None:
        return None
    turn = float(np.min(d.q[last:k + 1, joint] * sign))
    return float(d.q[k, joint] * sign - turn)


def last_below(x: Array, sign: float, limit: float, k: int, block: int = 4096) -> int | None:
    """The last index i < k with x[i]·sign < limit (None if none), searched back from k in
    doubling blocks: the last turning point is usually a plateau or two back, not at the
    start of the log. The same index as ``np.nonzero(x[:k] * sign < limit)[0][-1]``."""
    end = k
    while end > 0:
        start = max(0, end - block)
        hits = np.flatnonzero(x[start:end] * sign < limit)
        if len(hits):
            return start + int(hits[-1])
        end, block = start, 2 * block
    return None


def measure_all(spans: list[tuple[JointData, list[tuple[float, float]]]], joint: int,
                direction: str, settle_counts: float) -> list[PlateauResult]:
    """Every listed plateau of ``joint`` measured, keeping ``direction`` (both, positive,
    negative)."""
    measured = [measure_plateau(d, joint, a, b, settle_counts) for d, windows in spans
                for a, b in windows]
    return [p for p in measured if not (direction == "positive" and p.velocity < 0)
            and not (direction == "negative" and p.velocity > 0)]
