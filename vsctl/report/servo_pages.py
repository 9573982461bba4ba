"""Pages of visual-servo trials, one function each: (trials, footer) → Figure.

One column per trial; every row shares its y-limits across the columns (style.grid)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from vsctl.analysis.sliding import SlidingCheck
from vsctl.report import style as st
from vsctl.report.data import SlidingEnvelope, TrialReport

LAST_S = 10.0  # the summary's "last 10 s" window, shaded where errors are drawn
T = TypeVar("T")


def _cols(reps: list[TrialReport]) -> list[str]:
    return [r.label for r in reps]


def _page(title: str, subtitle: str, footer: str, rows: int, reps: list[TrialReport]
          ) -> tuple[Figure, NDArray[Any]]:
    """A page of ``rows`` panels a trial, one column per trial, rows sharing their y-scale."""
    fig = st.new_page(title, subtitle, footer)
    return fig, st.grid(fig, rows, len(reps))


def _columns(axes: NDArray[Any], reps: list[TrialReport], get: Callable[[TrialReport], T | None]
             ) -> Iterator[tuple[int, TrialReport, T, str]]:
    """(column, trial, its data, its colour) of each trial that has the data; each column's
    bottom panel is labelled with time."""
    for c, r in enumerate(reps):
        data = get(r)
        if data is None:
            continue
        yield c, r, data, st.TRIAL_COLORS[c % 2]
        axes[-1, c].set_xlabel("t (s)")


def _finish(fig: Figure, axes: NDArray[Any], reps: list[TrialReport], ylabels: Sequence[str],
            handles: Sequence[Any]) -> Figure:
    """Row labels on the first column, trial names above the columns, the page's legend."""
    for row, text in enumerate(ylabels):
        axes[row, 0].set_ylabel(text)
    st.column_titles(axes, _cols(reps))
    st.legend_above(fig, handles)
    return fig


def _trial_lines(reps: list[TrialReport]) -> list[Any]:
    return [st.line(st.TRIAL_COLORS[c % 2], r.label) for c, r in enumerate(reps)]


def _last_window(ax: Axes, t_end: float) -> None:
    ax.axvspan(t_end - LAST_S, t_end, color=st.SKY, alpha=0.12, lw=0, zorder=0)


def image_plane(reps: list[TrialReport], footer: str) -> Figure:
    fig = st.new_page("Image plane", "the landmark as the camera saw it, each valid frame of "
                      "the visual-servo phase, against the desired circle (v grows downwards)",
                      footer)
    axes = st.grid(fig, 1, len(reps), sharey_rows=True)
    for c, r in enumerate(reps):
        ax = axes[0, c]
        if r.desired_path is not None:
            ax.plot(r.desired_path[:, 0], r.desired_path[:, 1], color=st.BLACK, ls="--", lw=1.2)
        if r.pixels is not None:
            ax.plot(r.pixels.xs[:, 0], r.pixels.xs[:, 1], ".", ms=2.5,
                    color=st.TRIAL_COLORS[c % 2])
        ax.set_xlabel("u (px)")
        ax.set_aspect("equal", adjustable="box")
    axes[0, 0].set_ylabel("v (px)")
    axes[0, 0].invert_yaxis()
    st.column_titles(axes, _cols(reps))
    st.legend_above(fig, [st.line(st.BLACK, "desired", "--")] + [
        st.line(st.TRIAL_COLORS[c % 2], f"{r.label}: frames", "", marker=".")
        for c, r in enumerate(reps)])
    return fig


