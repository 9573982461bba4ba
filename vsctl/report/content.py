"""What a report holds, without anything of drawing: :class:`Report` (the results its pages
show) and :class:`PageRecord` (what a drawn page held). Matplotlib-free, so that a process
that only computes a report never imports matplotlib (the drawing may be done by another,
:mod:`vsctl.report.drawer`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from vsctl.report.data import Provenance, TrialReport
from vsctl.report.friction_data import FrictionReport

if TYPE_CHECKING:
    from vsctl.calibration.twin_gate import TwinComparison


@dataclass(frozen=True)
class PageRecord:
    title: str
    axes_items: list[int]  # data items of each visible axes, as checked before saving


@dataclass
class Report:
    """Everything a report shows: the trials, the friction identification (if any) and the
    lines saying which pages were left out and why."""

    title: str
    trials: list[TrialReport]
    friction: FrictionReport | None = None
    notes: list[str] = field(default_factory=list)
    twin: list[TwinComparison] = field(default_factory=list)  # the twin page (report --twin)

    @property
    def sources(self) -> list[Provenance]:
        seen = [t.provenance for t in self.trials]
        if self.friction is not None:
            seen += [p for p in self.friction.sources if p.path not in {s.path for s in seen}]
        return seen
