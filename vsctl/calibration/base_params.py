"""The rigid-body base parameters θb = (θ1, θ2, θ3) of the horizontal two-link arm by least
squares on the logged torques (paper eqs. 1, 4; the Slotine–Li regressor Yr).

Per joint j and tick, τj − Fj(q̇j) = Yj(q, q̇, q̇, q̈)·θb, with F the identified LuGre steady
friction (the static map Fc + (Fs − Fc)·exp(−(v/vs)²) + σ2·v, eq. 35 at steady state). The
map holds while the joint slides, so only ticks where the joint moves faster than
``SLIDING_FACTOR``·vs (and at least ``MIN_SPEED``), ``GUARD_S`` away from a slower or saturated
tick, are used: a held or reversing joint's pre-sliding friction is not in the model. Both
sides are filtered alike (parallel filtering): q̇ and q̈ are central differences through the
zero-phase Butterworth ``FILTER``, the torque and the friction through the same filter applied
as often, so the visual servo's sliding-mode chatter and the encoder quantisation leave the
equation balanced. Rows are weighted by their joint's residual spread (two passes); the
standard errors count one independent residual per correlation length, raised to at least
the delete-one-block jackknife's over ``JACKKNIFE_BLOCKS`` time blocks of the rows, plus the
model error :data:`SPLIT_ERROR` along the direction the sweep leaves open.

The friction sweep excites θ1 + 2θ2·cos q2 (joint 1 moving, q2 held) and θ3 (joint 2
moving); the visual-servo trial's coupled motion separates θ2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vsctl.analysis.friction.logdata import encoder_torque
from vsctl.analysis.friction.uncertainty import (
    correlation_length,
    jackknife_cov,
    stderrs,
    widen,
)
from vsctl.errors import AnalysisError
from vsctl.logio.reader import TrialLog
from vsctl.models.lugre import LugreParams, steady_friction_array
from vsctl.velocity.filters import filtfilt
from vsctl.velocity.rig import butterworth

Array = NDArray[np.float64]
FILTER = (2, 4.0)  # order, cutoff Hz of the zero-phase low-pass applied to every signal
SLIDING_FACTOR = 3.0  # a row counts where |q̇j| > SLIDING_FACTOR·vs_j ...
MIN_SPEED = 0.04  # ... and > this, rad/s
GUARD_S = 0.1  # ... and no slow or saturated tick within this many seconds
MIN_ROWS = 200
JACKKNIFE_BLOCKS = 10  # time blocks of each joint's rows left out in turn
# Relative model error of θ2 along the direction the sweep leaves open (θ1 + 2θ2·cos q2 fixed):
# the split of θ1 + 2θ2 rests on the visual-servo trial's slow coupled motion, where the
# static friction map's errors are not in the residuals. Measured, not derived:
# benchmarks/twin_calibration.py (seed 2027, --short) had θ1, θ2 off by 2–5σ on 3 of 10
# plants without it, θ2 off by up to 8 %.
SPLIT_ERROR = 0.08


@dataclass(frozen=True)
class BaseParams:
    """θb (kg·m²) with its covariance, and what the fit used."""

    theta: tuple[float, float, float]
    se: tuple[float, float, float]
    cov: tuple[tuple[float, ...], ...]
    rows: tuple[int, int]  # per joint
    residual_rms_nm: tuple[float, float]


@dataclass(frozen=True)
class MotionData:
    """One log's filtered signals: q, q̇, q̈ (T, 2), the torque and the saturation flags."""

    q: Array
    v: Array
    a: Array
    tau: Array
    v_raw: Array  # q̇ filtered once (for the friction map)
    saturated: NDArray[np.bool_]
    fs: float


def motion_data(log: TrialLog) -> MotionData:
    d = encoder_torque(log, "the rigid-body fit")
    fs, tau = d.fs, d.tau
    q = (d.counts + 0.5) * (2 * math.pi / d.cpr)
    b, a = butterworth(FILTER[0], FILTER[1], fs)
    v1 = filtfilt(b, a, np.gradient(q, 1.0 / fs, axis=0))
    acc = filtfilt(b, a, np.gradient(v1, 1.0 / fs, axis=0))
    return MotionData(filtfilt(b, a, filtfilt(b, a, q)), filtfilt(b, a, v1), acc,
                      filtfilt(b, a, filtfilt(b, a, tau)), v1,
                      d.saturated, fs)


def regressor_rows(q: Array, v: Array, a: Array) -> tuple[Array, Array]:
    """Yr(q, q̇, q̇, q̈) rows of joint 1 and joint 2 (each (T, 3)): the horizontal-plane
    regressor Yr of eq. 4."""
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    row1 = np.column_stack([a[:, 0],
                            c2 * (2 * a[:, 0] + a[:, 1])
                            - s2 * (v[:, 1] * v[:, 0] + (v[:, 0] + v[:, 1]) * v[:, 1]),
                            a[:, 1]])
    row2 = np.column_stack([np.zeros(len(q)), c2 * a[:, 0] + s2 * v[:, 0] * v[:, 0],
                            a[:, 0] + a[:, 1]])
    return row1, row2


