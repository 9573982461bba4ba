"""What friction identification returns: one estimate per parameter with its status
(``identified``, ``bound``, ``assumed``, ``not determined``: docs/friction.md), per joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vsctl.analysis.friction.bristle import BristleFit

IDENTIFIED = "identified"
BOUND = "bound"
ASSUMED = "assumed"
NOT_DETERMINED = "not determined"
PARAMS = ("fc", "fs", "vs", "sigma0", "sigma1", "sigma2")


@dataclass(frozen=True)
class Estimate:
    value: float | None  # None when not determined; the bound itself for a bound
    stderr: float | None  # one standard error (identified only)
    status: str  # identified | bound | assumed | not determined
    side: str | None = None  # a bound's side: "lower" (parameter ≥ value) or "upper"
    note: str = ""  # from which data, where from (assumed), or why not determined

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"value": self.value, "stderr": self.stderr,
                               "status": self.status}
        if self.side is not None:
            out["side"] = self.side
        if self.note:
            out["note"] = self.note
        return out

    @property
    def known(self) -> float | None:
        """The value when it stands for the parameter (identified or assumed), else None."""
        return self.value if self.status in (IDENTIFIED, ASSUMED) else None


def not_determined(why: str) -> Estimate:
    return Estimate(None, None, NOT_DETERMINED, note=why)


@dataclass(frozen=True)
class PlateauResult:
    joint: int
    t_start: float
    t_end: float
    velocity: float  # from position change, rad/s
    torque: float  # mean, N·m
    accel: float  # mean, rad/s²
    counts: float
    rejected: str | None  # reason, or None if used
    source: str  # path of the log
    # distance (rad) from the last velocity reversal to the start of the measured stretch, or
    # None when the data show none before it (the bristles are then taken as settled)
    from_reversal: float | None = None


@dataclass
class JointFit:
    joint: int
    params: dict[str, Estimate] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    plateaus: list[PlateauResult] = field(default_factory=list)
    inertia: float | None = None  # J of the static fit, kg·m²
    torque_offset: Estimate | None = None  # N·m, common to both directions
    presliding_x: tuple[float, ...] | None = None  # last output-error solution (a start)
    direction: str = "both"
    bristle: BristleFit | None = None  # the bristle sines' fit σ1 came from (for the report)

    @property
    def used(self) -> list[PlateauResult]:
        return [p for p in self.plateaus if p.rejected is None]

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"joint": self.joint}
        for name in PARAMS:
            est = self.params.get(name)
            out[name] = est.as_dict() if est else None
        out["warnings"] = list(self.warnings)
        out["plateaus_used"] = len(self.used)
        out["plateaus_rejected"] = len(self.plateaus) - len(self.used)
        out["rejections"] = [{"t_start": p.t_start, "velocity": p.velocity,
                              "reason": p.rejected} for p in self.plateaus if p.rejected]
        out["inertia"] = self.inertia
        out["torque_offset"] = self.torque_offset.as_dict() if self.torque_offset else None
        if self.direction != "both":
            out["direction"] = self.direction
        return out


@dataclass(frozen=True)
class FrictionResult:
    joints: list[JointFit]

    def as_dict(self) -> dict[str, Any]:
        return {"joints": [j.as_dict() for j in self.joints]}
