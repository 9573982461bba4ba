"""The summary page: the reader's first question answered in one table.

Rows are built by :func:`headline_rows` (plain values, testable without drawing); the page
draws them with the configuration beside and, when friction was identified, its parameters
below. With two trials the table has a difference column and the better value in bold.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import accumulate
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from vsctl.report import style as st
from vsctl.report.data import TrialReport
from vsctl.report.friction_data import SYMBOLS, UNITS, FrictionReport, estimate_text


@dataclass(frozen=True)
class Row:
    name: str
    unit: str
    cells: list[str]
    values: list[float | None]  # what the better-marking compares (None: not comparable)
    lower_is_better: bool | None = None  # None: no "better" (a count or a description)

    @property
    def better(self) -> int | None:
        """Index of the better trial when two differ; None when equal or not comparable."""
        v = self.values
        if self.lower_is_better is None or len(v) != 2 or v[0] is None or v[1] is None:
            return None
        if not (math.isfinite(v[0]) and math.isfinite(v[1])) or v[0] == v[1]:
            return None
        first_lower = v[0] < v[1]
        return 0 if first_lower == self.lower_is_better else 1

    def difference(self) -> str:
        v = self.values
        if len(v) != 2 or v[0] is None or v[1] is None or self.lower_is_better is None:
            return ""
        d = v[1] - v[0]
        if not math.isfinite(d):
            return ""
        rel = f" ({100 * d / abs(v[0]):+.2g} %)" if v[0] != 0.0 else ""
        return f"{d:+.3g}{rel}"


def _row(reps: list[TrialReport], name: str, unit: str,
         get: Callable[[TrialReport], float | None], spec: str = ".3f",
         lower: bool | None = True) -> Row:
    vals = [get(r) for r in reps]
    return Row(name, unit, [st.fmt(v, spec) for v in vals], vals, lower)


def _text_row(reps: list[TrialReport], name: str, unit: str,
              get: Callable[[TrialReport], str]) -> Row:
    return Row(name, unit, [get(r) for r in reps], [None for _ in reps])


def _sliding(r: TrialReport) -> str:
    if r.sliding is None:
        return "not determined"
    v = r.sliding.verdict
    if v.holds:
        return "holds"
    return f"does not hold ({100 * v.sliding_fraction:.0f} % in layer)"


def _pair(r: TrialReport, get: Callable[[Any], tuple[float, float] | None],
          spec: str = ".0f") -> str:
    v = get(r.sliding.verdict) if r.sliding is not None else None
    return "—" if v is None else f"{st.fmt(v[0], spec)} / {st.fmt(v[1], spec)}"


def _shares(r: TrialReport, name: str) -> str:
    """A term's projection onto the demand, per joint, in the per cent ``vsctl info`` prints
    (rounded so that a joint's shares add up to 100.0)."""
    terms = r.terms
    if terms is None or not terms.determined:
        return "not determined"
    s = terms.percent_shares()[name]
    return f"{s[0]:.1f} / {s[1]:.1f}"


def _reversal_count(r: TrialReport) -> float | None:
    return float(r.reversals.count) if r.reversals is not None else None


def servo_rows(reps: list[TrialReport]) -> list[Row]:
    def tr(fn: Callable[[Any], float | None]) -> Callable[[TrialReport], float | None]:
        return lambda r: fn(r.tracking) if r.tracking is not None else None

    rows = [
        _row(reps, "RMS pixel error, last 10 s", "px", tr(lambda t: t.rms_last10_px)),
        _row(reps, "worst pixel error, last 10 s", "px", tr(lambda t: t.max_last10_px)),
        _row(reps, "RMS pixel error, whole servo phase", "px", tr(lambda t: t.rms_px)),
        _row(reps, "within 2 px from (after servo start)", "s",
             tr(lambda t: t.convergence_s), ".2f"),
        _row(reps, "velocity reversals (trajectory's)", "", _reversal_count, ".0f", None),
        _row(reps, "mean peak error after a reversal", "px",
             lambda r: r.reversals.mean_peak_px if r.reversals else None),
        _row(reps, "saturated ticks", "ticks", tr(lambda t: float(t.saturated_ticks)), ".0f"),
        *_peak_rows(reps, lambda r: (r.tracking.max_abs_tau, r.tracking.tau_max)
                    if r.tracking is not None else None),
        _text_row(reps, "sliding condition (γs2 > sup |ε4|)", "", _sliding),
        _text_row(reps, "γs2, u / v", "px/s²", lambda r: _pair(r, lambda v: v.gamma_s2, "g")),
        _text_row(reps, "sup |ε4| after reaching, u / v", "px/s²",
                  lambda r: _pair(r, lambda v: v.eps4_sup)),
        _text_row(reps, "|ε4| p99 after reaching, u / v", "px/s²",
                  lambda r: _pair(r, lambda v: v.eps4_p99)),
        _text_row(reps, "reaching time, seen / eq. 34", "s", lambda r: _pair(
            r, lambda v: (v.reach_observed_s, v.reach_predicted_s), ".2f")),
        _row(reps, "open-loop replay: max |τ − logged τ|", "N·m",
             lambda r: r.terms.reproduction_error if r.terms is not None else None, ".1e",
             None),
    ]
    if any(r.terms is not None for r in reps):
        from vsctl.analysis.torque_terms import TERM_LABELS
        for name, label in TERM_LABELS.items():
            rows.append(Row(f"share of τ: {label}, joint 1 / 2", "%",
                            [_shares(r, name) for r in reps], [None for _ in reps]))
    return rows


def definitions(rows: list[Row]) -> list[str]:
    """What the rows' less obvious figures are, printed under the table."""
    names = [r.name for r in rows]
    out = []
    if any(n.startswith("share of τ") for n in names):
        out.append("share of τ: the term's projection onto the demand over the visual-servo "
                   "phase, Σ term·τ / Σ τ² per joint — a joint's shares add up to 100 %; a "
                   "negative share opposes the demand")
    if any("reversal" in n for n in names):
        out.append("reversals: sign changes of the desired joint velocities (the trajectory's); "
                   "peak: the largest |error| in the 0.5 s after each; times are seconds after "
                   "the servo start (the end of the PD initialisation)")
    return out


def common_rows(reps: list[TrialReport]) -> list[Row]:
    return [
        _text_row(reps, "experiment", "", lambda r: r.experiment),
        _row(reps, "duration", "s", lambda r: r.info.duration_s, ".2f", None),
        _text_row(reps, "file", "", lambda r: "complete" if r.info.complete else
                  f"DAMAGED ({r.info.damage})"),
        _row(reps, "lost samples", "", lambda r: float(r.lost_samples), ".0f", None),
        _row(reps, "warnings and errors", "events", lambda r: float(r.warnings), ".0f", None),
    ]


def hold_rows(reps: list[TrialReport]) -> list[Row]:
    def h(k: int, rms: bool) -> Callable[[TrialReport], float | None]:
        return lambda r: (r.hold.rms_mrad[k] if rms else r.hold.max_mrad[k]) if r.hold else None

    return [_row(reps, f"q{k + 1} − pose, RMS after settling", "mrad", h(k, True))
            for k in range(2)] + [_row(reps, f"q{k + 1} − pose, worst after settling", "mrad",
                                      h(k, False)) for k in range(2)]


def _peak_rows(reps: list[TrialReport], peaks: Callable[[TrialReport], tuple[Any, Any] | None]
               ) -> list[Row]:
    """Each joint's peak |τ| with its limit beside; ``peaks``: a trial's peaks and limits per
    joint (N·m), or None."""
    got = [peaks(r) for r in reps]
    return [Row(f"max |τ{k + 1}| (limit)", "N·m",
                [f"{st.fmt(float(g[0][k]), '.3f')} ({g[1][k]:g})" if g else "—" for g in got],
                [float(g[0][k]) if g else None for g in got]) for k in range(2)]


def torque_rows(reps: list[TrialReport]) -> list[Row]:
    """Peak torque against the limit, and saturation, from the torque channel (experiments
    without a tracking summary)."""
    sat = [float(r.joints.saturated.any(axis=1).sum()) if r.joints is not None else None
           for r in reps]
    return [*_peak_rows(reps, lambda r: (np.abs(r.joints.tau).max(axis=0), r.joints.tau_max)
                        if r.joints is not None else None),
            Row("saturated ticks", "ticks", [st.fmt(v, ".0f") for v in sat], sat)]


def headline_rows(reps: list[TrialReport]) -> list[Row]:
    servo = any(r.experiment == "visual-servo" for r in reps)
    rows = servo_rows(reps) if servo else torque_rows(reps)
    if any(r.hold is not None for r in reps):
        rows += hold_rows(reps)
    return rows + common_rows(reps)


def friction_rows(fr: FrictionReport) -> tuple[list[str], list[list[str]]]:
    """Header and one row per joint: each parameter with its status."""
    header = ["joint"] + [f"{SYMBOLS[k]} ({UNITS[k]})" for k in SYMBOLS] + ["plateaus used"]
    rows = []
    for jf in fr.joints:
        fit = jf.fit
        cells = [str(fit.joint)] + [estimate_text(fit, k) for k in SYMBOLS]
        cells.append(f"{len(fit.used)} of {len(fit.plateaus)}")
        rows.append(cells)
    return header, rows


# a cell's text starts this fraction of the cell's width in (matplotlib's Table.PAD)
CELL_PAD = 0.1


def _table(fig: Figure, rect: tuple[float, float, float, float], header: list[str],
           body: list[list[str]], widths: list[float], bold: Sequence[tuple[int, int]] = (),
           font: float = 9.0) -> None:
    """A ruled table in ``rect`` (figure fractions: left, bottom, width, height), the
    header row bold on grey, ``widths`` the columns' shares of the width, each text left
    in its cell and centred on its row. Drawn as one set of rules and one text a cell:
    what matplotlib's ``Table`` draws, without a rectangle artist a cell and without
    measuring every cell's text at each draw."""
    left, bottom, width, height = rect
    rows = [header, *body]
    row_h = height / len(rows)
    total = sum(widths)
    xs = [left + width * w / total for w in accumulate(widths, initial=0.0)]
    top = bottom + height
    fig.add_artist(Rectangle((left, top - row_h), width, row_h, transform=fig.transFigure,
                             facecolor="0.92", edgecolor="none", zorder=1))
    rules = [[(left, top - i * row_h), (left + width, top - i * row_h)]
             for i in range(len(rows) + 1)]
    rules += [[(x, bottom), (x, top)] for x in xs]
    fig.add_artist(LineCollection(rules, colors="0.75", linewidths=0.5,
                                  transform=fig.transFigure, zorder=2))
    bold_cells = set(bold)
    for r, cells in enumerate(rows):
        y = top - (r + 0.5) * row_h
        for c, text in enumerate(cells):
            if not text:
                continue
            heavy = r == 0 or (r - 1, c) in bold_cells
            fig.text(xs[c] + CELL_PAD * (xs[c + 1] - xs[c]), y, text, fontsize=font,
                     ha="left", va="center", fontweight="bold" if heavy else "normal")


def draw(fig: Figure, reps: list[TrialReport], friction: FrictionReport | None,
         notes: list[str]) -> None:
    rows = headline_rows(reps)
    two = len(reps) == 2 and all(r.experiment == "visual-servo" for r in reps)
    header = ["", "unit"] + [r.label for r in reps] + (["difference (2 − 1)", "better"]
                                                       if two else [])
    body, bold = [], []
    for i, row in enumerate(rows):
        cells = [row.name, row.unit, *row.cells]
        if two:
            b = row.better
            cells += [row.difference(), reps[b].label if b is not None else ""]
            if b is not None:
                bold.append((i, 2 + b))
        body.append(cells)
    widths = [0.27, 0.05] + [0.19] * len(reps) + ([0.15, 0.17] if two else [])
    fr_rows = friction_rows(friction) if friction is not None and friction.joints else None
    gained = [r for r in reps if r.gains]
    notes = notes[:5]
    # fit everything between the title block and the footer: rows shrink if they must
    top, bottom = 0.885, 0.075
    fixed = (0.03 + (0.045 if fr_rows else 0.0) + 0.03 * len(gained) + 0.021 * len(notes)
             + 0.021 * len(definitions(rows)) + 0.02)
    rows_n = len(body) + 1 + (len(fr_rows[1]) + 1 if fr_rows else 0)
    row_h = min(0.028, max(0.017, (top - bottom - fixed) / max(rows_n, 1)))
    font = 9.0 if row_h >= 0.024 else 8.0
    height = row_h * (len(body) + 1)
    _table(fig, (st.LEFT, top - height, st.RIGHT - st.LEFT if two else 0.6, height), header,
           body, widths, bold, font)
    y = top - height - 0.03
    if fr_rows is not None:
        fh, fb = fr_rows
        fig.text(st.LEFT, y, "Identified friction (LuGre, eq. 35), per joint", fontsize=10,
                 fontweight="bold", va="top")
        h = row_h * (len(fb) + 1)
        _table(fig, (st.LEFT, y - 0.025 - h, st.RIGHT - st.LEFT, h), fh, fb,
               [0.06, 0.13, 0.13, 0.13, 0.14, 0.14, 0.14, 0.13], font=font)
        y = y - 0.045 - h
    for r in gained:
        text = "   ".join(f"{s} {v}{' ' + u if u else ''}" for s, v, u in r.gains)
        fig.text(st.LEFT, y, f"{r.label} ({r.controller}):  {text}", fontsize=7.8, va="top")
        y -= 0.03
    for line in definitions(rows):
        fig.text(st.LEFT, y, line, fontsize=7.8, color="0.25", va="top")
        y -= 0.021
    for i, note in enumerate(notes):
        fig.text(st.LEFT, y - 0.021 * i, "• " + note[:170], fontsize=8.5, color="0.25",
                 va="top")
