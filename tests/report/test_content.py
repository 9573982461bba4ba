"""What the report's pages say is true: every figure labelled as what it is, every axis with its
unit, no page half empty, no nuisance value printed as a result, and a log the other commands
refuse refused here too."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure
from pypdf import PdfReader

from tests.helpers import run
from tests.logio.per_message import add_message
from vsctl.analysis.tracking import pixel_errors, reversal_errors, tracking_summary
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.mcap_sink import McapSink
from vsctl.logio.reader import scan
from vsctl.models.arm import inverse_kinematics
from vsctl.report import style as st
from vsctl.report.data import Provenance
from vsctl.report.pdf import footer, pages_of
from vsctl.report.summary import headline_rows

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware_logs"
KINDS = ["servo", "compared", "friction", "hold", "firmware-sweep"]


def _figures(rep: Any) -> list[tuple[str, Figure]]:
    out = []
    for title, draw in pages_of(rep)[1:]:
        fig = draw("footer")
        fig.draw_without_rendering()  # the layout as saved: aspect, tick labels
        out.append((title, fig))
    return out


@pytest.fixture(scope="module")
def figures(reports: Any, presliding_log: Path) -> dict[str, list[tuple[str, Figure]]]:
    from vsctl.report import build

    made = {kind: _figures(reports[kind][0].content) for kind in KINDS[:-1]}
    # the example sweep, whose Stribeck part is not determined: its map is drawn without it
    made["firmware-sweep"] = _figures(build([read_log(FIRMWARE / "sim-friction-sweep.mcap"),
                                             read_log(presliding_log)]))
    yield made
    for figs in made.values():
        for _, fig in figs:
            plt.close(fig)


def test_each_joints_shares_of_the_demand_add_up_to_100_percent(reports):
    rep = reports["servo"][0].content
    terms = rep.trials[0].terms
    assert terms is not None and terms.determined
    shares = terms.shares()
    for k in range(2):
        assert math.isclose(sum(s[k] for s in shares.values()), 1.0, abs_tol=1e-9)
        printed = sum(s[k] for s in terms.percent_shares().values())
        assert round(printed, 6) == 100.0
    # each share is the term's projection onto the demand (an independent computation)
    d = terms.demand[terms.servo]
    for name, values in terms.terms.items():
        v = values[terms.servo]
        for k in range(2):
            assert math.isclose(shares[name][k], float(v[:, k] @ d[:, k] / (d[:, k] @ d[:, k])),
                                rel_tol=1e-9, abs_tol=1e-12)
    rows = [r for r in headline_rows(rep.trials) if r.name.startswith("share of τ")]
    assert rows
    for k in range(2):  # the cells the summary prints add up to 100.0 too
        assert math.isclose(sum(float(r.cells[0].split(" / ")[k]) for r in rows), 100.0,
                            abs_tol=1e-9)


def test_the_time_to_within_2_px_is_counted_from_the_servo_start(short_log):
    log = read_log(short_log)
    s = tracking_summary(log)
    start = log.config.trajectory.pd_init_s
    assert s.servo_start_s == start
    # independently: the first frame from which the 0.5 s running RMS (each window over the
    # frames it holds, cut short at the ends) stays within 2 px
    pe = pixel_errors(log)
    n = pe.norm
    win = max(1, round(0.5 * len(n) / (pe.t[-1] - pe.t[0])))
    running = np.sqrt([np.mean(n[max(0, i - win // 2):i + (win - 1) // 2 + 1] ** 2)
                       for i in range(len(n))])
    above = np.nonzero(running > 2.0)[0]
    first = pe.t[0] if len(above) == 0 else pe.t[above[-1] + 1]
    assert s.convergence_s is not None
    assert s.convergence_s == pytest.approx(first - start, abs=1e-9)
    assert s.convergence_s < pe.t[-1] - start


def _trajectory_reversals(log: Any, t_end: float) -> list[tuple[int, float]]:
    """Sign changes of the desired joint velocities, from the scalar inverse kinematics of the
    circle in the base frame (1 ms grid)."""
    tr = log.config.trajectory
    l1, l2 = log.config.robot.l
    t = np.arange(tr.pd_init_s, t_end, 1e-3)
    ph = tr.omega * (t - tr.pd_init_s)
    q = np.array([inverse_kinematics(l1, l2, (tr.center[0] + tr.radius * math.cos(p),
                                              tr.center[1] + tr.radius * math.sin(p)))
                  for p in ph])
    v = np.diff(q, axis=0)
    out = []
    for j in range(2):
        for i in np.nonzero(v[1:, j] * v[:-1, j] < 0)[0]:
            out.append((j + 1, float(t[i + 1])))
    return sorted(out, key=lambda r: r[1])


def test_the_reversals_scored_are_the_trajectorys():
    log = read_log(FIRMWARE / "sim-circle-sosm-friction.mcap")
    rev = reversal_errors(log)
    want = _trajectory_reversals(log, float(pixel_errors(log).t[-1]))
    assert rev.count == len(want) > 0
    assert list(rev.joints) == [j for j, _ in want]
    assert np.allclose(rev.times, [t for _, t in want], atol=2e-3)
    assert len(rev.peaks_px) == rev.count  # one score a reversal


_UNIT = re.compile(r"\(.+\)")


def _labelled(text: Any) -> bool:
    return any(t.get_visible() and t.get_text() for t in text)


@pytest.mark.parametrize("kind", KINDS)
def test_every_axis_with_numbers_is_labelled_with_its_unit(figures, kind):
    for title, fig in figures[kind]:
        for ax in fig.axes:
            if not (ax.get_visible() and ax.axison):
                continue
            if _labelled(ax.get_xticklabels()):
                assert _UNIT.search(ax.get_xlabel()), (title, "x", ax.get_xlabel())
            if _labelled(ax.get_yticklabels()):
                assert _UNIT.search(ax.get_ylabel()), (title, "y", ax.get_ylabel())


def _covered(fig: Figure, box: tuple[float, float, float, float]) -> float:
    """The share of ``box`` (x0, y0, x1, y1, figure fractions) under axes with data."""
    x0, y0, x1, y1 = box
    grid = np.zeros((40, 40), dtype=bool)
    xs = np.linspace(x0, x1, 40)
    ys = np.linspace(y0, y1, 40)
    for ax in fig.axes:
        if not (ax.get_visible() and ax.axison) or st.data_items(ax) == 0:
            continue
        p = ax.get_position()
        grid |= ((xs[None, :] >= p.x0) & (xs[None, :] <= p.x1)
                 & (ys[:, None] >= p.y0) & (ys[:, None] <= p.y1))
    return float(grid.mean())


@pytest.mark.parametrize("kind", KINDS)
def test_no_page_has_an_empty_half(figures, kind):
    mid_x = (st.LEFT + st.RIGHT) / 2
    mid_y = (st.BOTTOM + st.TOP) / 2
    halves = {"left": (st.LEFT, st.BOTTOM, mid_x, st.TOP),
              "right": (mid_x, st.BOTTOM, st.RIGHT, st.TOP),
              "top": (st.LEFT, mid_y, st.RIGHT, st.TOP),
              "bottom": (st.LEFT, st.BOTTOM, st.RIGHT, mid_y)}
    for title, fig in figures[kind]:
        for name, box in halves.items():
            assert _covered(fig, box) >= 0.3, (title, name)


@pytest.mark.parametrize("kind", KINDS)
def test_every_subtitle_fits_on_its_line_above_the_legend(figures, kind):
    for title, fig in figures[kind]:
        sub = [t for t in fig.texts if math.isclose(t.get_position()[1], 0.915)]
        assert len(sub) == 1 and "\n" not in sub[0].get_text(), title


def test_no_nuisance_value_is_printed_as_a_result(reports):
    rep = reports["friction"][0]
    fr = rep.content.friction
    assert fr is not None
    text = "\n".join(p.extract_text() for p in PdfReader(rep.path).pages)
    modelled = [r for r in fr.ramps if r.model is not None]
    assert modelled
    for jf in fr.joints:
        fit = jf.fit
        x = fit.presliding_x
        if x is None or fit.params["sigma1"].status == "identified":
            continue
        for value in x[1:]:  # σ1 (and J): the output-error fit's nuisance values
            for spec in (".3g", ".4g", ".2e"):
                assert f"σ1 {value:{spec}}" not in text
                assert f"J {value:{spec}}" not in text
        assert re.search(r"σ1 [0-9]", " ".join(r.model_note for r in modelled)) is None


def test_the_footer_names_every_log():
    src = [Provenance(f"log{i}.mcap", f"/x/log{i}.mcap", f"rig t{i}", "presliding", "sim",
                      f"{i:012d}") for i in range(4)]
    text = footer(src)
    assert all(f"log{i}.mcap" in text for i in range(4)) and "more" not in text


def _copy(src: Path, dst: Path, *, topics: Callable[[str], bool] = lambda t: True,
          keep: Callable[[str, int], bool] = lambda t, i: True,
          data: Callable[[str, bytes], bytes] = lambda t, d: d,
          meta: Callable[[str, dict[str, str]], dict[str, str] | None] = lambda n, m: m
          ) -> Path:
    """``src`` rewritten (CRCs right) with topics, messages, payloads or metadata changed
    (``meta`` returning None drops the record)."""
    raw = scan(src)
    with open(dst, "wb") as stream:
        sink = McapSink(stream, profile=raw.header.profile if raw.header else "",
                        library="test")
        for name, record in raw.metadata.items():
            changed = meta(name, dict(record))
            if changed is not None:
                sink.add_metadata(name, changed)
        for ch in raw.channels.values():
            if not topics(ch.topic):
                continue
            sid = sink.register_schema(ch.schema_name, ch.schema_encoding, ch.schema_data)
            cid = sink.register_channel(ch.topic, ch.message_encoding, sid)
            for i, (lt, pt, seq, payload) in enumerate(zip(ch.log_time, ch.publish_time,
                                                           ch.sequence, ch.data, strict=True)):
                if keep(ch.topic, i):
                    add_message(sink, cid, log_time=lt, data=data(ch.topic, payload),
                                      publish_time=pt, sequence=seq)
            sink.flush()
        sink.finish()
    return dst


def _kd_text(name: str, record: dict[str, str]) -> dict[str, str]:
    if name == S.TRIAL_METADATA:
        cfg = json.loads(record["rig_config"])
        cfg["controller"]["kd"] = "x"
        record["rig_config"] = json.dumps(cfg)
    return record


def test_a_gain_that_is_not_a_number_is_one_error_line(short_log, tmp_path, capsys):
    bad = _copy(short_log, tmp_path / "kd.mcap", meta=_kd_text)
    out = tmp_path / "r.pdf"
    code, _, err = run(["report", "-o", str(out), str(bad)], capsys)
    assert code == 2 and "Traceback" not in err
    [line] = err.strip().splitlines()
    assert line.startswith("vsctl: error: ") and "controller.kd" in line and "'x'" in line
    assert not out.exists()


@pytest.mark.parametrize("case", ["torque-invalid-json", "only-events", "half-the-encoder"])
def test_a_log_the_other_commands_refuse_is_refused_by_the_report(case, short_log, tmp_path,
                                                                  capsys):
    dst = tmp_path / f"{case}.mcap"
    if case == "torque-invalid-json":
        bad = _copy(short_log, dst, data=lambda t, d: b'{"tick": ' if t == S.TOPIC_TORQUE else d)
        other = ["replay"]
    elif case == "only-events":
        bad = _copy(short_log, dst, topics=lambda t: t == S.TOPIC_EVENTS)
        other = ["velocity"]
    else:
        bad = _copy(short_log, dst, keep=lambda t, i: not (t == S.TOPIC_ENCODER and i % 2))
        other = ["velocity"]
    code_other, _, err_other = run([*other, str(bad)], capsys)
    assert code_other == 2
    out = tmp_path / "r.pdf"
    code, _, err = run(["report", "-o", str(out), str(bad)], capsys)
    assert code == 2, err
    [line] = err.strip().splitlines()
    assert line.startswith(f"vsctl: error: {bad}: ")
    assert not out.exists()
    # the same fault named: the topic the other command names
    topic = re.search(r"/(rig|controller|sim)/[a-z]+", err_other)
    assert topic is not None and topic.group(0) in line


def _rig_copy(src: Path, dst: Path) -> Path:
    """``src`` as a rig would have recorded it: no /sim/truth, no truth record."""
    return _copy(src, dst, topics=lambda t: t != S.TOPIC_TRUTH,
                 meta=lambda n, m: m if n != S.TRUTH_METADATA else None)


def test_a_rig_trial_is_compared_with_the_identified_map_labelled_a_model(
        short_log, reports, tmp_path):
    from vsctl.report import Computed, build

    fr_result, fr_logs = reports["friction"]
    assert fr_result.content.friction is not None
    friction = fr_result.content.friction.result
    assert friction is not None
    log = read_log(_rig_copy(short_log, tmp_path / "rig.mcap"))
    assert log.truth_record is None and not log.has(S.TOPIC_TRUTH)
    alone = build([log])
    assert alone.trials[0].friction_compare is None
    assert any("no friction-compensation page" in n for n in alone.notes)
    rep = build([log], Computed(friction=friction, friction_logs=[read_log(p) for p in fr_logs]))
    fc = rep.trials[0].friction_compare
    assert fc is not None and fc.is_model and "a model" in fc.source
    terms = rep.trials[0].terms
    assert terms is not None
    assert np.array_equal(fc.compensation, terms.terms["friction"][terms.servo])
    # odd in velocity, as friction is: the map at −v is minus the map at v
    j = rep.trials[0].joints
    assert j is not None
    moving = np.abs(j.qd_best[terms.servo, 0]) > 0.05
    assert np.all(np.sign(fc.friction[moving, 0]) == np.sign(j.qd_best[terms.servo, 0][moving]))


def test_the_reaching_band_starts_at_the_servo_start_and_ends_where_judging_starts(figures,
                                                                                   reports):
    rep = reports["servo"][0].content
    sc = rep.trials[0].sliding
    assert sc is not None
    start = rep.trials[0].servo_start
    fig = next(f for title, f in figures["servo"] if title == "Sliding condition")
    for ax in fig.axes[:2]:
        band = ax.patches[0]
        xy = ax.transData.inverted().transform(
            band.get_transform().transform(band.get_path().vertices))
        assert xy[:, 0].min() == pytest.approx(start, abs=1e-6)
        assert xy[:, 0].max() == pytest.approx(start + sc.verdict.from_s, abs=1e-6)


def test_a_friction_parameter_is_printed_alike_on_every_page(reports):
    from vsctl.report.friction_data import estimate_text

    rep = reports["friction"][0]
    pages = [p.extract_text() for p in PdfReader(rep.path).pages]
    fr = rep.content.friction
    assert fr is not None
    static = next(p for p in pages if "Static friction map" in p)
    for jf in fr.joints:
        for name in ("fc", "sigma2"):
            text = estimate_text(jf.fit, name)
            assert text in pages[0] and text in static, (name, text)


@pytest.mark.parametrize("kind", ["servo", "compared", "friction", "hold"])
def test_every_time_axis_spans_the_trial_from_0(figures, reports, kind):
    rep = reports[kind][0].content
    end = max(t.t_end for t in rep.trials)
    axes = [ax for _, fig in figures[kind] for ax in fig.axes
            if ax.get_xlabel().startswith("trial time") and ax.get_xlabel().endswith("(s)")]
    assert axes
    for ax in axes:
        lo, hi = ax.get_xlim()
        assert lo == 0.0 and hi == pytest.approx(end), ax.get_xlabel()
