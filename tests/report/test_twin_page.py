"""The report's twin page: logged against predicted joint angles and torques, from the gate's
traces (computed first, drawn from them)."""

from pathlib import Path

import numpy as np
import pytest

from vsctl.calibration.twin_gate import twin_comparison
from vsctl.config import load_config
from vsctl.config.plant import plant_toml
from vsctl.logio import read_log
from vsctl.report import ReportError, build
from vsctl.report import style as st
from vsctl.report.content import Report
from vsctl.report.pdf import pages_of
from vsctl.sim.trial import simulate_to_file


@pytest.fixture(scope="module")
def comparison(tmp_path_factory: pytest.TempPathFactory):
    d = tmp_path_factory.mktemp("twin-page")
    plant = d / "nominal.toml"
    plant.write_text(plant_toml(load_config()))
    log = d / "other.mcap"
    simulate_to_file(load_config(overrides=["robot.l=[0.42, 0.29]"]), log, duration_s=4.0,
                     firmware=load_config())
    return twin_comparison(read_log(log), plant, "other"), plant


def test_the_comparison_holds_the_logged_and_the_predicted_trial(comparison):
    cmp, _ = comparison
    assert cmp.q_log.shape == cmp.q_twin.shape == (4000, 2) == cmp.tau_log.shape
    assert not cmp.verdict.predicts  # the lengths differ
    # the log's own encoder angles, not the twin's
    assert np.array_equal(cmp.q_log, np.asarray(read_log(cmp.verdict.path).channel(
        "/rig/encoder")["q"], dtype=float))
    assert np.max(np.abs(cmp.q_log - cmp.q_twin)) > 0.01


def test_the_twin_page_is_planned_and_every_panel_holds_data(comparison):
    from vsctl.report import twin_page

    cmp, _ = comparison
    rep = Report("Visual-servo trial", [], twin=[cmp])
    assert [title for title, _ in pages_of(rep)] == ["Summary", "Twin"]
    fig = twin_page.twin([cmp], "footer")
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.get_ylabel()]
    assert len(panels) == 4 and all(st.data_items(ax) >= 2 for ax in panels)


def test_a_twin_page_needs_whole_visual_servo_trials(comparison, sweep_log: Path):
    _, plant = comparison
    with pytest.raises(ReportError, match="--twin gates whole visual-servo trials"):
        build([read_log(sweep_log)], twin_plant=plant)
