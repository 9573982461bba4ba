"""Tracking metrics of a visual-servo trial.

Pixel error is measured between each captured, valid frame and the desired image position at
that frame's capture time, over the visual-servo part of the trial (capture time ≥ the end of
the PD initialisation). The desired position comes from the trial's configuration (trajectory
through the nominal camera), so a log without ``/controller/state`` is measured the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl.config.schema import RigConfig
from vsctl.control.trajectory import circle_from_config, desired_image_array
from vsctl.errors import AnalysisError
from vsctl.logio import schemas as S
from vsctl.logio.reader import TrialLog
from vsctl.samples import PixelSample, TickBlock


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
    convergence_s: float | None  # from when the 0.5 s running RMS error stays ≤ 2 px
    frames_used: int
    frames_invalid: int
    saturated_fraction: float
    saturated_ticks: int
    max_abs_tau: tuple[float, float]
    tau_max: tuple[float, float]

    def as_dict(self) -> dict[str, object]:
        return {"rms_px": self.rms_px, "rms_last10_px": self.rms_last10_px,
                "max_last10_px": self.max_last10_px, "max_px": self.max_px,
                "convergence_s": self.convergence_s, "frames_used": self.frames_used,
                "frames_invalid": self.frames_invalid,
                "saturated_fraction": self.saturated_fraction,
                "saturated_ticks": self.saturated_ticks, "max_abs_tau": list(self.max_abs_tau),
                "tau_max": list(self.tau_max)}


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
    # convergence: the running RMS over 0.5 s (15 frames at 30 Hz) stays within 2 px, so one
    # frame's rounding or a reversal's short peak does not reset it
    win = max(1, round(0.5 * len(n) / max(pe.t[-1] - pe.t[0], 1e-9)))
    running = np.sqrt(np.convolve(n**2, np.ones(win) / win, mode="same"))
    above = np.nonzero(running > 2.0)[0]
    if len(above) == 0:
        conv: float | None = float(pe.t[0])
    elif above[-1] + 1 < len(n):
        conv = float(pe.t[above[-1] + 1])
    else:
        conv = None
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
        tau_max=config.robot.tau_max)


REVERSAL_SETTLE_S = 2.0  # reversals this soon after the servo starts belong to the transient


def velocity_reversals(log: TrialLog, min_gap_s: float = 0.5) -> list[tuple[int, float]]:
    """Joint velocity reversals in the tracking phase: (joint 1-based, time in s), from the
    sign changes of the rig's velocity estimate, from ``REVERSAL_SETTLE_S`` after the servo
    starts, ignoring sign flickers closer than ``min_gap_s`` to the previous reversal of the
    same joint."""
    enc = log.channel(S.TOPIC_ENCODER, "reversal detection")
    t = enc["t"].astype(np.float64)
    qd = enc["qd"].astype(np.float64)
    start = log.config.trajectory.pd_init_s + REVERSAL_SETTLE_S
    out: list[tuple[int, float]] = []
    for j in range(2):
        s = np.sign(qd[:, j])
        idx = np.nonzero((s[1:] * s[:-1] < 0) & (t[1:] >= start))[0] + 1
        last = -np.inf
        for i in idx:
            if t[i] - last >= min_gap_s:
                out.append((j + 1, float(t[i])))
            last = t[i]
    return sorted(out, key=lambda r: r[1])


@dataclass(frozen=True)
class ReversalErrors:
    count: int
    rms_px: float  # over all frames within ±window of a reversal
    mean_peak_px: float  # mean over reversals of the largest error within ±window


def reversal_errors(log: TrialLog, window_s: float = 0.5) -> ReversalErrors:
    """Pixel error around joint velocity reversals, where friction dominates."""
    pe = pixel_errors(log)
    near = np.zeros(len(pe.t), dtype=bool)
    peaks = []
    reversals = velocity_reversals(log)
    for _, tr in reversals:
        here = np.abs(pe.t - tr) <= window_s
        near |= here
        if here.any():
            peaks.append(float(pe.norm[here].max()))
    return ReversalErrors(len(reversals), _rms(pe.norm[near]),
                          float(np.mean(peaks)) if peaks else float("nan"))
