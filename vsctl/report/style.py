"""One rule set for every report page: A4 landscape, the Okabe–Ito palette, a title block, one
legend above the panels (never on the data), one column per compared trial with each row's
y-limits shared across the trials, a footer naming the log, and a check that no axes is empty.

Sizes are chosen to read at 100 % on A4 landscape: 9–10 pt text, 8 pt at the smallest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from cycler import cycler
from matplotlib.axes import Axes
from matplotlib.collections import Collection
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.table import Table
from numpy.typing import NDArray

A4 = (11.69, 8.27)  # inches, landscape
MAX_POINTS = 3000  # a line is decimated to this many points for drawing (extremes kept)

# Okabe & Ito (2008), "Color universal design": distinguishable with every common colour-vision
# deficiency. Trials are blue and vermillion; references black; limits and warnings orange.
BLACK = "#000000"
ORANGE = "#E69F00"
SKY = "#56B4E9"
GREEN = "#009E73"
YELLOW = "#F0E442"
BLUE = "#0072B2"
VERMILLION = "#D55E00"
PURPLE = "#CC79A7"
TRIAL_COLORS = (BLUE, VERMILLION)
SERIES = (BLUE, VERMILLION, GREEN, PURPLE, ORANGE, SKY, BLACK)
GREY = "0.45"

plt.rcParams.update({
    "font.size": 9.5, "axes.titlesize": 10, "axes.labelsize": 9.5, "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5, "legend.fontsize": 9, "figure.titlesize": 14,
    "axes.grid": True, "grid.alpha": 0.35, "grid.linewidth": 0.6, "lines.linewidth": 1.0,
    "axes.prop_cycle": cycler(color=list(SERIES)), "pdf.fonttype": 42,
    "axes.spines.top": False, "axes.spines.right": False, "axes.titlelocation": "left",
})

# the panel area of every page (figure fractions): title block above, footer below
TOP = 0.81
BOTTOM = 0.11
LEFT = 0.075
RIGHT = 0.975


def new_page(title: str, subtitle: str, footer: str) -> Figure:
    """An empty A4 landscape page with its title, a one-line subtitle and the footer."""
    fig = plt.figure(figsize=A4)
    fig.text(LEFT, 0.955, title, fontsize=15, fontweight="bold", va="top")
    if subtitle:
        fig.text(LEFT, 0.915, subtitle, fontsize=9.5, color="0.25", va="top", wrap=True)
    fig.text(LEFT, 0.012, footer, fontsize=7.5, color="0.35", va="bottom", linespacing=1.4)
    fig.subplots_adjust(left=LEFT, right=RIGHT, top=TOP, bottom=BOTTOM, hspace=0.35,
                        wspace=0.18)
    return fig


def grid(fig: Figure, rows: int, cols: int, *, sharex: bool = True,
         sharey_rows: bool = True) -> NDArray[Any]:
    """rows × cols axes; with ``sharey_rows`` every row keeps one y-scale across its columns
    (one column per compared trial), so two trials are read against the same limits."""
    axes = fig.subplots(rows, cols, squeeze=False, sharex="all" if sharex else "none",
                        sharey="row" if sharey_rows else "none")
    return np.asarray(axes)


def legend_above(fig: Figure, handles: Sequence[Any], labels: Sequence[str] | None = None,
                 ncol: int | None = None) -> None:
    """One legend for the page, between the title block and the panels."""
    if labels is None:
        labels = [str(h.get_label()) for h in handles]
    if not handles:
        return
    fig.legend(handles, labels, loc="lower left", bbox_to_anchor=(LEFT, 0.86),
               ncol=ncol or min(len(handles), 5), frameon=False, borderaxespad=0.0,
               handlelength=2.2, columnspacing=1.6)


def line(color: str, label: str, ls: str = "-", lw: float = 1.5, marker: str = "") -> Line2D:
    """A legend handle."""
    return Line2D([], [], color=color, ls=ls, lw=lw, marker=marker, label=label)


def patch(color: str, label: str, alpha: float = 0.35) -> Patch:
    return Patch(facecolor=color, alpha=alpha, label=label)


def decimate(t: NDArray[Any], y: NDArray[Any], n: int = MAX_POINTS
             ) -> tuple[NDArray[Any], NDArray[Any]]:
    """Min/max decimation for drawing: buckets of equal length, each drawn by its extremes in
    time order, so peaks survive (the metrics are computed on the full data)."""
    if len(t) <= n:
        return t, y
    k = math.ceil(len(t) / (n // 2))
    m = (len(t) // k) * k
    tb = t[:m].reshape(-1, k)
    yb = y[:m].reshape(-1, k)
    lo = np.argmin(yb, axis=1)
    hi = np.argmax(yb, axis=1)
    rows = np.arange(len(yb))
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return tt, yy


def fmt(x: float | None, spec: str = ".3g", unit: str = "") -> str:
    if x is None or not math.isfinite(x):
        return "—"
    text = format(x, spec)
    return f"{text} {unit}" if unit else text


def column_titles(axes: NDArray[Any], labels: Sequence[str]) -> None:
    """Name each column by its trial (only when trials are compared)."""
    if len(labels) < 2:
        return
    for col, label in enumerate(labels):
        axes[0, col].set_title(label, color=TRIAL_COLORS[col % 2], fontweight="bold")


def data_items(ax: Axes) -> int:
    """Data items excluding the constant reference lines (axhline, axvline): lines with more
    than two points, collections, images, tables, patches beyond the axes background."""
    n = 0
    for artist in ax.get_children():
        if isinstance(artist, Line2D) and not getattr(artist, "_vsctl_reference", False):
            n += int(np.size(np.asarray(artist.get_xdata())))
        elif isinstance(artist, Collection):
            n += len(artist.get_paths()) or int(np.size(np.asarray(artist.get_offsets())))
        elif isinstance(artist, AxesImage | Table):
            n += 1
    n += sum(1 for p in ax.patches if p.get_visible())
    return n


def reference(line_: Line2D) -> Line2D:
    """Mark a constant line (a limit, a floor) as a reference, not data."""
    line_._vsctl_reference = True  # type: ignore[attr-defined]
    return line_


def hline(ax: Axes, y: float, **kw: Any) -> Line2D:
    return reference(ax.axhline(y, **kw))
