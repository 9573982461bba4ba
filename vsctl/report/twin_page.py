"""The twin page: a log's joint angles and torques against what the twin predicted for it
(:func:`vsctl.calibration.twin_gate.twin_comparison`, computed before drawing; docs/twin.md).

One column per log: the logged and the predicted joint angles, their difference in mrad, and
the torques low-passed as the gate compares them. The subtitle says which plant predicted."""

from __future__ import annotations

from typing import TYPE_CHECKING

from matplotlib.figure import Figure

from vsctl.report import style as st

if TYPE_CHECKING:
    from vsctl.calibration.twin_gate import TwinComparison

LOGGED, PREDICTED = st.BLUE, st.VERMILLION


def twin(comparisons: list[TwinComparison], footer: str) -> Figure:
    plant = comparisons[0].plant.describe().removeprefix("plant: ")
    cutoff = comparisons[0].torque_cutoff_hz
    fig = st.new_page("Twin", f"logged against predicted by {plant}; torques low-passed at "
                      f"{cutoff:g} Hz (zero phase), as the replay gate compares them", footer)
    axes = st.grid(fig, 4, len(comparisons))
    for c, cmp in enumerate(comparisons):
        q_ax, dq_ax, tau1_ax, tau2_ax = axes[0, c], axes[1, c], axes[2, c], axes[3, c]
        for k, ls in ((0, "-"), (1, "--")):
            q_ax.plot(*st.decimate(cmp.t, cmp.q_log[:, k]), color=LOGGED, ls=ls)
            q_ax.plot(*st.decimate(cmp.t, cmp.q_twin[:, k]), color=PREDICTED, ls=ls, lw=0.8)
            dq_ax.plot(*st.decimate(cmp.t, 1e3 * (cmp.q_log[:, k] - cmp.q_twin[:, k])),
                       color=st.BLACK, ls=ls, lw=0.8)
        for k, ax in ((0, tau1_ax), (1, tau2_ax)):
            ax.plot(*st.decimate(cmp.t, cmp.tau_log[:, k]), color=LOGGED)
            ax.plot(*st.decimate(cmp.t, cmp.tau_twin[:, k]), color=PREDICTED, lw=0.8)
        ratio = cmp.verdict.channel("joint_angle").ratio
        verdict = "predicts" if cmp.verdict.predicts else "does NOT predict"
        # the columns are logs, the colours logged/predicted: titles in black
        q_ax.set_title(cmp.label, fontweight="bold")
        dq_ax.set_title(f"the twin {verdict} this log; joint-angle gap {ratio[0]:.1f}× / "
                        f"{ratio[1]:.1f}× the noise floor (last 10 s)", fontsize=8.5)
        axes[-1, c].set_xlabel("t (s)")
    for row, text in enumerate(["q (rad)", "Δq, logged − predicted (mrad)", "τ1 filtered (N·m)",
                                "τ2 filtered (N·m)"]):
        axes[row, 0].set_ylabel(text)
    st.legend_above(fig, [st.line(LOGGED, "logged"), st.line(PREDICTED, "predicted"),
                          st.line(st.GREY, "joint 1", "-"), st.line(st.GREY, "joint 2", "--")])
    return fig
