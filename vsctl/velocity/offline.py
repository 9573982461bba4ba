"""Offline (non-causal) joint velocity estimators.

What the rig could run online lives in :mod:`vsctl.velocity.rig`; nothing here is causal. Each
estimator takes joint angles ``q`` (shape (T, 2), rad, one row per control tick — as the encoder
quantised them) and the control rate ``fs`` (Hz), and returns velocity per tick (T, 2), rad/s.

* :func:`zero_phase` — central difference, then a Butterworth low-pass run forward and backward
  (``scipy.signal.filtfilt``): no lag, squared magnitude response.
* :func:`kalman_rts` — constant-velocity Kalman filter with measurement noise the
  quantisation variance R = Δ²/12, white-acceleration process noise, then the
  Rauch–Tung–Striebel smoother: a compiled kernel doing filterpy's ``KalmanFilter.batch_filter``
  and ``rts_smoother`` arithmetic written out for the 2-state model (filterpy is the reference
  in the tests, within 1e-12 rad/s).
* :func:`savgol` — Savitzky–Golay fit of position, differentiated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vsctl.errors import AnalysisError
from vsctl.jit import kernel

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
    from scipy import signal  # ~0.5 s to import: only where a scipy filter is used

    b, a = signal.butter(params.order, params.cutoff_hz, fs=fs)
    pad = 3 * max(len(a), len(b))
    q = _check(q, max(pad + 1, 3), "zero-phase velocity")
    v = np.gradient(q, 1.0 / fs, axis=0)
    return np.asarray(signal.filtfilt(b, a, v, axis=0, padtype="odd", padlen=pad))


def savgol(q: Array, fs: float, params: SavgolParams = SavgolParams()) -> Array:
    """Savitzky–Golay differentiator of position (window centred on each tick)."""
    from scipy import signal

    window = round(params.window_s * fs) | 1
    q = _check(q, window, "Savitzky–Golay velocity")
    return np.asarray(signal.savgol_filter(q, window, params.polyorder, deriv=1,
                                           delta=1.0 / fs, axis=0, mode="interp"))


@kernel
def kalman_rts_kernel(z: Array, dt: float, q00: float, q01: float, q11: float, r: float,
                      v: Array) -> None:
    """Velocity (into ``v``) of one joint's angles ``z`` (rad) sampled every dt seconds.

    Model x = (angle, velocity): x⁺ = F x + w, F = [[1, dt], [0, 1]], Cov w = Q = [[q00, q01],
    [q01, q11]]; measurement z = x₀ + e, Var e = r. Start x = (z₀, 0), P = diag(r, 1). Each sample:
    predict (x = F x, P = F P Fᵀ + Q), update with the Joseph form (K = P Hᵀ/S, S = P₀₀ + r,
    P = (I − K H) P (I − K H)ᵀ + K r Kᵀ); then the RTS pass from the end:
    Pp = F P_k Fᵀ + Q, G = P_k Fᵀ Pp⁻¹, x_k += G (x_{k+1} − F x_k), P_k += G (P_{k+1} − Pp) Gᵀ.
    """
    n = z.size
    xs = np.empty((n, 2))
    ps = np.empty((n, 2, 2))
    x0, x1 = z[0], 0.0
    p00, p01, p10, p11 = r, 0.0, 0.0, 1.0
    for k in range(n):
        # predict
        x0 = x0 + dt * x1
        a00 = p00 + dt * p10
        a01 = p01 + dt * p11
        p00 = a00 + a01 * dt + q00
        p01 = a01 + q01
        p10 = p10 + p11 * dt + q01
        p11 = p11 + q11
        # update (Joseph form)
        s = p00 + r
        k0 = p00 / s
        k1 = p10 / s
        y = z[k] - x0
        x0 += k0 * y
        x1 += k1 * y
        b00 = (1.0 - k0) * p00
        b01 = (1.0 - k0) * p01
        b10 = p10 - k1 * p00
        b11 = p11 - k1 * p01
        p00 = b00 * (1.0 - k0) + r * k0 * k0
        p01 = b01 - b00 * k1 + r * k0 * k1
        p10 = b10 * (1.0 - k0) + r * k1 * k0
        p11 = b11 - b10 * k1 + r * k1 * k1
        xs[k, 0], xs[k, 1] = x0, x1
        ps[k, 0, 0], ps[k, 0, 1], ps[k, 1, 0], ps[k, 1, 1] = p00, p01, p10, p11
    for k in range(n - 2, -1, -1):
        p00, p01, p10, p11 = ps[k, 0, 0], ps[k, 0, 1], ps[k, 1, 0], ps[k, 1, 1]
        # P_k Fᵀ and Pp = F P_k Fᵀ + Q
        c00 = p00 + p01 * dt
        c10 = p10 + p11 * dt
        e00 = c00 + dt * c10 + q00
        e01 = p01 + dt * p11 + q01
        e10 = c10 + q01
        e11 = p11 + q11
        det = e00 * e11 - e01 * e10
        g00 = (c00 * e11 - p01 * e10) / det
        g01 = (p01 * e00 - c00 * e01) / det
        g10 = (c10 * e11 - p11 * e10) / det
        g11 = (p11 * e00 - c10 * e01) / det
        d0 = xs[k + 1, 0] - (xs[k, 0] + dt * xs[k, 1])
        d1 = xs[k + 1, 1] - xs[k, 1]
        xs[k, 0] += g00 * d0 + g01 * d1
        xs[k, 1] += g10 * d0 + g11 * d1
        m00 = ps[k + 1, 0, 0] - e00
        m01 = ps[k + 1, 0, 1] - e01
        m10 = ps[k + 1, 1, 0] - e10
        m11 = ps[k + 1, 1, 1] - e11
        h00 = g00 * m00 + g01 * m10
        h01 = g00 * m01 + g01 * m11
        h10 = g10 * m00 + g11 * m10
        h11 = g10 * m01 + g11 * m11
        ps[k, 0, 0] = p00 + h00 * g00 + h01 * g01
        ps[k, 0, 1] = p01 + h00 * g10 + h01 * g11
        ps[k, 1, 0] = p10 + h10 * g00 + h11 * g01
        ps[k, 1, 1] = p11 + h10 * g10 + h11 * g11
    for k in range(n):
        v[k] = xs[k, 1]


def kalman_rts(q: Array, fs: float, params: KalmanParams = KalmanParams()) -> Array:
    """Constant-velocity Kalman filter and RTS smoother, per joint (:func:`kalman_rts_kernel`)."""
    q = _check(q, 3, "Kalman velocity")
    dt = 1.0 / fs
    qc = params.accel_psd
    r = params.quantum_rad**2 / 12.0
    out = np.empty_like(q)
    for j in range(2):
        v = np.empty(len(q))
        kalman_rts_kernel(np.ascontiguousarray(q[:, j]), dt, qc * (dt**3 / 3), qc * (dt**2 / 2),
                          qc * dt, r, v)
        out[:, j] = v
    return out
