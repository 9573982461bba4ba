"""Settings of the offline velocity estimators chosen from the log itself (docs/velocity.md):
the encoder quantum, the Kalman smoother's q_c per joint, the zero-phase cutoff and the
Savitzky–Golay window per joint, each a :class:`Choice` with the sentence saying how it was made.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsctl.errors import AnalysisError
from vsctl.velocity import offline

Array = NDArray[np.float64]

# A measured factor, not a likelihood: maximum likelihood fits the angle's one-tick prediction
# (benchmarks/velocity_estimators.py, docs/velocity.md)
ML_SCALE = 1.0 / 3.0
ML_SCALE_WHY = ("the factor of least velocity error on the tuned benchmark rigs; maximum "
                "likelihood fits the angle's one-tick prediction, not the velocity")
LOG10_Q_GRID = np.arange(-6.0, 4.0 + 1e-9, 0.25)  # (rad/s²)²/Hz, 1e-6 … 1e4


def _log_grid(lo: float, hi: float, step: float, decimals: int) -> Array:
    """10**x for x from ``lo`` to ``hi`` in ``step``s, rounded to ``decimals``."""
    return np.round(10.0 ** np.arange(lo, hi + 1e-9, step), decimals).astype(np.float64)


CUTOFF_GRID_HZ = _log_grid(0.0, 2.5, 0.05, 3)  # 1 … 316 Hz
WINDOW_GRID_S = _log_grid(-2.3, -0.3, 0.04, 4)  # 5 ms … 0.5 s


@dataclass(frozen=True)
class Choice:
    value: tuple[float, float]  # per joint
    how: str

    def as_dict(self) -> dict[str, Any]:
        return {"value": list(self.value), "how": self.how}


@dataclass(frozen=True)
class Quantum:
    rad: float
    steps: int  # counts move in multiples of this
    how: str

    def as_dict(self) -> dict[str, Any]:
        return {"rad": self.rad, "count_step": self.steps, "how": self.how}


def encoder_quantum(counts: NDArray[np.int64], cpr: int) -> Quantum:
    """The angle quantum of the logged counts: 2π/cpr times the gcd of their changes."""
    base = 2.0 * math.pi / cpr
    steps = np.abs(np.diff(np.asarray(counts, dtype=np.int64), axis=0)).ravel()
    steps = steps[steps > 0]
    if len(steps) == 0:
        return Quantum(base, 1, f"2π/cpr (cpr {cpr} from the configuration; the counts never "
                                "change, so the data cannot say more)")
    g = int(np.gcd.reduce(steps))
    if g == 1:
        return Quantum(base, 1, f"2π/cpr (cpr {cpr} from the configuration; the counts change "
                                "by single counts)")
    return Quantum(g * base, g, f"{g}·2π/cpr (cpr {cpr} from the configuration; every count "
                                f"change is a multiple of {g})")


def parabola_min(x: NDArray[Any], y: Array) -> float:
    """The vertex of the parabola through three evenly spaced points (x[1] if it opens down)."""
    den = y[0] - 2 * y[1] + y[2]
    return float(x[1] + 0.5 * (x[1] - x[0]) * (y[0] - y[2]) / den) if den > 0 else float(x[1])


def ml_accel_psd(counts: NDArray[np.int64], quantum: Quantum, fs: float,
                 grid: Array = LOG10_Q_GRID) -> Choice:
    """q_c per joint maximising the likelihood of the Kalman filter's innovations on the
    quantised measurements (:func:`offline.quantised_measurements` of the counts in units of
    the quantum), searched on ``grid`` (log₁₀ q_c): every other grid point, then the
    neighbours of the best, then a parabola through the best and its neighbours."""
    c = np.asarray(counts, dtype=np.int64) // quantum.steps
    meas = [offline.quantised_measurements(c[:, j], quantum.rad, fs) for j in range(2)]

    @functools.cache
    def at(i: int) -> Array:  # the negative log-likelihood at grid point i, per joint
        return np.array([offline.negative_log_likelihood(*meas[j], fs, 10.0 ** grid[i])
                         for j in range(2)])

    k = _grid_argmin(at, len(grid), stride=2)
    best: list[float] = []
    notes: list[str] = []
    for j in range(2):
        i = k[j]
        if 0 < i < len(grid) - 1:
            y = np.array([at(i - 1)[j], at(i)[j], at(i + 1)[j]])
            best.append(10.0 ** parabola_min(grid[i - 1:i + 2], y))
        else:
            best.append(10.0 ** grid[i])
            notes.append(f"joint {j + 1} at the search bound {10.0 ** grid[i]:.0e}")
    how = (f"maximum likelihood of the Kalman filter's innovations, per joint (q_c searched "
           f"from {10.0 ** grid[0]:.0e} to {10.0 ** grid[-1]:.0e} (rad/s²)²/Hz in "
           f"{grid[1] - grid[0]:g}-decade steps, refined by a parabola)")
    if notes:
        how += "; " + ", ".join(notes) + ": the maximum is not determined"
    return Choice((best[0], best[1]), how)


def _core(n: int, fs: float) -> slice:
    """The samples a match is scored on: all but 0.5 s at each end when the log is long."""
    edge = int(0.5 * fs)
    return slice(edge, n - edge) if n > 4 * edge else slice(0, n)


def _grid_argmin(cost: Callable[[int], Array], n: int, stride: int = 4) -> tuple[int, int]:
    """Per joint, the grid index of the least cost (``cost(i)`` gives both joints): every
    ``stride``-th index first, then every index within a stride of each joint's best."""
    at = functools.cache(cost)
    coarse = sorted(set(range(0, n, stride)) | {n - 1})
    best = [min(coarse, key=lambda i: float(at(i)[j])) for j in range(2)]
    for j in range(2):
        near = range(max(0, best[j] - stride + 1), min(n, best[j] + stride))
        best[j] = min(near, key=lambda i: float(at(i)[j]))
    return best[0], best[1]


