"""The identification's driver and its assumed values, against answers known by construction.

tests/test_identify_friction.py runs :func:`identify` on simulated experiments, minutes with the
JIT off and every joint alike. Here it runs in a fraction of a second on a constructed sweep:
each joint (with its own map, speeds and torque limit) at constant speeds in both directions,
its torque the static map written out, the plateaus listed as a sweep lists them — the answer
is the map itself. :func:`fill` and :func:`complete_set` run on estimates made by hand, each
assumed value against its closed form (σ2·Fc/(Fs − Fc), 2ζ√(σ0 J) − σ2).
"""

from __future__ import annotations

import importlib
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.analysis.test_mut_logdata import Channel
from vsctl.analysis.friction.identify import (
    DAMPING_RATIO,
    PASSIVITY_MARGIN,
    complete_set,
    configured_inertia,
    fill,
    identify,
)
from vsctl.analysis.friction.result import (
    ASSUMED,
    BOUND,
    IDENTIFIED,
    NOT_DETERMINED,
    Estimate,
    JointFit,
    not_determined,
)
from vsctl.config import load_config
from vsctl.config.params import arm_params_from_config
from vsctl.errors import AnalysisError, LogError
from vsctl.logio import schemas as S
from vsctl.models.arm import inertia_matrix
from vsctl.models.lugre import LugreParams

FS = 500.0
CPR = 65536
DELTA = 2 * math.pi / CPR
TRUTH = ({"fc": 0.3, "fs": 0.45, "vs": 0.05, "sigma2": 0.2},
         {"fc": 0.12, "fs": 0.2, "vs": 0.03, "sigma2": 0.05})
OFFSET = (0.01, -0.02)  # a constant torque offset of each joint (gravity, a bias)
SPEEDS = (0.01, 0.02, 0.035, 0.05, 0.08, 0.12, 0.2, 0.35, 0.6)
SCALE = (1.0, 0.7)  # joint 2 runs at 0.7 of joint 1's speeds
# the module itself (the package's ``identify`` is the function)
identify_module = importlib.import_module("vsctl.analysis.friction.identify")
CONFIG = {"fc": [0.25, 0.1], "fs": [0.5, 0.3], "vs": [0.04, 0.02], "sigma2": [0.3, 0.07],
          "sigma0": [900.0, 400.0], "sigma1": [1.0, 0.5]}


def stribeck_map(p: dict[str, float], v: float) -> float:
    return (math.copysign(1.0, v) * (p["fc"] + (p["fs"] - p["fc"]) * math.exp(-(v / p["vs"]) ** 2))
            + p["sigma2"] * v)


class SweepLog:
    """A friction sweep: each joint through SPEEDS (× SCALE) in both directions, 2 s each, at
    exactly constant speed, its torque the map at that speed plus OFFSET."""

    path = Path("/logs/sweep.mcap")

    def __init__(self, experiment: str = "friction_sweep", listed: bool = True,
                 still: tuple[bool, bool] = (False, False), friction: dict[str, Any] | None = None,
                 pose: list[float] | None = None) -> None:
        self.experiment = experiment
        vel = [v * sg for v in SPEEDS for sg in (1, -1)]
        n = int(FS * 2.0)
        t = np.arange(len(vel) * n) / FS
        q = np.zeros((len(t), 2))
        tau = np.zeros((len(t), 2))
        plateaus = []
        for j in (0, 1):
            pos = 0.0
            for k, v in enumerate(vel):
                vj = 0.0 if still[j] else v * SCALE[j]
                span = slice(k * n, (k + 1) * n)
                q[span, j] = pos + vj * np.arange(n) / FS
                pos = q[(k + 1) * n - 1, j] + vj / FS
                tau[span, j] = stribeck_map(TRUTH[j], vj or v) + OFFSET[j]
                plateaus.append({"joint": j + 1, "t_start": k * n / FS + 0.1,
                                 "t_end": (k + 1) * n / FS - 0.01})
        self.channels = {S.TOPIC_ENCODER: Channel(t=t, counts=q / DELTA),
                         S.TOPIC_TORQUE: Channel(t=t, tau=tau, tau_demand=tau)}
        self.rig_config_table: dict[str, Any] = {
            "encoder": {"cpr": CPR}, "rates": {"control_hz": FS},
            "robot": {"tau_max": [3.5, 1.2]}, "friction": friction or {}}
        self.experiment_params: dict[str, Any] = {"plateaus": plateaus} if listed else {}
        if pose is not None:
            self.experiment_params["pose"] = pose
        self.with_config = False

    def channel(self, topic: str, needed_for: str = "") -> Channel:
        return self.channels[topic]

    @property
    def config(self) -> Any:
        if not self.with_config:
            raise LogError(f"{self.path}: no configuration")
        return load_config()


