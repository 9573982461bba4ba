"""``vsctl report``: every page kind, read back from the PDF as a reader gets it."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import pytest
from pypdf import PdfReader

from tests.helpers import run
from vsctl import __version__
from vsctl.logio import read_log
from vsctl.report import style as st
from vsctl.report.data import config_hash
from vsctl.report.pdf import EmptyAxesError, _check
from vsctl.report.summary import headline_rows

SERVO = ["Summary", "Image plane", "Pixel error", "Joint angles", "Torques", "Joint velocity",
         "Velocity reversals", "Controller internals", "Sliding condition", "Sliding variables",
         "Torque terms", "Friction compensation"]
TITLES = {"servo": SERVO, "compared": SERVO,
          "friction": ["Summary", "Friction sweep over time", "Static friction map",
                       "Pre-sliding fit"],
          "presliding": ["Summary", "Pre-sliding ramps"],
          "hold": ["Summary", "PD hold"]}


def texts(path: Path) -> list[str]:
    return [page.extract_text() for page in PdfReader(path).pages]


@pytest.mark.parametrize("kind", list(TITLES))
def test_each_page_kind_has_its_pages_bookmarks_metadata_and_footer(reports, kind):
    result, logs = reports[kind]
    assert result.pages == TITLES[kind]
    reader = PdfReader(result.path)
    pages = [p.extract_text() for p in reader.pages]
    assert len(pages) == len(TITLES[kind])
    for text, title in zip(pages[1:], TITLES[kind][1:], strict=True):
        assert title in text
    outline = [(item.title, reader.get_destination_page_number(item))
               for item in reader.outline]
    assert outline == [(title, i) for i, title in enumerate(TITLES[kind])]
    meta = reader.metadata
    first = read_log(logs[0])
    trial_id = f"{first.metadata['rig_id']} {first.metadata['started_at']}"
    assert meta is not None and meta.title and trial_id in (meta.subject or "")
    for text in pages:  # the footer: log, trial id, configuration hash, version
        assert logs[0].name in text and trial_id in text
        assert f"config {config_hash(first.rig_config_table)}" in text
        assert f"vsctl {__version__}" in text


@pytest.mark.parametrize("kind", list(TITLES))
def test_no_page_has_an_empty_axes(reports, kind):
    result, _ = reports[kind]
    for record in result.records[1:]:
        assert record.axes_items and all(n > 0 for n in record.axes_items), record.title


def test_an_empty_axes_is_refused_before_saving():
    fig = st.new_page("t", "", "f")
    ax = fig.add_subplot(2, 1, 1)
    ax.plot([0, 1], [0, 1])
    empty = fig.add_subplot(2, 1, 2)
    st.hline(empty, 1.0)  # a reference line alone is not data
    with pytest.raises(EmptyAxesError):
        _check(fig, "t")
    plt.close(fig)


@pytest.mark.parametrize("kind", ["servo", "compared"])
def test_summary_figures_equal_vsctl_info_json(reports, kind, capsys):
    result, logs = reports[kind]
    summary = texts(result.path)[0]
    for log in logs:
        code, out, err = run(["info", "--json", str(log)], capsys)
        assert code == 0, err
        info = json.loads(out)
        tr = info["tracking"]
        for key in ("rms_last10_px", "max_last10_px", "rms_px"):
            assert f"{tr[key]:.3f}" in summary, key
        shares = info["torque_terms"]["terms"]
        for term in shares.values():
            s = term["share_percent"]
            assert f"{s[0]:.1f} / {s[1]:.1f}" in summary
    assert "sliding condition" in summary and ("holds" in summary or "does not hold" in summary)


def test_two_trials_have_their_difference_and_the_better_one_marked(reports):
    result, _ = reports["compared"]
    summary = texts(result.path)[0]
    assert "difference (2 − 1)" in summary and "better" in summary
    rep = result.content
    rms = next(r for r in headline_rows(rep.trials) if r.name.startswith("RMS pixel error, last"))
    a, b = rms.values
    assert a is not None and b is not None and a != b
    assert rms.better == (0 if a < b else 1)
    assert f"{b - a:+.3g}" in summary


def test_a_friction_report_shows_friction_and_nothing_of_a_servo_trial(reports):
    result, _ = reports["friction"]
    pages = texts(result.path)
    summary = pages[0]
    assert "Identified friction" in summary and "Fc (N·m)" in summary and "σ0 (N·m/rad)" in summary
    for text in pages:
        assert "Kd" not in text and "q1 − q1,d" not in text and "γs2" not in text
    assert "no image-plane, pixel-error, controller or sliding pages" in summary


def test_the_static_map_is_scaled_by_its_data_not_by_the_band(reports):
    from vsctl.report.friction_pages import static_map

    rep = reports["friction"][0].content
    assert rep.friction is not None
    fig = static_map(rep.friction, "footer")
    maps = [ax for ax in fig.axes if ax.get_xscale() == "log" and "steady" in ax.get_ylabel()]
    assert len(maps) == 2
    for ax, jf in zip(maps, rep.friction.joints, strict=True):
        torques = [abs(p.torque) for p in jf.points]
        lo, hi = ax.get_ylim()
        assert hi - lo <= 1.6 * max(torques)  # the band may reach far beyond; the scale not
    plt.close(fig)


def test_a_presliding_log_alone_says_why_it_has_no_model(reports):
    result, _ = reports["presliding"]
    pages = texts(result.path)
    assert "friction not identified" in pages[0]
    assert "no model curve" in pages[1]


def test_logs_of_different_kinds_are_refused_in_one_line(short_log, hold_log, tmp_path,
                                                        capsys):
    out = tmp_path / "mixed.pdf"
    code, _, err = run(["report", str(short_log), str(hold_log), "-o", str(out)], capsys)
    assert code == 2 and err.startswith("vsctl: error: cannot report") and err.count("\n") == 1
    assert not out.exists()


def test_torque_terms_the_caller_computed_are_shown_not_replayed_again(short_log,
                                                                      monkeypatch):
    import vsctl.replay
    from vsctl.report import Computed, build

    log = read_log(short_log)
    terms = vsctl.replay.open_loop(log, vsctl.replay.replay_config(log)).terms

    def no_replay(*args, **kwargs):
        raise AssertionError("the report replayed the log again")

    monkeypatch.setattr(vsctl.replay, "torque_terms", no_replay)
    rep = build([log], Computed(terms={log.path: terms}))
    assert rep.trials[0].terms is terms and rep.trials[0].info.torque_terms is terms



@pytest.mark.parametrize(("plane", "pattern"), [
    ("horizontal", r"Θ̂b \((10\S+ )?kg·m²\)"),
    ("vertical", r"Θ̂b \((?P<p>(10\S+ )?)kg·m² \(θ4, θ5: (?P=p)kg·m\)\)")])
def test_the_internals_page_gives_theta_b_the_units_of_its_plane(plane, pattern, tmp_path):
    """θ1..θ3 are inertias (kg·m²); the vertical plane's θ4, θ5 multiply gravity (kg·m), drawn
    in the same power of 1000."""
    import re

    from vsctl.config import load_config
    from vsctl.report.data import trial_report
    from vsctl.report.servo_pages import internals
    from vsctl.sim.trial import simulate_to_file

    path = tmp_path / f"{plane}.mcap"
    config = load_config(overrides=["trajectory.pd_init_s=0.5", f"robot.plane='{plane}'"])
    simulate_to_file(config, path, duration_s=1.5)
    fig = internals([trial_report(read_log(path), plane)], "footer")
    labels = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel().startswith("Θ̂b")]
    plt.close(fig)
    assert len(labels) == 1 and re.fullmatch(pattern, labels[0]), labels
