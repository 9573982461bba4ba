"""Drawing the report: one function per page, from :mod:`vsctl.report.data` results only.

Vector PDF (matplotlib's pdf backend), A4 landscape, units on every axis. Long signals are
decimated for drawing (at most ``MAX_POINTS`` per line, keeping each bucket's extremes); the
metrics on the summary page are computed on the full data.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from numpy.typing import NDArray

from vsctl import __version__
from vsctl.analysis.tracking import TrackingSummary
from vsctl.report.data import TrialReport

A4 = (11.69, 8.27)
MAX_POINTS = 4000
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
plt.rcParams.update({"font.size": 10, "axes.grid": True, "grid.alpha": 0.3,
                     "axes.titlesize": 11, "figure.titlesize": 14, "pdf.fonttype": 42,
                     "lines.linewidth": 1.0})


def decimate(t: NDArray[Any], y: NDArray[Any], n: int = MAX_POINTS) -> tuple[NDArray[Any],
                                                                             NDArray[Any]]:
    """Min/max decimation for drawing: buckets of equal length, each drawn by its extremes."""
    if len(t) <= n:
        return t, y
    k = math.ceil(len(t) / (n // 2))
    m = (len(t) // k) * k
    tb = t[:m].reshape(-1, k)
    yb = y[:m].reshape(-1, k)
    lo = np.argmin(yb, axis=1)
    hi = np.argmax(yb, axis=1)
    rows = np.arange(len(yb))
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return tt, yy


def _page(title: str, subtitle: str = "") -> Figure:
    fig = plt.figure(figsize=A4)
    fig.suptitle(title, x=0.05, ha="left", fontweight="bold")
    if subtitle:
        fig.text(0.05, 0.925, subtitle, fontsize=9, color="0.35")
    fig.text(0.95, 0.02, f"vsctl {__version__}", ha="right", fontsize=8, color="0.5")
    return fig


def _fmt(x: float | None, spec: str = ".3f") -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(
        x, spec)


def summary_page(pdf: PdfPages, reps: list[TrialReport]) -> None:
    fig = _page("Trial summary", " · ".join(r.info.path for r in reps))
    y = 0.86
    for r in reps:
        m = r.metadata
        lines = [
            (f"{r.label}", "bold"),
            (f"experiment {m.get('experiment', '?')}   source {m.get('source', '?')}"
             f"   rig {m.get('rig_id', '?')}   started {m.get('started_at', '?')}", None),
            (f"controller {r.controller}   "
             + "   ".join(f"{k} {v}" for k, v in r.gains.items()), None),
            (f"duration {r.info.duration_s:.2f} s   file "
             f"{'complete' if r.info.complete else 'DAMAGED'}   lost samples "
             f"{r.lost_samples}   warnings {r.warnings}", None),
        ]
        for text, weight in lines:
            fig.text(0.05, y, text, fontsize=10, fontweight=weight or "normal", wrap=True)
            y -= 0.035
        y -= 0.01
    rows: list[tuple[str, Callable[[TrackingSummary], str]]] = [
            ("RMS pixel error, whole servo (px)", lambda t: _fmt(t.rms_px)),
            ("RMS pixel error, last 10 s (px)", lambda t: _fmt(t.rms_last10_px)),
            ("max pixel error, last 10 s (px)", lambda t: _fmt(t.max_last10_px)),
            ("max pixel error (px)", lambda t: _fmt(t.max_px)),
            ("within 2 px from (s)", lambda t: _fmt(t.convergence_s, ".2f")),
            ("max |τ1| / limit (N·m)", lambda t: f"{t.max_abs_tau[0]:.3f} / {t.tau_max[0]:g}"),
            ("max |τ2| / limit (N·m)", lambda t: f"{t.max_abs_tau[1]:.3f} / {t.tau_max[1]:g}"),
            ("saturated ticks", lambda t: f"{t.saturated_ticks} "
                                          f"({100 * t.saturated_fraction:.2f} %)"),
            ("invalid frames", lambda t: str(t.frames_invalid))]
    tracked = [r for r in reps if r.tracking is not None]
    if tracked:
        ax = fig.add_axes((0.05, 0.08, 0.9, max(0.1, y - 0.12)))
        ax.axis("off")
        cells = [[name] + [fn(r.tracking) for r in tracked if r.tracking is not None]
                 for name, fn in rows]
        extra = [["lost samples"] + [str(r.lost_samples) for r in tracked],
                 ["warnings and errors (events)"] + [str(r.warnings) for r in tracked]]
        table = ax.table(cellText=cells + extra, colLabels=["metric"] + [r.label for r in tracked],
                         loc="upper left", cellLoc="left", colLoc="left")
        table.auto_set_font_size(False)
        table.set_fontsize(10)
        table.scale(1, 1.5)
    notes = [n for r in reps for n in r.notes]
    for i, note in enumerate(notes[:4]):
        fig.text(0.05, 0.05 + 0.025 * i, note, fontsize=8, color="0.4")
    pdf.savefig(fig)  # type: ignore[no-untyped-call]
    plt.close(fig)


def image_plane_page(pdf: PdfPages, reps: list[TrialReport]) -> None:
    fig = _page("Image plane", "landmark path as the camera sees it (v grows downwards)")
    ax = fig.add_subplot(1, 1, 1)
    first = reps[0]
    if first.desired_path is not None:
        ax.plot(first.desired_path[:, 0], first.desired_path[:, 1], "k--", lw=1.5,
                label="desired")
    for i, r in enumerate(reps):
        if r.pixels is not None:
            ax.plot(r.pixels.xs[:, 0], r.pixels.xs[:, 1], ".", ms=2.5, color=COLORS[i],
                    label=f"{r.label} (frames)")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.invert_yaxis()
    ax.legend(loc="best")
    pdf.savefig(fig)  # type: ignore[no-untyped-call]
    plt.close(fig)


def pixel_error_page(pdf: PdfPages, reps: list[TrialReport]) -> None:
    fig = _page("Pixel error", "each frame against the desired position at its capture time")
    axes = fig.subplots(3, 1, sharex=True)
    for i, r in enumerate(reps):
        if r.pixels is None:
            continue
        p = r.pixels
        for ax, y, name in zip(axes, (p.error[:, 0], p.error[:, 1], p.norm),
                               ("u error (px)", "v error (px)", "|error| (px)"), strict=True):
            ax.plot(p.t, y, color=COLORS[i], label=r.label)
            ax.set_ylabel(name)
    for ax in axes:
        ax.axhline(1.0, color="0.3", ls=":", lw=1)
        if ax is not axes[2]:
            ax.axhline(-1.0, color="0.3", ls=":", lw=1)
    axes[2].text(0.99, 0.9, "1-pixel floor (dotted)", transform=axes[2].transAxes,
                 ha="right", fontsize=8, color="0.3")
    axes[2].set_yscale("log")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(loc="upper right")
    pdf.savefig(fig)  # type: ignore[no-untyped-call]
    plt.close(fig)


def joints_page(pdf: PdfPages, reps: list[TrialReport]) -> None:
    fig = _page("Joints", "actual angles and the desired ones (image trajectory through the "
                "nominal camera and inverse kinematics)")
    axes = fig.subplots(2, 2, sharex=True)
    for i, r in enumerate(reps):
        j = r.joints
        if j is None:
            continue
        step = max(1, len(j.t) // 3000)
        for k in range(2):
            axes[0, k].plot(*decimate(j.t, j.q[:, k]), color=COLORS[i], label=f"{r.label}")
            if j.q_desired is not None:
                td = j.t[::step][: len(j.q_desired)]
                axes[0, k].plot(td, j.q_desired[:, k], "k--", lw=1,
                                label="desired" if i == 0 else None)
                err = j.q[::step][: len(j.q_desired), k] - j.q_desired[:, k]
                axes[1, k].plot(td, 1e3 * err, color=COLORS[i])
            axes[0, k].set_ylabel(f"q{k + 1} (rad)")
            axes[1, k].set_ylabel(f"q{k + 1} − q{k + 1},d (mrad)")
            axes[1, k].set_xlabel("t (s)")
    axes[0, 0].legend(loc="best")
    pdf.savefig(fig)  # type: ignore[no-untyped-call]
    plt.close(fig)


def torque_velocity_page(pdf: PdfPages, reps: list[TrialReport]) -> None:
    fig = _page("Torques and velocity", "torque sent (limits dashed, saturated ticks marked); "
                "the rig's velocity estimate against the best offline one")
    axes = fig.subplots(2, 2, sharex=True)
    for i, r in enumerate(reps):
        j = r.joints
        if j is None:
            continue
        for k in range(2):
            ax = axes[0, k]
            ax.plot(*decimate(j.t, j.tau[:, k]), color=COLORS[i], label=r.label)
            if i == 0:
                for s in (1, -1):
                    ax.axhline(s * j.tau_max[k], color="k", ls="--", lw=1)
            if j.saturated.any():
                ax.plot(j.t[j.saturated], j.tau[j.saturated, k], "x", color="k", ms=4,
                        label="saturated")
            ax.set_ylabel(f"τ{k + 1} (N·m)")
            lim = max(1e-3, 1.2 * float(np.max(np.abs(j.tau[:, k]))))
            ax.set_ylim(-lim, lim)
            ax = axes[1, k]
            if i == 0:
                ax.plot(*decimate(j.t, j.qd_rig[:, k]), color="0.6", label="rig qd")
                ax.plot(*decimate(j.t, j.qd_best[:, k]), color="k", lw=0.8,
                        label=f"offline ({j.best_method})")
            ax.set_ylabel(f"q̇{k + 1} (rad/s)")
            ax.set_xlabel("t (s)")
    axes[0, 0].legend(loc="upper right")
    axes[1, 0].legend(loc="upper right")
    pdf.savefig(fig)  # type: ignore[no-untyped-call]
    plt.close(fig)


def internals_page(pdf: PdfPages, reps: list[TrialReport]) -> None:
    fig = _page("Controller internals", "Ssδ (visual error surface), Ŝq (joint surface) and "
                "the adapted parameters Θ̂")
    axes = fig.subplots(3, 1, sharex=True)
    for i, r in enumerate(reps):
        c = r.internals
        if c is None:
            continue
        for k, style in ((0, "-"), (1, "--")):
            axes[0].plot(*decimate(c.t, c.s_sdelta[:, k]), style, color=COLORS[i],
                         label=f"{r.label} {'uv'[k]}")
            axes[1].plot(*decimate(c.t, c.sq_hat[:, k]), style, color=COLORS[i],
                         label=f"{r.label} joint {k + 1}")
        for p in range(c.theta_hat.shape[1]):
            axes[2].plot(*decimate(c.t, c.theta_hat[:, p]), color=COLORS[i], alpha=0.4 + 0.6 *
                         (p / max(1, c.theta_hat.shape[1] - 1)))
    axes[0].set_ylabel("Ssδ (px/s)")
    axes[1].set_ylabel("Ŝq (rad/s)")
    axes[2].set_ylabel("Θ̂ (SI)")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(loc="upper right", ncol=2, fontsize=8)
    axes[1].legend(loc="upper right", ncol=2, fontsize=8)
    pdf.savefig(fig)  # type: ignore[no-untyped-call]
    plt.close(fig)


def sliding_page(pdf: PdfPages, reps: list[TrialReport]) -> None:
    fig = _page("Sliding condition", "ε4 (the term γs2·sign(Ssδ) must dominate, equivalent-"
                "control view, docs/sliding.md) against γs2, per image axis")
    axes = fig.subplots(2, 1, sharex=True)
    for i, r in enumerate(reps):
        sc = r.sliding
        if sc is None:
            continue
        for k in range(2):
            ax = axes[k]
            ax.plot(*decimate(sc.t, np.abs(sc.eps4[:, k])), color=COLORS[i], lw=0.7,
                    label=f"{r.label}: |ε4| (p99 {sc.eps4_p99[k]:.0f})")
            ax.axhline(sc.gamma_s2[k], color=COLORS[i], ls="--",
                       label=f"{r.label}: γs2 = {sc.gamma_s2[k]:g}"
                             f" ({'holds' if sc.holds else 'does not hold'})")
            ax.set_ylabel(f"{'uv'[k]} axis (px/s²)")
            ax.set_yscale("symlog", linthresh=1.0)
    axes[1].set_xlabel("t (s)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].legend(loc="upper right", fontsize=8)
    pdf.savefig(fig)  # type: ignore[no-untyped-call]
    plt.close(fig)


def _stribeck(v: NDArray[np.float64], fc: float, fs: float, vs: float, s2: float
              ) -> NDArray[np.float64]:
    return np.asarray(np.sign(v) * (fc + (fs - fc) * np.exp(-((v / vs) ** 2))) + s2 * v)


def friction_page(pdf: PdfPages, r: TrialReport) -> None:
    fr = r.friction
    assert fr is not None
    fig = _page("Friction sweep", "plateau torque against plateau velocity; the fitted static "
                "map (band: ±2 standard errors of Fc, Fs); rejected plateaus as crosses")
    axes = fig.subplots(1, len(fr.joints), squeeze=False)[0]
    for ax, j in zip(axes, fr.joints, strict=True):
        used = [p for p in j.plateaus if p.rejected is None]
        rej = [p for p in j.plateaus if p.rejected is not None]
        ax.plot([p.velocity for p in used], [p.torque for p in used], "o", ms=4,
                color=COLORS[0], label="plateaus used")
        if rej:
            ax.plot([p.velocity for p in rej], [p.torque for p in rej], "x", ms=6,
                    color=COLORS[1], label="rejected")
        e = j.params
        vmax = max(abs(p.velocity) for p in j.plateaus)
        v = np.concatenate([-np.geomspace(vmax, 1e-4, 300), np.geomspace(1e-4, vmax, 300)])

        vs, s2 = e["vs"].value, e["sigma2"].value
        ax.plot(v, _stribeck(v, e["fc"].value, e["fs"].value, vs, s2), "k-", label="fit")
        dfc = 2 * (e["fc"].stderr or 0.0)
        dfs = 2 * (e["fs"].stderr or 0.0)
        ax.fill_between(v, _stribeck(v, e["fc"].value - dfc, e["fs"].value - dfs, vs, s2),
                        _stribeck(v, e["fc"].value + dfc, e["fs"].value + dfs, vs, s2),
                        color="0.7", alpha=0.5)
        ax.set_xscale("symlog", linthresh=0.01)
        ax.set_xlabel(f"q̇{j.joint} (rad/s)")
        ax.set_ylabel(f"τ{j.joint} (N·m)")
        ax.set_title(f"joint {j.joint}: Fc {e['fc'].value:.3f}, Fs {e['fs'].value:.3f} "
                     f"({e['fs'].status}), vs {e['vs'].value:.3g}, σ2 {e['sigma2'].value:.3f}")
        ax.legend(loc="upper left", fontsize=8)
    pdf.savefig(fig)  # type: ignore[no-untyped-call]
    plt.close(fig)


def write_pdf(path: Path, reps: list[TrialReport]) -> list[str]:
    """Draw every page whose analysis exists; returns the page titles in order."""
    titles: list[str] = []
    meta = {"Title": "vsctl trial report", "Creator": f"vsctl {__version__}",
            "Subject": ", ".join(r.info.path for r in reps)}
    with PdfPages(path, metadata=meta) as pdf:
        summary_page(pdf, reps)
        titles.append("Trial summary")
        if any(r.pixels is not None for r in reps):
            image_plane_page(pdf, reps)
            pixel_error_page(pdf, reps)
            titles += ["Image plane", "Pixel error"]
        if any(r.joints is not None for r in reps):
            joints_page(pdf, reps)
            torque_velocity_page(pdf, reps)
            titles += ["Joints", "Torques and velocity"]
        if any(r.internals is not None for r in reps):
            internals_page(pdf, reps)
            titles.append("Controller internals")
        if any(r.sliding is not None for r in reps):
            sliding_page(pdf, reps)
            titles.append("Sliding condition")
        for r in reps:
            if r.friction is not None:
                friction_page(pdf, r)
                titles.append("Friction sweep")
    return titles
