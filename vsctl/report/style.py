"""One rule set for every report page: A4 landscape, the Okabe–Ito palette, a title block, one
legend above the panels (never on the data), one column per compared trial with each row's
y-limits shared across the trials, a footer naming the log, and a check that no axes is empty.

Sizes are chosen to read at 100 % on A4 landscape: 9–10 pt text, 8 pt at the smallest. The
pages are built and saved inside :func:`report_style` (matplotlib's ``rc_context``): importing
this module changes nothing in matplotlib, and matplotlib is as it was after a report.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from contextlib import AbstractContextManager
from typing import Any

import matplotlib as mpl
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
# a line is drawn from this many points, each bucket by its minimum and maximum: about one
# line width a bucket across a panel (docs/report.md, Lines)
MAX_POINTS = 2000
SUBTITLE_PT = 9.5
LEGEND_PT = 9.0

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

# fonts as Type 3 from matplotlib 3.11 on (every character kept as text), as TrueType before
# (docs/report.md, Fonts as Type 3)
PDF_FONTTYPE = 3 if tuple(mpl.__version_info__[:2]) >= (3, 11) else 42

# the report's matplotlib settings, in force while its pages are built and saved
RC: dict[Any, Any] = {
    "font.size": 9.5, "axes.titlesize": 10, "axes.labelsize": 9.5, "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5, "legend.fontsize": 9, "figure.titlesize": 14,
    "axes.grid": True, "grid.alpha": 0.35, "grid.linewidth": 0.6, "lines.linewidth": 1.0,
    "axes.prop_cycle": cycler(color=list(SERIES)), "pdf.fonttype": PDF_FONTTYPE,
    "axes.spines.top": False, "axes.spines.right": False, "axes.titlelocation": "left",
    "axes.formatter.useoffset": False,  # tick labels are the values, never value − offset
    "pdf.compression": 1,  # zlib level 1 for the page streams: less CPU, a larger PDF
    # titles at the top of their axes (where matplotlib's automatic placement puts them on
    # these pages: no axes has tick labels or an axis label above it), not placed again at
    # each draw by measuring the axes' decorations
    "axes.titley": 1.0,
}


def report_style() -> AbstractContextManager[None]:
    """While open, matplotlib builds and saves figures with :data:`RC` (its ``rc_context``:
    the settings before are back after the block, however it ends)."""
    return mpl.rc_context(RC)

# the panel area of every page (figure fractions): title block above, footer below
TOP = 0.81
BOTTOM = 0.11
LEFT = 0.075
RIGHT = 0.975


def new_page(title: str, subtitle: str, footer: str) -> Figure:
    """An empty A4 landscape page with its title, a one-line subtitle and the footer."""
    fig = Figure(figsize=A4)
    fig.text(LEFT, 0.955, title, fontsize=15, fontweight="bold", va="top")
    if subtitle:
        fig.text(LEFT, 0.915, wrap_line(subtitle, (1.0 - LEFT - 0.02) * A4[0] * 72.0,
                                        SUBTITLE_PT),
                 fontsize=SUBTITLE_PT, color="0.25", va="top")
    fig.text(LEFT, 0.012, footer, fontsize=7.5, color="0.35", va="bottom", linespacing=1.4)
    fig.subplots_adjust(left=LEFT, right=RIGHT, top=TOP, bottom=BOTTOM, hspace=0.35,
                        wspace=0.18)
    return fig


def text_width_pt(text: str, size_pt: float) -> float:
    """Width of one line of text in the default font, points (a FreeType measurement, the
    one matplotlib makes when it lays the text out)."""
    from matplotlib.font_manager import FontProperties, findfont, get_font

    font = get_font(findfont(FontProperties()))
    font.set_size(size_pt, 72.0)
    font.set_text(text, 0.0)
    return float(font.get_width_height()[0]) / 64.0


def wrap_line(text: str, width_pt: float, size_pt: float) -> str:
    """``text`` broken at spaces into lines no wider than ``width_pt``: matplotlib's
    ``wrap=True`` gives the same lines but measures every prefix of every line again at each
    draw; this measures the text once and each line it proposes."""
    if text_width_pt(text, size_pt) <= width_pt:
        return text
    words = text.split(" ")
    lines: list[str] = []
    while words:
        # the longest prefix of the remaining words that fits (at least one word)
        lo, hi = 1, len(words)
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if text_width_pt(" ".join(words[:mid]), size_pt) <= width_pt:
                lo = mid
            else:
                hi = mid - 1
        lines.append(" ".join(words[:lo]))
        words = words[lo:]
    return "\n".join(lines)


def plain_log_ticks(ax: Axes, axis: str = "y") -> None:
    """Label a log axis in plain numbers (0.01, 0.1, 1, 10) instead of matplotlib's 10^k in
    mathtext, slow to lay out; minor ticks are labelled as matplotlib labels them (only when
    the axis spans less than a decade or so)."""
    from matplotlib.ticker import LogFormatter

    class Plain(LogFormatter):
        """matplotlib's choice of which ticks to label, each label the plain number."""

        def __call__(self, x: float, pos: int | None = None) -> str:
            return f"{x:.6g}" if super().__call__(x, pos) else ""

    target = ax.yaxis if axis == "y" else ax.xaxis
    target.set_major_formatter(Plain(labelOnlyBase=False))
    target.set_minor_formatter(Plain(labelOnlyBase=False, minor_thresholds=(1, 0.4)))


