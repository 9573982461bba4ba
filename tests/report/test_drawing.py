"""What the pages are drawn with: decimated lines that keep every extreme, thinned markers,
plain units, wrapped subtitles, and pages drawn by two processes put back in reading order."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure
from numpy.typing import NDArray
from pypdf import PdfReader

from vsctl.report import style as st
from vsctl.report import ticks
from vsctl.report.pdf import EmptyAxesError, PageRecord, _draw_two


def test_a_decimated_line_keeps_every_buckets_extremes_and_its_last_samples():
    rng = np.random.default_rng(1)
    t = np.arange(30_001) / 1000.0
    y = rng.normal(size=len(t))
    y[12_345] = 40.0  # a one-tick spike
    y[-1] = -50.0  # in the last, shorter bucket
    tt, yy = st.decimate(t, y)
    assert len(tt) <= st.MAX_POINTS + 2
    assert np.all(np.diff(tt) >= 0)  # still in time order
    assert 40.0 in yy and -50.0 in yy and tt[-1] == t[-1]
    assert yy.max() == y.max() and yy.min() == y.min()


def test_saturated_ticks_are_marked_once_per_place_and_side():
    t = np.arange(30_000) / 1000.0
    mask = np.zeros(len(t), dtype=bool)
    mask[1000:1600] = True  # 0.6 s saturated: 600 ticks
    side = np.where(t < 1.3, 1.0, -1.0)
    idx = st.thin_marks(t, mask, side)
    assert 0 < len(idx) < 100
    assert idx[0] == 1000 and set(np.sign(side[idx])) == {1.0, -1.0}
    apart = np.zeros(len(t), dtype=bool)
    apart[[5, 7, 9000]] = True  # 5 and 7 are 2 ms apart: one place on the page
    assert list(st.thin_marks(t, apart, side)) == [5, 9000]


@pytest.mark.parametrize(("peak", "factor", "prefix"), [
    (2.6e-4, 1e-6, "10⁻⁶ "), (1.2e-5, 1e-6, "10⁻⁶ "), (3e-3, 1e-3, "10⁻³ "), (0.02, 1.0, ""),
    (5.0, 1.0, ""), (0.0, 1.0, "")])
def test_small_values_are_drawn_in_a_scaled_unit(peak, factor, prefix):
    assert st.unit_scale(peak) == (factor, prefix)
    if factor != 1.0:
        assert 1.0 <= peak / factor < 1000.0


def test_a_long_subtitle_is_wrapped_to_the_page_width():
    text = " ".join(["the visual error surface Ssδ and the joint surface Ŝq"] * 6)
    width = 500.0
    wrapped = st.wrap_line(text, width, 9.5)
    lines = wrapped.split("\n")
    assert len(lines) > 1 and " ".join(lines) == text
    assert all(st.text_width_pt(line, 9.5) <= width for line in lines)
    assert st.wrap_line("short", width, 9.5) == "short"


def _page(n: int, empty: bool = False):
    def draw(foot: str) -> Figure:
        fig = st.new_page(f"page {n}", "", foot)
        ax = fig.add_subplot(1, 1, 1)
        if not empty:
            ax.plot([0, 1], [0, n])
        return fig
    return (f"page {n}", draw)


def test_pages_drawn_by_two_processes_come_back_in_reading_order(tmp_path: Path):
    parts = [tmp_path / "a.pdf", tmp_path / "b.pdf"]
    records, order = _draw_two(parts, [_page(n) for n in range(5)], "footer")
    assert [r.title for r in records] == [f"page {n}" for n in range(5)]
    assert all(isinstance(r, PageRecord) and r.axes_items == [2] for r in records)
    assert order == [[0, 2, 4], [1, 3]]
    for part, numbers in zip(parts, order, strict=True):
        texts = [p.extract_text() for p in PdfReader(part).pages]
        assert all(f"page {n}" in t for n, t in zip(numbers, texts, strict=True))


def test_an_empty_axes_in_the_other_process_stops_the_report(tmp_path: Path):
    pages = [_page(0), _page(1, empty=True), _page(2)]
    with pytest.raises(EmptyAxesError, match="page 1"):
        _draw_two([tmp_path / "a.pdf", tmp_path / "b.pdf"], pages, "footer")
    plt.close("all")


def _embedded_font_tables(pdf: Path) -> dict[str, set[str]]:
    """Base font name → the tables of its embedded TrueType file, for every font of ``pdf``."""
    from io import BytesIO

    from fontTools.ttLib import TTFont

    out: dict[str, set[str]] = {}
    for page in PdfReader(pdf).pages:
        for font in page["/Resources"]["/Font"].values():
            font = font.get_object()
            for desc in font.get("/DescendantFonts", []):
                fd = desc.get_object()["/FontDescriptor"].get_object()
                data = fd["/FontFile2"].get_object().get_data()
                out[str(font["/BaseFont"])] = set(TTFont(BytesIO(data)).keys())
    return out


def test_embedded_fonts_leave_out_the_layout_tables_and_keep_the_glyphs(tmp_path: Path):
    from fontTools import subset

    from vsctl.report.fonts import LAYOUT_TABLES
    from vsctl.report.pdf import _draw_pages

    before = list(subset.Options._drop_tables_default)
    _draw_pages(tmp_path / "a.pdf", [_page(1)], "footer θ̂b (10⁻⁶ kg·m²) fi")
    assert subset.Options._drop_tables_default == before  # restored after the report
    tables = _embedded_font_tables(tmp_path / "a.pdf")
    assert tables and all(not t & set(LAYOUT_TABLES) for t in tables.values())
    assert all({"glyf", "hmtx", "loca", "cmap"} <= t for t in tables.values())
    text = PdfReader(tmp_path / "a.pdf").pages[0].extract_text()
    assert "page 1" in text and "kg·m²" in text


def _text_page(foot: str) -> Figure:
    fig = st.new_page("θ̂ fi fl", "τ1 (N·m), |ε4| px/s², −0.25", foot)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot([-1.5, 30.0], [-0.02, 0.3])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("Θ̂b (10⁻⁶ kg·m²)")
    ax.text(0.5, 0.5, "max |τ1| 1.92 N·m = 27 % of the limit", transform=ax.transAxes)
    return fig


def _contents(pdf: Path) -> list[bytes]:
    return [page.get_contents().get_data() for page in PdfReader(pdf).pages]


def test_cached_text_gives_the_same_pdf_pages_as_matplotlib(tmp_path: Path):
    from matplotlib.backends.backend_pdf import PdfPages

    from vsctl.report import fonts

    with PdfPages(tmp_path / "plain.pdf") as pdf:
        pdf.savefig(_text_page("footer · trial"))
    fonts._extents.clear()
    fonts._layouts.clear()
    with fonts.text_cache(), PdfPages(tmp_path / "cached.pdf") as pdf:
        pdf.savefig(_text_page("footer · trial"))  # filled
        pdf.savefig(_text_page("footer · trial"))  # every text from the cache
    assert fonts._extents and fonts._layouts
    plain, cached = _contents(tmp_path / "plain.pdf"), _contents(tmp_path / "cached.pdf")
    assert cached == [plain[0], plain[0]]
    from matplotlib import _text_helpers
    from matplotlib.backends import _backend_pdf_ps, backend_pdf

    assert vars(backend_pdf)["_text_helpers"] is _text_helpers  # restored
    assert _backend_pdf_ps.RendererPDFPSBase._get_font_ttf.__module__.startswith("matplotlib")


def test_ticks_are_placed_inside_the_view_only(tmp_path: Path):
    fig = _text_page("f")
    ax = fig.axes[0]
    ax.set_yscale("log")
    ax.set_ylim(0.01, 0.3)
    ax.set_xlim(-1.5, 30.0)
    outside = list(ax.xaxis.get_major_locator()())
    ticks.prepare(fig)
    ticks.prepare(fig)  # once prepared, left as it is
    assert isinstance(ax.xaxis.get_major_locator(), ticks.InView)
    assert not isinstance(ax.xaxis.get_major_locator().inner, ticks.InView)
    assert sum(isinstance(a, ticks.Rules) for a in ax.artists) == 1
    inside = list(ax.xaxis.get_major_locator()())
    assert inside == [x for x in outside if -1.5 <= x <= 30.0] and len(inside) < len(outside)
    assert all(0.01 <= y <= 0.3 * (1 + 1e-12) for y in ax.yaxis.get_minor_locator()())


def _panels() -> Figure:
    fig = st.new_page("panels", "", "f")
    axes = st.grid(fig, 2, 1)
    for k, ax in enumerate(axes[:, 0]):
        ax.plot([0.0, 30.0], [-0.2 * k, 1.7])
    axes[1, 0].set_yscale("log")
    return fig


def _pixels(fig: Figure) -> NDArray[Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba(), dtype=float)


def test_grid_lines_and_tick_marks_drawn_by_one_artist_look_as_matplotlibs():
    plain = _pixels(_panels())
    fig = _panels()
    ticks.prepare(fig)
    top, bottom = fig.axes
    prepared = _pixels(fig)
    # drawn at the same places: differing only where lines cross, by a little
    assert np.mean(np.abs(prepared - plain)) < 0.01
    assert np.count_nonzero(np.abs(prepared - plain).max(axis=2) > 40) < 10
    # no tick objects beyond the first where a tick has no label (the upper x axis)
    assert len(top.xaxis.majorTicks) == 1
    assert len(bottom.xaxis.majorTicks) > 3 and len(bottom.yaxis.minorTicks) > 3
    blank = _panels()
    for ax in blank.axes:
        ax.grid(False)
        ax.tick_params(which="both", bottom=False, left=False)
    assert np.mean(np.abs(_pixels(blank) - plain)) > 0.05  # the test sees grid and marks


def _text_places(pdf: Path) -> list[tuple[str, float, float]]:
    """Every piece of text on the first page with where it is drawn (x, y in pt)."""
    found: list[tuple[str, float, float]] = []

    def visit(text: str, cm: Any, tm: Any, font: Any, size: Any) -> None:
        if text.strip():
            found.append((text, round(float(cm[4] + tm[4]), 2), round(float(cm[5] + tm[5]), 2)))

    PdfReader(pdf).pages[0].extract_text(visitor_text=visit)
    return sorted(found)


def test_legends_are_laid_out_as_matplotlibs(tmp_path: Path):
    from matplotlib.backends.backend_pdf import PdfPages

    handles = [st.line(st.BLUE, "rig estimate (logged)"), st.line(st.BLACK, "desired", "--"),
               st.line(st.VERMILLION, "frames", "", marker="."),
               st.patch(st.SKY, "last 10 s", 0.25), st.line(st.GREY, "±1 px", ":"),
               st.line(st.ORANGE, "Θ̂b (10⁻⁶ kg·m²)"), st.line(st.GREEN, "θf,1|q̇|")]
    labels = [str(h.get_label()) for h in handles]
    ours, theirs = st.new_page("t", "", "f"), st.new_page("t", "", "f")
    st.legend_above(ours, handles)
    theirs.legend(handles, labels, loc="lower left", bbox_to_anchor=(st.LEFT, 0.86), ncol=5,
                  frameon=False, borderaxespad=0.0, handlelength=2.2, columnspacing=1.6)
    for fig in (ours, theirs):  # and one beside an axes, as the Θ̂ panels have
        ax = fig.add_axes((0.1, 0.1, 0.6, 0.3))
        lines = [ax.plot([0, 1], [0, k], label=f"θ{k}")[0] for k in (1, 2, 3)]
        if fig is ours:
            st.legend_beside(fig, ax, lines)
        else:
            ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)
    for name, fig in (("ours", ours), ("theirs", theirs)):
        with PdfPages(tmp_path / f"{name}.pdf") as pdf:
            pdf.savefig(fig)
    got = _text_places(tmp_path / "ours.pdf")
    assert got == _text_places(tmp_path / "theirs.pdf")
    assert {"desired", "frames", "last 10 s"} <= {text.strip() for text, _, _ in got}
    assert sum(1 for a in ours.artists if isinstance(a, st.Line2D)) == len(handles) - 1 + 3
