"""The bristle page: per joint, the encoder through the bristle experiment's sines against the
model σ1 was fitted with, and each sine's amplitude against its frequency (the response
through the resonance). Cheap to draw: the time series decimated, ten points a joint beside."""

from __future__ import annotations

from matplotlib.figure import Figure

from vsctl.report import style as st
from vsctl.report.friction_data import FrictionReport


def bristle(fr: FrictionReport, footer: str) -> Figure:
    joints = fr.bristle
    fitted = any(b.model is not None for b in joints)
    fig = st.new_page("Bristle fit" if fitted else "Bristle sines",
                      "sines through the bristle resonance √(σ0/J): the encoder angle"
                      + (" and the fitted model's" if fitted else "")
                      + "; right: the compliance |θ/τ| of each sine", footer)
    axes = st.grid(fig, len(joints), 2, sharex=False, sharey_rows=False)
    for r, b in enumerate(joints):
        a_q, a_f = axes[r]
        a_q.plot(*st.decimate(b.t, b.counts), color=st.BLUE, lw=0.7)
        if b.model is not None:
            a_q.plot(*st.decimate(b.t, b.model), color=st.VERMILLION, lw=0.7)
        a_q.set_ylabel(f"q{b.joint} from the sines' start (counts)")
        a_q.set_xlabel("t from the first sine (s)")
        a_q.set_title(f"joint {b.joint}: {b.sigma1}", fontweight="bold", loc="left")
        freq = [s.freq_hz for s in b.steps]
        a_f.plot(freq, [s.data for s in b.steps], "o", ms=4, color=st.BLUE, ls="none")
        modelled = [(s.freq_hz, s.model) for s in b.steps if s.model is not None]
        if modelled:
            a_f.plot(*zip(*modelled, strict=True), color=st.VERMILLION, lw=1.0, marker=".")
        if b.resonance_hz is not None:
            a_f.axvline(b.resonance_hz, color=st.GREY, ls="--", lw=1.0)
        a_f.set_xlabel("sine frequency (Hz)")
        a_f.set_ylabel(f"|q{b.joint}| / |τ{b.joint}| (counts/(N·m))")
        a_f.set_ylim(bottom=0.0)
        a_f.set_title(_wrapped(b.note), fontsize=7.2, loc="left")
    handles = [st.line(st.BLUE, "encoder", marker="o")]
    if fitted:
        handles += [st.line(st.VERMILLION, "fitted model"),
                    st.line(st.GREY, "fitted resonance", "--", 1.0)]
    st.legend_above(fig, handles)
    fig.subplots_adjust(hspace=0.6, wspace=0.25)
    return fig


def _wrapped(text: str, width: int = 80) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width)[:3]) or text
