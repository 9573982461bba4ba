"""A calibrated value: per element (joint, or image axis) its value, one standard error and
its status — the statuses of friction identification (:mod:`vsctl.analysis.friction.result`):

- ``identified`` — a value the data determine, with a standard error (the truth within ±2σ
  on ≥ 90 % of the benchmark's simulated rigs, ``benchmarks/twin_calibration.py``);
- ``bound`` — a one-sided bound the data guarantee (``side``: ``lower`` means the parameter
  is at least ``value``); not an estimate;
- ``assumed`` — not from the data: ``note`` says where the value comes from;
- ``not determined`` — the data do not determine it; the value is NaN and the plant file
  leaves it to the nominal configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from vsctl.analysis.friction.result import ASSUMED, BOUND, IDENTIFIED, NOT_DETERMINED

STATUSES = (IDENTIFIED, BOUND, ASSUMED, NOT_DETERMINED)


@dataclass(frozen=True)
class CalValue:
    """``key`` names the value as ``table.key`` (``robot.m``), or a calibration-only quantity
    (``robot.theta_b``, ``camera.alpha_l``); tuples have one element per joint or axis."""

    key: str
    value: tuple[float, ...]
    se: tuple[float, ...]
    status: tuple[str, ...]
    unit: str = ""
    note: str = ""
    side: tuple[str, ...] = ()  # per element: "lower" / "upper" for a bound, "" otherwise

    def __post_init__(self) -> None:
        n = len(self.value)
        if len(self.se) != n or len(self.status) != n or (self.side and len(self.side) != n):
            raise ValueError(f"{self.key}: value, se, status (and side) need one entry each")
        for s in self.status:
            if s not in STATUSES:
                raise ValueError(f"{self.key}: unknown status {s!r}")

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"value": [_num(v) for v in self.value],
                               "se": [_num(v) for v in self.se], "status": list(self.status)}
        if self.side:
            out["side"] = list(self.side)
        if self.unit:
            out["unit"] = self.unit
        if self.note:
            out["note"] = self.note
        return out


def _num(x: float) -> float | None:
    return x if math.isfinite(x) else None


def uniform(key: str, value: tuple[float, ...], se: tuple[float, ...], status: str,
            unit: str = "", note: str = "") -> CalValue:
    """A value whose elements share one status."""
    return CalValue(key, value, se, (status,) * len(value), unit, note)


def not_determined(key: str, n: int, unit: str, why: str) -> CalValue:
    nan = (math.nan,) * n
    return CalValue(key, nan, nan, (NOT_DETERMINED,) * n, unit, why)


__all__ = ["ASSUMED", "BOUND", "IDENTIFIED", "NOT_DETERMINED", "CalValue", "not_determined",
           "uniform"]
