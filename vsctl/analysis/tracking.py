"""Tracking metrics of a visual-servo trial.

Pixel error is measured between each captured, valid frame and the desired image position at
that frame's capture time, over the visual-servo part of the trial (capture time ≥ the end of
the PD initialisation). The desired position comes from the trial's configuration (trajectory
through the nominal camera), so a log without ``/controller/state`` is measured the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl.config.fields import section_to_dict
from vsctl.config.schema import RigConfig
from vsctl.control.trajectory import circle_from_config, desired_image_array
from vsctl.errors import AnalysisError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.samples import PixelSample, TickBlock

#: The window of the running RMS pixel error whose staying within 2 px is the convergence, s.
CONVERGENCE_WINDOW_S = 0.5


@dataclass(frozen=True)
class PixelErrors:
    t: NDArray[np.float64]  # capture times, s
    error: NDArray[np.float64]  # (N, 2) xs − xsd, px
    xs: NDArray[np.float64]  # (N, 2) measured
    xsd: NDArray[np.float64]  # (N, 2) desired

    @property
    def norm(self) -> NDArray[np.float64]:
        return np.asarray(np.hypot(self.error[:, 0], self.error[:, 1]))


@dataclass(frozen=True)
class TrackingSummary:
    rms_px: float
    rms_last10_px: float
    max_last10_px: float
    max_px: float
    # s after the servo start (the end of the PD initialisation) from which the 0.5 s running
    # RMS error stays ≤ 2 px; None: it never does, or (convergence_determined False) the frames
    # span less than the 0.5 s the running RMS needs
    convergence_s: float | None
    frames_used: int
    frames_invalid: int
    saturated_fraction: float
    saturated_ticks: int
    max_abs_tau: tuple[float, float]
    tau_max: tuple[float, float]
    servo_start_s: float = 0.0  # trial time of the servo start, s
    convergence_determined: bool = True

    def as_dict(self) -> dict[str, object]:
        return section_to_dict(self)


def pixel_errors(log: TrialLog) -> PixelErrors:
    cam = log.channel(S.TOPIC_CAMERA, "the tracking summary")
    return _pixel_errors(cam["t"], cam["xs"], cam["valid"], log.config)


def _pixel_errors(t_cap: NDArray[Any], xs_all: NDArray[Any], valid_all: NDArray[Any],
                  config: RigConfig) -> PixelErrors:
    """The errors of the valid frames captured after the PD initialisation (capture times
    ``t_cap`` s, pixels ``xs_all`` (N, 2), ``valid_all``)."""
    t = t_cap.astype(np.float64)
    valid = valid_all.astype(bool)
    keep = valid & (t >= config.trajectory.pd_init_s)
    xs = xs_all.astype(np.float64)[keep]
    circle = circle_from_config(config)
    xsd = desired_image_array(circle, t[keep])
    return PixelErrors(t[keep], xs - xsd, xs, xsd)


def _rms(x: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")


def tracking_summary(log: TrialLog) -> TrackingSummary:
    cam = log.channel(S.TOPIC_CAMERA, "the tracking summary")
    tq = log.channel(S.TOPIC_TORQUE, "the tracking summary")
    return _summary(str(log.path), cam["t"], cam["xs"], cam["valid"], tq["tau_demand"],
                    tq["tau"], log.config)


class TrackingTally:
    """The tracking summary as a running sink (:class:`vsctl.samples.Sink`): it takes a
    trial's blocks as they are produced and gives :func:`tracking_summary`'s result for the
    log they make, without reading the log."""

    def __init__(self, config: RigConfig, name: str) -> None:
        self.config, self.name = config, name
        self._frames: list[tuple[float, float, float, bool]] = []
        self._torque: list[NDArray[np.float64]] = []

    def take(self, block: TickBlock) -> None:
        for _, sample in block.irregular:
            if isinstance(sample, PixelSample):
                self._frames.append((sample.t, sample.xs[0], sample.xs[1], sample.valid))
        if len(block.torque):
            self._torque.append(block.torque)

    def summary(self) -> TrackingSummary:
        frames = np.array(self._frames, dtype=np.float64).reshape(-1, 4)
        torque = (np.concatenate(self._torque) if self._torque
                  else np.zeros((0, 4)))
        return _summary(self.name, frames[:, 0], frames[:, 1:3], frames[:, 3] != 0.0,
                        torque[:, 2:4], torque[:, :2], self.config)


def _summary(name: str, t_cap: NDArray[Any], xs: NDArray[Any], valid: NDArray[Any],
             demand: NDArray[Any], tau: NDArray[Any], config: RigConfig) -> TrackingSummary:
    """The summary of a trial's frames (capture time s, pixels, valid) and torques (demand
    and sent, N·m, (T, 2)) under ``config``."""
    pe = _pixel_errors(t_cap, xs, valid, config)
    if len(pe.t) == 0:
        raise AnalysisError(f"{name}: no valid camera frame after the PD initialisation; "
                            "no tracking error can be measured")
    n = pe.norm
    t_end = float(pe.t[-1])
    last = pe.t >= t_end - 10.0
    start = float(config.trajectory.pd_init_s)
    conv, determined = _convergence(pe, start)
    tau_max = np.asarray(config.robot.tau_max)
    sat = np.any(np.abs(demand.astype(np.float64)) > tau_max, axis=1)
    tau_abs = np.abs(tau.astype(np.float64))
    return TrackingSummary(
        rms_px=_rms(n), rms_last10_px=_rms(n[last]), max_last10_px=float(n[last].max()),
        max_px=float(n.max()), convergence_s=conv, frames_used=len(n),
        frames_invalid=int((~valid.astype(bool)).sum()),
        saturated_fraction=float(sat.mean()) if len(sat) else 0.0,
        saturated_ticks=int(sat.sum()),
        max_abs_tau=(float(tau_abs[:, 0].max()), float(tau_abs[:, 1].max())),
        tau_max=config.robot.tau_max, servo_start_s=start, convergence_determined=determined)


def _convergence(pe: PixelErrors, start: float) -> tuple[float | None, bool]:
    """(s after the servo start ``start`` from which the running RMS pixel error over
    :data:`CONVERGENCE_WINDOW_S` stays within 2 px, None if it never does; whether that is
    determined: not when the frames span less than the window)."""
    n = pe.norm
    span = float(pe.t[-1] - pe.t[0])
    if span < CONVERGENCE_WINDOW_S:
        return None, False
    win = max(1, round(CONVERGENCE_WINDOW_S * len(n) / span))
    above = np.nonzero(running_rms(n, win) > 2.0)[0]
    if len(above) == 0:
        return float(pe.t[0]) - start, True
    if above[-1] + 1 < len(n):
        return float(pe.t[above[-1] + 1]) - start, True
    return None, True


def running_rms(x: NDArray[np.float64], win: int) -> NDArray[np.float64]:
    """The RMS of ``x`` (N,) over ``win`` ≤ N samples about each: samples i − win//2 …
    i + (win − 1)//2 (``np.convolve``'s "same" centring). A window cut short by the ends
    averages the samples it holds — no zeros that are not data."""
    box = np.ones(win)
    held = np.convolve(np.ones(len(x)), box, mode="same")
    return np.asarray(np.sqrt(np.convolve(x**2, box, mode="same") / held))


def desired_joint_path(config: RigConfig, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """The joint angles the trajectory asks for at trial times ``t`` (T, 2), rad: the circle in
    the base frame (before its start, its start point) through the inverse kinematics of the
    configured links, elbow up (q2 > 0). :class:`AnalysisError` when the circle leaves the
    reach."""
    tr = config.trajectory
    tt = np.maximum(np.asarray(t, dtype=np.float64) - tr.pd_init_s, 0.0)
    x = tr.center[0] + tr.radius * np.cos(tr.omega * tt)
    y = tr.center[1] + tr.radius * np.sin(tr.omega * tt)
    l1, l2 = config.robot.l
    c2 = (x**2 + y**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
    if np.any(np.abs(c2) > 1.0):
        raise AnalysisError("the desired circle leaves the configured arm's reach "
                            f"(links {l1:g} m, {l2:g} m): no desired joint angles")
    q2 = np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.column_stack([q1, q2])


def trajectory_reversals(config: RigConfig, t_end: float) -> list[tuple[int, float]]:
    """The velocity reversals the trajectory asks for: (joint 1-based, trial time in s) of each
    sign change of a desired joint velocity between the servo start and ``t_end``, in time
    order. The desired velocity is the circle's, so the reversals are the trajectory's own,
    whatever the controller did (1 ms grid; a crossing's time is interpolated linearly)."""
    start = float(config.trajectory.pd_init_s)
    if t_end <= start:
        return []
    t = np.arange(start, t_end, 1e-3)
    q = desired_joint_path(config, t)
    qd = np.diff(q, axis=0)  # velocity × 1 ms, at the midpoints
    tm = 0.5 * (t[1:] + t[:-1])
    out: list[tuple[int, float]] = []
    for j in range(2):
        v = qd[:, j]
        idx = np.nonzero(v[1:] * v[:-1] < 0)[0]
        for i in idx:
            out.append((j + 1, float(tm[i] + (tm[i + 1] - tm[i]) * v[i] / (v[i] - v[i + 1]))))
    return sorted(out, key=lambda r: r[1])


@dataclass(frozen=True)
class ReversalErrors:
    """Pixel error after each velocity reversal of the trajectory, where friction dominates."""

    joints: tuple[int, ...]  # the joint (1-based) of each reversal
    times: tuple[float, ...]  # s, trial time of each reversal
    peaks_px: tuple[float, ...]  # largest |error| within ``window_s`` after each (nan: no frame)
    window_s: float
    rms_px: float  # over every frame within ``window_s`` after a reversal

    @property
    def count(self) -> int:
        return len(self.times)

    @property
    def mean_peak_px(self) -> float:
        """Mean of the peaks over the reversals with frames after them."""
        p = [x for x in self.peaks_px if math.isfinite(x)]
        return float(np.mean(p)) if p else float("nan")


def reversal_errors(log: TrialLog, window_s: float = 0.5) -> ReversalErrors:
    """The largest pixel error within ``window_s`` after each of the trajectory's velocity
    reversals (:func:`trajectory_reversals`), over the trial's servo phase."""
    pe = pixel_errors(log)
    if len(pe.t) == 0:
        raise AnalysisError(f"{log.path}: no valid camera frame after the PD initialisation; "
                            "no error at the reversals can be measured")
    reversals = trajectory_reversals(log.config, float(pe.t[-1]))
    near = np.zeros(len(pe.t), dtype=bool)
    peaks = []
    for _, tr in reversals:
        here = (pe.t >= tr) & (pe.t <= tr + window_s)
        near |= here
        peaks.append(float(pe.norm[here].max()) if here.any() else float("nan"))
    return ReversalErrors(tuple(j for j, _ in reversals), tuple(t for _, t in reversals),
                          tuple(peaks), window_s, _rms(pe.norm[near]))