def check_map(fits: Any, joints: tuple[int, ...] = (0, 1)) -> None:
    assert [f.joint for f in fits.joints] == [j + 1 for j in joints]
    for f, j in zip(fits.joints, joints, strict=True):
        for k, want in TRUTH[j].items():
            e = f.params[k]
            assert e.status == IDENTIFIED, (j, k, e)
            assert e.value == pytest.approx(want, rel=2e-3), (j, k)
        assert f.torque_offset is not None
        assert f.torque_offset.value == pytest.approx(OFFSET[j], abs=1e-4)


def test_a_constructed_sweep_identifies_each_joint_s_own_map():
    r = identify([SweepLog()], pose_inertia=(0.5, 0.1))  # type: ignore[list-item]
    check_map(r)
    for f in r.joints:
        assert f.params["sigma0"] == not_determined("no pre-sliding data (record a presliding "
                                                    "experiment)")
        assert f.params["sigma1"].status == NOT_DETERMINED
        assert "σ0 not determined: no pre-sliding data (record a presliding experiment)" \
            in f.warnings
        assert any(w.startswith("σ1 not determined: no bristle data") and
                   w.endswith("(--fill-assumed chooses one inside the passivity region)")
                   for w in f.warnings)
        assert len(f.plateaus) == 2 * len(SPEEDS)
        assert not any("passive" in w for w in f.warnings)  # no complete set to check


def test_one_joint_alone_is_that_joint():
    check_map(identify([SweepLog()], joints=(1,)), joints=(1,))  # type: ignore[list-item]


@pytest.mark.parametrize(("direction", "sign"), [("positive", 1.0), ("negative", -1.0)])
def test_one_direction_keeps_that_direction_s_plateaus(direction, sign):
    r = identify([SweepLog()], joints=(1,), direction=direction)  # type: ignore[list-item]
    f = r.joints[0]
    assert f.direction == direction and len(f.plateaus) == len(SPEEDS)
    assert all(p.velocity * sign > 0 for p in f.plateaus)


@pytest.mark.parametrize("direction", ["postive", "", "Both"])
def test_an_unknown_direction_is_refused(direction):
    with pytest.raises(AnalysisError) as err:
        identify([SweepLog()], direction=direction)  # type: ignore[list-item]
    assert str(err.value) == ("direction must be one of both, positive, negative, got "
                              f"{direction!r}")


def test_unlisted_plateaus_of_a_sweep_are_searched_for():
    r = identify([SweepLog(listed=False)], joints=(0,))  # type: ignore[list-item]
    f = r.joints[0]
    assert f.plateaus and f.params["fc"].status == IDENTIFIED
    assert f.params["fc"].value == pytest.approx(TRUTH[0]["fc"], rel=0.02)


@pytest.mark.parametrize("experiment", ["presliding", "bristle"])
def test_ramps_or_sines_have_no_plateaus_by_design(experiment):
    with pytest.raises(AnalysisError, match=r"^joint 1: no constant-speed plateau in the data; "
                                            "record a friction-sweep experiment$"):
        identify([SweepLog(experiment, listed=False)], joints=(0,))  # type: ignore[list-item]


def test_a_joint_that_never_moves_in_any_log_is_refused():
    log = SweepLog(still=(False, True))
    with pytest.raises(AnalysisError, match=r"^joint 2 never moves in the data \(less than 2 "
                                            r"encoder counts\): nothing to identify$"):
        identify([log], joints=(1,))  # type: ignore[list-item]
    check_map(identify([log, SweepLog()], joints=(1,)), joints=(1,))  # type: ignore[list-item]