def pixel_error(reps: list[TrialReport], footer: str) -> Figure:
    fig, axes = _page("Pixel error", "each valid frame against the desired position at its "
                      f"capture time; shaded: the last {LAST_S:g} s the summary reports; dotted: "
                      "the 1-pixel floor", footer, 3, reps)
    for c, _, p, color in _columns(axes, reps, lambda r: r.pixels):
        for row, y in enumerate((p.error[:, 0], p.error[:, 1], p.norm)):
            ax = axes[row, c]
            _last_window(ax, float(p.t[-1]))
            ax.plot(*st.decimate(p.t, y), color=color, lw=0.9)
            st.hline(ax, 1.0, color=st.GREY, ls=":", lw=1)
            if row < 2:
                st.hline(ax, -1.0, color=st.GREY, ls=":", lw=1)
        axes[2, c].set_yscale("log")
        st.plain_log_ticks(axes[2, c])
    return _finish(fig, axes, reps, ["u error (px)", "v error (px)", "|error| (px)"],
                   [*_trial_lines(reps), st.line(st.GREY, "±1 px", ":"),
                    st.patch(st.SKY, f"last {LAST_S:g} s", 0.25)])


def joints(reps: list[TrialReport], footer: str) -> Figure:
    fig, axes = _page("Joint angles", "measured (encoder) against the desired angles: the "
                      "image trajectory through the nominal camera and inverse kinematics",
                      footer, 4, reps)
    for c, _, j, color in _columns(axes, reps, lambda r: r.joints):
        for k in range(2):
            ax, err = axes[k, c], axes[2 + k, c]
            ax.plot(*st.decimate(j.t, j.q[:, k]), color=color)
            if j.q_desired is not None and j.t_desired is not None and j.q_error is not None:
                ax.plot(j.t_desired, j.q_desired[:, k], color=st.BLACK, ls="--", lw=1)
                err.plot(j.t_desired, 1e3 * j.q_error[:, k], color=color)
                st.hline(err, 0.0, color=st.GREY, lw=0.8)
            else:
                err.axis("off")
                err.text(0.5, 0.5, "desired angles not determined: the desired path leaves "
                         "the configured arm's reach", ha="center", transform=err.transAxes)
    return _finish(fig, axes, reps, ["q1 (rad)", "q2 (rad)", "q1 − q1,d (mrad)",
                                     "q2 − q2,d (mrad)"],
                   [*_trial_lines(reps), st.line(st.BLACK, "desired", "--")])


