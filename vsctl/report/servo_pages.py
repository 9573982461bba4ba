"""Pages of visual-servo trials, one function each: (trials, footer) → Figure.

One column per trial; every row shares its y-limits across the columns (style.grid)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from vsctl.report import style as st
from vsctl.report.data import TrialReport

LAST_S = 10.0  # the summary's "last 10 s" window, shaded where errors are drawn


def _cols(reps: list[TrialReport]) -> list[str]:
    return [r.label for r in reps]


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
    fig = st.new_page("Pixel error", "each valid frame against the desired position at its "
                      f"capture time; shaded: the last {LAST_S:g} s the summary reports; dotted: "
                      "the 1-pixel floor", footer)
    axes = st.grid(fig, 3, len(reps))
    for c, r in enumerate(reps):
        p = r.pixels
        if p is None:
            continue
        color = st.TRIAL_COLORS[c % 2]
        for row, (y, name) in enumerate(((p.error[:, 0], "u error (px)"),
                                         (p.error[:, 1], "v error (px)"),
                                         (p.norm, "|error| (px)"))):
            ax = axes[row, c]
            _last_window(ax, float(p.t[-1]))
            ax.plot(p.t, y, color=color, lw=0.9)
            st.hline(ax, 1.0, color=st.GREY, ls=":", lw=1)
            if row < 2:
                st.hline(ax, -1.0, color=st.GREY, ls=":", lw=1)
            if c == 0:
                ax.set_ylabel(name)
        axes[2, c].set_yscale("log")
        axes[2, c].set_xlabel("t (s)")
    st.column_titles(axes, _cols(reps))
    st.legend_above(fig, [st.line(st.TRIAL_COLORS[c % 2], r.label) for c, r in enumerate(reps)]
                    + [st.line(st.GREY, "±1 px", ":"),
                       st.patch(st.SKY, f"last {LAST_S:g} s", 0.25)])
    return fig


def joints(reps: list[TrialReport], footer: str) -> Figure:
    fig = st.new_page("Joint angles", "measured (encoder) against the desired angles: the "
                      "image trajectory through the nominal camera and inverse kinematics",
                      footer)
    axes = st.grid(fig, 4, len(reps))
    for c, r in enumerate(reps):
        j = r.joints
        if j is None:
            continue
        color = st.TRIAL_COLORS[c % 2]
        for k in range(2):
            ax = axes[k, c]
            ax.plot(*st.decimate(j.t, j.q[:, k]), color=color)
            if j.q_desired is not None and j.t_desired is not None and j.q_error is not None:
                ax.plot(j.t_desired, j.q_desired[:, k], color=st.BLACK, ls="--", lw=1)
                axes[2 + k, c].plot(j.t_desired, 1e3 * j.q_error[:, k], color=color)
                st.hline(axes[2 + k, c], 0.0, color=st.GREY, lw=0.8)
            else:
                axes[2 + k, c].axis("off")
                axes[2 + k, c].text(0.5, 0.5, "desired angles not determined: the desired "
                                    "path leaves the configured arm's reach", ha="center",
                                    transform=axes[2 + k, c].transAxes)
            if c == 0:
                ax.set_ylabel(f"q{k + 1} (rad)")
                axes[2 + k, c].set_ylabel(f"q{k + 1} − q{k + 1},d (mrad)")
        axes[3, c].set_xlabel("t (s)")
    st.column_titles(axes, _cols(reps))
    st.legend_above(fig, [st.line(st.TRIAL_COLORS[c % 2], r.label) for c, r in enumerate(reps)]
                    + [st.line(st.BLACK, "desired", "--")])
    return fig


def torques(reps: list[TrialReport], footer: str) -> Figure:
    fig = st.new_page("Torques", "torque sent to each joint, on the scale of its limit "
                      "(dashed); ticks whose demand exceeded the limit are marked on the limit",
                      footer)
    axes = st.grid(fig, 2, len(reps))
    any_sat = False
    for c, r in enumerate(reps):
        j = r.joints
        if j is None:
            continue
        color = st.TRIAL_COLORS[c % 2]
        sat = j.saturated
        for k in range(2):
            ax = axes[k, c]
            lim = j.tau_max[k]
            ax.plot(*st.decimate(j.t, j.tau[:, k]), color=color, lw=0.8)
            for s in (1.0, -1.0):
                st.hline(ax, s * lim, color=st.ORANGE, ls="--", lw=1.4)
            if sat[:, k].any():
                any_sat = True
                idx = np.nonzero(sat[:, k])[0]
                ax.plot(j.t[idx], np.sign(j.tau_demand[idx, k]) * lim, "v", ms=5,
                        color=st.BLACK, zorder=5)
            peak = float(np.max(np.abs(j.tau[:, k])))
            ax.text(0.01, 0.98, f"max |τ{k + 1}| {peak:.3g} N·m = {100 * peak / lim:.0f} % "
                    f"of the limit {lim:g} N·m; {int(sat[:, k].sum())} saturated ticks",
                    transform=ax.transAxes, fontsize=8.5, va="top",
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
            ax.set_ylim(-1.3 * lim, 1.3 * lim)
            if c == 0:
                ax.set_ylabel(f"τ{k + 1} (N·m)")
        axes[1, c].set_xlabel("t (s)")
    st.column_titles(axes, _cols(reps))
    handles = [st.line(st.TRIAL_COLORS[c % 2], r.label) for c, r in enumerate(reps)]
    handles.append(st.line(st.ORANGE, "torque limit ±τmax", "--"))
    if any_sat:
        handles.append(st.line(st.BLACK, "saturated tick", "", marker="v"))
    st.legend_above(fig, handles)
    return fig


def velocity(reps: list[TrialReport], footer: str) -> Figure:
    method = next(r.joints.best_method for r in reps if r.joints is not None)
    fig = st.new_page("Joint velocity", "the rig's causal estimate (logged q̇) against the "
                      f"offline {method} smoother of the encoder counts, and their difference",
                      footer)
    axes = st.grid(fig, 4, len(reps))
    for c, r in enumerate(reps):
        j = r.joints
        if j is None:
            continue
        for k in range(2):
            ax = axes[k, c]
            ax.plot(*st.decimate(j.t, j.qd_rig[:, k]), color=st.ORANGE, lw=0.9)
            ax.plot(*st.decimate(j.t, j.qd_best[:, k]), color=st.BLUE, lw=0.9)
            d = axes[2 + k, c]
            d.plot(*st.decimate(j.t, j.qd_rig[:, k] - j.qd_best[:, k]), color=st.BLACK, lw=0.6)
            if c == 0:
                ax.set_ylabel(f"q̇{k + 1} (rad/s)")
                d.set_ylabel(f"Δq̇{k + 1} rig − offline (rad/s)")
        axes[3, c].set_xlabel("t (s)")
    st.column_titles(axes, _cols(reps))
    st.legend_above(fig, [st.line(st.ORANGE, "rig estimate (logged)"),
                          st.line(st.BLUE, f"offline ({method})"),
                          st.line(st.BLACK, "rig − offline")])
    return fig


def internals(reps: list[TrialReport], footer: str) -> Figure:
    fig = st.new_page("Controller internals", "the visual error surface Ssδ, the joint surface "
                      "Ŝq (eq. 17), the adapted Θ̂ = [Θ̂b, Θ̂f] (eq. 44, from 0); dotted: servo "
                      "start", footer)
    friction = any(r.internals is not None and r.internals.theta_hat.shape[1] >
                   r.internals.rigid for r in reps)
    axes = st.grid(fig, 5 if friction else 3, len(reps))
    for c, r in enumerate(reps):
        ci = r.internals
        if ci is None:
            continue
        for row, y in enumerate((ci.s_sdelta, ci.sq_hat)):
            ax = axes[row, c]
            for k in range(2):
                ax.plot(*st.decimate(ci.t, y[:, k]), color=st.SERIES[2 * k], lw=0.7)
        panels = [(axes[2, c], list(range(ci.rigid)))]
        if friction:
            f = list(range(ci.rigid, ci.theta_hat.shape[1]))
            panels += [(axes[3, c], f[0::2]), (axes[4, c], f[1::2])]
        for ax, cols in panels:
            if not cols:
                ax.axis("off")
                ax.text(0.5, 0.5, f"{r.controller}: no friction compensation (no Θ̂f)",
                        ha="center", va="center", transform=ax.transAxes, fontsize=9)
                continue
            for n, p in enumerate(cols):
                ax.plot(*st.decimate(ci.t, ci.theta_hat[:, p]), color=st.SERIES[n % 7],
                        lw=1.1, label=ci.theta_names[p])
            ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)
        for ax in axes[:, c]:
            if ax.axison:
                st.reference(ax.axvline(ci.servo_start, color=st.GREY, ls=":", lw=1))
        axes[-1, c].set_xlabel("t (s)")
    units = next(r.internals.theta_units for r in reps if r.internals is not None)
    ylabels = ["Ssδ (px/s)", "Ŝq (rad/s)", f"Θ̂b ({units[0]})"]
    if friction:
        ylabels += ["Θ̂f, |q̇| (N·m·s/rad)", "Θ̂f, const. (N·m)"]
    for row, text in enumerate(ylabels):
        axes[row, 0].set_ylabel(text)
    st.column_titles(axes, _cols(reps))
    st.legend_above(fig, [st.line(st.SERIES[0], "u axis / joint 1"),
                          st.line(st.SERIES[2], "v axis / joint 2")])
    fig.subplots_adjust(right=0.9)
    return fig


def sliding(reps: list[TrialReport], footer: str) -> Figure:
    fig = st.new_page("Sliding condition", "|ε4| (eq. 34, docs/sliding.md) against γs2 per "
                      "image axis: the condition holds when γs2 exceeds sup |ε4| after reaching",
                      footer)
    axes = st.grid(fig, 2, len(reps))
    top = [0.0, 0.0]
    for c, r in enumerate(reps):
        sc, env = r.sliding, r.envelope
        if sc is None or env is None:
            continue
        color = st.TRIAL_COLORS[c % 2]
        for k in range(2):
            ax = axes[k, c]
            v = sc.verdict
            ax.axvspan(float(env.t[0]), v.from_s, color=st.GREY, alpha=0.12, lw=0, zorder=0)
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
            if c == 0:
                ax.set_ylabel(f"|ε4|, {'uv'[k]} axis (px/s²)")
        axes[1, c].set_xlabel("t (s)")
    for k in range(2):
        axes[k, 0].set_ylim(0.0, 1.25 * top[k])  # only peaks before reaching are clipped
    st.column_titles(axes, _cols(reps))
    st.legend_above(fig, [st.patch(st.GREY, "|ε4|, largest in 20 ms"),
                          st.line(st.GREY, "sup |ε4| after reaching"),
                          st.line(st.GREY, "99th percentile", ":"),
                          st.line(st.BLACK, "γs2", "--", lw=2.0),
                          st.patch(st.GREY, "reaching (not judged)", 0.12)])
    return fig


def torque_terms(reps: list[TrialReport], footer: str) -> Figure:
    from vsctl.analysis.torque_terms import TERM_LABELS

    fig = st.new_page("Torque terms", "the demand of the visual-servo phase term by term "
                      "(eq. 25/43), as the controller computed it (open-loop replay of the log)",
                      footer)
    axes = st.grid(fig, 2, len(reps))
    colors = dict(zip(TERM_LABELS, (st.ORANGE, st.BLUE, st.GREEN, st.PURPLE), strict=False))
    for c, r in enumerate(reps):
        terms = r.terms
        if terms is None:
            continue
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
            if c == 0:
                ax.set_ylabel(f"joint {k + 1} torque (N·m)")
        axes[1, c].set_xlabel("t (s)")
    st.column_titles(axes, _cols(reps))
    st.legend_above(fig, [st.line(colors[n], label) for n, label in TERM_LABELS.items()]
                    + [st.line(st.BLACK, "demand τ (their sum)")])
    return fig