@pytest.mark.parametrize(("counts", "refused"), [(1.99, True), (2.0, False)])
def test_never_moving_is_under_2_counts_end_to_end(counts, refused):
    log = SweepLog(still=(False, True))
    c = log.channels[S.TOPIC_ENCODER]["counts"]
    c[-1, 1] = counts
    if refused:
        with pytest.raises(AnalysisError, match="never moves"):
            identify([log], joints=(1,))  # type: ignore[list-item]
    else:  # moved 2 counts: past the check (the zero-speed plateaus that follow fit nothing)
        try:
            identify([log], joints=(1,))  # type: ignore[list-item]
        except AnalysisError as e:
            assert "never moves" not in str(e)


def test_fill_assumed_takes_sigma0_from_the_configuration_and_sigma1_from_passivity():
    j_big = (5.0, 2e-6)  # joint 1: critical damping far above 0.5 × the passivity limit;
    # joint 2: below it
    r = identify([SweepLog(friction=CONFIG)], fill_assumed=True,  # type: ignore[list-item]
                 pose_inertia=j_big)
    for f in r.joints:
        i = f.joint - 1
        s0 = f.params["sigma0"]
        assert s0 == Estimate(CONFIG["sigma0"][i], None, ASSUMED,
                              note="the log's rig configuration (friction.sigma0)")
        fc, fs, s2 = (f.params[k].value for k in ("fc", "fs", "sigma2"))
        assert fc is not None and fs is not None and s2 is not None
        limit = s2 * fc / (fs - fc)
        crit = 2.0 * math.sqrt(CONFIG["sigma0"][i] * j_big[i]) - s2
        s1 = f.params["sigma1"]
        assert s1.status == ASSUMED
        if i == 0:
            assert crit > 0.5 * limit
            assert s1.value == pytest.approx(0.5 * limit, rel=1e-12)
            assert s1.note == ("not identifiable; chosen as 0.5 × the passivity limit "
                               f"σ2·Fc/(Fs − Fc) = {limit:.4g}")
        else:
            assert 0 < crit < 0.5 * limit
            assert s1.value == pytest.approx(crit, rel=1e-12)
            assert s1.note.startswith("not identifiable; chosen as critical damping")
            assert f"J = {j_big[1]:.4g} kg·m²" in s1.note
        assert f"σ1 assumed = {s1.value:.4g} N·m·s/rad" in f.warnings[-1]
        assert not any(w.startswith("σ1 not determined") for w in f.warnings)
        assert complete_set(f) == LugreParams(CONFIG["sigma0"][i], s1.value, s2, fc, fs,
                                              f.params["vs"].value)


def test_fill_assumed_without_a_configured_sigma0_is_one_error():
    with pytest.raises(AnalysisError, match=r"^joint 1: sigma0 is not identified and the "
                                            "log's configuration has no friction.sigma0 to "
                                            "assume$"):
        identify([SweepLog(friction={})], joints=(0,), fill_assumed=True)  # type: ignore[list-item]


def test_the_configured_inertia_is_read_at_the_sweep_s_pose_for_each_joint():
    cfg = load_config()
    arm = arm_params_from_config(cfg.robot)
    default = [float(x) for x in cfg.experiments.friction_sweep.pose]
    pose = [default[0] + 0.4, default[1] - 1.1]
    log: Any = SweepLog(pose=pose)
    assert configured_inertia(log, 0) is None  # no configuration: no robot model
    log.with_config = True
    h = inertia_matrix(arm, (pose[0], pose[1]))
    assert configured_inertia(log, 0) == float(h[0][0])
    assert configured_inertia(log, 1) == float(h[1][1])
    assert h[0][0] != h[1][1]
    log.experiment_params.pop("pose")
    h0 = inertia_matrix(arm, (default[0], default[1]))
    assert configured_inertia(log, 0) == float(h0[0][0]) != float(h[0][0])


def test_the_configured_inertia_is_what_fill_assumed_uses_without_a_given_one():
    log: Any = SweepLog(friction=CONFIG)
    log.with_config = True
    h = configured_inertia(log, 0)
    assert h is not None
    f = identify([log], joints=(0,), fill_assumed=True).joints[0]
    fc, fs, s2 = (f.params[k].value for k in ("fc", "fs", "sigma2"))
    assert fc is not None and fs is not None and s2 is not None
    crit = 2.0 * math.sqrt(CONFIG["sigma0"][0] * h) - s2
    want = min(0.5 * s2 * fc / (fs - fc), max(crit, 0.0))
    assert f.params["sigma1"].value == pytest.approx(want, rel=1e-12)