def matched_cutoff(q: Array, fs: float, reference: Array,
                   grid: Array = CUTOFF_GRID_HZ) -> Choice:
    """The zero-phase cutoff per joint whose estimate differs least (RMS) from ``reference``."""
    grid = grid[grid < 0.45 * fs]
    core = _core(len(q), fs)

    def cost(i: int) -> Array:
        v = offline.zero_phase(q, fs, offline.ZeroPhaseParams(cutoff_hz=float(grid[i])))
        return np.asarray(np.sqrt(np.mean((v - reference)[core] ** 2, axis=0)))

    k = _grid_argmin(cost, len(grid))
    return Choice((float(grid[k[0]]), float(grid[k[1]])), "matched to the Kalman/RTS "
                  "estimate: the least RMS difference over a grid of cutoffs from "
                  f"{grid[0]:g} to {grid[-1]:g} Hz, 20 a decade")


def matched_window(q: Array, fs: float, reference: Array, polyorder: int = 3,
                   grid: Array = WINDOW_GRID_S) -> Choice:
    """The Savitzky–Golay window per joint whose estimate differs least (RMS) from
    ``reference``."""
    windows = sorted({round(w * fs) | 1 for w in grid
                      if polyorder + 2 <= (round(w * fs) | 1) <= len(q)})
    if not windows:
        raise AnalysisError(f"Savitzky–Golay velocity: the log is too short ({len(q)} "
                            "samples) for any window of the search")
    core = _core(len(q), fs)

    def cost(i: int) -> Array:
        v = offline.savgol(q, fs, offline.SavgolParams(window_s=windows[i] / fs,
                                                       polyorder=polyorder))
        return np.asarray(np.sqrt(np.mean((v - reference)[core] ** 2, axis=0)))

    k = _grid_argmin(cost, len(windows))
    return Choice((windows[k[0]] / fs, windows[k[1]] / fs), "matched to the Kalman/RTS "
                  "estimate: the least RMS difference over a grid of windows from "
                  f"{windows[0]} to {windows[-1]} ticks, 25 a decade")
