"""Physically consistent link parameters m, lc, I that reproduce identified base parameters.

In the horizontal plane the motion determines only θb = (θ1, θ2, θ3) (paper eq. 4):
θ1 = I1 + I2 + m1 lc1² + m2 (l1² + lc2²), θ2 = m2 l1 lc2, θ3 = I2 + m2 lc2². Six link
parameters (m1, m2, lc1, lc2, I1, I2) map onto three, so the decomposition is a choice: the one
closest to the nominal values (least squares in log ratio, so every parameter stays positive)
whose θb equals the identified one, with each centre of mass inside its link (0 < lc ≤ l).
The simulator's dynamics depend on θb alone, so any such choice is the same plant; the
individual values are labelled assumed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from vsctl.errors import AnalysisError

Array = NDArray[np.float64]
TOLERANCE = 1e-6  # relative mismatch of θb the decomposition may leave
CONSTRAINT_WEIGHT = 1e4


@dataclass(frozen=True)
class LinkParams:
    m: tuple[float, float]  # kg
    lc: tuple[float, float]  # m
    inertia: tuple[float, float]  # kg·m², about each centre of mass


def theta_b(x: Array, l1: float) -> Array:
    """θb of x = (m1, m2, lc1, lc2, I1, I2)."""
    m1, m2, lc1, lc2, i1, i2 = x
    return np.array([i1 + i2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2), m2 * l1 * lc2,
                     i2 + m2 * lc2**2])


def decompose(theta: tuple[float, float, float], lengths: tuple[float, float],
              nominal: LinkParams) -> LinkParams:
    """The link parameters closest to ``nominal`` that give ``theta`` exactly (see the module);
    AnalysisError when no physical arm with these link lengths has these base parameters."""
    target = np.asarray(theta, dtype=np.float64)
    if not np.all(target > 0):
        raise AnalysisError(f"identified base parameters θb = {tuple(round(t, 6) for t in theta)}"
                            " are not all positive: no physical arm has them")
    l1, l2 = lengths
    x_nom = np.array([*nominal.m, *nominal.lc, *nominal.inertia], dtype=np.float64)
    x_nom[2] = min(x_nom[2], 0.99 * l1)
    x_nom[3] = min(x_nom[3], 0.99 * l2)
    lo = np.log(x_nom) - 5.0
    hi = np.log(x_nom) + 5.0
    hi[2], hi[3] = math.log(l1), math.log(l2)
    lo = np.minimum(lo, hi - 1e-6)

    def residual(u: Array) -> Array:
        x = np.exp(u)
        return np.concatenate([CONSTRAINT_WEIGHT * (theta_b(x, l1) / target - 1.0),
                               u - np.log(x_nom)])

    u0 = np.clip(np.log(x_nom), lo + 1e-9, hi - 1e-9)
    sol = optimize.least_squares(residual, u0, bounds=(lo, hi), xtol=1e-14, ftol=1e-14,
                                 gtol=1e-14)
    x = np.exp(sol.x)
    mismatch = float(np.max(np.abs(theta_b(x, l1) / target - 1.0)))
    if not mismatch <= TOLERANCE:
        raise AnalysisError(f"no physically consistent arm with link lengths "
                            f"{l1:.4g} / {l2:.4g} m reproduces θb = "
                            f"{tuple(round(t, 6) for t in theta)} (closest: {mismatch:.1e} off)")
    return LinkParams((float(x[0]), float(x[1])), (float(x[2]), float(x[3])),
                      (float(x[4]), float(x[5])))
