"""Each term's share of the commanded torque (eq. 25/43): τ = −Kd Ŝq + Yr Θ̂b + Yf Θ̂f + Yv σ̂12.

The terms are what the controller kernel computed at each tick
(:class:`vsctl.control.sosm.TorqueTerms`), collected while a log is replayed open loop
(:func:`vsctl.replay.torque_terms`), so they are the firmware's own terms wherever the replay
reproduces the logged torque — and "not determined" where it does not.
"""

from __future__ import annotations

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
        """Each term's RMS over the demand's RMS in the visual-servo phase (terms can oppose
        each other, so the shares need not add up to 1)."""
        total = self.demand_rms()
        return {name: (r[0] / total[0] if total[0] > 0 else float("nan"),
                       r[1] / total[1] if total[1] > 0 else float("nan"))
                for name, r in self.rms().items()}

    def as_dict(self) -> dict[str, Any]:
        if not self.determined:
            return {"determined": False,
                    "why": ("no visual-servo ticks" if not self.servo.any() else
                            f"open-loop replay differs from the logged demand by "
                            f"{self.reproduction_error:.3g} N·m"),
                    "reproduction_error_nm": self.reproduction_error}
        shares = self.shares()
        return {"determined": True, "phase": "visual-servo",
                "ticks": int(self.servo.sum()),
                "demand_rms_nm": list(self.demand_rms()),
                "terms": {name: {"label": TERM_LABELS[name], "rms_nm": list(r),
                                 "share": list(shares[name])}
                          for name, r in self.rms().items()},
                "sum_error_nm": self.sum_error,
                "reproduction_error_nm": self.reproduction_error}


def _rms(a: Array) -> tuple[float, float]:
    if not len(a):
        return (0.0, 0.0)
    r = np.sqrt(np.mean(a**2, axis=0))
    return (float(r[0]), float(r[1]))
