"""Check figures quoted in the docs against a fresh measurement, so quoted numbers cannot go stale.

Each entry names a doc, a pattern that finds the quoted numbers in its text, the measurement
that produces them and a tolerance. The script simulates the paper's trial with the shipped
configuration, measures, and prints doc | quoted | measured | verdict. A pattern that no longer
matches its doc is an error too (the sentence was reworded: update the entry with it).

    python benchmarks/docs_figures.py          # exit 0 when every quoted figure holds

``tests/test_docs_figures.py`` runs the same check on the test session's paper trial.

Covered: docs/replay.md (closed-loop replay of the paper's trial) and docs/sliding.md (the
camera fit). docs/testing.md says how to add more.
"""

from __future__ import annotations

import re
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vsctl.analysis.camera_fit import CameraFit, fit_camera
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.replay import closed_loop
from vsctl.sim.trial import simulate_to_file

ROOT = Path(__file__).resolve().parents[1]
Measured = dict[str, float]


@dataclass(frozen=True)
class Figure:
    doc: str
    pattern: str  # regex; each group is one quoted number, in the order of ``keys``
    keys: tuple[str, ...]
    tolerance: tuple[float, ...]  # absolute, one per key


def _num(x: str) -> float:
    return float(x.replace("−", "-").replace("+", ""))


FIGURES = (
    Figure("docs/replay.md",
           r"RMS pixel error ([\d.]+) → ([\d.]+) px, last 10 s ([\d.]+) → ([\d.]+)\s+px",
           ("orig_rms", "rep_rms", "orig_last10", "rep_last10"), (0.01, 0.01, 0.01, 0.01)),
    Figure("docs/sliding.md",
           r"α ([\d.]+) ± ([\d.]+) px/m \(true 800\), θ ([\d.]+) ± ([\d.]+) rad",
           ("alpha", "alpha_err", "theta", "theta_err"), (0.01, 0.01, 1e-5, 1e-5)),
    Figure("docs/sliding.md",
           r"L ([\d.]+) ±\s+([\d.]+) ms, 95 % ([\d.]+)–([\d.]+) ms, θ–latency correlation "
           r"([+−-][\d.]+), residual ([\d.]+) px",
           ("lat_ms", "lat_err_ms", "lat_lo_ms", "lat_hi_ms", "corr", "rms"),
           (0.01, 0.01, 0.01, 0.01, 0.01, 0.01)),
    Figure("docs/sliding.md",
           r"steady circle \(8 s on\), the fit gives ([\d.]+) ms, the interval is "
           r"([\d.]+)–([\d.]+) ms with correlation ([+−-][\d.]+)",
           ("circle_ms", "circle_lo_ms", "circle_hi_ms", "circle_corr"), (0.1, 0.1, 0.1, 0.01)),
)


def _camera(fit: CameraFit, prefix: str = "") -> Measured:
    lo, hi = fit.latency_interval_s
    return {f"{prefix}alpha": fit.alpha, f"{prefix}alpha_err": fit.stderr["alpha"],
            f"{prefix}theta": fit.theta, f"{prefix}theta_err": fit.stderr["theta"],
            f"{prefix}lat_ms": 1e3 * fit.latency_s,
            f"{prefix}lat_err_ms": 1e3 * fit.stderr["latency_s"],
            f"{prefix}lat_lo_ms": 1e3 * lo, f"{prefix}lat_hi_ms": 1e3 * hi,
            f"{prefix}corr": fit.latency_theta_corr, f"{prefix}rms": fit.residual_rms_px}


def measure(tmp: Path, paper: Path | None = None) -> Measured:
    """The figures, from ``paper`` (the paper's trial with the shipped configuration; simulated
    into ``tmp`` if not given)."""
    if paper is None:
        paper = tmp / "paper.mcap"
        simulate_to_file(load_config(), paper)
    out: Measured = {}
    cl = closed_loop(read_log(paper), (), (), None, tmp / "same.mcap")
    out.update(orig_rms=cl.original.rms_px, rep_rms=cl.replayed.rms_px,
               orig_last10=cl.original.rms_last10_px, rep_last10=cl.replayed.rms_last10_px)
    out.update(_camera(fit_camera(read_log(paper))))
    log = read_log(paper)
    cam = log.channel(S.TOPIC_CAMERA)
    cam["valid"][np.asarray(cam["t"]) < 8.0] = False
    circle = _camera(fit_camera(log))
    out.update(circle_ms=circle["lat_ms"], circle_lo_ms=circle["lat_lo_ms"],
               circle_hi_ms=circle["lat_hi_ms"],
               circle_corr=circle["corr"])
    return out


def check(measured: Measured, read: Callable[[str], str],
          figures: tuple[Figure, ...] = FIGURES) -> tuple[list[str], bool]:
    """One line a quoted figure and whether all hold; ``read`` gives a doc's text."""
    lines, ok = [], True
    for fig in figures:
        m = re.search(fig.pattern.replace(" ", r"\s+"), read(fig.doc))  # any line break
        if m is None:
            lines.append(f"{fig.doc}: pattern not found: {fig.pattern!r} — ERROR")
            ok = False
            continue
        for key, quoted, tol in zip(fig.keys, m.groups(), fig.tolerance, strict=True):
            value = measured[key]
            good = abs(_num(quoted) - value) <= tol
            ok &= good
            lines.append(f"{fig.doc:16s} {key:13s} quoted {quoted:>9s}  measured {value:<11.6g}"
                         f"  {'ok' if good else 'STALE'}")
    return lines, ok


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="vsctl-docs-") as tmp:
        measured = measure(Path(tmp))
    lines, ok = check(measured, lambda doc: (ROOT / doc).read_text("utf-8"))
    print("\n".join(lines))
    print("every quoted figure holds" if ok else "some quoted figures are stale")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