# --- fill and complete_set on hand-made estimates ----------------------------------------------

def fit_with(**params: Estimate) -> JointFit:
    f = JointFit(2)
    base = {k: Estimate(v, 0.001, IDENTIFIED) for k, v in
            {"fc": 0.1, "fs": 0.15, "vs": 0.03, "sigma2": 0.06}.items()}
    base |= {"sigma0": not_determined("x"), "sigma1": not_determined("y")}
    f.params = base | params
    return f


def test_the_constants_are_the_documented_ones():
    assert PASSIVITY_MARGIN == 0.5 and DAMPING_RATIO == 1.0


def test_a_lower_bound_above_the_configuration_is_assumed_instead():
    f = fit_with(fs=Estimate(0.42, None, BOUND, side="lower"),
                 vs=Estimate(0.01, None, BOUND, side="lower"))
    fill(f, CONFIG, 0.01)
    assert f.params["fs"] == Estimate(0.42, None, ASSUMED, note=(
        "the data's lower bound (the log's configuration, 0.3, lies below it)"))
    assert f.params["vs"] == Estimate(0.02, None, ASSUMED, note=(
        "the log's rig configuration (friction.vs); the data give vs ≥ 0.01"))
    assert f.params["fc"].status == IDENTIFIED and f.params["fc"].value == 0.1


def test_an_upper_bound_is_named_and_the_configuration_kept():
    f = fit_with(vs=Estimate(0.01, None, BOUND, side="upper"),
                 fs=Estimate(0.2, None, BOUND, side="upper"))
    fill(f, CONFIG, None)
    assert f.params["vs"] == Estimate(0.02, None, ASSUMED, note=(
        "the log's rig configuration (friction.vs); the data give vs ≤ 0.01"))
    assert f.params["fs"].value == 0.3


def test_a_lower_bound_equal_to_the_configuration_keeps_the_configuration_s_note():
    f = fit_with(fs=Estimate(0.3, None, BOUND, side="lower"))
    fill(f, CONFIG, None)
    assert f.params["fs"].note == ("the log's rig configuration (friction.fs); the data give "
                                   "fs ≥ 0.3")


def test_an_assumed_fs_below_the_identified_fc_is_raised_to_fc():
    f = fit_with(fc=Estimate(0.35, 0.001, IDENTIFIED), fs=not_determined("z"))
    fill(f, CONFIG, None)  # configured Fs of joint 2: 0.3
    assert f.params["fs"] == Estimate(0.35, None, ASSUMED, note=(
        "Fc (the assumed Fs 0.3 was below the identified Fc)"))
    # Fs = Fc: no Stribeck drop, and no inertia: σ1 = 0
    assert f.params["sigma1"].value == 0.0
    assert f.params["sigma1"].note == "not identifiable; chosen as no Stribeck drop and no " \
                                      "inertia: 0"
    f = fit_with(fc=Estimate(0.3, 0.001, IDENTIFIED), fs=not_determined("z"))
    fill(f, CONFIG, None)
    assert f.params["fs"].note == "the log's rig configuration (friction.fs)"  # equal: kept


def test_no_stribeck_drop_with_an_inertia_is_critical_damping():
    f = fit_with(fs=Estimate(0.1, 0.001, IDENTIFIED))
    fill(f, CONFIG, 0.004)
    want = 2.0 * math.sqrt(400.0 * 0.004) - 0.06
    assert f.params["sigma1"].value == pytest.approx(want, rel=1e-14)


def test_critical_damping_below_zero_is_zero():
    f = fit_with()
    fill(f, CONFIG, 1e-9)  # 2√(σ0 J) ≈ 0.0013 < σ2 = 0.06
    assert f.params["sigma1"].value == 0.0
    assert "critical damping" in f.params["sigma1"].note


