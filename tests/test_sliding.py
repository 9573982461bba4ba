"""``vsctl calibrate-camera`` and ``vsctl check-sliding`` on simulated trials."""

import math

import orjson
import pytest

from tests.helpers import run
from vsctl.analysis.camera_fit import fit_camera
from vsctl.analysis.sliding import check_sliding
from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file


@pytest.fixture(scope="module")
def no_sign_log(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    path = tmp_path_factory.mktemp("sl") / "gamma0.mcap"
    simulate_to_file(load_config(overrides=["controller.gamma_s2=[0, 0]",
                                            "trajectory.pd_init_s=1.0"]), path, duration_s=8.0)
    return path


# A rig whose joint loop is fast enough to carry out the 1 kHz switching (20-bit encoders, a
# 100 Hz velocity filter, Kd four times Table I's), γs2 well above the disturbance, and κs large so
# that Ssd vanishes at once and Ssδ starts at Ss(t0): a real reaching phase (docs/sliding.md).
FAST_LOOP = ["encoder.cpr=1048576", "velocity_filter.cutoff_hz=100.0",
             "controller.kd=[80.0,6.6]", "controller.gamma_s2=[300.0,300.0]",
             "controller.kappa_s=[1000.0,1000.0]", "trajectory.pd_init_s=1.0"]


@pytest.fixture(scope="module")
def sliding_log(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    path = tmp_path_factory.mktemp("sl") / "fast-loop.mcap"
    simulate_to_file(load_config(overrides=FAST_LOOP), path, duration_s=6.0)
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


def test_gamma_zero_does_not_hold_and_ten_times_the_bound_does(no_sign_log, capsys):
    log = read_log(no_sign_log)
    r = check_sliding(log)
    assert r.gamma_s2 == (0.0, 0.0) and not r.holds
    assert all(0 < e < math.inf for e in r.eps4_max)
    big = 10 * max(r.eps4_max)
    code, out, err = run(["check-sliding", str(no_sign_log), "--gamma-s2", str(big), "--json"],
                         capsys)
    assert code == 0, err
    doc = orjson.loads(out)
    assert doc["holds"] is True and doc["gamma_s2"] == [big, big]
    assert doc["epsilon4"]["max"] == pytest.approx(list(r.eps4_max))
    assert set(doc) >= {"margin", "reach_time_s", "sliding_fraction", "camera_fit"}


def test_a_log_without_controller_state_is_refused(sweep_log, capsys):
    code, _, err = run(["check-sliding", str(sweep_log)], capsys)
    assert code == 2 and "needs" in err and "/controller/state" in err


def test_bad_gamma_is_refused(no_sign_log, capsys):
    code, _, err = run(["check-sliding", str(no_sign_log), "--gamma-s2", "fast"], capsys)
    assert code == 2 and "--gamma-s2" in err


def test_a_trial_above_the_bound_slides_and_reaches_when_predicted(sliding_log, capsys):
    code, out, err = run(["check-sliding", str(sliding_log), "--json"], capsys)
    assert code == 0, err
    doc = orjson.loads(out)
    assert doc["gamma_s2"] == [300.0, 300.0] and doc["holds"] is True
    assert max(doc["epsilon4"]["p99"]) < 300.0
    assert doc["sliding_fraction"] > 0.9
    reach = doc["reach_time_s"]
    assert reach["observed"] is not None and reach["predicted"] is not None
    assert 0.5 <= reach["predicted"] / reach["observed"] <= 2.0
    # the worst-case bound (ε4 at its p99 all along) is never shorter than what happened
    assert reach["bound"] >= reach["observed"]


def test_the_reference_rig_at_the_paper_gains_does_not_slide_strictly(paper_log):
    r = check_sliding(read_log(paper_log))
    assert not r.holds and min(r.eps4_p99) > r.gamma_s2[0]
