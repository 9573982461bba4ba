"""Pages of joint-space experiments: the friction sweep over time, the static friction map with
its plateau residuals, the pre-sliding fit, and a pd-hold trial. One column per joint."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from vsctl.report import style as st
from vsctl.report.data import TrialReport
from vsctl.report.friction_data import STATIC, SYMBOLS, FrictionReport, estimate_text


def sweep_series(rep: TrialReport, fr: FrictionReport | None, footer: str) -> Figure:
    j = rep.joints
    assert j is not None
    fig = st.new_page("Friction sweep over time", "joint angle, offline velocity "
                      f"({j.best_method}) and torque sent; shaded: the constant-speed "
                      "plateaus the identification used (green) and rejected (orange)", footer)
    axes = st.grid(fig, 3, 2, sharey_rows=False)
    for k in range(2):
        for row, (y, label) in enumerate(((j.q[:, k], f"q{k + 1} (rad)"),
                                          (j.qd_best[:, k], f"q̇{k + 1} (rad/s)"),
                                          (j.tau[:, k], f"τ{k + 1} (N·m)"))):
            ax = axes[row, k]
            ax.plot(*st.decimate(j.t, y), color=st.BLUE, lw=0.7)
            ax.set_ylabel(label)
            for jf in fr.joints if fr is not None else []:
                if jf.fit.joint != k + 1:
                    continue
                for p in jf.fit.plateaus:
                    if p.source == rep.info.path:
                        ax.axvspan(p.t_start, p.t_end, lw=0, alpha=0.25, zorder=0,
                                   color=st.GREEN if p.rejected is None else st.ORANGE)
        axes[0, k].set_title(f"joint {k + 1}", fontweight="bold")
        axes[2, k].set_xlabel("trial time t (s)")
        axes[2, k].set_xlim(0.0, rep.t_end or float(j.t[-1]))  # every time axis: 0 to the end
    identified = fr is not None and bool(fr.joints)
    st.legend_above(fig, [st.line(st.BLUE, "measured")] + (
        [st.patch(st.GREEN, "plateau used"), st.patch(st.ORANGE, "plateau rejected")]
        if identified else []))
    return fig


def static_map(fr: FrictionReport, footer: str) -> Figure:
    fig = st.new_page("Static friction map", "plateau torque against speed (each direction as a "
                      "magnitude) and the map drawn from the identified values; below, what it "
                      "leaves of each plateau", footer)
    gs = fig.add_gridspec(2, len(fr.joints), height_ratios=(2.0, 1.2), hspace=0.12,
                          wspace=0.18)
    handles: dict[str, object] = {}
    for c, jf in enumerate(fr.joints):
        ax = fig.add_subplot(gs[0, c])
        res_ax = fig.add_subplot(gs[1, c], sharex=ax)
        ax.tick_params(labelbottom=False)
        fit = jf.fit
        ys: list[float] = []
        for direction, col, marker, name in ((1, st.BLUE, "o", "+q"),
                                             (-1, st.VERMILLION, "s", "−q")):
            pts = [p for p in jf.points if np.sign(p.velocity) == direction]
            for used, mk, ms, key, label, shown in (
                    (True, marker, 5, f"plateaus, {name}", f"plateaus moving {name}", col),
                    (False, "x", 6, "rejected", "rejected plateaus", st.GREY)):
                group = [p for p in pts if p.used is used]
                if group:
                    ax.plot([abs(p.velocity) for p in group],
                            [direction * p.torque for p in group], mk, ms=ms, color=col,
                            ls="none")
                    handles[key] = st.line(shown, label, "", marker=mk)
                    ys += [direction * p.torque for p in group]
                res = [(abs(p.velocity), 1e3 * p.residual) for p in group
                       if p.residual is not None]
                if res:
                    res_ax.plot(*zip(*res, strict=True), mk, ms=5, color=col, ls="none")
        m = jf.static
        if m is not None:
            ax.plot(m.speed, m.positive, color=st.BLUE, lw=1.2)
            ax.plot(m.speed, m.negative, color=st.VERMILLION, lw=1.2, ls="--")
            handles["fit"] = st.line(st.BLACK, "map drawn (+q solid, −q dashed)")
            ys += list(m.positive) + list(m.negative)
            if m.fs_bound is not None:
                st.hline(ax, m.fs_bound, color=st.PURPLE, ls="-.", lw=1.2)
                handles["fs"] = st.line(st.PURPLE, "Fs lower bound (data)", "-.")
                ys.append(m.fs_bound)
            if m.band is not None:
                ax.fill_between(m.speed, *m.band, color=st.GREY, alpha=0.2, lw=0)
                handles["band"] = st.patch(st.GREY, "±2σ of Fc, Fs", 0.2)
        note = jf.left_out or "no fitted curve: Fc or σ2 not determined"
        ax.text(0.02, 0.97, _lines(note), transform=ax.transAxes,
                ha="left", va="top", fontsize=7.8,
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85})
        if ys:  # the data and the fit set the scale, never the band
            lo, hi = min(ys), max(ys)
            pad = 0.08 * (hi - lo or abs(hi) or 1.0)
            ax.set_ylim(min(0.0, lo - pad), hi + 3 * pad)
        ax.set_xscale("log")
        st.plain_log_ticks(ax, "x")
        parts = [f"{SYMBOLS[k]} {estimate_text(fit, k)}" for k in STATIC]
        ax.set_title(f"joint {fit.joint}: " + ", ".join(parts), fontsize=9.5)
        ax.set_ylabel(f"|τ{fit.joint}| at steady speed (N·m)")
        res_ax.set_ylabel("|τ| − map (mN·m)")
        res_ax.set_xlabel(f"|q̇{fit.joint}| (rad/s, log scale)")
        st.hline(res_ax, 0.0, color=st.GREY, lw=0.8)
        if not res_ax.get_lines()[:-1]:
            res_ax.plot([], [])
            res_ax.text(0.5, 0.5, "no residuals: no map drawn (Fc or σ2 not determined)",
                        transform=res_ax.transAxes, ha="center", fontsize=8.5)
        if jf.rejections:
            ax.text(0.98, 0.03, "rejected plateaus:\n" + "\n".join(
                _lines(r, 60) for r in jf.rejections[:4]), transform=ax.transAxes,
                fontsize=7.2, va="bottom", ha="right", color="0.2",
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85})
    st.legend_above(fig, list(handles.values()))
    return fig


def _lines(text: str, width: int = 70) -> str:
    """``text`` broken at spaces into lines of at most ``width`` characters (a panel's note)."""
    import textwrap

    return "\n".join(textwrap.wrap(text, width)) or text


def presliding(fr: FrictionReport, footer: str) -> Figure:
    ramps = fr.ramps
    fitted = any(r.model is not None for r in ramps)
    fig = st.new_page("Pre-sliding fit" if fitted else "Pre-sliding ramps",
                      "torque ramps below breakaway: the encoder angle"
                      + (" against the identified model's (σ0 is fitted to it)" if fitted
                         else "") + "; right: angle against torque (the pre-sliding spring)",
                      footer)
    axes = st.grid(fig, len(ramps), 3, sharex=False, sharey_rows=False)
    for r, ramp in enumerate(ramps):
        a_tau, a_q, a_loop = axes[r]
        a_tau.plot(ramp.t, ramp.tau, color=st.BLACK, lw=0.9)
        a_tau.set_ylabel(f"τ{ramp.joint} (N·m)")
        a_q.step(ramp.t, ramp.counts, where="post", color=st.BLUE, lw=0.9)
        a_loop.plot(ramp.tau, ramp.counts, color=st.BLUE, lw=0.8)
        if ramp.model is not None:
            a_q.plot(ramp.t, ramp.model, color=st.VERMILLION, lw=1.2)
            a_loop.plot(ramp.tau, ramp.model, color=st.VERMILLION, lw=1.0)
        a_q.set_ylabel(f"q{ramp.joint} from ramp start (counts)")
        a_loop.set_ylabel(f"q{ramp.joint} (counts)")
        a_loop.set_xlabel(f"τ{ramp.joint} (N·m)")
        a_tau.set_xlabel("t from ramp start (s)")
        a_q.set_xlabel("t from ramp start (s)")
        a_tau.set_title(f"joint {ramp.joint}", fontweight="bold")
        a_q.set_title(ramp.model_note, fontsize=7.5, loc="left")
    st.legend_above(fig, [st.line(st.BLACK, "torque sent"), st.line(st.BLUE, "encoder")]
                    + ([st.line(st.VERMILLION, "identified model")] if fitted else []))
    fig.subplots_adjust(hspace=0.55, wspace=0.28)
    return fig


def hold(rep: TrialReport, footer: str) -> Figure:
    h, j = rep.hold, rep.joints
    assert h is not None and j is not None
    fig = st.new_page("PD hold", "the joints moved to the pose and held there by the PD; error "
                      f"statistics from t = {h.settle_s:.2f} s (shaded before)", footer)
    axes = st.grid(fig, 3, 2, sharey_rows=False)
    for k in range(2):
        err = 1e3 * (j.q[:, k] - h.pose[k])
        for row, (y, label) in enumerate(((j.q[:, k], f"q{k + 1} (rad)"),
                                          (err, f"q{k + 1} − pose (mrad)"),
                                          (j.tau[:, k], f"τ{k + 1} (N·m)"))):
            ax = axes[row, k]
            ax.axvspan(float(j.t[0]), h.settle_s, color=st.GREY, alpha=0.12, lw=0, zorder=0)
            ax.plot(*st.decimate(j.t, y), color=st.BLUE, lw=0.8)
            ax.set_ylabel(label)
        st.hline(axes[0, k], h.pose[k], color=st.BLACK, ls="--", lw=1)
        keep = j.t >= h.settle_s
        lim = max(float(np.max(np.abs(err[keep]))) * 1.3, 1e-3)
        axes[1, k].set_ylim(-lim, lim)
        axes[1, k].text(0.99, 0.95, f"after settling: RMS {h.rms_mrad[k]:.3f} mrad, worst "
                        f"{h.max_mrad[k]:.3f} mrad", transform=axes[1, k].transAxes,
                        ha="right", va="top", fontsize=8.5)
        for s in (1.0, -1.0):
            st.hline(axes[2, k], s * j.tau_max[k], color=st.ORANGE, ls="--", lw=1.2)
        axes[2, k].set_ylim(-1.2 * j.tau_max[k], 1.2 * j.tau_max[k])
        axes[0, k].set_title(f"joint {k + 1}", fontweight="bold")
        axes[2, k].set_xlabel("trial time t (s)")
        axes[2, k].set_xlim(0.0, rep.t_end or float(j.t[-1]))
    st.legend_above(fig, [st.line(st.BLUE, "measured"), st.line(st.BLACK, "pose", "--"),
                          st.line(st.ORANGE, "torque limit ±τmax", "--"),
                          st.patch(st.GREY, "settling (not in the statistics)", 0.15)])
    return fig
