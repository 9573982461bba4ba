"""Pages of visual-servo trials, one function each: (trials, footer) → Figure.

Rules every page keeps: a trial has one colour on every page (``TRIAL_COLORS``: blue the
first, vermillion the second; no other series is drawn in either), so compared trials are
overlaid on shared axes wherever one quantity of both is drawn, with a difference panel
(second − first) where the difference is the point; pages of what happens inside one
controller (velocity estimates, internals, sliding) keep one column a trial. Every time axis
is trial time from 0 to the longest trial's end, the servo start (end of the PD
initialisation) dotted; every axis is labelled with its unit."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from numpy.typing import NDArray

from vsctl.analysis.sliding import SlidingCheck
from vsctl.report import style as st
from vsctl.report.data import SlidingEnvelope, TrialReport

LAST_S = 10.0  # the summary's "last 10 s" window, shaded where errors are drawn
# series inside one trial (joints, image axes, parameters): never a trial's colour
AXIS_COLORS = (st.BLACK, st.GREEN)  # u axis / joint 1, v axis / joint 2
PARAM_COLORS = (st.BLACK, st.GREEN, st.PURPLE, st.SKY, st.YELLOW)
ZOOM_BEFORE_S, ZOOM_AFTER_S = 0.3, 0.8  # a reversal's zoom window
MAX_ZOOMS = 6
T = TypeVar("T")


def color(c: int) -> str:
    """The colour of the trial in column / position ``c`` on every page."""
    return st.TRIAL_COLORS[c % 2]


def _time_axis(ax: Axes, reps: Sequence[TrialReport], label: bool = True) -> None:
    """Every time axis: trial time from 0 to the longest trial's end, each servo start dotted."""
    ax.set_xlim(0.0, max((r.t_end for r in reps), default=1.0) or 1.0)
    for start in sorted({r.servo_start for r in reps if r.servo_start > 0}):
        st.reference(ax.axvline(start, color=st.GREY, ls=":", lw=1))
    if label:
        ax.set_xlabel("trial time t (s)")


def _stack(title: str, subtitle: str, footer: str, rows: int,
           ratios: Sequence[float] | None = None) -> tuple[Figure, list[Axes]]:
    """A page of ``rows`` panels one above the other sharing the time axis (trials overlaid)."""
    fig = st.new_page(title, subtitle, footer)
    gs = fig.add_gridspec(rows, 1, height_ratios=ratios, hspace=0.3)
    axes: list[Axes] = []
    for k in range(rows):
        axes.append(fig.add_subplot(gs[k, 0], sharex=axes[0] if axes else None))
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    return fig, axes


def _every(reps: Sequence[TrialReport], get: Callable[[TrialReport], T | None]) -> list[T]:
    """``get`` of each trial: a page is planned only for trials that all have its data
    (:func:`vsctl.report.pdf.plan`); ValueError if one has not (a bug)."""
    data = [d for d in map(get, reps) if d is not None]
    if len(data) != len(reps):
        raise ValueError("a report page drawn for a trial without its data")
    return data


def _columns(axes: NDArray[Any], reps: list[TrialReport], get: Callable[[TrialReport], T | None]
             ) -> Iterator[tuple[int, TrialReport, T, str]]:
    """(column, trial, its data, its colour) of each trial (:func:`_every`); each column's
    panels get the common time axis, the bottom one labelled."""
    for c, (r, data) in enumerate(zip(reps, _every(reps, get), strict=True)):
        yield c, r, data, color(c)
        for ax in axes[:, c]:
            _time_axis(ax, reps, label=ax is axes[-1, c])


def _finish(fig: Figure, axes: NDArray[Any], reps: list[TrialReport], ylabels: Sequence[str],
            handles: Sequence[Any]) -> Figure:
    """Row labels on the first column, trial names above the columns (when trials are
    compared), the page's legend."""
    for row, text in enumerate(ylabels):
        axes[row, 0].set_ylabel(text)
    for c, r in enumerate(reps if len(reps) > 1 else []):
        axes[0, c].set_title(r.label, color=color(c), fontweight="bold")
    st.legend_above(fig, handles)
    return fig


def _trial_lines(reps: list[TrialReport]) -> list[Any]:
    return [st.line(color(c), r.label) for c, r in enumerate(reps)]


