"""Ticks and grid lines at less cost, the same on the page.

matplotlib makes a tick object for every tick location of every axis — two marks, a grid
line and two labels, about 1.5 ms each — and draws each grid line and each mark as an
artist of its own (about 0.7 ms each). A report page is complete before it is drawn, so
:func:`prepare` changes how, not what, is drawn: tick locations inside the view only
(:class:`InView`), and each axes' grid lines and tick marks drawn by one artist
(:class:`Rules`) as one path a style, in the style matplotlib's ticks had. Tick objects
remain only where a tick has a label to draw.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.path import Path
from matplotlib.ticker import Locator, NullLocator
from matplotlib.transforms import IdentityTransform
from numpy.typing import NDArray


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



class _Style:
    """How one kind of line of an axis was to be drawn (read from its first tick)."""

    def __init__(self, line: Any, marker: bool) -> None:
        self.visible = bool(line.get_visible())
        self.color = line.get_markeredgecolor() if marker else line.get_color()
        self.alpha = line.get_alpha()
        self.width = float(line.get_markeredgewidth() if marker else line.get_linewidth())
        self.size = float(line.get_markersize()) if marker else 0.0
        self.dashes = line._dash_pattern if not marker else (0.0, None)
        self.cap = "butt" if marker else line.get_solid_capstyle()


class Rules(Artist):
    """The grid lines and the tick marks of both axes of one axes, drawn at the tick
    locations of the view (:meth:`matplotlib.axis.Axis.get_majorticklocs`, minor ones
    without those on a major location), in the style of the ticks they replace: one path
    for the grid lines and one a kind of mark (matplotlib strokes each alone)."""

    def __init__(self, ax: Axes, styles: dict[str, dict[str, _Style]]) -> None:
        super().__init__()
        self.ax = ax
        self.styles = styles  # "x"/"y" → {"grid", "major", "minor"} → style
        self.set_zorder(1.5)  # where matplotlib draws an axis below the lines

    def draw(self, renderer: Any) -> None:
        if not self.get_visible():
            return
        ax = self.ax
        px = renderer.points_to_pixels(1.0)
        for name, axis, trans in (("x", ax.xaxis, ax.get_xaxis_transform),
                                  ("y", ax.yaxis, ax.get_yaxis_transform)):
            styles = self.styles.get(name)
            if styles is None:
                continue
            major = np.asarray(axis.get_majorticklocs(), dtype=float)
            minor = (np.asarray(axis.get_minorticklocs(), dtype=float)
                     if "minor" in styles else np.empty(0))
            grid = styles["grid"]
            if grid.visible and len(major):
                a, b = self._ends(trans("grid"), name, major, 0.0, 1.0)
                self._stroke(renderer, a, b, grid)
            for which, locs in (("major", major), ("minor", minor)):
                mark = styles.get(which)
                if mark is not None and mark.visible and len(locs) and mark.size > 0.0:
                    a, _ = self._ends(trans("tick1"), name, locs, 0.0, 1.0)
                    b = a.copy()
                    b[:, 1 if name == "x" else 0] -= mark.size * px  # outwards
                    self._stroke(renderer, a, b, mark)

    @staticmethod
    def _ends(trans: Any, name: str, locs: NDArray[Any], lo: float, hi: float
              ) -> tuple[NDArray[Any], NDArray[Any]]:
        """Display coordinates of each location at the axes fractions ``lo`` and ``hi``."""
        ones = np.ones_like(locs)
        pairs = [(locs, lo * ones), (locs, hi * ones)] if name == "x" else [
            (lo * ones, locs), (hi * ones, locs)]
        a, b = (trans.transform(np.column_stack(p)) for p in pairs)
        return a, b

    def _stroke(self, renderer: Any, a: NDArray[Any], b: NDArray[Any], style: _Style) -> None:
        verts = np.empty((2 * len(a), 2))
        verts[0::2], verts[1::2] = a, b
        codes = np.tile([Path.MOVETO, Path.LINETO], len(a)).astype(Path.code_type)
        gc = renderer.new_gc()
        gc.set_foreground(style.color)
        gc.set_alpha(style.alpha)
        gc.set_linewidth(style.width)
        gc.set_dashes(*style.dashes)
        gc.set_capstyle(style.cap)
        gc.set_antialiased(True)
        renderer.draw_path(gc, Path(verts, codes), IdentityTransform())
        gc.restore()


def prepare(fig: Figure) -> None:
    """Ready a complete page for drawing: every axis places its ticks inside its view only
    (:class:`InView`), and each visible axes' grid lines and tick marks are drawn by one
    :class:`Rules` in the style its ticks had, its ticks keeping only their labels. Once per
    page, before it is drawn."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for ticker in (axis.major, axis.minor):
                if ticker.locator is not None and not isinstance(ticker.locator,
                                                                 InView | NullLocator):
                    wrapped = InView(ticker.locator)
                    wrapped.set_axis(axis)
                    ticker.locator = wrapped
        if not (ax.get_visible() and ax.axison) or any(isinstance(a, Rules)
                                                       for a in ax.artists):
            continue
        styles: dict[str, dict[str, _Style]] = {}
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            if not axis.get_visible():
                continue
            # minor ticks only where the axis has them (a log axis): matplotlib makes none
            # where the minor locator is null, and reading their style would make one
            minor = not isinstance(axis.get_minor_locator(), NullLocator)
            first = axis.majorTicks[0]
            styles[name] = {"grid": _Style(first.gridline, False),
                            "major": _Style(first.tick1line, True)}
            if minor:
                styles[name]["minor"] = _Style(axis.minorTicks[0].tick1line, True)
            axis.set_tick_params(which="both" if minor else "major", gridOn=False,
                                 tick1On=False, tick2On=False, label2On=False)
        ax.add_artist(Rules(ax, styles))
