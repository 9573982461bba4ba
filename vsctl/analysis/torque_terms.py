"""Each term's share of the commanded torque (eq. 25/43): τ = −Kd Ŝq + Yr Θ̂b + Yf Θ̂f + Yv σ̂12.

A share is the term's projection onto the demand over the visual-servo phase, ⟨term, τ⟩ / ⟨τ, τ⟩
per joint, so the shares add up to 1. The terms are the controller kernel's
(:class:`vsctl.control.sosm.TorqueTerms`) from the open-loop replay
(:func:`vsctl.replay.torque_terms`): the firmware's own where the replay reproduces the logged
torque, "not determined" where it does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

TERM_LABELS = {"kd": "−Kd Ŝq", "rigid": "Yr Θ̂b", "friction": "Yf Θ̂f", "viscous": "Yv σ̂12"}

# the replayed demand must equal the logged one this closely for the terms to be the firmware's
REPRODUCE_TOL_NM = 1e-6


@dataclass(frozen=True)
class TorqueTerms:
    """Per-tick torque terms of a visual-servo trial, N·m, arrays (n, 2) [joint 1, joint 2]."""

    t: Array  # s, trial time of each tick
    servo: NDArray[np.bool_]  # ticks in the visual-servo phase (after the PD initialisation)
    terms: dict[str, Array]  # TERM_NAMES → (n, 2)
    demand: Array  # the replayed torque demand before saturation
    logged_demand: Array  # the log's tau_demand

    @property
    def sum_error(self) -> float:
        """max |Σ terms − demand| over the trial, N·m (rounding only)."""
        total = sum(self.terms.values(), np.zeros_like(self.demand))
        return float(np.max(np.abs(total - self.demand))) if len(self.demand) else 0.0

    @property
    def reproduction_error(self) -> float:
        """max |replayed − logged demand|, N·m: how far the terms are the firmware's own."""
        if not len(self.demand):
            return 0.0
        return float(np.max(np.abs(self.demand - self.logged_demand)))

    @property
    def determined(self) -> bool:
        return self.reproduction_error <= REPRODUCE_TOL_NM and bool(self.servo.any())

    def rms(self) -> dict[str, tuple[float, float]]:
        """RMS of each term over the visual-servo phase, N·m a joint."""
        return {name: _rms(v[self.servo]) for name, v in self.terms.items()}

    def demand_rms(self) -> tuple[float, float]:
        return _rms(self.demand[self.servo])

    def shares(self) -> dict[str, tuple[float, float]]:
        """Each term's projection onto the demand in the visual-servo phase, per joint,
        Σ term·τ / Σ τ² (nan for a joint whose demand is 0 throughout): they add up to 1."""
        d = self.demand[self.servo]
        norm = np.sum(d**2, axis=0)
        out = {}
        for name, v in self.terms.items():
            dot = np.sum(v[self.servo] * d, axis=0)
            out[name] = (float(dot[0] / norm[0]) if norm[0] > 0 else float("nan"),
                         float(dot[1] / norm[1]) if norm[1] > 0 else float("nan"))
        return out

    def percent_shares(self) -> dict[str, tuple[float, float]]:
        """:meth:`shares` in per cent, rounded to 0.1 % so that each joint's printed shares add
        up to exactly 100.0 (the largest-remainder rule: the rounding is spread over the
        terms whose tenths were cut most)."""
        raw = self.shares()
        names = list(raw)
        cols = []
        for k in range(2):
            tenths = [1000.0 * raw[n][k] for n in names]
            if not all(np.isfinite(tenths)):
                cols.append([float("nan")] * len(names))
                continue
            low = [math.floor(x) for x in tenths]
            short = 1000 - sum(low)  # tenths still to hand out (the shares add up to 1)
            order = sorted(range(len(names)), key=lambda i: low[i] - tenths[i])
            for i in order[:max(0, short)]:
                low[i] += 1
            cols.append([x / 10.0 for x in low])
        return {n: (cols[0][i], cols[1][i]) for i, n in enumerate(names)}

    def as_dict(self) -> dict[str, Any]:
        if not self.determined:
            return {"determined": False,
                    "why": ("no visual-servo ticks" if not self.servo.any() else
                            f"open-loop replay differs from the logged demand by "
                            f"{self.reproduction_error:.3g} N·m"),
                    "reproduction_error_nm": self.reproduction_error}
        shares = self.shares()
        percent = self.percent_shares()
        return {"determined": True, "share_is": "projection onto the demand, Σ term·τ / Σ τ²",
                "phase": "visual-servo",
                "ticks": int(self.servo.sum()),
                "demand_rms_nm": list(self.demand_rms()),
                "terms": {name: {"label": TERM_LABELS[name], "rms_nm": list(r),
                                 "share": list(shares[name]),
                                 "share_percent": list(percent[name])}
                          for name, r in self.rms().items()},
                "sum_error_nm": self.sum_error,
                "reproduction_error_nm": self.reproduction_error}


def _rms(a: Array) -> tuple[float, float]:
    if not len(a):
        return (0.0, 0.0)
    r = np.sqrt(np.mean(a**2, axis=0))
    return (float(r[0]), float(r[1]))
