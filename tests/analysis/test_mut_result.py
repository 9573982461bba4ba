"""What friction identification returns, as it is handed to JSON, against dictionaries written out.

The identification's tests read these objects through whole fits; here each is made by hand,
with every optional field both present and absent, and its ``as_dict`` compared with the
dictionary written out, through the standard library's ``json`` (what ``--json`` prints).
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from vsctl.analysis.friction.result import (
    ASSUMED,
    BOUND,
    IDENTIFIED,
    NOT_DETERMINED,
    PARAMS,
    Estimate,
    FrictionResult,
    JointFit,
    PlateauResult,
    not_determined,
)


def test_the_statuses_and_parameters_are_the_documented_ones():
    assert (IDENTIFIED, BOUND, ASSUMED, NOT_DETERMINED) == ("identified", "bound", "assumed",
                                                           "not determined")
    assert PARAMS == ("fc", "fs", "vs", "sigma0", "sigma1", "sigma2")


def test_an_estimate_s_dict_has_side_and_note_only_when_set():
    assert Estimate(0.3, 0.01, IDENTIFIED).as_dict() == {"value": 0.3, "stderr": 0.01,
                                                         "status": "identified"}
    assert Estimate(150.0, None, BOUND, side="lower", note="a torque").as_dict() == {
        "value": 150.0, "stderr": None, "status": "bound", "side": "lower", "note": "a torque"}
    assert Estimate(0.2, None, BOUND, side="upper").as_dict() == {
        "value": 0.2, "stderr": None, "status": "bound", "side": "upper"}
    assert Estimate(0.5, None, ASSUMED, note="from x").as_dict() == {
        "value": 0.5, "stderr": None, "status": "assumed", "note": "from x"}
    # a side of "" is still a side; a note of "" is none
    assert Estimate(1.0, None, BOUND, side="", note="").as_dict() == {
        "value": 1.0, "stderr": None, "status": "bound", "side": ""}


def test_not_determined_has_no_value_and_says_why():
    e = not_determined("no pre-sliding data")
    assert e == Estimate(None, None, "not determined", None, "no pre-sliding data")
    assert e.as_dict() == {"value": None, "stderr": None, "status": "not determined",
                           "note": "no pre-sliding data"}


@pytest.mark.parametrize(("status", "known"), [(IDENTIFIED, 2.5), (ASSUMED, 2.5), (BOUND, None),
                                               (NOT_DETERMINED, None), ("other", None)])
def test_only_an_identified_or_assumed_value_is_known(status, known):
    assert Estimate(2.5, 0.1, status).known == known


def test_an_estimate_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Estimate(1.0, None, IDENTIFIED).value = 2.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        plateau(0.1, None).joint = 2  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        FrictionResult([]).joints = []  # type: ignore[misc]


def plateau(v: float, rejected: str | None, t: float = 1.0) -> PlateauResult:
    return PlateauResult(joint=2, t_start=t, t_end=t + 2.0, velocity=v, torque=0.31, accel=0.0,
                         counts=420.0, rejected=rejected, source="/logs/a.mcap")


def test_a_plateau_s_reversal_distance_defaults_to_none():
    assert plateau(0.1, None).from_reversal is None


def test_a_fresh_joint_fit_is_empty_and_fits_do_not_share_their_lists():
    a, b = JointFit(1), JointFit(2)
    a.params["fc"] = Estimate(0.3, 0.01, IDENTIFIED)
    a.warnings.append("w")
    a.plateaus.append(plateau(0.1, None))
    assert (b.params, b.warnings, b.plateaus) == ({}, [], [])
    assert (b.inertia, b.torque_offset, b.presliding_x, b.direction, b.bristle) == (
        None, None, None, "both", None)


def test_a_joint_fit_s_dict_lists_every_parameter_and_its_rejections():
    fit = JointFit(2)
    fit.params = {"fc": Estimate(0.3, 0.01, IDENTIFIED),
                  "sigma0": Estimate(150.0, None, BOUND, side="lower", note="n"),
                  "vs": not_determined("why")}
    fit.warnings = ["w1", "w2"]
    fit.plateaus = [plateau(0.1, None, 1.0), plateau(-0.2, "unsteady", 4.0),
                    plateau(0.4, None, 7.0), plateau(-0.5, "saturated", 10.0)]
    fit.inertia = 0.012
    fit.torque_offset = Estimate(0.02, 0.001, IDENTIFIED)
    assert [p.velocity for p in fit.used] == [0.1, 0.4]
    got = fit.as_dict()
    want = {"joint": 2,
            "fc": {"value": 0.3, "stderr": 0.01, "status": "identified"},
            "fs": None, "vs": {"value": None, "stderr": None, "status": "not determined",
                               "note": "why"},
            "sigma0": {"value": 150.0, "stderr": None, "status": "bound", "side": "lower",
                       "note": "n"},
            "sigma1": None, "sigma2": None,
            "warnings": ["w1", "w2"], "plateaus_used": 2, "plateaus_rejected": 2,
            "rejections": [{"t_start": 4.0, "velocity": -0.2, "reason": "unsteady"},
                           {"t_start": 10.0, "velocity": -0.5, "reason": "saturated"}],
            "inertia": 0.012,
            "torque_offset": {"value": 0.02, "stderr": 0.001, "status": "identified"}}
    assert got == want
    assert list(got) == list(want)  # in this order
    assert json.loads(json.dumps(got)) == want
    got["warnings"].append("x")  # a copy
    assert fit.warnings == ["w1", "w2"]


def test_a_one_direction_fit_says_its_direction():
    fit = JointFit(1, direction="negative")
    got = fit.as_dict()
    assert got["direction"] == "negative" and list(got)[-1] == "direction"
    assert got["torque_offset"] is None and got["rejections"] == []
    assert (got["plateaus_used"], got["plateaus_rejected"]) == (0, 0)
    assert "direction" not in JointFit(1).as_dict()


def test_a_result_s_dict_is_its_joints_in_order():
    a, b = JointFit(2), JointFit(1, direction="positive")
    assert FrictionResult([a, b]).as_dict() == {"joints": [a.as_dict(), b.as_dict()]}
    assert FrictionResult([]).as_dict() == {"joints": []}
