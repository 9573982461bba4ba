"""CPU of drawing each page kind of ``vsctl report``, relative to the joint angles page: the
page costs by which the two drawing processes take the pages, dearest first
(``vsctl.report.pdf.PAGE_COST``).

For one 30 s simulated visual-servo trial (the reference configuration, as
``firmware_logs/sim-circle-sosm-friction.mcap``), every page is built, checked, prepared and
saved as PDF into memory, in one process after a throw-away page, ``--repeat`` times; the
best CPU time of each page is printed, with its ratio to the joint angles page and the ratio
``PAGE_COST`` holds, and what each of the two drawing processes would draw, each taking the
dearest page left when it is free. The machine is shared: compare the ratios, not the
seconds.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from pathlib import Path

from matplotlib.backends.backend_pdf import PdfPages

from vsctl.config import load_config
from vsctl.logio.reader import read_log
from vsctl.report import build, ticks
from vsctl.report import pdf as report_pdf
from vsctl.report import style as st
from vsctl.sim.trial import simulate_to_file


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed drawings of each page")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "circle-sosm-friction.mcap"
        simulate_to_file(load_config(), log)
        rep = build([read_log(log)])
    pages = report_pdf.pages_of(rep)
    foot = report_pdf.footer(rep.sources)
    report_pdf.warm_up()
    best: dict[str, float] = {}
    closing: dict[str, float] = {}  # the PDF's close: the fonts the page uses embedded
    for _ in range(args.repeat):
        for title, draw in pages:
            with st.report_style():
                out = PdfPages(io.BytesIO())
                start = time.process_time()
                fig = draw(foot)
                report_pdf._check(fig, title)
                ticks.prepare(fig)
                out.savefig(fig)
                drawn = time.process_time()
                out.close()
                closed = time.process_time()
            best[title] = min(best.get(title, drawn - start), drawn - start)
            closing[title] = min(closing.get(title, closed - drawn), closed - drawn)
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


if __name__ == "__main__":
    main()
