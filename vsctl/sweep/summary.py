"""The end of a sweep: a summary table and a plot of each metric against the swept parameters."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from vsctl.outputs import atomic_output


def ok_rows(table: pd.DataFrame) -> pd.Series:
    """Rows without an error (CSV reads an empty error column as NaN)."""
    if "error" not in table:
        return pd.Series(True, index=table.index)
    err = table["error"]
    return err.isna() | (err.astype("object") == "")


def summary_text(table: pd.DataFrame, metrics: tuple[str, ...], top: int = 8) -> str:
    ok = table[ok_rows(table)]
    lines = [f"{len(ok)} cases succeeded, {len(table) - len(ok)} failed"]
    if len(ok) == 0 or not metrics:
        return "\n".join(lines)
    first = metrics[0]
    cols = [c for c in ok.columns if c not in ("case_id", "error", "wall_s", "worker_pid")]
    best = ok.sort_values(first).head(top)[cols]
    lines.append(f"best {min(top, len(ok))} by {first}:")
    lines.append(best.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    return "\n".join(lines)


def plot_sweep(table: pd.DataFrame, metrics: tuple[str, ...], swept: list[str],
               out: Path) -> Path | None:
    """Scatter of every metric against every swept column; None if nothing to draw. Drawn
    on a figure of its own by matplotlib's Agg canvas (no pyplot: matplotlib's backend and
    figures stay as they were)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = table[ok_rows(table)]
    xcols = [c for c in ok.columns if any(c == s or c.startswith(s + "_") for s in swept)
             and pd.api.types.is_numeric_dtype(ok[c])]
    if len(ok) == 0 or not xcols or not metrics:
        return None
    fig = Figure(figsize=(3.2 * len(xcols) + 1, 2.6 * len(metrics) + 0.5))
    FigureCanvasAgg(fig)  # the figure draws on it
    axes = fig.subplots(len(metrics), len(xcols), squeeze=False)
    for i, m in enumerate(metrics):
        for j, x in enumerate(xcols):
            ax = axes[i][j]
            ax.plot(ok[x], ok[m], "o", ms=4)
            ax.set_xlabel(x)
            ax.set_ylabel(m)
            ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_output(out, force=True, suffix=".partial.png") as tmp:
        fig.savefig(tmp, format="png")
    return out
