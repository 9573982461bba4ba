"""σ1 is identified only where the bristle sines played reached the fitted resonance: a
joint whose sines were designed from a σ0 four times too soft (they all lie below its
resonance) leaves σ1 not determined with the reason and the ``--set`` lines that put the next
sines around it, which a plan designed with them does."""

from __future__ import annotations

import dataclasses
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from tests.analysis.test_bristle import linear_response, plan_torque, synthetic
from vsctl.analysis.friction.bristle import (
    BAND_MARGIN,
    MAX_RELATIVE_SE,
    MODEL_ERROR,
    fit_bristle,
    played_frequencies,
    resonance_missed,
    sigma1_estimate,
)
from vsctl.analysis.friction.logdata import JointData
from vsctl.analysis.friction.result import IDENTIFIED, NOT_DETERMINED, Estimate
from vsctl.config import load_config
from vsctl.config.schema import RigConfig
from vsctl.control import experiments as ex
from vsctl.errors import LogError

SIGMA1, SIGMA2 = 0.3, 0.05
FC, FS, VS = 0.15, 0.22, 0.05
STATIC = (FC, FS, VS, SIGMA2)
SE2 = Estimate(SIGMA2, 0.001, IDENTIFIED)


def joint1_data(config: RigConfig, sigma0: float) -> tuple[JointData, list[float], float]:
    """Joint 1's sines as ``config`` designs them, played into J θ̈ + (σ1 + σ2) θ̇ + σ0 θ = τ
    (scipy's exact discretisation; a deflection of ~1 % of Fs/σ0, where LuGre's hysteresis
    is small, on an encoder of 2²² counts: tens of counts of response, the model followed
    within a count), the log carrying ``config``; with the step edges and J."""
    plan = ex.bristle_plan(config, (0.0, 1.0))
    fs = config.rates.control_hz
    tau, edges = plan_torque(plan, 0, fs)
    small = 1e-2 * tau
    inertia = plan.targets[0].inertia
    theta = linear_response(small, fs, inertia, SIGMA1 + SIGMA2, sigma0)
    d = synthetic(theta, small, fs, 1 << 22)
    return JointData(d.t, d.q, d.v, d.tau, d.saturated, d.delta, d.fs, d.source,
                     SimpleNamespace(config=config)), edges, inertia  # type: ignore[arg-type]


def test_the_frequencies_played_are_read_from_the_logged_torque() -> None:
    config = load_config()
    plan = ex.bristle_plan(config, (0.0, 1.0))
    d, edges, _ = joint1_data(config, config.friction.sigma0[0])
    listed = [s.freq_hz for s in plan.steps if s.joint == 1]
    assert played_frequencies(d, 0, edges) == pytest.approx(listed, rel=1e-9)


def test_sigma1_stays_identified_when_the_sines_bracket_the_resonance() -> None:
    config = load_config()
    d, edges, _ = joint1_data(config, config.friction.sigma0[0])
    est, bf = sigma1_estimate(d, 0, edges, STATIC, SE2, None, 0.8 * config.friction.sigma0[0])
    assert est.status == IDENTIFIED, est.note
    assert bf is not None and est.value is not None and est.stderr is not None
    assert abs(est.value - SIGMA1) <= 2 * est.stderr
    assert resonance_missed(d, 0, edges, bf.resonance_hz) is None


@pytest.fixture(scope="module")
def missed() -> tuple[RigConfig, JointData, list[float], float]:
    """The design's σ0 a quarter of the plant's: every sine (0.6–1.5 × the designed
    resonance) lies at 0.3–0.75 × the true one."""
    config = load_config()
    d, edges, inertia = joint1_data(config, 4 * config.friction.sigma0[0])
    return config, d, edges, inertia


def test_sigma1_is_not_determined_when_every_sine_lies_below_the_resonance(
        missed: tuple[RigConfig, JointData, list[float], float]) -> None:
    config, d, edges, inertia = missed
    s0 = 4 * config.friction.sigma0[0]
    # the fit finds the resonance from sines below it, follows the angle and its standard
    # error would pass: without the check σ1 would be called identified — yet the damping,
    # which only sines near the resonance show, is extrapolated (here 2.3σ low)
    bf = fit_bristle(d, 0, edges, STATIC, None, config.friction.sigma0[0])
    assert bf is not None
    assert bf.resonance_hz == pytest.approx(math.sqrt(s0 / inertia) / (2 * math.pi), rel=0.02)
    assert bf.span_counts >= 5 and bf.misfit_counts <= 1.0
    se = math.hypot(bf.se_sigma1, SE2.stderr or 0.0, MODEL_ERROR * bf.sigma1)
    assert se < MAX_RELATIVE_SE * bf.sigma1
    assert abs(bf.sigma1 - SIGMA1) > 2 * bf.se_sigma1
    est, _ = sigma1_estimate(d, 0, edges, STATIC, SE2, None, config.friction.sigma0[0])
    assert est.status == NOT_DETERMINED and est.value is None
    played = played_frequencies(d, 0, edges)
    assert (f"the fitted resonance {bf.resonance_hz:.3g} Hz lies outside the sines played, "
            f"{played.min():.3g}–{played.max():.3g} Hz") in est.note