def test_the_two_sigma1_rules_meet_at_equality_on_the_passivity_side():
    # Fc 0.5, Fs 0.75, σ2 0.25: limit 0.5; σ0 256, J 2⁻¹²: 2√(σ0 J) − σ2 = 0.25 = 0.5 × limit,
    # every step exact in binary
    f = fit_with(fc=Estimate(0.5, 0.001, IDENTIFIED), fs=Estimate(0.75, 0.001, IDENTIFIED),
                 sigma2=Estimate(0.25, 0.001, IDENTIFIED),
                 sigma0=Estimate(256.0, None, ASSUMED))
    fill(f, CONFIG, 2.0 ** -12)
    assert f.params["sigma1"].value == 0.25
    assert "passivity limit σ2·Fc/(Fs − Fc)" in f.params["sigma1"].note
    assert not f.params["sigma1"].note.startswith("not identifiable; chosen as critical")


def test_an_identified_sigma1_is_kept_and_assumed_values_are_not_refilled():
    s1 = Estimate(0.7, 0.01, IDENTIFIED)
    vs = Estimate(0.011, None, ASSUMED, note="given")
    f = fit_with(sigma1=s1, vs=vs)
    fill(f, CONFIG, 0.01)
    assert f.params["sigma1"] is s1 and f.params["vs"] is vs
    assert f.params["sigma0"].value == 400.0
    assert not f.warnings


@pytest.mark.parametrize("config", [{}, {"sigma0": [1.0]}, {"sigma0": "x"},
                                    {"sigma0": [1.0, "many"]}, {"sigma0": [1.0, None]}])
def test_a_missing_configured_value_is_one_error_naming_the_joint(config):
    with pytest.raises(AnalysisError, match=r"^joint 2: sigma0 is not identified and the "
                                            r"log's configuration has no friction\.sigma0"):
        fill(fit_with(), config, 0.01)


def test_a_complete_set_needs_every_parameter_known():
    f = fit_with(sigma0=Estimate(400.0, None, ASSUMED), sigma1=Estimate(0.2, 0.01, IDENTIFIED))
    assert complete_set(f) == LugreParams(400.0, 0.2, 0.06, 0.1, 0.15, 0.03)
    for k in ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs"):
        g = fit_with(sigma0=Estimate(400.0, None, ASSUMED),
                     sigma1=Estimate(0.2, 0.01, IDENTIFIED))
        g.params[k] = Estimate(1.0, None, BOUND, side="lower")
        assert complete_set(g) is None, k


# --- the pre-sliding and bristle branches, their fits replaced by recorders --------------------
# (the fits themselves: tests/analysis/test_friction_presliding.py and test_bristle.py; here
# what identify hands them and does with what they return)

class Recorder:
    def __init__(self, monkeypatch: pytest.MonkeyPatch, sigma0: float | None,
                 sigma1: float | None = None) -> None:
        self.sigma0_calls: list[tuple[Any, ...]] = []
        self.sigma1_calls: list[tuple[Any, ...]] = []
        self.settles: list[float] = []
        self.static_calls: list[tuple[Any, ...]] = []
        real_measure = identify_module.measure_all
        real_static = identify_module.fit_static_map

        def fit_sigma0(d: Any, j: int, fit: JointFit, windows: Any, static: Any,
                       inertia: Any) -> None:
            self.sigma0_calls.append((d, j, list(windows), static, inertia))
            fit.params["sigma0"] = (Estimate(sigma0, sigma0 / 50, IDENTIFIED)
                                    if sigma0 is not None else
                                    Estimate(100.0, None, BOUND, side="lower"))

        def measure_all(spans: Any, j: int, direction: str, settle: float) -> Any:
            self.settles.append(settle)
            return real_measure(spans, j, direction, settle)

        def fit_static_map(plateaus: Any, fit: JointFit, prior_vs: float, *rest: Any) -> Any:
            self.static_calls.append((prior_vs, *rest))
            fit.warnings.append("static fit ran")
            return real_static(plateaus, fit, prior_vs, *rest)

        def sigma1_estimate(d: Any, j: int, edges: Any, static: Any, s2: Estimate,
                            inertia: Any, s0_start: float) -> Any:
            self.sigma1_calls.append((d, j, edges, static, s2, inertia, s0_start))
            return Estimate(sigma1, 0.01, IDENTIFIED), None

        for name, f in (("fit_sigma0", fit_sigma0), ("measure_all", measure_all),
                        ("fit_static_map", fit_static_map),
                        ("sigma1_estimate", sigma1_estimate)):
            monkeypatch.setattr(identify_module, name, f)