def _servo_handle() -> Any:
    return st.line(st.GREY, "servo start", ":", lw=1.0)


def _difference(t1: NDArray[Any], y1: NDArray[Any], t2: NDArray[Any], y2: NDArray[Any]
                ) -> tuple[NDArray[Any], NDArray[Any]]:
    """y2 − y1 at the first trial's times inside both trials' spans (the second trial's values
    interpolated linearly; frames of one camera rate fall on the same times)."""
    keep = (t1 >= t2[0]) & (t1 <= t2[-1])
    return t1[keep], np.interp(t1[keep], t2, y2) - y1[keep]


def image_plane(reps: list[TrialReport], footer: str) -> Figure:
    fig = st.new_page("Image plane", "each valid frame of the visual-servo phase against the "
                      "desired circle (v grows downwards); right: u and v over time", footer)
    gs = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.35), wspace=0.22, hspace=0.3)
    plane = fig.add_subplot(gs[:, 0])
    series = [fig.add_subplot(gs[0, 1])]
    series.append(fig.add_subplot(gs[1, 1], sharex=series[0]))
    series[0].tick_params(labelbottom=False)
    pixels = _every(reps, lambda r: r.pixels)
    for c, p in enumerate(pixels):
        plane.plot(p.xs[:, 0], p.xs[:, 1], ".", ms=2.5, color=color(c))
        for k in range(2):
            series[k].plot(p.t, p.xs[:, k], color=color(c), lw=0.9)
    path = reps[0].desired_path
    if path is not None:
        plane.plot(path[:, 0], path[:, 1], color=st.BLACK, ls="--", lw=1.2)
    for k in range(2):
        series[k].plot(pixels[0].t, pixels[0].xsd[:, k], color=st.BLACK, ls="--", lw=1.0)
        series[k].set_ylabel(f"{'uv'[k]} (px)")
        _time_axis(series[k], reps, label=k == 1)
    plane.set_xlabel("u (px)")
    plane.set_ylabel("v (px)")
    plane.set_aspect("equal", adjustable="datalim")
    plane.invert_yaxis()
    series[1].invert_yaxis()
    st.legend_above(fig, [st.line(st.BLACK, "desired", "--")]
                    + [st.line(color(c), f"{r.label}: frames", "", marker=".")
                       for c, r in enumerate(reps)] + [_servo_handle()])
    return fig


def pixel_error(reps: list[TrialReport], footer: str) -> Figure:
    pixels = _every(reps, lambda r: r.pixels)
    two = len(reps) == 2
    fig, axes = _stack("Pixel error", "each valid frame against the desired position at its "
                       f"capture time; shaded: the last {LAST_S:g} s"
                       + ("; bottom: |error| of trial 2 less trial 1's" if two else ""),
                       footer, 4 if two else 3,
                       (1.0, 1.0, 1.2, 0.9) if two else None)
    for c, p in enumerate(pixels):
        for row, y in enumerate((p.error[:, 0], p.error[:, 1], p.norm)):
            axes[row].plot(*st.decimate(p.t, y), color=color(c), lw=0.9)
        axes[2].axvspan(float(p.t[-1]) - LAST_S, float(p.t[-1]), color=st.SKY, alpha=0.12, lw=0,
                        zorder=0)
    for row, ax in enumerate(axes[:3]):
        st.hline(ax, 1.0, color=st.GREY, ls=":", lw=1)
        if row < 2:
            st.hline(ax, -1.0, color=st.GREY, ls=":", lw=1)
    axes[2].set_yscale("log")
    st.plain_log_ticks(axes[2])
    labels = ["u error (px)", "v error (px)", "|error| (px)"]
    if two:
        p1, p2 = pixels
        td, d = _difference(p1.t, p1.norm, p2.t, p2.norm)
        axes[3].plot(*st.decimate(td, d), color=st.BLACK, lw=0.8)
        st.hline(axes[3], 0.0, color=st.GREY, lw=0.8)
        labels.append("|error| 2 − 1 (px)")
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        _time_axis(ax, reps, label=ax is axes[-1])
    handles = [*_trial_lines(reps), st.line(st.GREY, "±1 px", ":"),
               st.patch(st.SKY, f"last {LAST_S:g} s", 0.25)]
    if two:
        handles.insert(len(reps), st.line(st.BLACK, "2 − 1"))
    else:
        handles.append(_servo_handle())
    st.legend_above(fig, handles)
    return fig


