"""What the pages are drawn with: decimated lines that keep every extreme, thinned markers,
plain units, wrapped subtitles, and pages drawn by two processes put back in reading order."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text
from numpy.typing import NDArray
from pypdf import PdfReader

from vsctl.report import pdf as report_pdf
from vsctl.report import style as st
from vsctl.report import ticks
from vsctl.report.content import Report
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


def test_every_character_of_a_page_stays_text_with_the_font_type_it_embeds(tmp_path: Path):
    # Greek, a combining accent, the minus sign, a bold title: all past Latin-1 but the title;
    # matplotlib before 3.11 draws a Type 3 font's characters past Latin-1 as pictures
    label = "share of τ: Yr Θ̂b, q̇ −0.25 σ1 ε4 γs2"
    path = tmp_path / "page.pdf"
    report_pdf._draw_pages(path, [("Text", lambda foot: _label_page(label, foot))], "footer")
    page = PdfReader(path).pages[0]
    text = page.extract_text()
    assert "Title in bold" in text and "footer" in text
    # matplotlib 3.11 gives each glyph of a cluster (Θ̂) the whole cluster's characters
    assert all(ch in text for ch in label)
    fonts = [f.get_object() for f in page["/Resources"]["/Font"].values()]
    want = "/Type3" if st.PDF_FONTTYPE == 3 else "/Type0"
    assert fonts and all(f["/Subtype"] == want for f in fonts)


def _label_page(label: str, foot: str) -> Figure:
    fig = st.new_page("Title in bold", "", foot)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot([0, 1], [0, 1])
    ax.set_title(label)
    return fig


def _page(n: int, empty: bool = False):
    def draw(foot: str) -> Figure:
        fig = st.new_page(f"page {n}", "", foot)
        ax = fig.add_subplot(1, 1, 1)
        if not empty:
            ax.plot([0, 1], [0, n])
        return fig
    return (f"page {n}", draw)


def test_pages_drawn_by_two_processes_come_back_in_reading_order(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    parts = [tmp_path / "a.pdf", tmp_path / "b.pdf"]
    drawn = _draw_two(parts, [_page(n) for n in range(5)], "footer")
    order = [[n for n, _ in part] for part in drawn]
    assert all(isinstance(r, PageRecord) and r.axes_items == [2]
               for part in drawn for _, r in part)
    # each page drawn once, by whichever process took it
    assert sorted(order[0] + order[1]) == list(range(5))
    for part, numbers in zip(parts, order, strict=True):
        if not numbers:  # the other process took every page: this part was never written
            assert not part.exists()
            continue
        texts = [p.extract_text() for p in PdfReader(part).pages]
        assert len(texts) == len(numbers)
        assert all(f"page {n}" in t for n, t in zip(numbers, texts, strict=True))
    # and put together in reading order, one bookmark a page
    monkeypatch.setattr(report_pdf, "pages_of", lambda rep: [_page(n) for n in range(5)])
    monkeypatch.setattr(report_pdf, "footer", lambda sources: "footer")
    records = report_pdf.write_pdf(tmp_path / "r.pdf", Report("two", []), jobs=2)
    assert [r.title for r in records] == [f"page {n}" for n in range(5)]
    reader = PdfReader(tmp_path / "r.pdf")
    assert [f"page {n}" in p.extract_text() for n, p in enumerate(reader.pages)] == [True] * 5
    assert [(item.title, reader.get_destination_page_number(item)) for item in reader.outline
            ] == [(f"page {n}", n) for n in range(5)]

@pytest.mark.parametrize("jobs", [1, 2])
def test_a_report_keeps_the_drawn_pdf_s_creation_date_whichever_process_drew_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, jobs: int):
    monkeypatch.setattr(report_pdf, "pages_of", lambda rep: [_page(n) for n in range(5)])
    monkeypatch.setattr(report_pdf, "footer", lambda sources: "footer")
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")  # matplotlib's date: 2023-11-14
    report_pdf.write_pdf(tmp_path / "r.pdf", Report("dated", []), jobs=jobs)
    meta = PdfReader(tmp_path / "r.pdf").metadata
    assert meta is not None and meta.title == "dated" and meta.creator.startswith("vsctl ")
    assert str(meta["/CreationDate"]).startswith("D:20231114")
    assert str(meta["/Producer"]).startswith("Matplotlib")



def test_two_processes_take_the_dearest_page_left_each_page_once(monkeypatch):
    monkeypatch.setattr(report_pdf, "PAGE_COST", {"b": 3.0, "c": 2.0})
    assert report_pdf.dearest_first(["a", "b", "c", "d"]) == [1, 2, 0, 3]
    queue = report_pdf.PageQueue(list(range(300)))
    try:
        takers = [queue.take(), queue.take()]
        got: list[list[int]] = [[], []]
        for n in range(300):  # two takers in turn share one queue, as two processes do
            got[n % 2].append(next(takers[n % 2]))
        assert sorted(got[0] + got[1]) == list(range(300))
        assert all(next(t, None) is None for t in takers)  # none left for either
    finally:
        queue.close()


def test_an_empty_axes_in_the_other_process_stops_the_report(tmp_path: Path):
    pages = [_page(0), _page(1, empty=True), _page(2)]
    with pytest.raises(EmptyAxesError, match="page 1"):
        _draw_two([tmp_path / "a.pdf", tmp_path / "b.pdf"], pages, "footer")


def _text_page(foot: str) -> Figure:
    fig = st.new_page("θ̂ fi fl", "τ1 (N·m), |ε4| px/s², −0.25", foot)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot([-1.5, 30.0], [-0.02, 0.3])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("Θ̂b (10⁻⁶ kg·m²)")
    ax.text(0.5, 0.5, "max |τ1| 1.92 N·m = 27 % of the limit", transform=ax.transAxes)
    return fig


def _drawn_ticks(ax: Any) -> dict[str, Any]:
    """What :func:`ticks.prepare` added to ``ax``: its rules (grid lines and marks) and the
    positions and texts of its tick labels per axis."""
    added = [a for a in ax.get_children() if a.get_gid() == ticks.RULES_GID]
    texts = [a for a in added if isinstance(a, Text)]
    return {"rules": [a for a in added if not isinstance(a, Text | ticks.LabelPlacer)],
            "x": [(t.get_position()[0], t.get_text()) for t in texts if t.get_va() == "top"],
            "y": [(t.get_position()[1], t.get_text()) for t in texts if t.get_va() != "top"]}


def test_ticks_are_placed_inside_the_view_only_and_labelled_once(tmp_path: Path):
    with st.report_style():  # grid lines on
        fig = _text_page("f")
    ax = fig.axes[0]
    ax.set_yscale("log")
    st.plain_log_ticks(ax)
    ax.set_ylim(0.01, 0.3)
    ax.set_xlim(-1.5, 30.0)
    outside = list(ax.xaxis.get_major_locator()())
    labels = [t.get_text() for t in ax.get_xticklabels()]
    ticks.prepare(fig)
    ticks.prepare(fig)  # once prepared, left as it is
    drawn = _drawn_ticks(ax)
    # per axis a grid and the major marks, and the log axis' minor marks
    assert len(drawn["rules"]) == 5
    inside = [x for x in outside if -1.5 <= x <= 30.0]
    assert [x for x, _ in drawn["x"]] == inside and len(inside) < len(outside)
    assert [text for _, text in drawn["x"]] == [
        text for x, text in zip(outside, labels, strict=True) if -1.5 <= x <= 30.0]
    assert all(0.01 <= y <= 0.3 * (1 + 1e-12) for y, _ in drawn["y"])
    assert {"0.01", "0.1"} <= {text for _, text in drawn["y"]}  # plain log labels
    # no tick objects left to make at each draw: the axes' locators are null
    assert not len(ax.xaxis.get_majorticklocs()) and not len(ax.yaxis.get_minorticklocs())


def _panels() -> Figure:
    fig = st.new_page("panels", "", "f")
    axes = st.grid(fig, 2, 2)
    for k, ax in enumerate(axes[:, 0]):
        ax.plot([0.0, 30.0], [-0.2 * k, 1.7])
        ax.set_ylabel("τ (N·m)" if k else "Θ̂b,1\n(10⁻⁶ kg·m²)")
        axes[k, 1].plot([0.0, 30.0], [-1200.0 * k, 1.7])
    axes[1, 0].set_yscale("log")
    axes[1, 0].set_xlabel("trial time t (s)")
    axes[1, 1].set_xlabel("t (s)")
    axes[0, 1].set_ylabel("q (rad)")
    return fig


def _circle() -> Figure:
    """An axes of fixed aspect that adjusts its limits (the image plane's)."""
    fig = st.new_page("plane", "", "f")
    ax = fig.add_subplot(1, 2, 1)
    t = np.linspace(0.0, 2 * np.pi, 200)
    ax.plot(320 + 80 * np.cos(t), 240 + 80 * np.sin(t))
    ax.set_aspect("equal", adjustable="datalim")
    ax.invert_yaxis()
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    return fig


def _pixels(fig: Figure) -> NDArray[Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba(), dtype=float)


@st.report_style()
@pytest.mark.parametrize("page", [_panels, _circle])
def test_grid_lines_tick_marks_and_labels_drawn_once_look_as_matplotlibs(page):
    plain = _pixels(page())
    fig = page()
    ticks.prepare(fig)
    prepared = _pixels(fig)
    # drawn at the same places: differing only where lines cross, by a little
    assert np.mean(np.abs(prepared - plain)) < 0.01
    assert np.count_nonzero(np.abs(prepared - plain).max(axis=2) > 40) < 10
    assert len(_drawn_ticks(fig.axes[0])["y"]) > 3 and len(_drawn_ticks(fig.axes[-1])["x"]) > 3
    blank = page()
    for ax in blank.axes:
        ax.grid(False)
        ax.tick_params(which="both", bottom=False, left=False)
    assert np.mean(np.abs(_pixels(blank) - plain)) > 0.05  # the test sees grid and marks
    moved = page()
    for ax in moved.axes:
        ax.xaxis.labelpad += 2.0  # an axis label 2 pt lower
    assert np.count_nonzero(np.abs(_pixels(moved) - plain).max(axis=2) > 40) > 10


@st.report_style()
def test_an_axis_with_labels_on_its_far_side_is_refused():
    fig = _panels()
    fig.axes[0].tick_params(labelright=True)
    with pytest.raises(ValueError, match="far side"):
        ticks.prepare(fig)


def test_the_legend_above_sits_between_the_title_block_and_the_panels():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    handles = [st.line(st.BLUE, "rig estimate (logged)"), st.line(st.BLACK, "desired", "--"),
               st.line(st.VERMILLION, "frames", "", marker="."),
               st.patch(st.SKY, "last 10 s", 0.25), st.line(st.GREY, "±1 px", ":"),
               st.line(st.ORANGE, "Θ̂b (10⁻⁶ kg·m²)"), st.line(st.GREEN, "θf,1|q̇|")]
    with st.report_style():
        fig = st.new_page("t", "a subtitle", "f")
        st.legend_above(fig, handles)
        ax = fig.add_axes((0.1, 0.3, 0.6, 0.3))
        lines = [ax.plot([0, 1], [0, k], label=f"θ{k}")[0] for k in (1, 2, 3)]
        st.legend_beside(fig, ax, lines)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
    renderer = canvas.get_renderer()
    above, beside = fig.legends[0], ax.get_legend()
    box = above.get_window_extent(renderer).transformed(fig.transFigure.inverted())
    assert [t.get_text() for t in above.get_texts()] == [h.get_label() for h in handles]
    assert box.y0 >= 0.86 - 1e-3 and box.y1 < 0.915 and box.x0 >= st.LEFT - 1e-3
    assert box.x1 <= 1.0 and not above.get_frame_on()
    side = beside.get_window_extent(renderer).transformed(fig.transFigure.inverted())
    assert side.x0 >= 0.7 - 1e-3 and side.y0 > 0.3 and side.y1 < 0.6
    assert [t.get_text() for t in beside.get_texts()] == ["θ1", "θ2", "θ3"]