def torques(reps: list[TrialReport], footer: str) -> Figure:
    fig, axes = _page("Torques", "torque sent to each joint, on the scale of its limit "
                      "(dashed); ticks whose demand exceeded the limit are marked on the limit",
                      footer, 2, reps)
    any_sat = False
    for c, _, j, color in _columns(axes, reps, lambda r: r.joints):
        sat = j.saturated
        for k in range(2):
            ax = axes[k, c]
            lim = j.tau_max[k]
            ax.plot(*st.decimate(j.t, j.tau[:, k]), color=color, lw=0.8)
            for s in (1.0, -1.0):
                st.hline(ax, s * lim, color=st.ORANGE, ls="--", lw=1.4)
            if sat[:, k].any():
                any_sat = True
                idx = st.thin_marks(j.t, sat[:, k], np.sign(j.tau_demand[:, k]))
                ax.plot(j.t[idx], np.sign(j.tau_demand[idx, k]) * lim, "v", ms=5,
                        color=st.BLACK, zorder=5)
            peak = float(np.max(np.abs(j.tau[:, k])))
            ax.text(0.01, 0.98, f"max |τ{k + 1}| {peak:.3g} N·m = {100 * peak / lim:.0f} % "
                    f"of the limit {lim:g} N·m; {int(sat[:, k].sum())} saturated ticks",
                    transform=ax.transAxes, fontsize=8.5, va="top",
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
            ax.set_ylim(-1.3 * lim, 1.3 * lim)
    handles = [*_trial_lines(reps), st.line(st.ORANGE, "torque limit ±τmax", "--")]
    if any_sat:
        handles.append(st.line(st.BLACK, "saturated tick", "", marker="v"))
    return _finish(fig, axes, reps, ["τ1 (N·m)", "τ2 (N·m)"], handles)


def velocity(reps: list[TrialReport], footer: str) -> Figure:
    method = next(r.joints.best_method for r in reps if r.joints is not None)
    fig, axes = _page("Joint velocity", "the rig's causal estimate (logged q̇) against the "
                      f"offline {method} smoother of the encoder counts, and their difference",
                      footer, 4, reps)
    for c, _, j, _ in _columns(axes, reps, lambda r: r.joints):
        for k in range(2):
            ax = axes[k, c]
            ax.plot(*st.decimate(j.t, j.qd_rig[:, k]), color=st.ORANGE, lw=0.9)
            ax.plot(*st.decimate(j.t, j.qd_best[:, k]), color=st.BLUE, lw=0.9)
            axes[2 + k, c].plot(*st.decimate(j.t, j.qd_rig[:, k] - j.qd_best[:, k]),
                                color=st.BLACK, lw=0.6)
    return _finish(fig, axes, reps, ["q̇1 (rad/s)", "q̇2 (rad/s)",
                                     "Δq̇1 (rad/s)\nrig − offline", "Δq̇2 (rad/s)\nrig − offline"],
                   [st.line(st.ORANGE, "rig estimate (logged)"),
                    st.line(st.BLUE, f"offline ({method})"), st.line(st.BLACK, "rig − offline")])


def internals(reps: list[TrialReport], footer: str) -> Figure:
    friction = any(r.internals is not None and r.internals.theta_hat.shape[1] >
                   r.internals.rigid for r in reps)
    fig, axes = _page("Controller internals", "the visual error surface Ssδ, the joint surface "
                      "Ŝq (eq. 17), the adapted Θ̂ = [Θ̂b, Θ̂f] (eq. 44, from 0); dotted: servo "
                      "start", footer, 5 if friction else 3, reps)
    series = [r.internals for r in reps if r.internals is not None]
    units = series[0].theta_units
    # Θ̂ rows: (columns of Θ̂ of a trial, unit); each row drawn in one power of 1000 of its unit
    rows: list[tuple[Callable[[Any], list[int]], str]] = [
        (lambda ci: list(range(ci.rigid)), units[0])]
    if friction:
        rows += [(lambda ci: list(range(ci.rigid, ci.theta_hat.shape[1]))[0::2], "N·m·s/rad"),
                 (lambda ci: list(range(ci.rigid, ci.theta_hat.shape[1]))[1::2], "N·m")]
    scales = [st.unit_scale(max((float(np.max(np.abs(ci.theta_hat[:, pick(ci)])))
                                 for ci in series if pick(ci)), default=0.0))
              for pick, _ in rows]
    beside: list[tuple[Axes, list[Any]]] = []  # Θ̂ panels and their lines, named beside
    for c, r, ci, _ in _columns(axes, reps, lambda r: r.internals):
        for row, y in enumerate((ci.s_sdelta, ci.sq_hat)):
            for k in range(2):
                axes[row, c].plot(*st.decimate(ci.t, y[:, k]), color=st.SERIES[2 * k], lw=0.7)
        for row, ((pick, _), (factor, _)) in enumerate(zip(rows, scales, strict=True),
                                                        start=2):
            ax, cols = axes[row, c], pick(ci)
            if not cols:
                ax.axis("off")
                ax.text(0.5, 0.5, f"{r.controller}: no friction compensation (no Θ̂f)",
                        ha="center", va="center", transform=ax.transAxes, fontsize=9)
                continue
            beside.append((ax, [ax.plot(*st.decimate(ci.t, ci.theta_hat[:, p] / factor),
                                        color=st.SERIES[n % 7], lw=1.1,
                                        label=ci.theta_names[p])[0]
                                for n, p in enumerate(cols)]))
        for ax in axes[:, c]:
            if ax.axison:
                st.reference(ax.axvline(ci.servo_start, color=st.GREY, ls=":", lw=1))
    names = ["Θ̂b", "Θ̂f, |q̇|", "Θ̂f, const."]
    ylabels = ["Ssδ (px/s)", "Ŝq (rad/s)"] + [
        f"{name} ({prefix}{unit})" for name, (_, unit), (_, prefix)
        in zip(names, rows, scales, strict=False)]
    _finish(fig, axes, reps, ylabels, [st.line(st.SERIES[0], "u axis / joint 1"),
                                       st.line(st.SERIES[2], "v axis / joint 2")])
    fig.subplots_adjust(right=0.9)
    for ax, lines in beside:
        st.legend_beside(fig, ax, lines)
    return fig


def sliding(reps: list[TrialReport], footer: str) -> Figure:
    fig, axes = _page("Sliding condition", "|ε4| (eq. 34, docs/sliding.md) against γs2 per "
                      "image axis: the condition holds when γs2 exceeds sup |ε4| after reaching",
                      footer, 2, reps)
    top = [0.0, 0.0]
    for c, _, (sc, env), color in _columns(axes, reps, _sliding_data):
        for k in range(2):
            ax = axes[k, c]
            ax.axvspan(float(env.t[0]), sc.verdict.from_s, color=st.GREY, alpha=0.12, lw=0,
                       zorder=0)
            ax.fill_between(env.t, 0.0, env.peak[:, k], color=color, alpha=0.3, lw=0)
            st.hline(ax, sc.gamma_s2[k], color=st.BLACK, ls="--", lw=2.0, zorder=6)
            st.hline(ax, sc.eps4_sup[k], color=color, ls="-", lw=1.4, zorder=6)
            st.hline(ax, sc.eps4_p99[k], color=color, ls=":", lw=1.6, zorder=6)
            ok = sc.gamma_s2[k] > sc.eps4_sup[k]
            ax.text(0.99, 0.97, f"γs2 {sc.gamma_s2[k]:g}, sup |ε4| {sc.eps4_sup[k]:.0f}, p99 "
                    f"{sc.eps4_p99[k]:.0f} px/s²: {'holds' if ok else 'does not hold'}",
                    transform=ax.transAxes, ha="right", va="top", fontsize=8.5,
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85})
            top[k] = max(top[k], sc.gamma_s2[k], sc.eps4_sup[k])
    for k in range(2):
        axes[k, 0].set_ylim(0.0, 1.25 * top[k])  # only peaks before reaching are clipped
    return _finish(fig, axes, reps, [f"|ε4|, {a} axis (px/s²)" for a in "uv"],
                   [st.patch(st.GREY, "|ε4|, largest in 20 ms"),
                    st.line(st.GREY, "sup |ε4| after reaching"),
                    st.line(st.GREY, "99th percentile", ":"),
                    st.line(st.BLACK, "γs2", "--", lw=2.0),
                    st.patch(st.GREY, "reaching (not judged)", 0.12)])


