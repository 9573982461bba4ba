"""The rig's velocity estimator, the firmware contract of vsctl-log/1.

v_k = (q_k − q_{k−1})·f_s with v_0 = 0, then a Butterworth low-pass (order and cutoff from the
configuration, bilinear design ``scipy.signal.butter(order, cutoff, fs=f_s)``) run causally in
direct form II transposed from zero initial state at tick 0 — the arithmetic of
``scipy.signal.lfilter``. :func:`rig_velocity_step` is the per-tick kernel the simulated rig
runs; :func:`rig_velocity` filters a chunk of samples and gives the same numbers.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vsctl.config.schema import RigConfig

Vec2 = tuple[float, float]


class RigFilter(NamedTuple):
    b: tuple[float, ...]
    a: tuple[float, ...]  # a[0] == 1
    fs: float


class RigFilterState(NamedTuple):
    q_prev: Vec2 | None  # None before tick 0
    z: tuple[tuple[float, ...], tuple[float, ...]]  # DF2T delay line per joint


def rig_filter(order: int, cutoff_hz: float, fs: float) -> RigFilter:
    from scipy import signal  # imported here: scipy.signal takes ~0.5 s to import

    b, a = signal.butter(order, cutoff_hz, fs=fs)
    return RigFilter(tuple(float(x) for x in b / a[0]), tuple(float(x) for x in a / a[0]), fs)


def rig_filter_from_config(config: RigConfig) -> RigFilter:
    vf = config.velocity_filter
    return rig_filter(vf.order, vf.cutoff_hz, config.rates.control_hz)


def initial_state(f: RigFilter) -> RigFilterState:
    zero = (0.0,) * (len(f.a) - 1)
    return RigFilterState(None, (zero, zero))


def _df2t(b: tuple[float, ...], a: tuple[float, ...], z: tuple[float, ...],
          x: float) -> tuple[float, tuple[float, ...]]:
    y = b[0] * x + z[0]
    n = len(z)
    new = [0.0] * n
    for i in range(n - 1):
        new[i] = b[i + 1] * x + z[i + 1] - a[i + 1] * y
    new[n - 1] = b[n] * x - a[n] * y
    return y, tuple(new)


def rig_velocity_step(f: RigFilter, state: RigFilterState, q: Vec2) -> tuple[Vec2, RigFilterState]:
    """One control tick: the rig's qd (rad/s) from the encoder angle q (rad)."""
    if state.q_prev is None:
        v1 = v2 = 0.0
    else:
        v1 = (q[0] - state.q_prev[0]) * f.fs
        v2 = (q[1] - state.q_prev[1]) * f.fs
    y1, z1 = _df2t(f.b, f.a, state.z[0], v1)
    y2, z2 = _df2t(f.b, f.a, state.z[1], v2)
    return (y1, y2), RigFilterState(q, (z1, z2))


def rig_velocity(f: RigFilter, q: NDArray[np.float64],
                 state: RigFilterState | None = None) -> tuple[NDArray[np.float64], RigFilterState]:
    """The rig's qd for a chunk of angles ``q`` (shape (T, 2), rad) → (qd (T, 2), end state).

    Filtering in chunks, passing the state on, equals filtering the whole record."""
    q = np.asarray(q, dtype=np.float64)
    if state is None:
        state = initial_state(f)
    v = np.empty_like(q)
    if len(q) == 0:
        return v, state
    if state.q_prev is None:
        v[0] = 0.0
    else:
        v[0] = (q[0] - np.asarray(state.q_prev)) * f.fs
    v[1:] = (q[1:] - q[:-1]) * f.fs
    from scipy import signal

    out = np.empty_like(q)
    zs = []
    for j in range(2):
        y, zf = signal.lfilter(f.b, f.a, v[:, j], zi=np.asarray(state.z[j]))
        out[:, j] = y
        zs.append(tuple(float(x) for x in zf))
    last = (float(q[-1, 0]), float(q[-1, 1]))
    return out, RigFilterState(last, (zs[0], zs[1]))
