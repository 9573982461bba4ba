"""The camera fit finds the latency without being told it, and says when it cannot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import orjson
import pytest

from vsctl.analysis.camera_fit import fit_camera, similarity_fit
from vsctl.config import load_config
from vsctl.logio import TrialLog, read_log
from vsctl.logio import schemas as S
from vsctl.sim.trial import simulate_to_file


def expected_latency(log: TrialLog) -> float:
    """Capture to arrival in the torque loop, averaged over the frames: the rig's true latency
    plus the wait for the next control tick (the frame reaches the loop at the first tick at or
    after capture + latency; docs/log-format.md)."""
    truth = orjson.loads(log.truth_record["plant"])["camera"]["latency_s"]
    fs = log.config.rates.control_hz
    t = np.asarray(log.channel(S.TOPIC_CAMERA)["t"], dtype=np.float64)
    return float(np.mean(np.ceil((t + truth) * fs - 1e-9) / fs - t))


def with_configured_latency(path: Path, latency_s: float) -> TrialLog:
    """The log as a rig would have written it with ``camera.latency_s`` configured wrong."""
    log = read_log(path)
    table = orjson.loads(log.metadata["rig_config"])
    table["camera"]["latency_s"] = latency_s
    log.metadata["rig_config"] = orjson.dumps(table).decode()
    assert log.config.camera.latency_s == latency_s
    return log


@pytest.fixture(scope="module", params=[0.025, 0.045], ids=["25ms", "45ms"])
def rig_latency(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
                ) -> tuple[Path, float]:
    """A 6 s trial (1 s of PD initialisation) on a rig whose frames arrive this late."""
    lat = float(request.param)
    path = tmp_path_factory.mktemp("cam") / f"lat{lat}.mcap"
    simulate_to_file(load_config(overrides=[f"camera.latency_s={lat}",
                                            "trajectory.pd_init_s=1.0"]), path, duration_s=6.0)
    return path, lat


@pytest.mark.parametrize("off", [-0.010, 0.010], ids=["configured-10ms", "configured+10ms"])
def test_a_wrong_configured_latency_does_not_move_the_fit(rig_latency, off: float) -> None:
    path, true_lat = rig_latency
    log = with_configured_latency(path, true_lat + off)
    fit = fit_camera(log)
    expected = expected_latency(log)
    # within 2 ms or flagged — here determined, and much closer than 2 ms
    assert fit.latency_determined, fit.warnings
    assert abs(fit.latency_s - expected) < 0.5e-3
    assert fit.latency_interval_s[0] <= expected <= fit.latency_interval_s[1]
    assert fit.latency_s == pytest.approx(fit_camera(read_log(path)).latency_s, abs=1e-9)
    assert any("configured camera.latency_s" in w for w in fit.warnings)
    assert fit.configured_latency_s == true_lat + off


def test_the_paper_trial_fits_the_true_camera_and_latency(paper_log: Path) -> None:
    log = read_log(paper_log)
    truth = orjson.loads(log.truth_record["plant"])["camera"]
    fit = fit_camera(log)
    assert abs(fit.alpha / truth["alpha"] - 1) < 0.002
    assert abs(fit.theta - truth["theta"]) < 0.002
    assert math.hypot(fit.beta[0] - truth["beta"][0], fit.beta[1] - truth["beta"][1]) < 1.0
    assert fit.latency_determined and not fit.warnings
    # a frame one control tick later than the rig's latency would be 1 ms off
    assert abs(fit.latency_s - expected_latency(log)) < 0.3e-3
    lo, hi = fit.latency_interval_s
    assert lo < fit.latency_s < hi and hi - lo < 4e-3
    assert fit.residual_rms_px < 1.0
    assert fit.stderr["latency_s"] > 0 and set(fit.stderr) >= {"alpha", "theta", "latency_s"}


def test_a_steady_circle_alone_cannot_separate_latency_from_rotation(paper_log: Path) -> None:
    """On a circle at constant speed a delay is a rotation of the path: only the frames after
    the circle has settled (8 s on) leave θ and L traded against each other."""
    log = read_log(paper_log)
    cam = log.channel(S.TOPIC_CAMERA)
    cam["valid"][np.asarray(cam["t"]) < 8.0] = False
    fit = fit_camera(log)
    assert not fit.latency_determined
    assert any("does not separate the camera latency from the camera rotation" in w
               for w in fit.warnings)
    # θ moves by ω (the circle's rate) per second of latency along the profile
    assert fit.theta_per_latency == pytest.approx(log.config.trajectory.omega, rel=0.1)
    assert abs(fit.latency_theta_corr) > 0.9


def test_the_similarity_fit_is_exact_on_exact_data() -> None:
    rng = np.random.default_rng(3)
    xb = rng.uniform(-0.5, 0.5, (50, 2))
    a, th, beta = 640.0, -0.3, np.array([12.0, -7.0])
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    f = similarity_fit(xb, a * xb @ rot.T + beta)
    assert math.hypot(f.a, f.b) == pytest.approx(a) and math.atan2(f.b, f.a) == pytest.approx(th)
    assert np.allclose(f.beta, beta) and f.rss < 1e-12
