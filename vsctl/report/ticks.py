"""Ticks and grid lines at less cost, the same on the page.

matplotlib makes a tick object for every tick location of every axis — two marks, a grid
line and two labels, about 1.5 ms each — and draws each grid line and each mark as an
artist of its own (about 0.7 ms each). A report page is complete before it is drawn, so
:func:`prepare` changes how, not what, is drawn: tick locations inside the view only
(:class:`InView`), and each axis' grid lines drawn as one line collection and its tick marks
of a kind as one line of markers, in the style matplotlib's ticks had (matplotlib's public
artists and getters). matplotlib's ticks then keep only their labels.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import Locator, NullLocator
from numpy.typing import NDArray

GRID_ZORDER = 1.5  # where matplotlib draws an axis (grid and ticks) below the lines
RULES_GID = "vsctl-rules"  # the id (matplotlib's gid) of the artists that draw an axes' rules


class InView(Locator):
    """The tick locations of ``inner`` inside the view interval. matplotlib's locators add a
    location beyond each end of the axis (to support autoscaling) and matplotlib makes a
    tick object — two marks, a grid line, two labels, about 1.5 ms — for each location
    before it drops those outside the view; on the report's pages that was 170 of 430 ticks.
    Inside the view, the same locations (matplotlib's own test: within 1e-10 of the
    interval's length, on the axis's scale), so the page is the same."""

    def __init__(self, inner: Locator) -> None:
        self.inner = inner

    def set_axis(self, axis: Any) -> None:
        super().set_axis(axis)
        self.inner.set_axis(axis)

    def __call__(self) -> Any:
        return self._inside(np.asarray(self.inner(), dtype=float))

    def tick_values(self, vmin: float, vmax: float) -> Any:
        return self._inside(np.asarray(self.inner.tick_values(vmin, vmax), dtype=float))

    def nonsingular(self, v0: float, v1: float) -> tuple[float, float]:
        return self.inner.nonsingular(v0, v1)

    def view_limits(self, vmin: float, vmax: float) -> tuple[float, float]:
        return self.inner.view_limits(vmin, vmax)

    def _inside(self, locs: NDArray[Any]) -> NDArray[Any]:
        axis: Any = self.axis
        if axis is None or not len(locs):
            return locs
        transform = axis.get_transform()
        lo, hi = sorted(transform.transform(np.asarray(axis.get_view_interval(), float)))
        tol = (hi - lo) * 1e-10
        with np.errstate(invalid="ignore", divide="ignore"):
            at = transform.transform(locs)
        inside: NDArray[Any] = locs[(at >= lo - tol) & (at <= hi + tol)]
        return inside



def _rules(ax: Axes, name: str, axis: Any, minor: bool) -> list[Artist]:
    """The grid lines and tick marks of ``axis`` at its tick locations in the view, as one
    line collection and one line of markers a kind of tick, in the style of its first tick
    (read with matplotlib's getters: colour, alpha, width, line style, marker, size)."""
    first = axis.get_major_ticks(1)[0]
    major = np.asarray(axis.get_majorticklocs(), dtype=float)
    trans = ax.get_xaxis_transform if name == "x" else ax.get_yaxis_transform
    out: list[Artist] = []
    grid = first.gridline
    if grid.get_visible() and len(major):
        ends = np.zeros((len(major), 2, 2))
        ends[:, :, 0 if name == "x" else 1] = major[:, None]
        ends[:, 1, 1 if name == "x" else 0] = 1.0
        lines = LineCollection(list(ends), colors=[grid.get_color()], alpha=grid.get_alpha(),
                               linewidths=[grid.get_linewidth()],
                               linestyles=[grid.get_linestyle()],
                               capstyle=grid.get_solid_capstyle(),
                               transform=trans(which="grid"), zorder=GRID_ZORDER)
        out.append(lines)
    marks = [(first.tick1line, major)]
    if minor:
        marks.append((axis.get_minor_ticks(1)[0].tick1line,
                      np.asarray(axis.get_minorticklocs(), dtype=float)))
    for mark, locs in marks:
        if not (mark.get_visible() and len(locs) and mark.get_markersize() > 0.0):
            continue
        zeros = np.zeros_like(locs)
        xy = (locs, zeros) if name == "x" else (zeros, locs)
        out.append(Line2D(*xy, linestyle="none", marker=mark.get_marker(),
                          markersize=mark.get_markersize(),
                          markeredgewidth=mark.get_markeredgewidth(),
                          markeredgecolor=mark.get_markeredgecolor(), alpha=mark.get_alpha(),
                          transform=trans(which="tick1"), clip_on=False, zorder=GRID_ZORDER,
                          gid=RULES_GID))
    return out


def prepare(fig: Figure) -> None:
    """Ready a complete page for drawing: every axis places its ticks inside its view only
    (:class:`InView`), and each visible axis' grid lines and tick marks are drawn by a line
    collection and lines of markers in the style its ticks had, its ticks keeping only their
    labels. Once per page, before it is drawn (the tick locations are the view's then)."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for get, put in ((axis.get_major_locator, axis.set_major_locator),
                             (axis.get_minor_locator, axis.set_minor_locator)):
                locator = get()
                if not isinstance(locator, InView | NullLocator):  # a shared axis: once
                    put(InView(locator))
        if not (ax.get_visible() and ax.axison) or any(
                a.get_gid() == RULES_GID for a in ax.get_children()):
            continue
        rules: list[Artist] = []
        sides: tuple[tuple[Literal["x", "y"], Any, dict[str, bool]], ...] = (
            ("x", ax.xaxis, {"bottom": False, "top": False, "labeltop": False}),
            ("y", ax.yaxis, {"left": False, "right": False, "labelright": False}))
        for name, axis, off in sides:
            if not axis.get_visible():
                continue
            # minor ticks only where the axis has them (a log axis): matplotlib makes none
            # where the minor locator is null, and reading their style would make one
            minor = not isinstance(axis.get_minor_locator(), NullLocator)
            rules += _rules(ax, name, axis, minor)
            which: Literal["major", "both"] = "both" if minor else "major"
            ax.grid(False, which=which, axis=name)
            ax.tick_params(axis=name, which=which, **off)  # the marks: the rules draw them
        for artist in rules:
            artist.set_gid(RULES_GID)
            ax.add_artist(artist)