def _usable(d: MotionData, joint: int, vs: float) -> NDArray[np.bool_]:
    fast = np.abs(d.v[:, joint]) > max(SLIDING_FACTOR * vs, MIN_SPEED)
    bad = ~fast | d.saturated[:, joint]
    guard = max(1, int(GUARD_S * d.fs))
    near_bad = np.convolve(bad.astype(np.float64), np.ones(2 * guard + 1), mode="same") > 0
    keep = ~near_bad
    keep[:guard] = keep[-guard:] = False  # the filter's edges
    return keep


def fit_base_params(data: list[MotionData], friction: tuple[LugreParams, LugreParams],
                    sweep_q2: float = 0.0) -> BaseParams:
    """θb from the logs' filtered motion with the friction ``friction`` taken out;
    ``sweep_q2`` (rad) is where the friction sweep held joint 2 (see :data:`SPLIT_ERROR`)."""
    b_, a_ = butterworth(FILTER[0], FILTER[1], data[0].fs)
    rows: list[list[Array]] = [[], []]
    rhs: list[list[Array]] = [[], []]
    for d in data:
        y1, y2 = regressor_rows(d.q, d.v, d.a)
        for j, y in enumerate((y1, y2)):
            p = friction[j]
            f = steady_friction_array(p.sigma2, p.fc, p.fs, p.vs, d.v_raw[:, j])
            f = filtfilt(b_, a_, filtfilt(b_, a_, f))
            keep = _usable(d, j, friction[j].vs)
            rows[j].append(y[keep])
            rhs[j].append(d.tau[keep, j] - f[keep])
    ys = [np.vstack(r) for r in rows]
    bs = [np.concatenate(r) for r in rhs]
    counts = (len(bs[0]), len(bs[1]))
    if min(counts) < MIN_ROWS:
        raise AnalysisError(f"the logs hold {counts[0]} / {counts[1]} ticks of sliding motion "
                            f"of joint 1 / 2; the rigid-body fit needs {MIN_ROWS} of each "
                            "(record a friction sweep and a visual-servo trial)")
    w = [1.0, 1.0]
    for _ in range(2):
        design = np.vstack([ys[0] * w[0], ys[1] * w[1]])
        target = np.concatenate([bs[0] * w[0], bs[1] * w[1]])
        theta, *_ = np.linalg.lstsq(design, target, rcond=None)
        res = [bs[j] - ys[j] @ theta for j in range(2)]
        w = [1.0 / max(float(np.std(r)), 1e-9) for r in res]
    design = np.vstack([ys[0] * w[0], ys[1] * w[1]])
    target = np.concatenate([bs[0] * w[0], bs[1] * w[1]])
    theta, *_ = np.linalg.lstsq(design, target, rcond=None)
    r = target - design @ theta
    corr = max(correlation_length(res[0]), correlation_length(res[1]))
    var = float(r @ r) / max(len(r) - 3, 1) * corr
    cov = np.linalg.pinv(design.T @ design) * var
    # at least the spread of the fit over time blocks: what the residuals' correlation does
    # not show (the friction map's own errors, slow drifts of the two logs' conditions)
    blocks = [np.array_split(np.arange(len(bs[j])), JACKKNIFE_BLOCKS) for j in range(2)]
    refits = []
    for b in range(JACKKNIFE_BLOCKS):
        kept = [np.ones(len(bs[j]), dtype=bool) for j in range(2)]
        for j in range(2):
            kept[j][blocks[j][b]] = False
        d_b = np.vstack([ys[0][kept[0]] * w[0], ys[1][kept[1]] * w[1]])
        t_b = np.concatenate([bs[0][kept[0]] * w[0], bs[1][kept[1]] * w[1]])
        refits.append(np.linalg.lstsq(d_b, t_b, rcond=None)[0])
    cov = widen(cov, stderrs(jackknife_cov(refits)))
    split = np.array([-2.0 * math.cos(sweep_q2), 1.0, 0.0])
    cov = cov + (SPLIT_ERROR * abs(float(theta[1]))) ** 2 * np.outer(split, split)
    se = stderrs(cov)
    res = [bs[j] - ys[j] @ theta for j in range(2)]
    return BaseParams((float(theta[0]), float(theta[1]), float(theta[2])),
                      (float(se[0]), float(se[1]), float(se[2])),
                      tuple(tuple(float(x) for x in row) for row in cov), counts,
                      (float(np.sqrt(np.mean(res[0] ** 2))), float(np.sqrt(np.mean(res[1] ** 2)))))
