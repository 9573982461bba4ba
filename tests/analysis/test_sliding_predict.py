"""The prediction of vsctl.sweep.sliding_predict: the what-if rig and its toggles, and the
validation of docs/sliding.md on the fast-inner-loop rig (short trials)."""

import io
import re
from pathlib import Path

import pytest

from vsctl import progress
from vsctl.analysis.sliding import check_sliding
from vsctl.config.load import config_to_table, load_config
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file
from vsctl.sweep.sliding_predict import PredictOptions, predict
from vsctl.sweep.sliding_whatif import (
    BASELINE,
    gamma_ceiling,
    run_whatif,
    toggled,
)

FAST_RIG = Path(__file__).resolve().parents[2] / "fixtures" / "fast-inner-loop.toml"


def test_the_gamma_ceiling_scales_with_the_torque_limits_and_the_camera_scale():
    base = load_config()
    g = gamma_ceiling(base)
    t = config_to_table(base)
    t["robot"]["tau_max"] = [2 * x for x in base.robot.tau_max]
    assert gamma_ceiling(load_config(base=t)) == pytest.approx(2 * g)
    t = config_to_table(base)
    t["camera"]["alpha"] = 2 * base.camera.alpha
    assert gamma_ceiling(load_config(base=t)) == pytest.approx(2 * g)
    assert 100 < g < 1e5


def test_each_toggle_changes_what_it_names():
    base = load_config()
    assert toggled(base, "fast-camera").rates.camera_hz == 4 * base.rates.camera_hz
    assert toggled(base, "fast-camera").camera.latency_s == base.camera.latency_s / 4
    fast = toggled(base, "fast-inner-loop")
    assert fast.encoder.cpr == 2**20 and fast.controller.kd == (80.0, 6.6)
    assert max(toggled(base, "no-friction").friction.fs) < 1e-5
    free = toggled(base, "no-torque-limit")
    assert free.robot.tau_max[0] == 1000 * base.robot.tau_max[0]
    assert free.dac.volts_per_nm[0] * free.robot.tau_max[0] == pytest.approx(
        base.dac.volts_per_nm[0] * base.robot.tau_max[0])  # same full-scale share
    assert toggled(base, "no-rounding") == base  # acts inside the trial


def test_unrounded_frames_change_the_trial_and_only_that_trial():
    cfg = load_config(overrides=["trajectory.pd_init_s=0.5"])
    a = run_whatif(cfg, BASELINE, 20.0, 1.5, 7.5)
    b = run_whatif(cfg, "no-rounding", 20.0, 1.5, 7.5)
    again = run_whatif(cfg, BASELINE, 20.0, 1.5, 7.5)
    assert a.verdict.eps4_sup != b.verdict.eps4_sup
    assert again.verdict.eps4_sup == a.verdict.eps4_sup
    assert a.verdict.estimator is not None and a.duration_s == 1.5


def test_the_prediction_holds_at_gamma_star_and_not_at_half_of_it(tmp_path):
    """docs/sliding.md, item 5 of the validation, on short trials: predict γs2* from a trial
    at γs2 = 20 on the fast-inner-loop rig, then run the rig at γs2* and at γs2*/2."""
    rig = load_config([FAST_RIG])
    low = tmp_path / "low.mcap"
    simulate_to_file(rig, low, duration_s=4.0)
    assert not check_sliding(read_log(low)).verdict.holds
    lines = io.StringIO()
    with progress.reporting(progress.LineReporter(lines, verbose=True)):
        pred = predict(read_log(low), PredictOptions(trial_s=2.0, grid=3, rounds=1,
                                                     confirm_s=3.0, limits=False, workers=2))
    shown = [x for x in lines.getvalue().splitlines() if re.match(r"what-if trials: .*γs2", x)]
    assert len(shown) == pred.trials  # a line per trial off a terminal with -v
    assert pred.gamma_star is not None and pred.gamma_star < pred.gamma_max
    verdicts = {}
    for name, g in (("star", pred.gamma_star), ("half", pred.gamma_star / 2)):
        path = tmp_path / f"{name}.mcap"
        simulate_to_file(load_config([FAST_RIG], [f"controller.gamma_s2=[{g},{g}]"]), path,
                         duration_s=4.0)
        verdicts[name] = check_sliding(read_log(path))
    assert verdicts["star"].verdict.holds, verdicts["star"].verdict.reasons
    assert not verdicts["half"].verdict.holds