def with_ramps(log: SweepLog, joint: int = 1) -> SweepLog:
    log.experiment_params["ramps"] = [{"joint": joint, "t_start": 0.5, "t_end": 1.5},
                                      {"joint": joint, "t_start": 2.5, "t_end": 3.0}]
    return log


@pytest.mark.parametrize(("sigma0", "settle"), [
    (900.0, 5.0 * 0.45 / 900.0 / DELTA),  # five bristle lengths Fs/σ0: 26 counts > 24
    (3000.0, 24.0),  # 7.8 counts: the 24-count floor, no second measurement
])
def test_an_identified_sigma0_remeasures_the_plateaus_and_refits_the_map_with_it(
        monkeypatch, sigma0, settle):
    rec = Recorder(monkeypatch, sigma0)
    log = with_ramps(SweepLog(friction={"vs": [0.07, 0.01]}))
    f = identify([log], joints=(0,), pose_inertia=(0.25, 0.5)).joints[0]  # type: ignore[list-item]
    assert rec.settles == ([24.0] if settle == 24.0 else [24.0, pytest.approx(settle, rel=2e-3)])
    assert rec.static_calls[0] == (0.07,)  # the configured vs as the prior, joint 1's
    assert rec.static_calls[1] == (0.07, sigma0, DELTA)
    assert f.warnings.count("static fit ran") == 1  # the first fit's warnings replaced
    assert len(rec.sigma0_calls) == 2
    for d, j, windows, static, inertia in rec.sigma0_calls:
        assert j == 0 and windows == [(0.5, 1.5), (2.5, 3.0)] and inertia == 0.25
        assert d.log is log
        assert static == pytest.approx((0.3, 0.45, 0.05, 0.2), rel=2e-3)
    assert f.params["sigma0"].value == sigma0
    assert f.params["fc"].value == pytest.approx(0.3, rel=2e-3)


def test_a_sigma0_bound_is_not_refitted(monkeypatch):
    rec = Recorder(monkeypatch, None)
    f = identify([with_ramps(SweepLog())], joints=(0,)).joints[0]  # type: ignore[list-item]
    assert rec.settles == [24.0] and len(rec.static_calls) == 1 and len(rec.sigma0_calls) == 1
    assert rec.static_calls[0] == (0.02,)  # no configured vs: the default prior 0.02 rad/s
    assert rec.sigma0_calls[0][4] is None  # no inertia given and no robot model
    assert f.params["sigma0"].status == BOUND


def test_the_ramps_of_the_other_joint_are_not_this_joint_s(monkeypatch):
    rec = Recorder(monkeypatch, 900.0)
    f = identify([with_ramps(SweepLog(), joint=2)], joints=(0,)).joints[0]  # type: ignore[list-item]
    assert rec.sigma0_calls[0][2] == []  # listed, none of joint 1's: the fit says so
    assert f.params["sigma0"].value == 900.0


def bristle_log(friction: dict[str, Any] | None = None) -> SweepLog:
    log = SweepLog(friction=friction)
    log.experiment_params["bristle_steps"] = [
        {"joint": 1, "t_start": 1.0, "t_end": 2.0}, {"joint": 2, "t_start": 3.0, "t_end": 4.0}]
    return log


def test_bristle_data_give_sigma1_started_from_the_identified_sigma0(monkeypatch):
    rec = Recorder(monkeypatch, 900.0, sigma1=0.02)
    log = with_ramps(bristle_log())
    f = identify([log], joints=(0,), pose_inertia=(0.25, 0.5)).joints[0]  # type: ignore[list-item]
    (d, j, edges, static, s2, inertia, s0_start), = rec.sigma1_calls
    assert d.log is log and j == 0 and edges == [1.0, 2.0]
    assert inertia is None  # J is fitted with σ0 and σ1
    assert s0_start == 900.0 and s2 is f.params["sigma2"]
    assert static == pytest.approx((0.3, 0.45, 0.05, 0.2), rel=2e-3)
    assert f.params["sigma1"] == Estimate(0.02, 0.01, IDENTIFIED)
    assert not any(w.startswith("σ1 not determined") for w in f.warnings)


