"""Offline smoothing filters in numpy and the compiled rig filter, so that the analyses do not
import ``scipy.signal`` (docs/speed.md). Arrays have time on axis 0.

* :func:`filtfilt` — ``scipy.signal.filtfilt(b, a, x, axis=0)`` with its defaults: the signal
  extended by its odd reflection at each end, each pass from the step-response steady state
  (:func:`lfilter_zi`) scaled to the first sample, in direct form II transposed
  (:func:`vsctl.velocity.rig.df2t_chunk`).
* :func:`savgol_filter` — ``scipy.signal.savgol_filter(..., mode="interp")`` (Savitzky & Golay
  1964): a fixed convolution, the first and last ``window // 2`` samples from the polynomial
  fitted to the first and last ``window`` samples.

Both give scipy's numbers bit for bit on the tested cases (tests/velocity/test_filters.py).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from vsctl.errors import AnalysisError
from vsctl.velocity.rig import df2t_chunk

Array = NDArray[np.float64]


def _normalised(b: Array, a: Array) -> tuple[Array, Array]:
    """(b, a) as float arrays of one length with a[0] = 1."""
    b = np.atleast_1d(np.asarray(b, dtype=np.float64))
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    if b.ndim != 1 or a.ndim != 1 or len(a) < 1 or a[0] == 0.0:
        raise ValueError("filter coefficients: expected 1-D b and a with a[0] ≠ 0")
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    n = max(len(a), len(b))
    return np.pad(b, (0, n - len(b))), np.pad(a, (0, n - len(a)))


def lfilter_zi(b: Array, a: Array) -> Array:
    """The delay line of the filter (b, a) in direct form II transposed at the steady state of
    a unit step: z = A z + (b[1:] − a[1:]·b[0]), A the transposed companion matrix of a."""
    b, a = _normalised(b, a)
    n = len(a)
    if n < 2:
        return np.zeros(0)
    companion = np.zeros((n - 1, n - 1))
    companion[0] = -a[1:]
    companion[np.arange(1, n - 1), np.arange(0, n - 2)] = 1.0
    rhs = b[1:] - a[1:] * b[0]
    return np.asarray(np.linalg.solve(np.eye(n - 1) - companion.T, rhs), dtype=np.float64)


def lfilter(b: Array, a: Array, x: Array, zi: Array) -> Array:
    """The filter (b, a) run causally over the 1-D signal ``x`` from delay line ``zi``
    (direct form II transposed, the rig's arithmetic)."""
    b, a = _normalised(b, a)
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.empty_like(x)
    if len(a) == 1:
        return np.asarray(b[0] * x, dtype=np.float64)
    df2t_chunk(b, a, np.array(zi, dtype=np.float64), x, y)
    return y


def filtfilt(b: Array, a: Array, x: Array, padlen: int | None = None) -> Array:
    """Zero-phase filtering of ``x`` (T,) or (T, k) along axis 0 (see the module docstring):
    the odd extension by ``padlen`` samples at each end (3·max(len a, len b) by default)."""
    b, a = _normalised(b, a)
    x = np.asarray(x, dtype=np.float64)
    edge = 3 * len(a) if padlen is None else padlen
    if len(x) <= edge:
        raise AnalysisError(f"zero-phase filter: {len(x)} samples, more than {edge} needed")
    cols = x.reshape(len(x), -1)
    zi = lfilter_zi(b, a)
    out = np.empty_like(cols)
    for j in range(cols.shape[1]):
        s = cols[:, j]
        if edge > 0:
            s = np.concatenate([2 * s[0] - s[edge:0:-1], s, 2 * s[-1] - s[-2:-(edge + 2):-1]])
        y = lfilter(b, a, s, zi * s[0])
        y = lfilter(b, a, y[::-1], zi * y[-1])[::-1]
        out[:, j] = y[edge:len(y) - edge]
    return out.reshape(x.shape)


def savgol_coeffs(window: int, polyorder: int, deriv: int = 0, delta: float = 1.0) -> Array:
    """Convolution weights of the Savitzky–Golay filter: row ``deriv`` of the pseudo-inverse of
    the Vandermonde matrix of the offsets −h…h (window = 2h + 1), scaled by deriv!/deltaᵈᵉʳⁱᵛ."""
    if window % 2 != 1 or not 0 <= polyorder < window:
        raise ValueError(f"Savitzky–Golay window {window}, order {polyorder}: expected an odd "
                         "window longer than the order")
    if deriv > polyorder:
        return np.zeros(window)
    half = window // 2
    offsets = np.arange(half, -half - 1, -1, dtype=np.float64)  # reversed: convolution weights
    vander = offsets ** np.arange(polyorder + 1, dtype=np.float64).reshape(-1, 1)
    unit = np.zeros(polyorder + 1)
    unit[deriv] = math.factorial(deriv) / delta**deriv
    rcond = np.finfo(np.float64).eps * max(vander.shape)
    coeffs = np.linalg.lstsq(vander, unit, rcond=rcond)[0]
    return np.asarray(coeffs, dtype=np.float64)


def convolve_centred(x: Array, w: Array) -> Array:
    """Σₖ w[k]·x[i + h − k] for each sample i of ``x`` (T, k), h = len(w) // 2 (odd), the
    samples beyond the ends taken as 0. Summed as ``scipy.ndimage.convolve1d`` sums: for
    weights symmetric (or antisymmetric) about the centre within ε, the centre term first,
    then the pairs x[i − m] ± x[i + m] from the outermost inwards, times the weight at offset
    −m; otherwise term by term from offset −h. The same numbers, bit for bit (tested)."""
    if len(w) % 2 != 1:
        raise ValueError("convolve_centred: expected an odd number of weights")
    h = len(w) // 2
    cw = np.asarray(w, dtype=np.float64)[::-1]  # correlation weights, cw[h + m] at offset m
    n = len(x)
    pad = np.zeros((n + 2 * h, x.shape[1]))
    pad[h:h + n] = x

    def at(m: int) -> Array:  # x[i + m] for every i
        return pad[h + m:h + m + n]

    eps = np.finfo(np.float64).eps
    sym = all(abs(cw[h + m] - cw[h - m]) <= eps for m in range(1, h + 1))
    anti = not sym and all(abs(cw[h + m] + cw[h - m]) <= eps for m in range(1, h + 1))
    if sym or anti:
        out = at(0) * cw[h]
        for m in range(h, 0, -1):
            pair = at(-m) + at(m) if sym else at(-m) - at(m)
            out = out + pair * cw[h - m]
        return np.asarray(out, dtype=np.float64)
    out = at(h) * cw[2 * h]
    for m in range(-h, h):
        out = out + at(m) * cw[h + m]
    return np.asarray(out, dtype=np.float64)


def savgol_filter(x: Array, window: int, polyorder: int, deriv: int = 0,
                  delta: float = 1.0) -> Array:
    """Savitzky–Golay filter of ``x`` (T,) or (T, k) along axis 0, the edges from the
    polynomial fitted to the first and last ``window`` samples (see the module docstring)."""
    x = np.asarray(x, dtype=np.float64)
    if window > len(x):
        raise AnalysisError(f"Savitzky–Golay filter: window of {window} samples, only "
                            f"{len(x)} given")
    cols = x.reshape(len(x), -1)
    out = convolve_centred(cols, savgol_coeffs(window, polyorder, deriv, delta))
    half = window // 2
    pos = np.arange(window, dtype=np.float64)
    for start, rows in ((0, slice(0, half)), (len(x) - window, slice(len(x) - half, len(x)))):
        poly = np.polyfit(pos, cols[start:start + window], polyorder)  # (order + 1, k)
        for _ in range(deriv):
            poly = poly[:-1] * np.arange(len(poly) - 1, 0, -1, dtype=np.float64)[:, None]
        at = np.arange(rows.start - start, rows.stop - start, dtype=np.float64)[:, None]
        values = np.zeros((len(at), cols.shape[1]))
        for c in poly:  # Horner
            values = values * at + c
        out[rows] = values / delta**deriv
    return out.reshape(x.shape)