def grid(fig: Figure, rows: int, cols: int, *, sharex: bool = True,
         sharey_rows: bool = True) -> NDArray[Any]:
    """rows × cols axes; with ``sharey_rows`` every row keeps one y-scale across its columns
    (one column per compared trial), so two trials are read against the same limits."""
    axes = fig.subplots(rows, cols, squeeze=False, sharex="all" if sharex else "none",
                        sharey="row" if sharey_rows else "none")
    return np.asarray(axes)


def legend_above(fig: Figure, handles: Sequence[Any]) -> None:
    """One legend of ``handles`` (their labels) for the page, between the title block and the
    panels (frameless, its lower-left corner at the panels' left edge)."""
    if handles:
        fig.legend(list(handles), [str(h.get_label()) for h in handles], loc="lower left",
                   bbox_to_anchor=(LEFT, 0.86), ncol=min(len(handles), 5), fontsize=LEGEND_PT,
                   frameon=False, borderaxespad=0.0, handlelength=2.2, columnspacing=1.6)


def legend_beside(fig: Figure, ax: Axes, handles: Sequence[Any]) -> None:
    """A legend of ``handles`` (their labels, 8 pt) right of ``ax``, centred on it."""
    if handles:
        ax.legend(list(handles), [str(h.get_label()) for h in handles], loc="center left",
                  bbox_to_anchor=(1.0, 0.5), fontsize=8.0, frameon=False)


def line(color: str, label: str, ls: str = "-", lw: float = 1.5, marker: str = "") -> Line2D:
    """A legend handle."""
    return Line2D([], [], color=color, ls=ls, lw=lw, marker=marker, label=label)


def patch(color: str, label: str, alpha: float = 0.35) -> Patch:
    return Patch(facecolor=color, alpha=alpha, label=label)


def decimate(t: NDArray[Any], y: NDArray[Any]) -> tuple[NDArray[Any], NDArray[Any]]:
    """Min/max decimation for drawing to :data:`MAX_POINTS`: buckets of equal length, each
    drawn by its extremes in time order, so peaks survive (the metrics use the full data)."""
    if len(t) <= MAX_POINTS:
        return t, y
    k = math.ceil(len(t) / (MAX_POINTS // 2))
    m = (len(t) // k) * k
    tt, yy = _extremes(t[:m].reshape(-1, k), y[:m].reshape(-1, k))
    if m < len(t):  # the last, shorter bucket
        tl, yl = _extremes(t[None, m:], y[None, m:])
        tt, yy = np.concatenate([tt, tl]), np.concatenate([yy, yl])
    return tt, yy


def _extremes(tb: NDArray[Any], yb: NDArray[Any]) -> tuple[NDArray[Any], NDArray[Any]]:
    """Each row's minimum and maximum, in time order."""
    at = np.sort(np.column_stack([np.argmin(yb, axis=1), np.argmax(yb, axis=1)]), axis=1)
    return (np.take_along_axis(tb, at, axis=1).ravel(),
            np.take_along_axis(yb, at, axis=1).ravel())


def thin_marks(t: NDArray[Any], mask: NDArray[Any], side: NDArray[Any]) -> NDArray[np.intp]:
    """Indices of the ticks in ``mask`` to mark, one per 1/n of the time span (n =
    :data:`MAX_POINTS` / 2) and ``side``: markers at the same place drawn once (a 5 pt marker
    covers many such buckets, so the page looks the same as with a marker on every tick)."""
    n = MAX_POINTS // 2
    idx = np.flatnonzero(mask)
    if len(idx) < 2 or len(t) < 2:
        return idx
    span = float(t[-1] - t[0]) or 1.0
    bucket = np.floor((t[idx] - t[0]) / span * n).astype(np.int64) * 2 + (side[idx] > 0)
    _, first = np.unique(bucket, return_index=True)
    return idx[np.sort(first)]


SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def unit_scale(peak: float) -> tuple[float, str]:
    """(factor, prefix) that draws values up to ``peak`` in a power of 1000 of their unit as
    numbers from 1 to 1000 — e.g. (1e-6, "10⁻⁶ ") for 2.6e-4, values drawn as 260 —, so no
    axis needs matplotlib's offset label ("1e−5" above the axis). (1, "") from 0.01 up."""
    if not math.isfinite(peak) or peak <= 0.0 or 0.01 <= peak < 1e4:
        return 1.0, ""
    e = 3 * math.floor(math.log10(peak) / 3)
    return 10.0**e, f"10{str(e).translate(SUPERSCRIPT)} "


def fmt(x: float | None, spec: str = ".3g") -> str:
    """``x`` formatted by ``spec``; "—" for None or a value that is not finite."""
    return "—" if x is None or not math.isfinite(x) else format(x, spec)


def data_items(ax: Axes) -> int:
    """Data items excluding the constant reference lines (axhline, axvline): lines with more
    than two points, collections, images, tables, patches beyond the axes background."""
    n = 0
    for artist in ax.get_children():
        if isinstance(artist, Line2D) and artist.get_gid() != REFERENCE_GID:
            n += int(np.size(np.asarray(artist.get_xdata())))
        elif isinstance(artist, Collection):
            n += len(artist.get_paths()) or int(np.size(np.asarray(artist.get_offsets())))
        elif isinstance(artist, AxesImage | Table):
            n += 1
    n += sum(1 for p in ax.patches if p.get_visible())
    return n


REFERENCE_GID = "vsctl-reference"  # the id (matplotlib's gid) of a line that is no data


def reference(line_: Line2D) -> Line2D:
    """Mark a constant line (a limit, a floor) as a reference, not data (by its gid, which
    the PDF does not show)."""
    line_.set_gid(REFERENCE_GID)
    return line_


def hline(ax: Axes, y: float, **kw: Any) -> Line2D:
    return reference(ax.axhline(y, **kw))