def test_the_lines_offered_put_the_next_sines_around_the_fitted_resonance(
        missed: tuple[RigConfig, JointData, list[float], float]) -> None:
    config, d, edges, _ = missed
    bf = fit_bristle(d, 0, edges, STATIC, None, config.friction.sigma0[0])
    assert bf is not None
    note = resonance_missed(d, 0, edges, bf.resonance_hz)
    assert note is not None
    lines = dict(re.findall(r"--set (\S+)=(\[[^]]+\])", note))
    assert sorted(lines) == ["experiments.bristle.band", "friction.sigma0"]
    before = ex.bristle_plan(config, (0.0, 1.0))

    def sines(plan: ex.BristlePlan, joint: int) -> list[float]:
        return [s.freq_hz for s in plan.steps if s.joint == joint]

    band = ex.bristle_plan(load_config(overrides=[
        f"experiments.bristle.band={lines['experiments.bristle.band']}"]), (0.0, 1.0))
    assert min(sines(band, 1)) < bf.resonance_hz < max(sines(band, 1))
    stiffer = ex.bristle_plan(load_config(overrides=[
        f"friction.sigma0={lines['friction.sigma0']}"]), (0.0, 1.0))
    assert min(sines(stiffer, 1)) < bf.resonance_hz < max(sines(stiffer, 1))
    # designed on the fitted resonance, as the first sines were on the designed one
    assert stiffer.targets[0].omega_n / (2 * math.pi) == pytest.approx(bf.resonance_hz,
                                                                        rel=0.01)
    assert sines(stiffer, 2) == sines(before, 2)  # joint 2's sines stay as they were


def test_a_resonance_within_half_the_sines_spacing_of_the_band_counts_as_reached() -> None:
    config = load_config()
    d, edges, _ = joint1_data(config, config.friction.sigma0[0])
    f = np.sort(played_frequencies(d, 0, edges))
    margin = BAND_MARGIN * float(np.max(np.diff(f)))
    for edge, out in ((f[0], -1.0), (f[-1], 1.0)):
        assert resonance_missed(d, 0, edges, float(edge + out * 0.98 * margin)) is None
        why = resonance_missed(d, 0, edges, float(edge + out * 1.02 * margin))
        assert why is not None and "outside the sines played" in why


class Unreadable:
    """A log whose configuration cannot be read (as TrialLog.config raises it)."""

    @property
    def config(self) -> RigConfig:
        raise LogError("x.mcap: the log's rig_config is not a complete vsctl configuration")


def test_a_resonance_beyond_what_the_plan_allows_says_so_and_offers_no_band_out_of_range(
        ) -> None:
    config = load_config()
    d, edges, _ = joint1_data(config, config.friction.sigma0[0])
    far = 20 * float(played_frequencies(d, 0, edges).max())  # band × 27: beyond its 20
    why = resonance_missed(d, 0, edges, far)
    assert why is not None
    assert "experiments.bristle.band" not in why and "--set friction.sigma0=[" in why
    assert (f"but the plan refuses sines up to {1.5 * far:.3g} Hz at "
            "rates.control_hz = 1000") in why


def test_without_the_design_or_the_sines_it_says_what_is_missing() -> None:
    config = load_config()
    d, edges, _ = joint1_data(config, config.friction.sigma0[0])
    blind = dataclasses.replace(d, log=Unreadable())
    why = resonance_missed(blind, 0, edges, 100.0)
    assert why is not None and why.endswith(
        "record the bristle experiment again with sines around 100 Hz (the log's "
        "configuration gives no design to start from: x.mcap: the log's rig_config is not a "
        "complete vsctl configuration)")
    still = dataclasses.replace(d, tau=np.zeros_like(d.tau))
    assert len(played_frequencies(still, 0, edges)) == 0
    assert resonance_missed(still, 0, edges, 2.0) == ("the logged torque plays no sine over "
                                                      "the bristle steps listed in the log")
