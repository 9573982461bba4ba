"""CPU of drawing each page kind of ``vsctl report``, relative to the joint angles page: the
page costs by which the two drawing processes take the pages, dearest first
(``vsctl.report.pdf.PAGE_COST``).

For one 30 s simulated visual-servo trial (the reference configuration, as
``firmware_logs/sim-circle-sosm-friction.mcap``), every page is built, checked, prepared and
saved as PDF into memory, in one process after a throw-away page, ``--repeat`` times; the
best CPU time of each page is printed, with its ratio to the joint angles page and the ratio
``PAGE_COST`` holds, and what each of the two drawing processes would draw, each taking the
dearest page left when it is free. With ``--fonttypes``: all pages into one PDF with the fonts
embedded as Type 3 (the report's, from matplotlib 3.11 on), as TrueType, and as Type 3 with the
page streams not compressed, in turn, and the ratio of their CPU (drawing the pages; closing
the PDF, where TrueType fonts are subset) and the PDF's size. The machine is shared: compare
the ratios, not the seconds.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import matplotlib as mpl
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from vsctl.config import load_config
from vsctl.logio.reader import read_log
from vsctl.report import build, ticks
from vsctl.report import pdf as report_pdf
from vsctl.report import style as st
from vsctl.sim.trial import simulate_to_file


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed drawings of each page")
    parser.add_argument("--fonttypes", action="store_true",
                        help="instead: all pages into one PDF with the fonts embedded as Type 3, "
                             "as TrueType (42) and as Type 3 without stream compression, in turn")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "circle-sosm-friction.mcap"
        simulate_to_file(load_config(), log)
        rep = build([read_log(log)])
    pages = report_pdf.pages_of(rep)
    foot = report_pdf.footer(rep.sources)
    report_pdf.warm_up()
    if args.fonttypes:
        font_types(pages, foot, args.repeat)
        return
    best: dict[str, float] = {}
    closing: dict[str, float] = {}  # the PDF's close: the fonts the page uses embedded
    for _ in range(args.repeat):
        for title, draw in pages:
            with st.report_style():
                drawing, close, _ = draw_into_pdf([(title, draw)], foot)
            best[title] = min(best.get(title, drawing), drawing)
            closing[title] = min(closing.get(title, close), close)
    # the two drawing processes as the queue runs them, were each page to cost what it cost
    # here: each takes the dearest page left (PAGE_COST's order) when it is free
    ends = [0.0, 0.0]
    for n in report_pdf.dearest_first([title for title, _ in pages]):
        free = ends.index(min(ends))
        ends[free] += best[pages[n][0]]
    unit = best["Joint angles"]
    print(f"CPU of each page, best of {args.repeat}, one process; and of closing a PDF of that "
          "page alone (embedding the subsets of the fonts it uses)")
    print(f"  {'page':<24}{'CPU':>9}{'ratio':>8}{'PAGE_COST':>11}{'close':>9}")
    for title, took in best.items():
        print(f"  {title:<24}{took:8.3f}s{took / unit:8.2f}"
              f"{report_pdf.PAGE_COST.get(title, 1.0):11.2f}{closing[title]:8.3f}s")
    print(f"  all pages {sum(best.values()):.3f}s; two drawing processes taking the dearest page "
          f"left: {max(ends):.3f}s and {min(ends):.3f}s of pages (each also closes its PDF)")


def draw_into_pdf(pages: list[tuple[str, Callable[[str], Figure]]], foot: str
                  ) -> tuple[float, float, int]:
    """``pages`` drawn into one PDF in memory as a drawing process draws them: the CPU of
    drawing them, of closing the PDF (the fonts embedded), and the PDF's bytes."""
    buf = io.BytesIO()
    out = PdfPages(buf)
    start = time.process_time()
    for title, draw in pages:
        fig = draw(foot)
        report_pdf._check(fig, title)
        ticks.prepare(fig)
        out.savefig(fig)
    drawn = time.process_time()
    out.close()
    closed = time.process_time()
    return drawn - start, closed - drawn, len(buf.getvalue())


VARIANTS = {"Type 3": {"pdf.fonttype": 3}, "TrueType": {"pdf.fonttype": 42},
            "Type 3, streams not compressed": {"pdf.fonttype": 3, "pdf.compression": 0}}


def font_types(pages: list[tuple[str, Callable[[str], Figure]]], foot: str, repeat: int
               ) -> None:
    """Every page into one PDF in memory, as a drawing process draws them, with the fonts
    embedded as Type 3 and as TrueType (``pdf.fonttype`` 3 and 42), and as Type 3 without
    compressing the page streams (``pdf.compression`` 0; the report's is 1), in turn ``repeat``
    times: the best CPU of drawing the pages and of closing the PDF (TrueType: the fonts subset
    by fontTools), each against Type 3, and the PDF's size."""
    best: dict[tuple[str, str], float] = {}
    for _ in range(repeat):
        for name, rc in VARIANTS.items():
            with st.report_style(), mpl.rc_context(rc):
                drawing, close, size = draw_into_pdf(pages, foot)
            for part, took in (("pages", drawing), ("close", close)):
                best[name, part] = min(best.get((name, part), took), took)
            best[name, "both"] = best[name, "pages"] + best[name, "close"]
            best[name, "bytes"] = size
    print(f"all {len(pages)} pages into one PDF, CPU, best of {repeat}, the variants in turn "
          "(ratio: to Type 3)")
    for name in VARIANTS:
        print(f"  {name}: " + ", ".join(
            f"{part} {best[name, part]:.3f}s ({best[name, part] / best['Type 3', part]:.2f}x)"
            for part in ("pages", "close", "both")) + f"; {best[name, 'bytes']:,} bytes")


if __name__ == "__main__":
    main()
