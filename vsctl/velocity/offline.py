"""Offline (non-causal) joint velocity estimators (docs/velocity.md); the causal rig filter is
:mod:`vsctl.velocity.rig`. Each takes joint angles ``q`` (T, 2), rad, one row per control tick
(or, :func:`kalman_quantised`, the encoder counts) and the control rate ``fs`` (Hz), and returns
velocity per tick (T, 2), rad/s: :func:`zero_phase` (central difference, Butterworth forward and
backward), :func:`kalman_rts` and :func:`kalman_quantised` (constant-velocity Kalman filter and
Rauch–Tung–Striebel smoother, compiled kernels doing filterpy's arithmetic), :func:`savgol`
(Savitzky–Golay derivative of position). The filters are :mod:`vsctl.velocity.filters`'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vsctl.errors import AnalysisError
from vsctl.jit import kernel
from vsctl.velocity.filters import filtfilt, savgol_filter
from vsctl.velocity.rig import butterworth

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
    """Central difference + zero-phase Butterworth (forward–backward): what
    ``scipy.signal.filtfilt(*butter(order, cutoff, fs=fs), v, axis=0, padtype="odd",
    padlen=3·max(len a, len b))`` gives, bit for bit (tested)."""
    b, a = butterworth(params.order, params.cutoff_hz, fs)
    pad = 3 * max(len(a), len(b))
    q = _check(q, max(pad + 1, 3), "zero-phase velocity")
    v = np.gradient(q, 1.0 / fs, axis=0)
    return np.asarray(filtfilt(b, a, v, padlen=pad))


def savgol(q: Array, fs: float, params: SavgolParams = SavgolParams()) -> Array:
    """Savitzky–Golay differentiator of position (window centred on each tick): what
    ``scipy.signal.savgol_filter(q, window, polyorder, deriv=1, delta=1/fs, axis=0,
    mode="interp")`` gives, bit for bit (tested)."""
    window = round(params.window_s * fs) | 1
    q = _check(q, window, "Savitzky–Golay velocity")
    return savgol_filter(q, window, params.polyorder, deriv=1, delta=1.0 / fs)


@kernel
def kalman_pass(z: Array, h: Array, r: Array, dt: float, q00: float, q01: float, q11: float,
                xs: Array, ps: Array) -> float:
    """Kalman filter of one joint: the filtered states into ``xs`` (n, 2) and covariances into
    ``ps`` (n, 2, 2); returns the negative log-likelihood of the innovations,
    ½ Σ (ln 2π S_k + y_k²/S_k).

    Model x = (angle, velocity): x⁺ = F x + w, F = [[1, dt], [0, 1]], Cov w = Q = [[q00, q01],
    [q01, q11]]; measurement z_k = x₀ + h_k x₁ + e, Var e = r_k (h_k = 0: the angle at the
    tick). Start x = (z₀, 0), P = diag(r₀, 1). Each sample: predict (x = F x,
    P = F P Fᵀ + Q), update with the Joseph form (H = [1, h_k], S = H P Hᵀ + r_k, K = P Hᵀ/S,
    P = (I − K H) P (I − K H)ᵀ + K r_k Kᵀ) — filterpy's ``KalmanFilter`` arithmetic.
    """
    n = z.size
    x0, x1 = z[0], 0.0
    p00, p01, p10, p11 = r[0], 0.0, 0.0, 1.0
    nll = 0.0
    for k in range(n):
        # predict
        x0 = x0 + dt * x1
        a00 = p00 + dt * p10
        a01 = p01 + dt * p11
        p00 = a00 + a01 * dt + q00
        p01 = a01 + q01
        p10 = p10 + p11 * dt + q01
        p11 = p11 + q11
        # update (Joseph form), H = [1, hk]
        hk = h[k]
        rk = r[k]
        ph0 = p00 + p01 * hk
        ph1 = p10 + p11 * hk
        s = ph0 + hk * ph1 + rk
        k0 = ph0 / s
        k1 = ph1 / s
        y = z[k] - (x0 + hk * x1)
        nll += 0.5 * (math.log(2.0 * math.pi * s) + y * y / s)
        x0 += k0 * y
        x1 += k1 * y
        i00 = 1.0 - k0
        i01 = -k0 * hk
        i11 = 1.0 - k1 * hk
        b00 = i00 * p00 + i01 * p10
        b01 = i00 * p01 + i01 * p11
        b10 = i11 * p10 - k1 * p00
        b11 = i11 * p11 - k1 * p01
        p00 = b00 * i00 + b01 * i01 + rk * k0 * k0
        p01 = b01 * i11 - b00 * k1 + rk * k0 * k1
        p10 = b10 * i00 + b11 * i01 + rk * k1 * k0
        p11 = b11 * i11 - b10 * k1 + rk * k1 * k1
        xs[k, 0], xs[k, 1] = x0, x1
        ps[k, 0, 0], ps[k, 0, 1], ps[k, 1, 0], ps[k, 1, 1] = p00, p01, p10, p11
    return nll


@kernel
def rts_pass(dt: float, q00: float, q01: float, q11: float, xs: Array, ps: Array) -> None:
    """Rauch–Tung–Striebel smoother over :func:`kalman_pass`'s output, in place, from the end:
    Pp = F P_k Fᵀ + Q, G = P_k Fᵀ Pp⁻¹, x_k += G (x_{k+1} − F x_k), P_k += G (P_{k+1} − Pp) Gᵀ
    (filterpy's ``rts_smoother``)."""
    n = xs.shape[0]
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


def smoothed_velocity(z: Array, h: Array, r: Array, fs: float, accel_psd: float) -> Array:
    """Velocity (rad/s) of one joint from the measurements (z, h, r) of :func:`kalman_pass`:
    Kalman filter with white-acceleration process noise of spectral density ``accel_psd``
    ((rad/s²)²/Hz: Q = q_c [[dt³/3, dt²/2], [dt²/2, dt]]), then the RTS smoother."""
    dt = 1.0 / fs
    q00, q01, q11 = process_noise(accel_psd, dt)
    n = z.size
    xs = np.empty((n, 2))
    ps = np.empty((n, 2, 2))
    kalman_pass(z, h, r, dt, q00, q01, q11, xs, ps)
    rts_pass(dt, q00, q01, q11, xs, ps)
    return xs[:, 1].copy()


def negative_log_likelihood(z: Array, h: Array, r: Array, fs: float, accel_psd: float) -> float:
    """The innovations' negative log-likelihood of the filter of :func:`smoothed_velocity`."""
    dt = 1.0 / fs
    n = z.size
    return float(kalman_pass(z, h, r, dt, *process_noise(accel_psd, dt), np.empty((n, 2)),
                             np.empty((n, 2, 2))))


def process_noise(accel_psd: float, dt: float) -> tuple[float, float, float]:
    """Q of white acceleration (density q_c) over one tick: q_c·(dt³/3, dt²/2, dt)."""
    return accel_psd * (dt**3 / 3), accel_psd * (dt**2 / 2), accel_psd * dt


def kalman_rts(q: Array, fs: float, params: KalmanParams = KalmanParams()) -> Array:
    """Constant-velocity Kalman filter and RTS smoother, per joint, every tick measuring the
    angle with the quantisation variance R = Δ²/12 (:func:`kalman_pass`, :func:`rts_pass`)."""
    q = _check(q, 3, "Kalman velocity")
    r = np.full(len(q), params.quantum_rad**2 / 12.0)
    h = np.zeros(len(q))
    out = np.empty_like(q)
    for j in range(2):
        out[:, j] = smoothed_velocity(np.ascontiguousarray(q[:, j]), h, r, fs, params.accel_psd)
    return out


DWELL_VARIANCE_FACTOR = 4.0  # r = 4·Δ²/12 at ticks without a count change (docs/velocity.md)


def quantised_measurements(counts: NDArray[np.int64], quantum_rad: float, fs: float,
                           dwell_factor: float = DWELL_VARIANCE_FACTOR
                           ) -> tuple[Array, Array, Array]:
    """Measurements (z, h, r) for :func:`kalman_pass` from one joint's encoder counts (T,), read
    as a floor quantiser does (docs/velocity.md): at a change by one count the crossed boundary
    max(c_k, c_{k−1})·Δ half a tick earlier (h = −dt/2) with the variance of its timing,
    (Δ/g)²/12 for g ticks since the previous change; at a larger change and the first tick the
    cell centre (c + ½)Δ with Δ²/12; while the count dwells the cell centre with
    ``dwell_factor``·Δ²/12. z in rad, h in s, r in rad²."""
    c = np.asarray(counts, dtype=np.int64)
    n = len(c)
    cell = quantum_rad**2 / 12.0
    z = (c.astype(np.float64) + 0.5) * quantum_rad
    h = np.zeros(n)
    r = np.full(n, dwell_factor * cell)
    if n == 0:
        return z, h, r
    dc = np.zeros(n, dtype=np.int64)
    dc[1:] = np.diff(c)
    changes = np.flatnonzero(dc)
    gap = np.ones(n)
    if len(changes):
        gap[changes] = np.diff(changes, prepend=0).astype(np.float64)
    one = np.abs(dc) == 1
    prev = np.concatenate((c[:1], c[:-1]))
    z[one] = np.maximum(c, prev)[one] * quantum_rad
    h[one] = -0.5 / fs
    r[one] = (quantum_rad / gap[one]) ** 2 / 12.0
    r[np.abs(dc) >= 2] = cell
    r[0] = cell
    return z, h, r


def kalman_quantised(counts: NDArray[np.int64], quantum_rad: float, fs: float,
                     accel_psd: tuple[float, float],
                     dwell_factor: float = DWELL_VARIANCE_FACTOR) -> Array:
    """Kalman filter + RTS smoother of the encoder counts (T, 2), in units of the quantum
    Δ = ``quantum_rad``, with the measurements of :func:`quantised_measurements` and
    process-noise density ``accel_psd`` per joint."""
    c = np.asarray(counts)  # (T, 2): vsctl.analysis.velocity.encoder_data checks the shape
    if len(c) < 3:
        raise AnalysisError(f"Kalman velocity: the log is too short for the filter ({len(c)} "
                            "encoder samples, at least 3 needed)")
    out = np.empty((len(c), 2))
    for j in range(2):
        z, h, r = quantised_measurements(c[:, j], quantum_rad, fs, dwell_factor)
        out[:, j] = smoothed_velocity(z, h, r, fs, accel_psd[j])
    return out
