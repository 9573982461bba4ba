"""Offline (non-causal) joint velocity estimators.

What the rig could run online lives in :mod:`vsctl.velocity.rig`; nothing here is causal. Each
estimator takes joint angles ``q`` (shape (T, 2), rad, one row per control tick — as the encoder
quantised them) and the control rate ``fs`` (Hz), and returns velocity per tick (T, 2), rad/s.

* :func:`zero_phase` — central difference, then a Butterworth low-pass run forward and backward
  (``scipy.signal.filtfilt``): no lag, squared magnitude response.
* :func:`kalman_rts` — constant-velocity Kalman filter (filterpy) with measurement noise the
  quantisation variance R = Δ²/12, white-acceleration process noise, then the
  Rauch–Tung–Striebel smoother.
* :func:`savgol` — Savitzky–Golay fit of position, differentiated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from numpy.typing import NDArray
from scipy import signal

from vsctl.errors import AnalysisError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ZeroPhaseParams:
    order: int = 2
    cutoff_hz: float = 20.0


@dataclass(frozen=True)
class KalmanParams:
    accel_psd: float = 0.02  # white-acceleration spectral density q_c, (rad/s²)²/Hz
    quantum_rad: float = 2 * np.pi / 8192  # encoder step Δ; R = Δ²/12


@dataclass(frozen=True)
class SavgolParams:
    window_s: float = 0.061
    polyorder: int = 3


def _check(q: Array, need: int, what: str) -> Array:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 2:
        raise AnalysisError(f"{what}: expected angles of shape (T, 2), got {q.shape}")
    if len(q) < need:
        raise AnalysisError(f"{what}: the log is too short for the filter ({len(q)} encoder "
                            f"samples, at least {need} needed)")
    if not np.all(np.isfinite(q)):
        raise AnalysisError(f"{what}: the encoder angles contain NaN or infinite samples")
    return q


def zero_phase(q: Array, fs: float, params: ZeroPhaseParams = ZeroPhaseParams()) -> Array:
    """Central difference + zero-phase Butterworth (forward–backward)."""
    b, a = signal.butter(params.order, params.cutoff_hz, fs=fs)
    pad = 3 * max(len(a), len(b))
    q = _check(q, max(pad + 1, 3), "zero-phase velocity")
    v = np.gradient(q, 1.0 / fs, axis=0)
    return np.asarray(signal.filtfilt(b, a, v, axis=0, padtype="odd", padlen=pad))


def savgol(q: Array, fs: float, params: SavgolParams = SavgolParams()) -> Array:
    """Savitzky–Golay differentiator of position (window centred on each tick)."""
    window = round(params.window_s * fs) | 1
    q = _check(q, window, "Savitzky–Golay velocity")
    return np.asarray(signal.savgol_filter(q, window, params.polyorder, deriv=1,
                                           delta=1.0 / fs, axis=0, mode="interp"))


def kalman_rts(q: Array, fs: float, params: KalmanParams = KalmanParams()) -> Array:
    """Constant-velocity Kalman filter and RTS smoother, per joint."""
    q = _check(q, 3, "Kalman velocity")
    dt = 1.0 / fs
    f_mat = np.array([[1.0, dt], [0.0, 1.0]])
    qc = params.accel_psd
    q_mat = qc * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    r = params.quantum_rad**2 / 12.0
    out = np.empty_like(q)
    for j in range(2):
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.F = f_mat
        kf.H = np.array([[1.0, 0.0]])
        kf.Q = q_mat
        kf.R = np.array([[r]])
        kf.x = np.array([[q[0, j]], [0.0]])
        kf.P = np.diag([r, 1.0])
        means, covs, _, _ = kf.batch_filter(q[:, j].reshape(-1, 1, 1))
        smoothed, _, _, _ = kf.rts_smoother(means, covs)
        out[:, j] = smoothed[:, 1, 0]
    return out
