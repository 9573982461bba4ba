"""The friction pages' ramps read from the log's experiment_params as the identification does."""

from __future__ import annotations

import json
from pathlib import Path

from tests.coverage_logs import rewrite_log
from vsctl.logio import read_log
from vsctl.report.friction_data import friction_report


def _with_ramps(short_log: Path, out: Path, ramps: list[dict[str, float]]) -> Path:
    def meta(name: str, values: dict[str, str]) -> dict[str, str]:
        if name == "vsctl.trial":
            values["experiment_params"] = json.dumps({"ramps": ramps})
        return values

    return rewrite_log(short_log, out, meta=meta)


def test_a_ramp_without_its_joint_is_a_note_not_a_page_under_another_joint(short_log,
                                                                            tmp_path):
    log = read_log(_with_ramps(short_log, tmp_path / "ramps.mcap",
                               [{"joint": 1, "t_start": 0.5, "t_end": 1.0},
                                {"t_start": 1.5, "t_end": 2.0}]))
    rep = friction_report(None, [log], "not identified")
    assert rep.ramps == []
    assert any(n.startswith("no pre-sliding page: ") and "ramps entries need joint, t_start "
               "and t_end" in n for n in rep.notes), rep.notes


def test_ramps_naming_their_joints_are_drawn_under_those_joints(short_log, tmp_path):
    log = read_log(_with_ramps(short_log, tmp_path / "ramps.mcap",
                               [{"joint": 2, "t_start": 0.5, "t_end": 1.0},
                                {"joint": 1, "t_start": 1.5, "t_end": 2.0}]))
    rep = friction_report(None, [log], "not identified")
    assert not any(n.startswith("no pre-sliding page") for n in rep.notes), rep.notes
    assert [r.joint for r in rep.ramps] == [2, 1]
