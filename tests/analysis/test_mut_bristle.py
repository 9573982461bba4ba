"""σ1 from the bristle sines (analysis/friction/bristle.py), in seconds with the JIT off.

The other tests fit the sines of a whole bristle design (15 000 ticks: minutes a fit with the
JIT off). Here one joint of a constructed log plays five short sines (2 cycles each, 3.125 to
8 Hz around a 5.03 Hz resonance, 200 Hz loop: 422 ticks) after a hold whose torque varies
about its mean; the angle is :func:`simulate_joint` of known parameters, started from the
bristle deflection that carries the hold's mean torque and from a non-zero velocity, with an
offset and a slope added per step (which the fit leaves free), on a 2¹⁸-count encoder. The
fit's model is then the plant, so the fit must return the truth to within the encoder's
rounding; the data sit on joint 2 (index 1) and joint 1 carries other numbers. What the fit
hands scipy (start, bounds, options, the residual and its Jacobian, the jackknife's blocks) is
recorded by a stand-in for ``scipy.optimize``; the labels of :func:`sigma1_estimate` are
checked on fits constructed by hand, each rule at its edge and one step past it; the texts
against the configuration's numbers worked out here.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from scipy import optimize

from vsctl.analysis.friction import bristle, uncertainty
from vsctl.analysis.friction.bristle import (
    BristleCurve,
    BristleFit,
    bristle_curve,
    fit_bristle,
    played_frequencies,
    resonance_missed,
    sigma1_estimate,
)
from vsctl.analysis.friction.joint_sim import simulate_joint, simulate_joint_sens
from vsctl.analysis.friction.logdata import JointData
from vsctl.analysis.friction.result import IDENTIFIED, NOT_DETERMINED, Estimate
from vsctl.analysis.friction.uncertainty import (
    correlation_length,
    covariance,
    jackknife_cov,
    stderrs,
    widen,
)
from vsctl.config import load_config
from vsctl.errors import LogError
from vsctl.models.lugre import LugreParams

FS = 200.0
J, S0, S1, S2 = 0.02, 20.0, 0.15, 0.05  # √(σ0/J)/2π = 5.03 Hz
FC, FSS, VS = 0.3, 0.4, 0.05
STATIC = (FC, FSS, VS, S2)
START = 0.8 * S0  # where the σ0 search starts
TAU_H, V0, AMP = 0.0625, 2e-4, 0.02  # hold torque (mean), start velocity, sine amplitude
CPR = 1 << 18
PRE, HOLD, TAIL = 20, 10, 20  # ticks before the hold, of the hold (0.05 s), after the sines
STEPS = [(3.125, 128), (4.0, 100), (5.0, 80), (6.25, 64), (8.0, 50)]  # Hz, ticks: 2 cycles
FIRST = PRE + HOLD
SKIP = 4  # 0.02 s at 200 Hz


def step_ends() -> np.ndarray:
    return np.cumsum([FIRST] + [k for _, k in STEPS])


def trend(n: int) -> np.ndarray:
    """An offset and a slope per step (rad), different in every step."""
    ends = step_ends()
    out = np.zeros(n)
    for i, (_, k) in enumerate(STEPS):
        kk = np.arange(k)
        out[ends[i]:ends[i + 1]] = (3 - i) * 1e-4 + (i - 2) * 2e-4 * (kk - k / 2) / FS
    return out


def constructed(with_trend: bool = True) -> tuple[JointData, list[float], np.ndarray]:
    """The log (joint 2 plays the sines), the step edges and the model's angle over them."""
    ends = step_ends()
    n = int(ends[-1]) + TAIL
    tau = np.zeros((n, 2))
    tau[:PRE, 1] = 0.5  # not part of the hold's mean
    tau[PRE:FIRST, 1] = TAU_H + 0.015625 * np.array([1, -1] * (HOLD // 2))
    for i, (f, k) in enumerate(STEPS):
        tau[ends[i]:ends[i + 1], 1] = TAU_H + AMP * np.sin(2 * np.pi * f * np.arange(k) / FS)
    tau[ends[-1]:, 1] = -0.3  # after the sines: not in the window
    tau[:, 0] = 0.7 * np.sin(np.arange(n) * 0.37)
    w = np.arange(FIRST, ends[-1])
    y = simulate_joint(LugreParams(S0, S1, S2, FC, FSS, VS), J, tau[w, 1], 1 / FS, TAU_H / S0,
                       substeps=2, v0=V0)
    delta = 2 * math.pi / CPR
    angle = np.full(n, 0.3)
    angle[w] += y + (trend(n)[w] if with_trend else 0.0)
    angle[ends[-1]:] += y[-1] + 0.01
    q = np.column_stack([-1.0 + 0.05 * np.sin(np.arange(n)), np.floor(angle / delta) * delta])
    v = np.zeros((n, 2))
    v[FIRST] = (0.5, V0)
    edges = [float(e / FS) for e in ends]
    d = JointData(np.arange(n) / FS, q, v, tau, np.zeros((n, 2), dtype=bool), delta, FS,
                  "constructed", SimpleNamespace(config=load_config()))  # type: ignore[arg-type]
    return d, edges, y


def detrend_reference(t: np.ndarray, a: np.ndarray, edges: list[float]) -> np.ndarray:
    """``a`` less its least-squares line over each step (numpy's lstsq, tick by tick)."""
    out = np.empty_like(a)
    step = np.searchsorted(np.asarray(edges[1:-1]), t, side="right")
    for i in np.unique(step):
        m = step == i
        b = np.column_stack([np.ones(m.sum()), t[m]])
        out[m] = a[m] - b @ np.linalg.lstsq(b, a[m], rcond=None)[0]
    return out


class Recorder:
    """scipy.optimize and simulate_joint_sens as fit_bristle sees them: each least_squares
    call (start, options, the functions and the result) and each simulation's arguments."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, fail: dict[int, Exception] | None = None
                 ) -> None:
        self.calls: list[dict[str, Any]] = []
        self.sims: list[dict[str, Any]] = []
        self.fail = fail or {}
        monkeypatch.setattr(bristle, "optimize", SimpleNamespace(least_squares=self.least_squares))
        monkeypatch.setattr(uncertainty, "optimize",  # the jackknife's refits
                            SimpleNamespace(least_squares=self.least_squares))
        monkeypatch.setattr(bristle, "simulate_joint_sens", self.simulate)

    def least_squares(self, fun: Any, x0: np.ndarray, **kw: Any) -> Any:
        index = len(self.calls)
        call = {"fun": fun, "x0": np.array(x0), **kw}
        self.calls.append(call)
        if index in self.fail:
            raise self.fail[index]
        call["result"] = optimize.least_squares(fun, x0, **kw)
        return call["result"]

    def simulate(self, p: LugreParams, inertia: float, tau: np.ndarray, dt: float, z0: float,
                 dz0: float = 0.0, substeps: int = 4, v0: float = 0.0
                 ) -> tuple[np.ndarray, np.ndarray]:
        self.sims.append({"p": p, "inertia": inertia, "tau": np.array(tau), "dt": dt, "z0": z0,
                          "dz0": dz0, "substeps": substeps, "v0": v0})
        return simulate_joint_sens(p, inertia, tau, dt, z0, dz0, substeps=substeps, v0=v0)


@pytest.fixture(scope="module")
def data() -> tuple[JointData, list[float], np.ndarray]:
    return constructed()


@pytest.fixture(scope="module")
def fitted(data: tuple[JointData, list[float], np.ndarray]
           ) -> tuple[BristleFit, Recorder]:
    """The fit with J free (no inertia given), recorded."""
    with pytest.MonkeyPatch.context() as mp:
        rec = Recorder(mp)
        bf = fit_bristle(data[0], 1, data[1], STATIC, None, START)
    assert bf is not None
    return bf, rec


def test_the_fit_returns_the_plant_that_made_the_angle(
        data: tuple[JointData, list[float], np.ndarray],
        fitted: tuple[BristleFit, Recorder]) -> None:
    d, edges, y = data
    bf, _ = fitted
    assert bf.sigma0 == pytest.approx(S0, rel=2e-3)
    assert bf.sigma1 == pytest.approx(S1, rel=2e-3)
    assert bf.inertia == pytest.approx(J, rel=2e-3)
    assert bf.static == STATIC
    assert bf.resonance_hz == math.sqrt(bf.sigma0 / bf.inertia) / (2 * math.pi)
    w = np.arange(FIRST, step_ends()[-1])
    assert bf.span_counts == round(np.ptp(d.q[w, 1] - d.q[FIRST, 1]) / d.delta)
    # the residual at the truth, detrended per step here: the encoder's rounding alone; the
    # fit's own (its minimum) lies just below
    t = d.t[w][SKIP:]
    truth = detrend_reference(t, (d.q[w, 1] - d.q[FIRST, 1] - y)[SKIP:], edges) / d.delta
    rms = math.sqrt(float(truth @ truth) / len(truth))
    assert 0.2 < rms < 0.35
    assert rms * 0.98 <= bf.misfit_counts <= rms * (1 + 1e-6)
    assert 0 < bf.se_sigma1 < 0.01 * S1
    assert abs(bf.sigma1 - S1) < 5 * bf.se_sigma1


def test_a_given_inertia_is_held_and_none_or_not_positive_is_fitted(
        data: tuple[JointData, list[float], np.ndarray], monkeypatch: pytest.MonkeyPatch
        ) -> None:
    d, edges, _ = data
    rec = Recorder(monkeypatch)
    held = fit_bristle(d, 1, edges, STATIC, 1.1 * J, START)
    assert held is not None and held.inertia == 1.1 * J
    call = rec.calls[0]
    crit = 2.0 * math.sqrt(START * 1.1 * J)
    np.testing.assert_array_equal(call["x0"], [START, 0.2 * crit])
    np.testing.assert_array_equal(call["bounds"][0], [0.2 * START, 0.0])
    np.testing.assert_array_equal(call["bounds"][1], [5.0 * START, 5.0 * crit])
    assert {s["inertia"] for s in rec.sims} == {1.1 * J}
    for inertia in (0.0, -J):
        rec.calls.clear()
        free = fit_bristle(d, 1, edges, STATIC, inertia, START)
        assert free is not None and free.inertia == pytest.approx(J, rel=2e-3)
        assert len(rec.calls[0]["x0"]) == 3 and rec.calls[0]["x0"][2] == 0.05


def test_what_least_squares_is_handed(fitted: tuple[BristleFit, Recorder]) -> None:
    _, rec = fitted
    main = rec.calls[0]
    crit = 2.0 * math.sqrt(START * 0.05)  # J starts at 0.05 kg·m² when it is fitted
    np.testing.assert_array_equal(main["x0"], [START, 0.2 * crit, 0.05])
    np.testing.assert_array_equal(main["bounds"][0], [0.2 * START, 0.0, 1e-4])
    np.testing.assert_array_equal(main["bounds"][1], [5.0 * START, 5.0 * crit, 100.0])
    assert main["x_scale"] == "jac" and main["max_nfev"] == 100
    sol = main["result"]
    n = len(sol.fun)
    assert n == step_ends()[-1] - FIRST - SKIP
    # the jackknife: one refit per block of 8, each from the fit, its block left out
    refits = rec.calls[1:]
    assert len(refits) == 8
    for call, block in zip(refits, np.array_split(np.arange(n), 8), strict=True):
        keep = np.ones(n, dtype=bool)
        keep[block] = False
        np.testing.assert_array_equal(call["x0"], sol.x)
        assert call["max_nfev"] == 10 and call["x_scale"] == "jac"
        np.testing.assert_array_equal(call["bounds"][0], main["bounds"][0])
        np.testing.assert_array_equal(call["bounds"][1], main["bounds"][1])
        np.testing.assert_array_equal(call["fun"](sol.x), main["fun"](sol.x)[keep])
        np.testing.assert_array_equal(call["jac"](sol.x), main["jac"](sol.x)[keep])


def test_the_jacobian_is_the_residual_s_derivative(fitted: tuple[BristleFit, Recorder]) -> None:
    _, rec = fitted
    main = rec.calls[0]
    x = main["result"].x
    jac = main["jac"](x)
    assert jac.shape == (len(main["result"].fun), 3)
    for i in range(3):
        h = 1e-6 * x[i]
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        numeric = (main["fun"](up) - main["fun"](down)) / (2 * h)
        scale = float(np.max(np.abs(numeric)))
        assert scale > 0
        assert float(np.max(np.abs(jac[:, i] - numeric))) < 1e-4 * scale


def test_the_simulations_start_from_the_hold(data: tuple[JointData, list[float], np.ndarray],
                                             fitted: tuple[BristleFit, Recorder]) -> None:
    d, _, _ = data
    _, rec = fitted
    x0 = rec.calls[0]["x0"]
    first = rec.sims[0]
    w = np.arange(FIRST, step_ends()[-1])
    np.testing.assert_array_equal(first["tau"], d.tau[w, 1])
    assert first["p"] == LugreParams(x0[0], x0[1], S2, FC, FSS, VS)
    assert first["inertia"] == x0[2]
    assert first["dt"] == 1 / FS and first["substeps"] == 2 and first["v0"] == V0
    assert first["z0"] == TAU_H / x0[0]  # the hold's mean torque: 0.0625 N·m
    assert first["dz0"] == -first["z0"] / x0[0]


def test_a_start_beyond_breakaway_is_clipped_to_99_percent_of_the_larger_of_fs_and_fc() -> None:
    assert bristle._z0(1.0, 0.4, 20.0) == 0.99 * 0.4 / 20.0
    assert bristle._z0(-1.0, 0.4, 20.0) == -0.99 * 0.4 / 20.0
    assert bristle._z0(0.39, 0.4, 20.0) == 0.39 / 20.0


def test_the_fit_s_breakaway_is_the_larger_of_fs_and_fc(
        data: tuple[JointData, list[float], np.ndarray], monkeypatch: pytest.MonkeyPatch
        ) -> None:
    d, edges, _ = data
    rec = Recorder(monkeypatch)
    fit_bristle(d, 1, edges, (0.45, 0.4, VS, S2), J, START)  # Fc above Fs
    assert rec.sims[0]["p"].fs == 0.45 and rec.sims[0]["p"].fc == 0.45


@pytest.mark.parametrize("failing", [0, 3])
@pytest.mark.parametrize("error", [ValueError("x"), np.linalg.LinAlgError("x")])
def test_a_fit_that_raises_gives_none_and_a_refit_that_raises_is_left_out(
        data: tuple[JointData, list[float], np.ndarray], monkeypatch: pytest.MonkeyPatch,
        failing: int, error: Exception) -> None:
    d, edges, _ = data
    rec = Recorder(monkeypatch, {failing: error})
    bf = fit_bristle(d, 1, edges, STATIC, J, START)
    if failing == 0:
        assert bf is None
        return
    assert bf is not None
    assert len(rec.calls) == 9  # the other refits still run
    sol = rec.calls[0]["result"]
    # seven refits of eight: the covariance alone, not widened
    cov = covariance(sol.jac, sol.fun, correlation_length(sol.fun))
    assert bf.se_sigma1 == float(stderrs(cov)[1])


def test_the_standard_error_is_the_covariance_widened_to_the_jackknife(
        fitted: tuple[BristleFit, Recorder]) -> None:
    bf, rec = fitted
    sol = rec.calls[0]["result"]
    cov = covariance(sol.jac, sol.fun, correlation_length(sol.fun))
    refits = [np.asarray(c["result"].x) for c in rec.calls[1:]]
    wide = widen(cov, stderrs(jackknife_cov(refits)))
    assert bf.se_sigma1 == float(stderrs(wide)[1])
    assert bf.se_sigma1 >= float(stderrs(cov)[1])


@pytest.mark.parametrize("bad", ["unsuccessful", "nan"])
def test_a_fit_that_does_not_converge_gives_none(
        data: tuple[JointData, list[float], np.ndarray], monkeypatch: pytest.MonkeyPatch,
        bad: str) -> None:
    d, edges, _ = data

    def least_squares(fun: Any, x0: np.ndarray, **kw: Any) -> Any:
        x = np.array(x0, dtype=float)
        if bad == "nan":
            x[1] = math.nan
        return SimpleNamespace(success=bad != "unsuccessful", x=x, fun=fun(x0), jac=kw["jac"](x0))

    monkeypatch.setattr(bristle, "optimize", SimpleNamespace(least_squares=least_squares))
    assert fit_bristle(d, 1, edges, STATIC, J, START) is None


def test_the_window_needs_200_ticks_and_reads_the_hold() -> None:
    d, edges, _ = constructed(with_trend=False)
    start = edges[0]
    assert bristle._window(d, 1, [start, start + 199 / FS]) is None
    got = bristle._window(d, 1, [start, start + 200 / FS])
    assert got is not None
    w, y, tau, z_force, v0, skip = got
    np.testing.assert_array_equal(w, np.arange(FIRST, FIRST + 200))
    np.testing.assert_array_equal(y, d.q[w, 1] - d.q[FIRST, 1])
    np.testing.assert_array_equal(tau, d.tau[w, 1])
    assert (z_force, v0, skip) == (TAU_H, V0, SKIP)
    # a window starting at tick 0 has no hold; one starting before a whole hold, the ticks
    # there are
    at0 = bristle._window(d, 1, [0.0, 1.5])
    assert at0 is not None and at0[3] == 0.0 and at0[4] == 0.0
    early = bristle._window(d, 1, [3 / FS, 1.5])
    assert early is not None and early[3] == 0.5
    # at 10 Hz the hold is one tick and the release skip one tick: 0.05 s and 0.02 s round
    # down to none
    slow = dataclasses.replace(d, fs=10.0)
    got = bristle._window(slow, 1, [(PRE + 1) / FS, 1.8])
    assert got is not None and got[3] == d.tau[PRE, 1] and got[5] == 1


def test_the_detrender_removes_each_step_s_own_line(
        data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, edges, _ = data
    t = d.t[FIRST + SKIP:step_ends()[-1]]
    a = np.random.default_rng(1).normal(size=len(t)) + 3 * t
    got = bristle._detrender(t, edges)(a)
    np.testing.assert_allclose(got, detrend_reference(t, a, edges), atol=1e-12)
    # and a sum of lines per step to zero
    line = trend(len(d.t))[FIRST + SKIP:step_ends()[-1]]
    np.testing.assert_allclose(bristle._detrender(t, edges)(line), 0.0, atol=1e-15)


def test_the_curve_is_the_model_with_the_trend_the_fit_leaves_free(
        data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, edges, _ = data
    w = np.arange(FIRST, step_ends()[-1])
    counts = (d.q[w, 1] - d.q[FIRST, 1])[SKIP:] / d.delta
    alone = bristle_curve(d, 1, edges, None)
    assert alone is not None and alone.model is None
    np.testing.assert_array_equal(alone.t, d.t[w][SKIP:])
    np.testing.assert_array_equal(alone.counts, counts)
    fit = BristleFit(1.05 * S0, 1.2 * S1, 0.95 * J, 0.0, 0.0, 0.0, 0.0, (FC, 0.45, VS, S2))
    curve = bristle_curve(d, 1, edges, fit)
    assert curve is not None and curve.model is not None
    model = simulate_joint(LugreParams(1.05 * S0, 1.2 * S1, S2, FC, 0.45, VS), 0.95 * J,
                           d.tau[w, 1], 1 / FS, TAU_H / (1.05 * S0), substeps=2, v0=V0)[SKIP:]
    data_rad = counts * d.delta
    matched = data_rad - detrend_reference(alone.t, data_rad - model, edges)
    np.testing.assert_allclose(curve.model, matched / d.delta, atol=1e-6)
    np.testing.assert_array_equal(curve.counts, counts)
    # the truth's model follows the encoder within its rounding
    truth = BristleFit(S0, S1, J, 0.0, 0.0, 0.0, 0.0, STATIC)
    near = bristle_curve(d, 1, edges, truth)
    assert near is not None and near.model is not None
    assert float(np.max(np.abs(near.model - near.counts))) < 1.5
    assert bristle_curve(d, 1, [edges[0], edges[0] + 199 / FS], truth) is None


def test_the_results_are_frozen() -> None:
    fit = BristleFit(S0, S1, J, 0.0, 0.0, 0.0, 0.0, STATIC)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fit.sigma1 = 1.0  # type: ignore[misc]
    curve = BristleCurve(np.zeros(1), np.zeros(1), None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        curve.model = np.zeros(1)  # type: ignore[misc]


# --- the frequencies played and the band ----------------------------------------------------

def test_the_frequencies_played_are_each_step_s_cycles_over_its_length(
        data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, edges, _ = data
    np.testing.assert_allclose(played_frequencies(d, 1, edges), [f for f, _ in STEPS],
                               rtol=1e-12)
    # joint 1's torque is another signal
    assert not np.allclose(played_frequencies(d, 0, edges), [f for f, _ in STEPS])
    # a step of 3 ticks is left out, one of 4 kept; a constant step is left out
    t0 = edges[0]
    tau = d.tau.copy()
    tau[FIRST:FIRST + 7, 1] = [0.0, 1.0, 0.0, 3.0, 1.0, -1.0, 1.0]
    tau[FIRST + 7:FIRST + 17, 1] = 0.25
    short = dataclasses.replace(d, tau=tau)
    got = played_frequencies(short, 1, [t0, t0 + 3 / FS, t0 + 7 / FS, t0 + 17 / FS])
    # the 4-tick step [3, 1, −1, 1]: its strongest bin is k = 1 (|X1| = 4 against |X2| = 2)
    np.testing.assert_allclose(got, [1 / (4 / FS)], rtol=1e-12)


def test_the_strongest_bin_names_the_frequency(
        data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, edges, _ = data
    tau = d.tau.copy()
    k = np.arange(100)
    tau[FIRST:FIRST + 100, 1] = np.sin(2 * np.pi * 3 * k / 100) + 0.3 * np.sin(
        2 * np.pi * 7 * k / 100)
    got = played_frequencies(dataclasses.replace(d, tau=tau), 1, [edges[0], edges[0] + 0.5])
    np.testing.assert_allclose(got, [3 / 0.5], rtol=1e-12)


def test_a_resonance_counts_as_reached_up_to_exactly_half_the_widest_gap(
        data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, edges, _ = data
    f = np.sort(played_frequencies(d, 1, edges))
    margin = 0.5 * float(np.max(np.diff(f)))  # 0.875 Hz between 6.25 and 8
    assert margin == pytest.approx(0.875)
    lo, hi = float(f[0]) - margin, float(f[-1]) + margin
    for edge, out in ((lo, -math.inf), (hi, math.inf)):
        assert resonance_missed(d, 1, edges, edge) is None
        assert resonance_missed(d, 1, edges, float(np.nextafter(edge, out))) is not None
    # 20 Hz: 3.84 × the design's resonance 3.125/0.6 Hz (its band (0.6, 1.5) holds 1)
    assert resonance_missed(d, 1, edges, 20.0) == (
        f"the fitted resonance 20 Hz lies outside the sines played, 3.12–8 Hz, by more than half "
        f"their widest spacing ({margin:.2g} Hz): they did not excite the resonance whose width "
        "σ1 sets; record the bristle experiment again with sines around 20 Hz: from the "
        "configuration these sines were designed from, with --set experiments.bristle.band="
        "[2.3, 5.76] (every joint's sines × 3.84) or --set friction.sigma0=[100, 589.8] (joint "
        "2's sines alone × 3.84)")


def test_a_single_sine_has_no_margin(data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, edges, _ = data
    one = edges[:2]
    assert resonance_missed(d, 1, one, 3.125) is None
    why = resonance_missed(d, 1, one, float(np.nextafter(3.125, 4.0)))
    assert why is not None and "(0 Hz)" in why


def logged(config: Any, d: JointData) -> JointData:
    return dataclasses.replace(d, log=SimpleNamespace(config=config))


def test_the_lines_offered_are_the_design_moved_onto_the_fitted_resonance(
        data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, _, _ = data
    config = load_config()  # band (0.6, 1.5), σ0 (100, 40), 1000 Hz, 20 ticks a cycle
    # the lowest sine, 3.125 Hz, is 0.6 × the design's resonance; the band holds 1: the fitted
    # resonance takes the design's place, × 12/5.2083 = 2.304
    scale = 12.0 / (3.125 / 0.6)
    why = bristle._rerun(logged(config, d), 1, 3.125, 12.0)
    assert why == (
        "record the bristle experiment again with sines around 12 Hz: from the configuration "
        f"these sines were designed from, with --set experiments.bristle.band=["
        f"{0.6 * scale:.3g}, {1.5 * scale:.3g}] (every joint's sines × {scale:.3g}) or "
        f"--set friction.sigma0=[100, {40 * scale**2:.4g}] (joint 2's sines alone × "
        f"{scale:.3g})")
    assert f"{40 * scale**2:.4g}" == "212.3"


@pytest.mark.parametrize("band", [(1.2, 2.0), (1.0, 2.0), (0.5, 1.0)])
def test_a_band_without_1_inside_is_moved_by_its_geometric_middle(
        data: tuple[JointData, list[float], np.ndarray], band: tuple[float, float]) -> None:
    d, _, _ = data
    config = load_config(overrides=[f"experiments.bristle.band=[{band[0]}, {band[1]}]"])
    lo, hi = band
    scale = 12.0 / (3.125 / lo) / math.sqrt(lo * hi)
    why = bristle._rerun(logged(config, d), 0, 3.125, 12.0)
    assert (f"--set experiments.bristle.band=[{lo * scale:.3g}, {hi * scale:.3g}] (every "
            f"joint's sines × {scale:.3g}) or --set friction.sigma0=[{100 * scale**2:.4g}, 40] "
            f"(joint 1's sines alone × {scale:.3g})") in why


def test_a_band_past_its_range_is_not_offered_and_a_plan_past_the_rate_says_so(
        data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, _, _ = data
    config = load_config()
    # scale 20/1.5: the band's top exactly at its limit 20 is offered
    played_lo = 3.125
    base = played_lo / 0.6
    at = bristle._rerun(logged(config, d), 1, played_lo, base * 20.0 / 1.5)
    assert "--set experiments.bristle.band=[" in at
    past = bristle._rerun(logged(config, d), 1, played_lo,
                          float(np.nextafter(base * 20.0 / 1.5, math.inf)))
    assert "experiments.bristle.band" not in past and "--set friction.sigma0=[" in past
    # the plan's top sine 1.5 × the resonance; 20 ticks a cycle at 1000 Hz: up to 50 Hz
    top = 50.0 / 1.5
    fine = bristle._rerun(logged(config, d), 1, played_lo, top)
    assert "refuses" not in fine
    refused = bristle._rerun(logged(config, d), 1, played_lo, 34.0)
    assert refused.endswith(
        f"; but the plan refuses sines up to {1.5 * 34.0:.3g} Hz at rates.control_hz = 1000 "
        "(experiments.bristle.min_cycle_ticks = 20)")


def test_without_a_readable_configuration_the_text_says_so(
        data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, _, _ = data

    class Unreadable:
        @property
        def config(self) -> Any:
            raise LogError("x.mcap: no configuration")

    why = bristle._rerun(dataclasses.replace(d, log=Unreadable()), 1, 3.125, 12.0)
    assert why == ("record the bristle experiment again with sines around 12 Hz (the log's "
                   "configuration gives no design to start from: x.mcap: no configuration)")


def test_no_sine_played_is_said(data: tuple[JointData, list[float], np.ndarray]) -> None:
    d, edges, _ = data
    still = dataclasses.replace(d, tau=np.zeros_like(d.tau))
    assert len(played_frequencies(still, 1, edges)) == 0
    assert resonance_missed(still, 1, edges, 5.0) == (
        "the logged torque plays no sine over the bristle steps listed in the log")


# --- the labels -------------------------------------------------------------------------------

def hand_fit(sigma1: float = 1.25, se: float = 0.375, span: float = 5.0, misfit: float = 1.0,
             resonance: float = 5.0) -> BristleFit:
    return BristleFit(S0, sigma1, J, se, misfit, span, resonance, STATIC)


class Labels:
    """sigma1_estimate with fit_bristle replaced by a fit made by hand (its arguments
    recorded)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, d: JointData, edges: list[float]
                 ) -> None:
        self.monkeypatch, self.d, self.edges = monkeypatch, d, edges
        self.args: tuple[Any, ...] = ()

    def __call__(self, fit: BristleFit | None, se2: float | None = 0.5,
                 model_error: float | None = 0.0, d: JointData | None = None
                 ) -> tuple[Estimate, BristleFit | None]:
        def fake(*args: Any) -> BristleFit | None:
            self.args = args
            return fit

        self.monkeypatch.setattr(bristle, "fit_bristle", fake)
        if model_error is not None:
            self.monkeypatch.setattr(bristle, "MODEL_ERROR", model_error)
        return sigma1_estimate(d or self.d, 1, self.edges, STATIC,
                               Estimate(S2, se2, IDENTIFIED), 0.9 * J, START)


@pytest.fixture
def labels(monkeypatch: pytest.MonkeyPatch, data: tuple[JointData, list[float], np.ndarray]
           ) -> Labels:
    return Labels(monkeypatch, data[0], data[1])


def test_identified_with_the_errors_added_in_quadrature(labels: Labels) -> None:
    fit = hand_fit(sigma1=1.5, se=0.125, span=40.0, misfit=0.3, resonance=5.0)
    est, bf = labels(fit, se2=0.25, model_error=None)  # the module's 20 % model error
    assert bf is fit
    assert labels.args == (labels.d, 1, labels.edges, STATIC, 0.9 * J, START)
    assert est.status == IDENTIFIED and est.value == 1.5
    assert est.stderr == math.sqrt(0.125**2 + 0.25**2 + (0.20 * 1.5) ** 2)
    assert est.note == ("output-error fit of the bristle sines: resonance 5 Hz, response 40 "
                        "counts peak to peak, residual 0.30 counts RMS; σ1 = fitted damping − σ2")


def test_without_data_or_a_fit_it_is_not_determined(labels: Labels) -> None:
    none, bf = sigma1_estimate(labels.d, 1, None, STATIC, Estimate(S2, 0.5, IDENTIFIED), None,
                               S0)
    assert bf is None and none.status == NOT_DETERMINED and none.value is None
    assert none.note == ("no bristle data (record a bristle experiment: small-amplitude sines "
                         "through the resonance √(σ0/J))")
    est, bf = labels(None)
    assert bf is None and est.status == NOT_DETERMINED
    assert est.note == "the output-error fit of the bristle sines did not converge"


def test_each_rule_at_its_edge_passes(labels: Labels) -> None:
    # a response of exactly 5 counts, a residual of exactly 1 count, a resonance of exactly
    # 10 ticks a cycle, σ1 one step above twice its error: identified
    slow = dataclasses.replace(labels.d, fs=50.0)
    sigma1 = float(np.nextafter(1.25, 2.0))  # se = √(0.375² + 0.5²) = 0.625 exactly
    est, _ = labels(hand_fit(sigma1=sigma1), d=slow)
    assert est.status == IDENTIFIED, est.note
    assert est.stderr == 0.625


def test_one_step_past_each_edge_is_not_determined(labels: Labels) -> None:
    est, bf = labels(hand_fit(span=4.0))
    assert bf is not None and est.status == NOT_DETERMINED and est.value is None
    assert est.note == ("the bristle sines moved the joint 4 encoder counts peak to peak (< 5): "
                        "quantisation hides the resonance")
    est, _ = labels(hand_fit(misfit=float(np.nextafter(1.0, 2.0))))
    assert est.note == ("the angle does not follow the pre-sliding model (residual 1.00 counts "
                        "RMS, > 1): the bristles broke away or the joint vibrated; lower the "
                        "sines' deflection")
    est, _ = labels(hand_fit(), d=dataclasses.replace(labels.d, fs=49.99))
    assert est.status == NOT_DETERMINED
    assert est.note == ("the fitted resonance 5 Hz is not resolved by the 49.99 Hz loop (< 10 "
                        "ticks a cycle)")
    est, _ = labels(hand_fit(resonance=20.0))
    assert est.status == NOT_DETERMINED and "lies outside the sines played" in est.note
    # σ1 exactly twice its error: uncertain; σ2's error below half σ1
    est, _ = labels(hand_fit(sigma1=1.25), se2=0.5)
    assert est.status == NOT_DETERMINED
    k = 0.375 / (0.5 * 1.25)
    assert est.note == ("the data leave it uncertain (σ1 = 1.25 ± 0.62 N·m·s/rad, σ2's error "
                        f"included; > 50% of the value); about {k:.2g}× more counts of response"
                        " (a larger deflection within Fs/σ0, or a finer encoder) would resolve "
                        "it")


def test_the_rules_apply_in_order(labels: Labels) -> None:
    est, _ = labels(hand_fit(span=4.0, misfit=2.0, resonance=20.0, sigma1=-1.0))
    assert "encoder counts peak to peak" in est.note
    est, _ = labels(hand_fit(misfit=2.0, resonance=20.0, sigma1=-1.0))
    assert "pre-sliding model" in est.note
    est, _ = labels(hand_fit(resonance=20.0, sigma1=-1.0))
    assert "outside the sines played" in est.note
    est, _ = labels(hand_fit(sigma1=-1.0), d=dataclasses.replace(labels.d, fs=49.99))
    assert "not resolved" in est.note


def test_sigma2_s_error_alone_past_half_sigma1_says_a_better_sweep_is_needed(
        labels: Labels) -> None:
    # σ2's error exactly half σ1: the sweep, not the sines, limits it
    est, _ = labels(hand_fit(sigma1=1.0, se=0.375), se2=0.5)
    assert est.status == NOT_DETERMINED
    assert est.note.endswith("> 50% of the value); σ2's own error alone exceeds that: a sweep "
                             "resolving σ2 better is needed")
    est, _ = labels(hand_fit(sigma1=1.0, se=0.375), se2=float(np.nextafter(0.5, 0.0)))
    assert "more counts of response" in est.note


@pytest.mark.parametrize("sigma1", [0.0, -0.5])
def test_sigma1_not_above_zero_is_not_determined(labels: Labels, sigma1: float) -> None:
    # tiny errors: only the sign keeps it from being identified; the 20 % model error of a
    # negative σ1 is 0, and any error of σ2 is past half of it
    est, _ = labels(hand_fit(sigma1=sigma1, se=0.001), se2=0.0, model_error=None)
    assert est.status == NOT_DETERMINED and est.value is None
    assert est.note == (f"the data leave it uncertain (σ1 = {sigma1:.3g} ± 0.001 N·m·s/rad, "
                        "σ2's error included; > 50% of the value); σ2's own error alone "
                        "exceeds that: a sweep resolving σ2 better is needed")


def test_a_sweep_without_an_error_for_sigma2_adds_none(labels: Labels) -> None:
    est, _ = labels(hand_fit(sigma1=1.5, se=0.125, span=40.0, misfit=0.3), se2=None,
                    model_error=None)
    assert est.status == IDENTIFIED
    assert est.stderr == math.sqrt(0.125**2 + (0.20 * 1.5) ** 2)
