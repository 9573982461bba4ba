"""The rig's velocity estimator, the firmware contract of vsctl-log/1 (docs/log-format.md): the
Euler difference (v_0 = 0) through a Butterworth low-pass (:func:`butterworth`, scipy's ``butter``
without importing it) in direct form II transposed from rest at tick 0 — :func:`df2t_sample` per
tick, :func:`rig_velocity` over a whole record, the same numbers bit for bit.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.errors import ConfigError
from vsctl.jit import kernel


class RigFilter(NamedTuple):
    b: tuple[float, ...]
    a: tuple[float, ...]  # a[0] == 1
    fs: float


def _poly(roots: NDArray[Any]) -> NDArray[Any]:
    """The monic polynomial with these roots, as ``scipy.signal``'s ``poly`` builds it."""
    a = np.ones((1,), dtype=roots.dtype)
    one = np.ones_like(roots[0])
    for r in roots:
        a = np.convolve(a, np.stack((one, -r)), mode="full")
    if np.iscomplexobj(a):
        im = np.imag(np.asarray(roots, dtype=np.complex128))
        if np.all(np.sort(im) == np.sort(-im)):  # conjugate pairs: the polynomial is real
            a = np.real(a).copy()
    return a


def butterworth(order: int, cutoff_hz: float, fs: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Digital Butterworth low-pass (b, a) of ``scipy.signal.butter(order, cutoff_hz, fs=fs)``:
    analog prototype poles −exp(iπm/2N), m = −N+1, −N+3, …, N−1; cutoff pre-warped,
    ω = 4 tan(π Wn / 2) with Wn = cutoff/(fs/2); bilinear transform z = (4 + s)/(4 − s), the N
    zeros at z = −1; gain k = ω^N / Π(4 − p). Same operations in the same order as scipy."""
    if order < 1 or not 0.0 < cutoff_hz < fs / 2.0:
        raise ConfigError(f"Butterworth filter of order {order} at {cutoff_hz} Hz for "
                          f"{fs} Hz sampling: expected order ≥ 1 and 0 < cutoff < fs/2")
    wn = np.asarray(cutoff_hz, dtype=np.float64) / (fs / 2)
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    p = -np.exp(1j * np.pi * m / (2 * order))  # buttap
    wo = float(2 * 2.0 * np.tan(np.pi * wn / 2.0))  # pre-warp, scipy's fs = 2
    p = wo * p  # lp2lp_zpk
    k = 1.0 * wo**order
    fs2 = 2.0 * 2.0  # bilinear_zpk
    p_z = (fs2 + p) / (fs2 - p)
    z_z = np.concatenate((np.zeros(0), -np.ones(order)))
    k_z = k * np.real(np.prod(fs2 - np.zeros(0)) / np.prod(fs2 - p))
    kk = np.asarray(k_z, dtype=np.result_type(np.real(z_z), np.real(p_z), k_z))  # zpk2tf
    b = np.multiply(np.atleast_1d(kk), _poly(z_z))
    a = _poly(p_z)
    return b.astype(np.float64), a.astype(np.float64)


def rig_filter(order: int, cutoff_hz: float, fs: float) -> RigFilter:
    b, a = butterworth(order, cutoff_hz, fs)
    return RigFilter(tuple(float(x) for x in b / a[0]), tuple(float(x) for x in a / a[0]), fs)


@kernel
def df2t_sample(b: NDArray[np.float64], a: NDArray[np.float64], z: NDArray[np.float64],
                x: float) -> float:
    """One sample x through the filter (b, a) in direct form II transposed, delay line z
    (len(a) − 1 values) updated in place: the rig's arithmetic, one implementation (the
    simulated rig's loop and :func:`df2t_chunk` use it)."""
    n = z.size
    y: float = b[0] * x + z[0]
    for i in range(n - 1):
        z[i] = b[i + 1] * x + z[i + 1] - a[i + 1] * y
    z[n - 1] = b[n] * x - a[n] * y
    return y


@kernel
def df2t_chunk(b: NDArray[np.float64], a: NDArray[np.float64], z: NDArray[np.float64],
               x: NDArray[np.float64], y: NDArray[np.float64]) -> None:
    """:func:`df2t_sample` over the samples x into y, delay line z updated in place."""
    for k in range(x.size):
        y[k] = df2t_sample(b, a, z, x[k])


def rig_velocity(f: RigFilter, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rig's qd (T, 2), rad/s, for the angles ``q`` (T, 2), rad, from rest at tick 0: equal
    to :func:`df2t_sample` tick by tick, bit for bit."""
    q = np.asarray(q, dtype=np.float64)
    v = np.zeros_like(q)
    v[1:] = (q[1:] - q[:-1]) * f.fs
    b = np.asarray(f.b, dtype=np.float64)
    a = np.asarray(f.a, dtype=np.float64)
    out = np.empty_like(q)
    for j in range(2):
        y = np.empty(len(q))
        df2t_chunk(b, a, np.zeros(len(a) - 1), np.ascontiguousarray(v[:, j]), y)
        out[:, j] = y
    return out
