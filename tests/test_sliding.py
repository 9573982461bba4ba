"""``vsctl calibrate-camera`` and ``vsctl check-sliding`` on simulated trials."""

import math
from pathlib import Path

import orjson
import pytest

from tests.helpers import run
from vsctl.analysis.camera_fit import fit_camera
from vsctl.analysis.sliding import check_sliding
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file

FAST_RIG = Path(__file__).resolve().parents[1] / "fixtures" / "fast-inner-loop.toml"


@pytest.fixture(scope="module")
def no_sign_log(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    path = tmp_path_factory.mktemp("sl") / "gamma0.mcap"
    simulate_to_file(load_config(overrides=["controller.gamma_s2=[0, 0]",
                                            "trajectory.pd_init_s=1.0"]), path, duration_s=5.0)
    return path


@pytest.fixture(scope="module")
def sliding_log(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """The fast-inner-loop rig (docs/sliding.md) at γs2 = 300, well above its ε4."""
    path = tmp_path_factory.mktemp("sl") / "fast-loop.mcap"
    simulate_to_file(load_config([FAST_RIG], ["controller.gamma_s2=[300.0,300.0]"]), path,
                     duration_s=5.0)
    return path


def test_the_camera_fit_recovers_the_true_camera(paper_log):
    log = read_log(paper_log)
    truth = orjson.loads(log.truth_record["plant"])["camera"]
    fit = fit_camera(log)
    assert abs(fit.alpha / truth["alpha"] - 1) < 0.01
    assert abs(fit.theta - truth["theta"]) < 0.01
    assert math.hypot(fit.beta[0] - truth["beta"][0], fit.beta[1] - truth["beta"][1]) < 1.0
    assert abs(fit.latency_s - truth["latency_s"]) <= 1e-3  # one control tick
    assert fit.residual_rms_px < 1.0


def test_gamma_zero_does_not_hold_exits_1_and_still_writes_json(no_sign_log, capsys):
    code, out, err = run(["check-sliding", str(no_sign_log), "--no-predict", "--json"], capsys)
    assert code == 1, err
    doc = orjson.loads(out)
    v = doc["verdict"]
    assert v["gamma_s2"] == [0.0, 0.0] and v["holds"] is False and v["reasons"]
    assert all(0 < e < math.inf for e in v["epsilon4"]["sup"])
    assert all(p <= s for p, s in zip(v["epsilon4"]["p99"], v["epsilon4"]["sup"], strict=True))
    assert doc["prediction"] is None and doc["suggested_gamma_s2"] is None


def test_a_static_check_is_labelled_and_does_not_change_the_verdict(no_sign_log, capsys):
    sup = max(check_sliding(read_log(no_sign_log)).verdict.eps4_sup)
    code, out, err = run(["check-sliding", str(no_sign_log), "--no-predict", "--static-check",
                          str(10 * sup), "--json"], capsys)
    assert code == 1, err  # the trial's own verdict decides the exit status
    doc = orjson.loads(out)
    assert doc["static_check"]["static_check"] is True and doc["static_check"]["holds"] is True
    assert doc["static_check"]["epsilon4"]["sup"] == doc["verdict"]["epsilon4"]["sup"]
    code, text, _ = run(["check-sliding", str(no_sign_log), "--no-predict", "--static-check",
                         str(10 * sup)], capsys)
    assert "NOT a prediction" in text and "prediction: not run" in text


def test_a_log_without_controller_state_is_refused(sweep_log, capsys):
    code, _, err = run(["check-sliding", str(sweep_log), "--no-predict"], capsys)
    assert code == 2 and "needs" in err and "/controller/state" in err


def test_bad_static_gamma_and_config_without_prediction_are_refused(no_sign_log, capsys):
    code, _, err = run(["check-sliding", str(no_sign_log), "--static-check", "fast"], capsys)
    assert code == 2 and "--static-check" in err
    code, _, err = run(["check-sliding", str(no_sign_log), "--no-predict", "--set",
                        "controller.kd=[1,1]"], capsys)
    assert code == 2 and "--no-predict" in err


def test_a_trial_above_the_bound_holds_and_exits_0(sliding_log, capsys):
    code, out, err = run(["check-sliding", str(sliding_log), "--no-predict", "--json"], capsys)
    assert code == 0, err
    v = orjson.loads(out)["verdict"]
    assert v["gamma_s2"] == [300.0, 300.0] and v["holds"] is True and v["reasons"] == []
    assert max(v["epsilon4"]["sup"]) < 300.0 and v["saturated_fraction"] == 0.0
    assert v["sliding_fraction"] > 0.9
    reach = v["reach_time_s"]
    assert reach["observed"] is not None and reach["bound"] >= reach["observed"]


def test_the_reference_rig_at_the_paper_gains_does_not_slide(paper_log):
    r = check_sliding(read_log(paper_log)).verdict
    assert not r.holds and min(r.eps4_sup) > r.gamma_s2[0]
    assert min(r.eps4_p99) > r.gamma_s2[0]  # not even the robust figure is dominated
