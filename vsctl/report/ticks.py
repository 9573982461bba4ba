"""Ticks, tick labels and grid lines at less cost, the same on the page.

:func:`prepare` computes a complete page's tick locations inside the view and their labels
once, by each axis' own locator and formatter, and draws them as one line collection of grid
lines, a line of markers a kind of tick mark and texts where matplotlib's ticks put their
labels, the axis label beside them (:class:`LabelPlacer`); the axes then have null locators,
so matplotlib makes no tick objects when it draws. Its public artists, getters and transforms
only.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.ticker import NullLocator
from matplotlib.transforms import Bbox, IdentityTransform, blended_transform_factory
from numpy.typing import NDArray

GRID_ZORDER = 1.5  # where matplotlib draws an axis (grid and ticks) below the lines
RULES_GID = "vsctl-rules"  # the id (matplotlib's gid) of the artists that draw an axes' rules


def _inside(axis: Any, locs: NDArray[Any]) -> NDArray[Any]:
    """The tick locations ``locs`` inside the view interval of ``axis`` (matplotlib's own
    test: within 1e-10 of the interval's length, on the axis' scale); matplotlib's locators
    add one beyond each end of the axis, for autoscaling."""
    if not len(locs):
        return locs
    transform = axis.get_transform()
    lo, hi = sorted(transform.transform(np.asarray(axis.get_view_interval(), float)))
    tol = (hi - lo) * 1e-10
    with np.errstate(invalid="ignore", divide="ignore"):
        at = transform.transform(locs)
    inside: NDArray[Any] = locs[(at >= lo - tol) & (at <= hi + tol)]
    return inside


Kind = tuple[Any, NDArray[Any], Any]  # an axis' first tick of a kind, its locations, formatter


def _kinds(axis: Any, minor: bool, seen: dict[tuple[int, bool, tuple[float, ...]], NDArray[Any]]
           ) -> list[Kind]:
    """The major (and with ``minor`` the minor) ticks of ``axis``: the first tick (its
    style), the locations in the view and the formatter. Shared axes share their locator
    (matplotlib's), so each locator is asked once per view (``seen``)."""
    out: list[Kind] = []
    for is_minor, ticker in ((False, axis.major), (True, axis.minor))[:1 + minor]:
        key = (id(ticker.locator), is_minor, tuple(float(v) for v in axis.get_view_interval()))
        if key not in seen:
            seen[key] = _inside(axis, np.asarray(ticker.locator(), dtype=float))
        tick = (axis.get_minor_ticks if is_minor else axis.get_major_ticks)(1)[0]
        out.append((tick, seen[key], ticker.formatter))
    return out


def _rules(ax: Axes, name: str, kinds: list[Kind]) -> list[Artist]:
    """The grid lines and tick marks of an axis at its tick locations in the view
    (:func:`_kinds`), as one line collection and one line of markers a kind of tick, in the
    style of its first tick (read with matplotlib's getters: colour, alpha, width, line
    style, marker, size)."""
    first, major, _ = kinds[0]
    trans = ax.get_xaxis_transform if name == "x" else ax.get_yaxis_transform
    out: list[Artist] = []
    grid = first.gridline
    if grid.get_visible() and len(major):
        ends = np.zeros((len(major), 2, 2))
        ends[:, :, 0 if name == "x" else 1] = major[:, None]
        ends[:, 1, 1 if name == "x" else 0] = 1.0
        out.append(LineCollection(list(ends), colors=[grid.get_color()],
                                  alpha=grid.get_alpha(), linewidths=[grid.get_linewidth()],
                                  linestyles=[grid.get_linestyle()],
                                  capstyle=grid.get_solid_capstyle(),
                                  transform=trans(which="grid"), zorder=GRID_ZORDER))
    for mark, locs in [(tick.tick1line, locs) for tick, locs, _ in kinds]:
        if not (mark.get_visible() and len(locs) and mark.get_markersize() > 0.0):
            continue
        zeros = np.zeros_like(locs)
        xy = (locs, zeros) if name == "x" else (zeros, locs)
        out.append(Line2D(*xy, linestyle="none", marker=mark.get_marker(),
                          markersize=mark.get_markersize(),
                          markeredgewidth=mark.get_markeredgewidth(),
                          markeredgecolor=mark.get_markeredgecolor(), alpha=mark.get_alpha(),
                          transform=trans(which="tick1"), clip_on=False, zorder=GRID_ZORDER))
    return out


class LabelPlacer(Artist):
    """Places an axes' axis labels at draw time as matplotlib would: ``labelpad`` beyond the
    tick labels' boxes (``labels``) and the spine with its tick marks outside the axes
    (``marks_out``, points, per axis), measured with the renderer that draws. Drawn first in its
    axes, it draws nothing itself."""

    def __init__(self, ax: Axes, labels: dict[str, list[Text]], marks_out: dict[str, float]
                 ) -> None:
        super().__init__()
        self.ax = ax
        self.labels = labels
        self.marks_out = marks_out
        self.set_zorder(-1e9)

    def draw(self, renderer: Any) -> None:
        ax = self.ax
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            if not axis.get_label_text():
                continue
            side = "bottom" if name == "x" else "left"
            spine = ax.spines.get(side)  # without it, the axes (and no marks' padding)
            boxes = [t.get_window_extent(renderer) for t in self.labels[name]]
            x0, y0, x1, y1 = (ax if spine is None else spine).get_window_extent(renderer).extents
            out = 0.0 if spine is None else renderer.points_to_pixels(self.marks_out[name])
            edge = Bbox.from_extents(x0 - out * (name == "y"), y0 - out * (name == "x"), x1, y1)
            box = Bbox.union([*boxes, edge])
            pad = renderer.points_to_pixels(axis.labelpad)  # matplotlib: labelpad · dpi / 72
            x, y = axis.label.get_position()
            if name == "x":
                axis.set_label_coords(x, box.y0 - pad, blended_transform_factory(
                    ax.transAxes, IdentityTransform()))
            else:
                axis.set_label_coords(box.x0 - pad, y, blended_transform_factory(
                    IdentityTransform(), ax.transAxes))


def _labels(ax: Axes, name: str, kinds: list[Kind]) -> list[Text]:
    """The tick labels of an axis as texts in ``ax`` where its ticks would put them
    (``label1``: below an x axis, left of a y axis), in the style of its first tick's label,
    each label the axis' formatter gives its location in the view (:func:`_kinds`; empty
    labels left out)."""
    out: list[Text] = []
    for tick, locs, formatter in kinds:
        if tick.label2.get_visible():
            raise ValueError(f"a report axis with tick labels on its {name} axis' far side: "
                             "vsctl.report.ticks draws the near side only")
        if not (tick.label1.get_visible() and len(locs)):
            continue
        texts = formatter.format_ticks(np.asarray(locs, dtype=float))
        if formatter.get_offset():  # the report's axes have none (axes.formatter.useoffset)
            raise ValueError(f"a report axis with an offset label ({formatter.get_offset()!r})")
        pad = tick.get_pad() + tick.get_tick_padding()
        text1 = ax.get_xaxis_text1_transform if name == "x" else ax.get_yaxis_text1_transform
        trans, va, ha = text1(pad)
        style = tick.label1
        for loc, text in zip(locs, texts, strict=True):
            if not text:
                continue
            x, y = (loc, 0.0) if name == "x" else (0.0, loc)
            # Axes.text: unclipped, and without the clip path add_artist would give it
            out.append(ax.text(x, y, text, transform=trans, va=va, ha=ha,
                               fontproperties=style.get_fontproperties(),
                               color=style.get_color(), rotation=style.get_rotation(),
                               clip_on=False, zorder=GRID_ZORDER, gid=RULES_GID))
    return out


def prepare(fig: Figure) -> None:
    """Ready a complete page for drawing: each visible axis' grid lines, tick marks and tick
    labels at its tick locations inside the view are drawn by a line collection, lines of
    markers and texts in the style its ticks had, its axis label placed beside them
    (:class:`LabelPlacer`); then every axis' locators are null, so matplotlib makes no tick
    objects. Once per page, before it is drawn (the tick locations are the view's then: an
    axes with a fixed aspect has its limits applied first); a page prepared is left as it is."""
    todo = [ax for ax in fig.axes if not any(a.get_gid() == RULES_GID for a in ax.get_children())]
    for ax in todo:
        ax.apply_aspect()
    added: list[tuple[Axes, list[Artist]]] = []
    seen: dict[tuple[int, bool, tuple[float, ...]], NDArray[Any]] = {}
    for ax in todo:  # everything read before any locator is made null (shared axes share them)
        if not (ax.get_visible() and ax.axison):
            continue
        rules: list[Artist] = []
        texts: dict[str, list[Text]] = {"x": [], "y": []}
        marks_out = {"x": 0.0, "y": 0.0}
        sides: tuple[tuple[Literal["x", "y"], Any, dict[str, bool]], ...] = (
            ("x", ax.xaxis, {"bottom": False, "top": False, "labeltop": False}),
            ("y", ax.yaxis, {"left": False, "right": False, "labelright": False}))
        for name, axis, off in sides:
            if not axis.get_visible():
                continue
            # minor ticks only where the axis has them (a log axis): matplotlib makes none
            # where the minor locator is null, and reading their style would make one
            minor = not isinstance(axis.get_minor_locator(), NullLocator)
            kinds = _kinds(axis, minor, seen)
            rules += _rules(ax, name, kinds)
            texts[name] = _labels(ax, name, kinds)
            # how far its visible marks reach outside the axes, as the spine's extent pads
            marks_out[name] = max([float(tick.get_tick_padding()) for tick, locs, _ in kinds
                                   if len(locs) and tick.tick1line.get_visible()], default=0.0)
            which: Literal["major", "both"] = "both" if minor else "major"
            ax.grid(False, which=which, axis=name)
            ax.tick_params(axis=name, which=which, **off)  # the marks: the rules draw them
        added.append((ax, [*rules, LabelPlacer(ax, texts, marks_out)]))
    for ax in todo:
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(NullLocator())
            axis.set_minor_locator(NullLocator())
    for ax, artists in added:
        for artist in artists:
            artist.set_gid(RULES_GID)
            ax.add_artist(artist)