def joints(reps: list[TrialReport], footer: str) -> Figure:
    series = _every(reps, lambda r: r.joints)
    desired = [j.desired for j in series if j.desired is not None]
    two = len(reps) == 2 and len(desired) == 2
    rows = 2 + (2 if desired else 0) + (1 if two else 0)
    note = ("; bottom: the second trial's |error| less the first's" if two else "" if desired
            else "; no desired angles: the circle leaves the configured arm's reach")
    fig, axes = _stack("Joint angles", "encoder against the desired angles (the circle through "
                       f"the configured arm's inverse kinematics){note}", footer, rows)
    for c, j in enumerate(series):
        for k in range(2):
            axes[k].plot(*st.decimate(j.t, j.q[:, k]), color=color(c))
            if j.desired is not None:
                axes[2 + k].plot(j.desired.t, 1e3 * j.desired.error[:, k], color=color(c),
                                 lw=0.9)
    labels = ["q1 (rad)", "q2 (rad)"]
    if desired:
        for k in range(2):
            axes[k].plot(desired[0].t, desired[0].q[:, k], color=st.BLACK, ls="--", lw=1)
            st.hline(axes[2 + k], 0.0, color=st.GREY, lw=0.8)
        labels += ["q1 − q1,d (mrad)", "q2 − q2,d (mrad)"]
    if two:
        a, b = desired
        for k in range(2):
            td, d = _difference(a.t, np.abs(a.error[:, k]), b.t, np.abs(b.error[:, k]))
            axes[4].plot(td, 1e3 * d, color=AXIS_COLORS[k], lw=0.8)
        st.hline(axes[4], 0.0, color=st.GREY, lw=0.8)
        labels.append("|error| 2 − 1 (mrad)")
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        _time_axis(ax, reps, label=ax is axes[-1])
    handles = [*_trial_lines(reps), st.line(st.BLACK, "desired", "--")]
    if two:
        handles += [st.line(AXIS_COLORS[k], f"joint {k + 1}: 2 − 1") for k in range(2)]
    else:
        handles.append(_servo_handle())
    st.legend_above(fig, handles)
    return fig


