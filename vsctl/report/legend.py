"""Legends laid out once, as matplotlib lays them out, and drawn as plain artists.

matplotlib's ``Legend`` packs its entries in offset boxes and lays them out again at every
draw, measuring each label several times: about 28 ms a legend, 11 legends in a report of one
trial. A report's legends never change after they are made, so :func:`place` lays the entries
out once, with matplotlib's rules and spacings (in font sizes: border 0.4, handles 2.2 long
and 0.7 high, 0.8 between handle and label, 0.5 between rows, the given spacing between
columns; entries filled column by column; each row on its label's baseline, a line handle
0.35 above it), and adds to the figure one line or patch a handle and one text a label.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from matplotlib.figure import Figure
from matplotlib.ft2font import LoadFlags
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

BORDER = 0.4  # matplotlib's legend.borderpad
HANDLE_HEIGHT = 0.7  # legend.handleheight
HANDLE_PAD = 0.8  # legend.handletextpad
ROW_SPACING = 0.5  # legend.labelspacing


def text_metrics_pt(text: str, size_pt: float) -> tuple[float, float, float]:
    """(width, height, descent) of one line of text in the default font, points: the
    FreeType measurement matplotlib's PDF renderer makes."""
    from matplotlib.font_manager import FontProperties, findfont, get_font

    font = get_font(findfont(FontProperties()))
    font.set_size(size_pt, 72.0)
    font.set_text(text, 0.0, flags=LoadFlags.NO_HINTING)
    w, h = font.get_width_height()
    return w / 64.0, h / 64.0, font.get_descent() / 64.0


def font_extent_pt(size_pt: float) -> tuple[float, float]:
    """The default font's ascent and descent at ``size_pt``, points: the least a line of text
    takes above and below its baseline in matplotlib's layout (its OS/2 typographic
    ascender and descender, else the horizontal header's)."""
    from matplotlib.font_manager import FontProperties, findfont, get_font

    font: Any = get_font(findfont(FontProperties()))
    em = float(font.get_sfnt_table("head")["unitsPerEm"])
    for table, up, down in (("OS/2", "sTypoAscender", "sTypoDescender"),
                            ("hhea", "ascent", "descent")):
        got = font.get_sfnt_table(table)
        if got is not None:
            return float(got[up]) * size_pt / em, -float(got[down]) * size_pt / em
    raise RuntimeError(f"the font {font.fname} has neither an OS/2 nor an hhea table")


def place(fig: Figure, handles: Sequence[Any], labels: Sequence[str], anchor: tuple[float, float],
          loc: str, ncol: int, size_pt: float, handle_length: float = 2.0,
          column_spacing: float = 2.0, pad: float = 0.5) -> None:
    """Draw a frameless legend of ``handles`` (Line2D or Patch) with ``labels`` on ``fig``,
    its box's lower-left corner (``loc`` "lower left") or the middle of its left side
    ("center left") ``pad`` font sizes inside ``anchor`` (figure fractions; matplotlib's
    borderaxespad), in ``ncol`` columns."""
    if not handles:
        return
    n = len(handles)
    ncol = max(1, min(ncol, n))
    rows, large = divmod(n, ncol)
    per_col = [rows + 1] * large + [rows] * (ncol - large)
    em = size_pt
    _, lp_h, lp_d = text_metrics_pt("lp", size_pt)
    ascent, descent = font_extent_pt(size_pt)
    # each entry as matplotlib lays its label out (at least the font's ascent and descent,
    # and the ascent of "lp") and packs it with its handle on the label's baseline
    widths, above, below = [], [], []
    for label in labels:
        w, h, d = text_metrics_pt(label, size_pt)
        widths.append(w)
        above.append(max(HANDLE_HEIGHT * em, lp_h - lp_d, ascent, h - d))
        below.append(max(descent, d))
    # columns side by side on their first entries' baseline (y = 0), each stacked downwards
    sep = ROW_SPACING * em
    x = 0.0
    entries: list[tuple[int, float, float]] = []  # (entry, x, baseline) in points
    bottom = 0.0
    start = 0
    for count in per_col:
        if count == 0:
            continue
        base = 0.0
        for k, i in enumerate(range(start, start + count)):
            if k:
                base -= below[i - 1] + sep + above[i]
            entries.append((i, x, base))
        bottom = min(bottom, base - below[start + count - 1])
        x += max((handle_length + HANDLE_PAD) * em + widths[i]
                 for i in range(start, start + count)) + column_spacing * em
        start += count
    top = max(above[i] for i, _, base in entries if base == 0.0)
    page_w, page_h = (float(v) * 72.0 for v in fig.get_size_inches())
    box_h = top - bottom + 2 * BORDER * em
    low = (anchor[1] * page_h + pad * em if loc == "lower left"
           else anchor[1] * page_h - box_h / 2)
    x0 = anchor[0] * page_w + (pad + BORDER) * em
    y0 = low + BORDER * em - bottom  # the first row's baseline
    for i, cx, base in entries:
        x, y = x0 + cx, y0 + base
        _handle(fig, handles[i], x / page_w, (x + handle_length * em) / page_w,
                y / page_h, (y + HANDLE_HEIGHT * em) / page_h)
        fig.text((x + (handle_length + HANDLE_PAD) * em) / page_w, y / page_h, labels[i],
                 fontsize=size_pt, va="baseline", ha="left")


def _handle(fig: Figure, handle: Any, x0: float, x1: float, y0: float, y1: float) -> None:
    """The handle drawn in the figure's box x0..x1, y0..y1 (fractions): a patch fills it, a
    line runs across its middle with its marker at the centre (as matplotlib's legend)."""
    if isinstance(handle, Patch):
        box = Rectangle((x0, y0), x1 - x0, y1 - y0, transform=fig.transFigure)
        box.update_from(handle)
        box.set_transform(fig.transFigure)
        box.set_clip_box(None)  # the handle may be drawn data: never clipped to its axes
        box.set_clip_path(None)
        fig.add_artist(box)
        return
    y = (y0 + y1) / 2
    mark = Line2D([x0, (x0 + x1) / 2, x1], [y, y, y])
    mark.update_from(handle)
    mark.set_markevery([1])
    mark.set_transform(fig.transFigure)
    mark.set_clip_box(None)
    mark.set_clip_path(None)
    mark.set_label("_legend")
    fig.add_artist(mark)
