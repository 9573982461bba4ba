"""Figures quoted in the docs hold for a fresh run (benchmarks/docs_figures.py)."""

from __future__ import annotations

from pathlib import Path

from benchmarks.docs_figures import FIGURES, ROOT, check, measure


def test_the_figures_quoted_in_the_docs_hold(paper_log: Path, tmp_path: Path) -> None:
    lines, ok = check(measure(tmp_path, paper_log), lambda doc: (ROOT / doc).read_text("utf-8"))
    assert ok, "\n".join(["stale figures in the docs (rerun benchmarks/docs_figures.py and "
                          "update the docs):", *lines])
    assert len(lines) == sum(len(f.keys) for f in FIGURES)


def test_a_stale_or_missing_figure_fails_the_check() -> None:
    text = "RMS pixel error 1.27 → 1.18 px, last 10 s 0.65 → 0.65\npx"
    good = {"orig_rms": 1.27, "rep_rms": 1.18, "orig_last10": 0.65, "rep_last10": 0.65}
    replay = tuple(f for f in FIGURES if f.doc == "docs/replay.md")
    assert check(good, lambda doc: text, replay)[1]
    assert not check({**good, "rep_rms": 1.27}, lambda doc: text, replay)[1]
    assert not check(good, lambda doc: "a reworded sentence", replay)[1]