def torques(reps: list[TrialReport], footer: str) -> Figure:
    fig, axes = _stack("Torques", "torque sent to each joint on the scale of its limit (dashed); "
                       "ticks whose demand exceeded the limit are marked on the limit", footer, 2)
    series = _every(reps, lambda r: r.joints)
    boxes: list[list[str]] = [[], []]
    lims = [max(j.tau_max[k] for j in series) for k in range(2)]
    for c, (r, j) in enumerate(zip(reps, series, strict=True)):
        sat = j.saturated
        for k in range(2):
            ax = axes[k]
            lim = j.tau_max[k]
            ax.plot(*st.decimate(j.t, j.tau[:, k]), color=color(c), lw=0.8)
            if sat[:, k].any():
                idx = st.thin_marks(j.t, sat[:, k], np.sign(j.tau_demand[:, k]))
                ax.plot(j.t[idx], np.sign(j.tau_demand[idx, k]) * lim, "v", ms=5,
                        color=color(c), mec=st.BLACK, zorder=5)
            peak = float(np.max(np.abs(j.tau[:, k])))
            boxes[k].append(f"{r.label}: max |τ{k + 1}| {st.fmt(peak, '.3f')} N·m = "
                            f"{100 * peak / lim:.0f} % of {lim:g} N·m; "
                            f"{int(sat[:, k].sum())} saturated ticks")
    for k, ax in enumerate(axes):
        for s in (1.0, -1.0):
            st.hline(ax, s * lims[k], color=st.ORANGE, ls="--", lw=1.4)
        ax.text(0.01, 0.98, "\n".join(boxes[k]), transform=ax.transAxes, fontsize=8.5,
                va="top", bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
        ax.set_ylim(-1.3 * lims[k], 1.3 * lims[k])
        ax.set_ylabel(f"τ{k + 1} (N·m)")
        _time_axis(ax, reps, label=k == 1)
    handles = [*_trial_lines(reps), st.line(st.ORANGE, "torque limit ±τmax", "--"),
               _servo_handle()]
    if any(j.saturated.any() for j in series):
        handles.append(st.line(st.GREY, "saturated tick", "", marker="v"))
    st.legend_above(fig, handles)
    return fig


def velocity(reps: list[TrialReport], footer: str) -> Figure:
    method = _every(reps, lambda r: r.joints)[0].best_method
    fig = st.new_page("Joint velocity", "the rig's causal estimate (logged q̇, black) against "
                      f"the offline {method} smoother of the encoder counts, and their "
                      "difference", footer)
    axes = st.grid(fig, 4, len(reps))
    for c, _, j, col in _columns(axes, reps, lambda r: r.joints):
        for k in range(2):
            ax = axes[k, c]
            ax.plot(*st.decimate(j.t, j.qd_rig[:, k]), color=st.BLACK, lw=0.9, alpha=0.6)
            ax.plot(*st.decimate(j.t, j.qd_best[:, k]), color=col, lw=0.9)
            axes[2 + k, c].plot(*st.decimate(j.t, j.qd_rig[:, k] - j.qd_best[:, k]),
                                color=st.GREY, lw=0.6)
    return _finish(fig, axes, reps, ["q̇1 (rad/s)", "q̇2 (rad/s)",
                                     "Δq̇1 (rad/s)\nrig − offline", "Δq̇2 (rad/s)\nrig − offline"],
                   [st.line(st.BLACK, "rig estimate (logged)"),
                    *[st.line(color(c), f"{r.label}: offline ({method})")
                      for c, r in enumerate(reps)],
                    st.line(st.GREY, "rig − offline"), _servo_handle()])


def internals(reps: list[TrialReport], footer: str) -> Figure:
    series = _every(reps, lambda r: r.internals)
    friction = any(ci.theta_hat.shape[1] > ci.rigid for ci in series)
    fig = st.new_page("Controller internals", "the visual error surface Ssδ, the joint surface "
                      "Ŝq (eq. 17), the adapted Θ̂ = [Θ̂b, Θ̂f] (eq. 44, from 0) against their "
                      "references (dashed)", footer)
    axes = st.grid(fig, 5 if friction else 3, len(reps))
    # Θ̂ rows: (columns of Θ̂ of a trial, unit, name, what the reference is); each row drawn in
    # one power of 1000 of its unit
    # (a unit's "{p}" is the row's power of 1000: θ4, θ5 of the vertical plane are in kg·m)
    rigid_unit = "kg·m²" if all(ci.rigid <= 3 for ci in series) else "kg·m² (θ4, θ5: {p}kg·m)"
    rows: list[tuple[Callable[[Any], list[int]], str, str, str]] = [
        (lambda ci: list(range(ci.rigid)), rigid_unit, "Θ̂b", "θb of the arm")]
    if friction:
        rows += [(lambda ci: list(range(ci.rigid, ci.theta_hat.shape[1]))[0::2], "N·m·s/rad",
                  "Θ̂f, |q̇|", "σ2 of each joint's friction"),
                 (lambda ci: list(range(ci.rigid, ci.theta_hat.shape[1]))[1::2], "N·m",
                  "Θ̂f, const.", "Fc of each joint's friction")]
    scales = [st.unit_scale(max((float(np.max(np.abs(ci.theta_hat[:, pick(ci)])))
                                 for ci in series if pick(ci)), default=0.0))
              for pick, *_ in rows]
    beside: list[tuple[Axes, list[Any]]] = []  # Θ̂ panels and their lines, named beside
    for c, r, ci, _ in _columns(axes, reps, lambda r: r.internals):
        for row, y in enumerate((ci.s_sdelta, ci.sq_hat)):
            for k in range(2):
                axes[row, c].plot(*st.decimate(ci.t, y[:, k]), color=AXIS_COLORS[k], lw=0.7)
        ref = r.theta_reference
        for row, ((pick, unit, _, what), (factor, _)) in enumerate(zip(rows, scales,
                                                                       strict=True), start=2):
            ax, cols = axes[row, c], pick(ci)
            if not cols:
                ax.axis("off")
                ax.text(0.5, 0.5, f"{r.controller}: no friction compensation (no Θ̂f)",
                        ha="center", va="center", transform=ax.transAxes, fontsize=9)
                continue
            lines = []
            off_scale = []
            peak = max(float(np.max(np.abs(ci.theta_hat[:, p]))) for p in cols) / factor
            for n, p in enumerate(cols):
                col = PARAM_COLORS[n % len(PARAM_COLORS)]
                lines.append(ax.plot(*st.decimate(ci.t, ci.theta_hat[:, p] / factor),
                                     color=col, lw=1.1, label=ci.theta_names[p])[0])
                value = ref.values[p] if ref is not None and p < len(ref.values) else None
                if value is None:
                    continue
                scaled = value / factor
                both = row > 2  # Θ̂f: the friction's scale on either sign (Yf acts on Ŝq)
                if abs(scaled) <= 3.0 * max(peak, 1e-30):
                    for sign in ((1.0, -1.0) if both else (1.0,)):
                        st.hline(ax, sign * scaled, color=col, ls="--", lw=0.9)
                else:
                    off_scale.append(f"{'±' if both else ''}{st.fmt(value, '.3g')}")
            if ref is not None:
                text = f"dashed: {ref.source} {what}"
                if off_scale:
                    text += (f"; off scale (> 3× the estimates): {', '.join(off_scale)} "
                             f"{unit.format(p='')}")
                ax.text(0.01, 0.97, text, transform=ax.transAxes, fontsize=7.5, va="top",
                        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
            beside.append((ax, lines))
    for row in range(2, 2 + len(rows)):  # a strip above the data for the references' note
        lo, hi = axes[row, 0].get_ylim()
        axes[row, 0].set_ylim(lo, hi + 0.35 * (hi - lo))
    ylabels = ["Ssδ (px/s)", "Ŝq (rad/s)"] + [
        f"{name} ({prefix}{unit.format(p=prefix)})"
        for (_, unit, name, _), (_, prefix) in zip(rows, scales, strict=True)]
    _finish(fig, axes, reps, ylabels, [st.line(AXIS_COLORS[0], "u axis / joint 1"),
                                       st.line(AXIS_COLORS[1], "v axis / joint 2"),
                                       _servo_handle()])
    fig.subplots_adjust(right=0.9)
    for ax, lines in beside:
        st.legend_beside(fig, ax, lines)
    return fig


def reversals(reps: list[TrialReport], footer: str) -> Figure:
    """The trajectory's velocity reversals: marked on the error, zoomed, and scored."""
    first = next(r.reversals for r in reps if r.reversals is not None)
    window = first.window_s
    fig = st.new_page("Velocity reversals", "|pixel error| at the trajectory's joint velocity "
                      f"reversals (marked; middle: the first {MAX_ZOOMS} zoomed); bottom: the "
                      f"largest error in the {window:g} s after each, per trial", footer)
    zooms = min(MAX_ZOOMS, first.count)
    gs = fig.add_gridspec(3, max(zooms, 1), height_ratios=(1.1, 1.0, 1.0), hspace=0.45,
                          wspace=0.12)
    top = fig.add_subplot(gs[0, :])
    score = fig.add_subplot(gs[2, :], sharex=top)
    for c, r in enumerate(reps):
        if r.pixels is None:
            continue
        top.plot(*st.decimate(r.pixels.t, r.pixels.norm), color=color(c), lw=0.8)
    hi = max(float(np.max(r.pixels.norm)) for r in reps if r.pixels is not None)
    # every reversal's line as one collection and each joint's marks as one line of markers
    # (a line and a mark a reversal drew the same, as 2 artists a reversal)
    marks = LineCollection([[(t, 0.0), (t, 1.0)] for t in first.times], colors=st.GREY,
                           linewidths=0.6, transform=top.get_xaxis_transform(), zorder=2)
    top.add_collection(marks, autolim=False)
    for joint, marker in ((1, "^"), (2, "v")):
        at = [t for j, t in zip(first.joints, first.times, strict=True) if j == joint]
        if at:
            top.plot(at, [hi * 1.3] * len(at), marker, color=st.GREY, ms=5, ls="none")
    top.set_yscale("log")
    st.plain_log_ticks(top)
    top.set_ylabel("|error| (px)")
    _time_axis(top, reps)
    shared = None
    for z in range(zooms):
        ax = fig.add_subplot(gs[1, z], sharey=shared)
        shared = shared or ax
        t0 = first.times[z]
        for c, r in enumerate(reps):
            if r.pixels is None:
                continue
            keep = (r.pixels.t >= t0 - ZOOM_BEFORE_S) & (r.pixels.t <= t0 + ZOOM_AFTER_S)
            ax.plot(r.pixels.t[keep] - t0, r.pixels.norm[keep], ".-", ms=3, lw=0.8,
                    color=color(c))
        ax.axvspan(0.0, window, color=st.GREY, alpha=0.12, lw=0, zorder=0)
        st.reference(ax.axvline(0.0, color=st.BLACK, lw=0.8))
        ax.set_title(f"joint {first.joints[z]}, t = {first.times[z]:.2f} s", fontsize=8.5)
        ax.set_xlabel("t − reversal (s)")
        if z == 0:
            ax.set_ylabel("|error| (px)")
        else:
            ax.tick_params(labelleft=False)
    means = []
    for c, r in enumerate(reps):
        rv = r.reversals
        if rv is None:
            continue
        score.plot(rv.times, rv.peaks_px, "o-", ms=5, lw=0.8, color=color(c))
        means.append(f"{r.label}: mean {st.fmt(rv.mean_peak_px, '.3f')} px over {rv.count} "
                     "reversals")
    score.text(0.99, 0.96, "\n".join(means), transform=score.transAxes, ha="right", va="top",
               fontsize=8.5, bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85})
    score.set_ylabel(f"peak |error|,\n{window:g} s after (px)")
    _time_axis(score, reps)
    handles = [*[st.line(color(c), r.label, "-", marker="o") for c, r in enumerate(reps)],
               st.patch(st.GREY, f"the {window:g} s scored", 0.12),
               st.line(st.GREY, "reversal (▲ joint 1, ▼ joint 2)", "-", lw=0.8)]
    st.legend_above(fig, handles)
    return fig


def sliding(reps: list[TrialReport], footer: str) -> Figure:
    fig = st.new_page("Sliding condition", "|ε4| (eq. 34) against γs2 per image axis, on a "
                      "log scale: the condition holds when γs2 exceeds sup |ε4| after reaching",
                      footer)
    axes = st.grid(fig, 2, len(reps))
    data = _every(reps, _sliding_data)
    # one floor for every trial, so the fills compare, and a top that clips nothing
    floors = [max(1e-3, 0.3 * min(min(sc.verdict.gamma_s2[k] for sc, _ in data),
                                  min(float(np.percentile(env.peak[:, k], 5)) for _, env in data)
                                  or 1.0)) for k in range(2)]
    tops = [3.0 * max(max(sc.verdict.gamma_s2[k], float(np.max(env.peak[:, k])))
                      for sc, env in data) for k in range(2)]
    for c, _, (sc, env), col in _columns(axes, reps, _sliding_data):
        start = float(sc.t[0])
        v = sc.verdict
        for k in range(2):
            ax = axes[k, c]
            ax.axvspan(start, start + v.from_s, color=st.GREY, alpha=0.25, lw=0,
                       zorder=0)
            ax.fill_between(env.t, floors[k], np.maximum(env.peak[:, k], floors[k]), color=col,
                            alpha=0.3, lw=0)
            st.hline(ax, v.gamma_s2[k], color=st.BLACK, ls="--", lw=2.0, zorder=6)
            st.hline(ax, v.eps4_sup[k], color=col, ls="-", lw=1.4, zorder=6)
            st.hline(ax, v.eps4_p99[k], color=col, ls=":", lw=1.6, zorder=6)
            ok = v.gamma_s2[k] > v.eps4_sup[k]
            ax.text(0.99, 0.97, f"γs2 {v.gamma_s2[k]:g}, sup |ε4| {v.eps4_sup[k]:.0f}, p99 "
                    f"{v.eps4_p99[k]:.0f} px/s²: {'holds' if ok else 'does not hold'}; "
                    f"reached {st.fmt(v.reach_observed_s, '.2f')} s after the "
                    "servo start", transform=ax.transAxes, ha="right", va="top",
                    fontsize=8.5, bbox={"facecolor": "white", "edgecolor": "none",
                                        "alpha": 0.85})
    for k in range(2):
        axes[k, 0].set_yscale("log")
        axes[k, 0].set_ylim(floors[k], tops[k])  # the spike at the start too
        st.plain_log_ticks(axes[k, 0])
    return _finish(fig, axes, reps, [f"|ε4|, {a} axis (px/s²)" for a in "uv"],
                   [st.patch(st.GREY, "|ε4|, largest in 20 ms"),
                    st.line(st.GREY, "sup |ε4| after reaching"),
                    st.line(st.GREY, "99th percentile", ":"),
                    st.line(st.BLACK, "γs2", "--", lw=2.0),
                    st.patch(st.GREY, "reaching and filter settling (not judged)", 0.25)])


def _sliding_data(r: TrialReport) -> tuple[SlidingCheck, SlidingEnvelope] | None:
    return None if r.sliding is None or r.envelope is None else (r.sliding, r.envelope)


def sliding_variables(reps: list[TrialReport], footer: str) -> Figure:
    fig = st.new_page("Sliding variables", "Ssδ against its rate per image axis, visual-servo "
                      "phase: line the first 0.5 s (reaching), dots after; dashed: the boundary "
                      "layer", footer)
    axes = st.grid(fig, 1, 2, sharex=False, sharey_rows=False)[0]
    for c, r in enumerate(reps):
        ph = r.phase
        if ph is None:
            continue
        n = ph.reaching_points
        for k in range(2):
            axes[k].plot(ph.s[n:, k], ph.sdot[n:, k], ".", color=color(c), ms=1.5, alpha=0.5)
            axes[k].plot(ph.s[:n + 1, k], ph.sdot[:n + 1, k], color=color(c), lw=1.0)
            axes[k].plot(ph.s[:1, k], ph.sdot[:1, k], "o", color=color(c), ms=5)
            if ph.layer is not None:
                for sign in (1.0, -1.0):
                    st.reference(axes[k].axvline(sign * ph.layer[k], color=color(c), ls="--",
                                                 lw=1.0))
    for k in range(2):
        ax = axes[k]
        st.hline(ax, 0.0, color=st.GREY, lw=0.8)
        st.reference(ax.axvline(0.0, color=st.GREY, lw=0.8))
        pts = np.concatenate([r.phase.sdot[:, k] for r in reps if r.phase is not None])
        lim = float(np.percentile(np.abs(pts), 99.5)) * 1.2 or 1.0
        ax.set_ylim(-lim, lim)  # the reaching phase's largest rates may leave the view
        ax.set_xlabel(f"Ssδ,{'uv'[k]} (px/s)")
        ax.set_ylabel(f"dSsδ,{'uv'[k]}/dt (px/s²)")
        ax.set_title(f"{'uv'[k]} axis", fontweight="bold")
    st.legend_above(fig, [*_trial_lines(reps),
                          st.line(st.GREY, "servo start (first point)", "", marker="o"),
                          st.line(st.GREY, "boundary layer ±", "--", lw=1.0)])
    return fig


def _envelope(ax: Axes, t: NDArray[Any], y: NDArray[Any], col: str, n: int = 600,
              alpha: float = 0.45) -> None:
    """A decimated envelope: the minimum and maximum of ``y`` in each of ``n`` buckets filled,
    their mean drawn (a dense oscillating term reads as its band, not as a smear)."""
    if len(t) <= 2 * n:
        ax.plot(t, y, color=col, lw=0.8)
        return
    k = len(t) // n
    m = k * n
    tb = t[:m].reshape(n, k).mean(axis=1)
    yb = y[:m].reshape(n, k)
    ax.fill_between(tb, yb.min(axis=1), yb.max(axis=1), color=col, alpha=alpha, lw=0)
    ax.plot(tb, yb.mean(axis=1), color=col, lw=0.8)


def torque_terms(reps: list[TrialReport], footer: str) -> Figure:
    from vsctl.analysis.torque_terms import TERM_LABELS

    every = _every(reps, lambda r: r.terms)
    drawn = [n for n in TERM_LABELS if any(tt.terms[n][tt.servo].any() for tt in every)]
    rows = ["demand", *drawn]
    fig = st.new_page("Torque terms", "the demand and each non-zero term (eq. 25/43, open-loop "
                      "replay of the log); band: the range in each 1/600 of the time, line: its "
                      "mean", footer)
    axes = st.grid(fig, len(rows), 2, sharey_rows=False)
    for c, terms in enumerate(every):
        t = terms.t[terms.servo]
        for row, name in enumerate(rows):
            values = terms.demand if name == "demand" else terms.terms[name]
            for k in range(2):
                _envelope(axes[row, k], t, values[terms.servo, k], color(c),
                          alpha=0.45 if len(reps) == 1 else 0.3)
    for row, name in enumerate(rows):
        for k in range(2):  # each panel its own scale, so each its label
            axes[row, k].set_ylabel(("τ demand" if name == "demand" else TERM_LABELS[name])
                                    + f", joint {k + 1} (N·m)")
            _time_axis(axes[row, k], reps, label=row == len(rows) - 1)
            st.hline(axes[row, k], 0.0, color=st.GREY, lw=0.6)
    for k in range(2):
        axes[0, k].set_title(f"joint {k + 1}", fontweight="bold")
    st.legend_above(fig, [*_trial_lines(reps), _servo_handle()])
    return fig


def friction_compensation(reps: list[TrialReport], footer: str) -> Figure:
    shown = [(c, r) for c, r in enumerate(reps) if r.friction_compare is not None]
    fc0 = shown[0][1].friction_compare
    assert fc0 is not None
    model = any(r.friction_compare is not None and r.friction_compare.is_model for _, r in shown)
    fig = st.new_page("Friction compensation", "Yf Θ̂f (eq. 39/43) against the friction it should "
                      f"cancel: {fc0.source}; middle: the joint's first reversal; bottom: their "
                      "difference",
                      footer)
    axes = st.grid(fig, 3, 2, sharex=False, sharey_rows=False)
    for c, r in shown:
        f = r.friction_compare
        assert f is not None
        rv = r.reversals
        res = f.rms_residual()
        rms = f.rms_friction()
        for k in range(2):
            _envelope(axes[0, k], f.t, f.friction[:, k], st.BLACK, alpha=0.25)
            _envelope(axes[0, k], f.t, f.compensation[:, k], color(c), alpha=0.35)
            _envelope(axes[2, k], f.t, f.friction[:, k] - f.compensation[:, k], color(c),
                      alpha=0.35)
            axes[2, k].text(0.01, 0.96 - 0.1 * c, f"{r.label}: RMS friction "
                            f"{st.fmt(rms[k], '.3f')}, RMS friction − Yf Θ̂f "
                            f"{st.fmt(res[k], '.3f')} N·m", transform=axes[2, k].transAxes,
                            fontsize=8, va="top", color=color(c),
                            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
            times = [t for j, t in zip(rv.joints, rv.times, strict=True) if j == k + 1] \
                if rv is not None else []
            t0 = times[0] if times else float(f.t[len(f.t) // 2])
            keep = (f.t >= t0 - 0.5) & (f.t <= t0 + 1.0)
            axes[1, k].plot(f.t[keep], f.friction[keep, k], color=st.BLACK, lw=1.0)
            axes[1, k].plot(f.t[keep], f.compensation[keep, k], color=color(c), lw=1.0)
            st.reference(axes[1, k].axvline(t0, color=st.GREY, lw=0.8))
            axes[1, k].set_xlabel(f"trial time t (s), reversal of joint {k + 1} at {t0:.2f} s"
                                  if times else f"trial time t (s), no reversal of joint {k + 1}:"
                                  f" around {t0:.2f} s")
    for k in range(2):
        for row in (0, 2):
            _time_axis(axes[row, k], reps)
            st.hline(axes[row, k], 0.0, color=st.GREY, lw=0.6)
        axes[0, k].set_title(f"joint {k + 1}", fontweight="bold")
        axes[0, k].set_ylabel(f"τ{k + 1} (N·m)")
        axes[1, k].set_ylabel(f"τ{k + 1} (N·m)")
        axes[2, k].set_ylabel("friction − Yf Θ̂f (N·m)")
    handles = [st.line(st.BLACK, "friction (model)" if model else "friction (true)")]
    handles += [st.line(color(c), f"{r.label}: Yf Θ̂f") for c, r in shown]
    st.legend_above(fig, [*handles, _servo_handle()])
    return fig