def _sliding_data(r: TrialReport) -> tuple[SlidingCheck, SlidingEnvelope] | None:
    return None if r.sliding is None or r.envelope is None else (r.sliding, r.envelope)


def torque_terms(reps: list[TrialReport], footer: str) -> Figure:
    from vsctl.analysis.torque_terms import TERM_LABELS

    fig, axes = _page("Torque terms", "the demand of the visual-servo phase term by term "
                      "(eq. 25/43), as the controller computed it (open-loop replay of the log)",
                      footer, 2, reps)
    colors = dict(zip(TERM_LABELS, (st.ORANGE, st.BLUE, st.GREEN, st.PURPLE), strict=False))
    for c, _, terms, _ in _columns(axes, reps, lambda r: r.terms):
        servo = terms.servo
        t = terms.t[servo]
        for k in range(2):
            ax = axes[k, c]
            for name, values in terms.terms.items():
                if name == "friction" and not values.any():
                    continue  # sosm: no Yf Θ̂f term
                ax.plot(*st.decimate(t, values[servo, k]), color=colors.get(name, st.GREY),
                        lw=0.8)
            ax.plot(*st.decimate(t, terms.demand[servo, k]), color=st.BLACK, lw=0.6,
                    alpha=0.7)
    return _finish(fig, axes, reps, [f"joint {k} torque (N·m)" for k in (1, 2)],
                   [st.line(colors[n], label) for n, label in TERM_LABELS.items()]
                   + [st.line(st.BLACK, "demand τ (their sum)")])