def test_without_sigma0_the_bristle_fit_starts_from_the_configured_one(monkeypatch):
    rec = Recorder(monkeypatch, None, sigma1=0.02)
    identify([bristle_log(CONFIG)], joints=(1,))  # type: ignore[list-item]
    assert rec.sigma1_calls[0][6] == CONFIG["sigma0"][1]
    with pytest.raises(AnalysisError, match=r"^joint 2: σ0 is not identified and the bristle "
                                            r"log's configuration has no friction\.sigma0 to "
                                            r"start the σ1 fit from$"):
        identify([bristle_log({"sigma0": [1.0]})], joints=(1,))  # type: ignore[list-item]


def test_a_bristle_log_among_others_is_found(monkeypatch):
    rec = Recorder(monkeypatch, None, sigma1=0.02)
    other = bristle_log(CONFIG)
    identify([SweepLog(friction=CONFIG), other], joints=(0,))  # type: ignore[list-item]
    assert rec.sigma1_calls[0][0].log is other


def test_an_identified_non_passive_sigma1_is_warned_about(monkeypatch):
    # joint 1: σ1 (Fs − Fc)/Fc = 0.5 σ1 ≥ σ2 = 0.2 from σ1 = 0.4 on
    Recorder(monkeypatch, 900.0, sigma1=0.5)
    f = identify([with_ramps(bristle_log(CONFIG))], joints=(0,),  # type: ignore[list-item]
                 fill_assumed=True).joints[0]
    assert f.params["sigma1"].value == 0.5 and f.params["sigma1"].status == IDENTIFIED
    assert f.warnings[-1].startswith("joint 1: LuGre parameters are not passive: σ2 = 0.2")
    Recorder(monkeypatch, 900.0, sigma1=0.3)
    f = identify([with_ramps(bristle_log(CONFIG))], joints=(0,),  # type: ignore[list-item]
                 fill_assumed=True).joints[0]
    assert not any("not passive" in w for w in f.warnings)


def test_a_sigma1_bound_is_open_and_gets_the_assumed_value():
    # no experiment gives σ1 a bound today; fill's contract covers every status but identified
    f = fit_with(sigma1=Estimate(0.01, None, BOUND, side="lower"))
    fill(f, CONFIG, None)
    assert f.params["sigma1"].status == ASSUMED
    assert f.params["sigma1"].value == pytest.approx(0.5 * 0.06 * 0.1 / 0.05, rel=1e-14)


@pytest.mark.parametrize(("fitted", "used"), [(1e-3, True), (2e-5, False), (1e-4, False)])
def test_without_a_given_or_configured_inertia_the_static_fit_s_is_used_above_1e_4(
        monkeypatch, fitted, used):
    real = identify_module.fit_static_map

    def fit_static_map(plateaus: Any, fit: JointFit, *rest: Any) -> Any:
        sol = real(plateaus, fit, *rest)
        fit.inertia = fitted
        return sol

    monkeypatch.setattr(identify_module, "fit_static_map", fit_static_map)
    friction = dict(CONFIG, sigma0=[1.0, 1.0])  # 2√(σ0 J) − σ2 < 0 for any J ≤ 0.01
    f = identify([SweepLog(friction=friction)], joints=(0,),  # type: ignore[list-item]
                 fill_assumed=True).joints[0]
    fc, fs, s2 = (f.params[k].value for k in ("fc", "fs", "sigma2"))
    assert fc is not None and fs is not None and s2 is not None
    if used:  # critical damping below zero: σ1 = 0
        assert f.params["sigma1"].value == 0.0
        assert f"J = {fitted:.4g} kg·m²" in f.params["sigma1"].note
    else:  # no inertia: the passivity rule alone
        assert f.params["sigma1"].value == pytest.approx(0.5 * s2 * fc / (fs - fc), rel=1e-12)


def test_the_pre_sliding_fit_s_inertia_is_the_first_log_s_configured_one(monkeypatch):
    rec = Recorder(monkeypatch, None)
    first: Any = with_ramps(SweepLog(pose=[0.2, 1.3]))
    first.with_config = True
    second = SweepLog()  # no configuration
    identify([first, second], joints=(1,))  # type: ignore[list-item]
    want = configured_inertia(first, 1)
    assert want is not None and rec.sigma0_calls[0][4] == want
    rec.sigma0_calls.clear()
    identify([second, first], joints=(1,))  # type: ignore[list-item]
    assert rec.sigma0_calls[0][4] is None
