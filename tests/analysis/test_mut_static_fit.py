"""The static friction map's fit and its labels, against references computed here.

The other tests reach :func:`fit_static_map` only through whole identifications, so what it
calls identified, a bound or not determined — and where each rule's edge lies — went unchecked
(cosmic-ray, docs/testing.md). Here:

* :func:`solve_static` on noise-free plateaus of the map written out (not ``static_model``):
  it must return the truth; its covariance, with fewer than five speed groups (no jackknife),
  against (JᵀJ)⁻¹·Σr²/(n − 6) with the analytic Jacobian;
* :func:`fit_static_map`'s labelling on a solution constructed by hand (``solve_static``
  replaced, the model error set to 0 so that each standard error is a chosen power of two):
  every rule exactly at its edge, and one step past it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from scipy import optimize

from vsctl.analysis.friction import static_fit, uncertainty
from vsctl.analysis.friction.result import (
    BOUND,
    IDENTIFIED,
    NOT_DETERMINED,
    JointFit,
    PlateauResult,
)
from vsctl.analysis.friction.static_fit import (
    StaticSolution,
    Transient,
    fit_static_map,
    fs_lower_bound,
    solve_static,
    static_jacobian,
    static_model,
)
from vsctl.analysis.friction.uncertainty import MODEL_ERROR
from vsctl.errors import AnalysisError

TRUTH = np.array([0.3, 0.45, 0.05, 0.2, 0.004, 0.007])  # Fc, Fs, vs, σ2, J, c


def written_out(x: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """τ̄ = sign(v)(Fc + (Fs − Fc)e^{−(v/vs)²}) + σ2 v + J a + c, term by term."""
    fc, fs, vs, s2, inertia, c = (float(t) for t in x)
    return np.array([math.copysign(1.0, vi) * (fc + (fs - fc) * math.exp(-(vi / vs) ** 2))
                     + s2 * vi + inertia * ai + c for vi, ai in zip(v, a, strict=True)])


def plateaus(v: np.ndarray, tau: np.ndarray, a: np.ndarray) -> list[PlateauResult]:
    return [PlateauResult(1, 0.0, 1.0, float(v[i]), float(tau[i]), float(a[i]), 200.0, None,
                          "synthetic") for i in range(len(v))]


def sweep(speeds: np.ndarray, both: bool = True) -> tuple[np.ndarray, np.ndarray]:
    v = np.ravel(np.column_stack([speeds, -speeds])) if both else speeds.copy()
    a = 0.05 * np.cos(7.0 * np.arange(len(v)))  # unequal, both signs
    return v, a


def test_the_static_model_is_the_map_written_out_with_the_transient_s_deficit():
    v, a = sweep(np.array([0.01, 0.04, 0.07, 0.3, 1.1]))
    assert static_model(TRUTH, v, a) == pytest.approx(written_out(TRUTH, v, a), rel=1e-13)
    start = np.linspace(0.001, 0.02, len(v))
    start[2] = math.inf  # no reversal before it: no deficit
    length = np.linspace(0.03, 0.004, len(v))
    sigma0 = 90.0
    g = written_out(np.array([*TRUTH[:3], 0.0, 0.0, 0.0]), np.abs(v), a * 0)
    xc = g / sigma0
    d = 2 * xc / length * (np.exp(-start / xc) - np.exp(-(start + length) / xc))
    expected = np.sign(v) * g * (1 - d) + TRUTH[3] * v + TRUTH[4] * a + TRUTH[5]
    got = static_model(TRUTH, v, a, Transient(sigma0, start, length))
    assert got == pytest.approx(expected, rel=1e-13)
    assert got[2] == pytest.approx(written_out(TRUTH, v, a)[2], rel=1e-13)


def test_the_transient_s_slope_is_zero_without_a_reversal_and_the_derivative_with_one():
    start = np.array([0.004, math.inf, 0.0])
    length = np.array([0.01, 0.02, 0.003])
    t = Transient(70.0, start, length)
    g = np.array([0.4, 0.35, 0.3])
    h = 1e-7
    fd = (t.deficit(g + h) - t.deficit(g - h)) / (2 * h)
    slope = t.deficit_slope(g)
    assert slope[1] == 0.0
    assert slope[[0, 2]] == pytest.approx(fd[[0, 2]], rel=1e-6)


@pytest.mark.parametrize("both", [True, False])
def test_noise_free_plateaus_give_back_the_truth(both: bool):
    truth = TRUTH.copy() if both else np.array([*TRUTH[:5], 0.0])
    v, a = sweep(np.geomspace(0.01, 0.9, 12), both)  # all slower than 1 rad/s
    sol = solve_static(plateaus(v, written_out(truth, v, a), a), 1, 0.03, None)
    assert sol.x[:4] == pytest.approx(truth[:4], rel=1e-6)
    assert sol.x[4:] == pytest.approx(truth[4:], abs=1e-5)
    assert np.max(np.abs(sol.resid)) < 1e-6
    if not both:  # the offset pinned at 0: no variance, no covariance
        assert np.all(sol.cov[static_fit.C] == 0.0) and np.all(sol.cov[:, static_fit.C] == 0.0)


def test_without_five_speed_groups_the_covariance_is_the_least_squares_one():
    """Four speeds each way (four groups: no jackknife): (JᵀJ)⁻¹·Σr²/(n − 6), J the analytic
    Jacobian at the solution."""
    v, a = sweep(np.array([0.02, 0.05, 0.15, 0.8]))
    a = 10 * a  # J well away from its bound 0 (a one-sided difference there)
    rng = np.random.default_rng(5)
    tau = written_out(TRUTH, v, a) + rng.normal(0.0, 0.0005, len(v))
    sol = solve_static(plateaus(v, tau, a), 1, 0.05, None)
    assert np.all(sol.x > 1e-3) and np.all(sol.x[:4] < 1.0)  # inside its bounds
    assert sol.resid == pytest.approx(tau - written_out(sol.x, v, a), abs=1e-12)
    jac = static_jacobian(sol.x, v, a)
    expected = np.linalg.inv(jac.T @ jac) * float(sol.resid @ sol.resid) / (len(v) - 6)
    assert sol.cov == pytest.approx(expected, rel=1e-3, abs=1e-12 * np.max(np.abs(expected)))


def test_a_fit_pushed_below_zero_coulomb_friction_stops_at_zero_and_is_not_determined():
    """Torques that fall short of the viscous line by 0.05 N·m in each direction (a negative
    Fc): the fit's range ends at Fc = 0, where it stops, and Fc is not determined."""
    v, a = sweep(np.geomspace(0.05, 0.9, 8))
    tau = -0.05 * np.sign(v) + 0.2 * v + 0.004 * a + 0.007
    ps = plateaus(v, tau, a)
    sol = solve_static(ps, 1, 0.05, None)
    assert 0.0 <= sol.x[static_fit.FC] < 1e-6
    fit = JointFit(1, plateaus=ps)
    fit_static_map(ps, fit, 0.05)
    assert fit.params["fc"].status == NOT_DETERMINED
    assert fit.params["fc"].note.startswith("the fit leaves it uncertain (")


class Recorder:
    """scipy.optimize as solve_static sees it, with each least_squares call's start, bounds and
    options kept (and the call made)."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, np.ndarray, dict[str, Any], Any]] = []

    def least_squares(self, fun: Any, x0: np.ndarray, **kw: Any) -> Any:
        out = optimize.least_squares(fun, x0, **kw)
        self.calls.append((fun, np.array(x0, dtype=float), kw, out))
        return out


def recorded(monkeypatch: pytest.MonkeyPatch, v: np.ndarray, tau: np.ndarray, a: np.ndarray,
             prior_vs: float) -> tuple[Recorder, StaticSolution | None]:
    rec = Recorder()
    monkeypatch.setattr(static_fit, "optimize", SimpleNamespace(least_squares=rec.least_squares))
    monkeypatch.setattr(uncertainty, "optimize",  # the jackknife's refits
                        SimpleNamespace(least_squares=rec.least_squares))
    sol = None
    with contextlib.suppress(AnalysisError):  # only the start matters in some cases
        sol = solve_static(plateaus(v, tau, a), 1, prior_vs, None)
    return rec, sol


def start_written_out(v: np.ndarray, tau: np.ndarray, prior_vs: float) -> np.ndarray:
    """Fc, σ2 from a line through |τ̄| against |v| of the faster half (|v| ≥ the median; Fc
    at least 1e-6, σ2 at least 0), Fs the slowest plateau's |τ̄| but at least 1.01·Fc, vs the
    prior within the speeds, J and c 0 (σ2 and J moved 1e-12 inside their bound 0)."""
    speed, mag = np.abs(v), np.abs(tau)
    fast = speed >= np.median(speed)
    if fast.sum() >= 2 and np.ptp(speed[fast]) > 0:
        slope, icept = np.polyfit(speed[fast], mag[fast], 1)
    else:
        slope, icept = 0.0, float(np.median(mag))
    fc = max(icept, 1e-6)
    return np.array([fc, max(mag[np.argmin(speed)], 1.01 * fc),
                     min(max(prior_vs, speed.min()), speed.max()), max(slope, 1e-12), 1e-12,
                     0.0])


@pytest.mark.parametrize("prior_vs", [0.001, 0.05, 3.0])
def test_the_fit_starts_from_the_line_through_the_fast_half_within_its_range(
        monkeypatch: pytest.MonkeyPatch, prior_vs: float):
    v, a = sweep(np.array([0.02, 0.05, 0.1, 0.3, 0.6]))  # five speed groups: a jackknife
    rng = np.random.default_rng(1)
    shared = np.repeat(rng.normal(0.0, 0.003, 5), 2)  # a cogging error a speed shares
    tau = written_out(TRUTH, v, a) + np.sign(v) * shared + rng.normal(0.0, 0.001, len(v))
    rec, sol = recorded(monkeypatch, v, tau, a, prior_vs)
    assert sol is not None
    fun, x0, kw, _ = rec.calls[0]
    assert x0 == pytest.approx(start_written_out(v, tau, prior_vs), rel=1e-12, abs=1e-15)
    scale, vmin, vmax = float(np.max(np.abs(tau))), 0.02, 0.6
    lo = [0.0, 0.0, vmin / 20, 0.0, 0.0, -scale]
    hi = [10 * scale, 20 * scale, 10 * vmax, 100 * scale / vmax, 100.0, scale]
    assert np.array(kw["bounds"]) == pytest.approx(np.array([lo, hi]), rel=1e-15)
    assert kw == {"jac": kw["jac"], "bounds": kw["bounds"], "method": "trf", "loss": "soft_l1",
                  "f_scale": pytest.approx(0.02 * scale, rel=1e-15), "x_scale": "jac",
                  "max_nfev": 2000}
    assert fun(sol.x) == pytest.approx(static_model(sol.x, v, a) - tau, abs=1e-15)
    assert kw["jac"](sol.x) == pytest.approx(static_jacobian(sol.x, v, a), rel=1e-15)
    # where the model is not finite (Fs infinite: ∞·e^{−(v/vs)²}, or ∞·0), the residual is
    # 1000 times the largest torque and its Jacobian 0
    huge = np.array([0.3, math.inf, 0.05, 0.2, 0.0, 0.0])
    assert np.all(fun(huge) == 1e3 * scale)
    assert np.all(kw["jac"](huge) == 0.0)
    # one refit a speed group, each without that group's two plateaus, from the solution
    refits = rec.calls[1:]
    assert len(refits) == 5
    for g, (fun_g, x0_g, kw_g, _) in enumerate(refits):
        keep = np.abs(np.abs(v) - [0.02, 0.05, 0.1, 0.3, 0.6][g]) > 1e-12
        assert fun_g(sol.x) == pytest.approx(fun(sol.x)[keep], abs=1e-15)
        assert x0_g.tolist() == sol.x.tolist()
        assert kw_g["max_nfev"] == 200 and kw_g["f_scale"] == kw["f_scale"]
        assert np.array(kw_g["bounds"]).tolist() == np.array(kw["bounds"]).tolist()
    # the covariance: the least-squares one, each error raised to the jackknife's
    x = np.array([r[3].x for r in refits])
    jk = 4 / 5 * (x - x.mean(axis=0)).T @ (x - x.mean(axis=0))
    jac = static_jacobian(sol.x, v, a)
    base = np.linalg.inv(jac.T @ jac) * float(sol.resid @ sol.resid) / (len(v) - 6)
    f = np.maximum(np.sqrt(np.diag(jk)) / np.sqrt(np.diag(base)), 1.0)
    assert np.any(f > 1.5) and np.any(f == 1.0)  # the jackknife widens some, not all
    assert sol.cov == pytest.approx(base * np.outer(f, f), rel=2e-3,
                                    abs=1e-9 * np.max(np.abs(base)))
    # the fits converge far below their evaluation caps
    assert rec.calls[0][3].nfev < 200 and all(r[3].nfev < 100 for r in refits)


@pytest.mark.parametrize("case", ["one speed", "no Stribeck rise", "falling", "below zero"])
def test_the_start_s_fallbacks_and_floors(monkeypatch: pytest.MonkeyPatch, case: str):
    v, a = sweep(np.geomspace(0.05, 0.8, 6))
    a = a * 0
    if case == "one speed":  # no line through the fast half: σ2 0, Fc the median torque
        v = np.array([0.3, -0.3, 0.3, -0.3, 0.3])
        a = np.zeros(5)
        tau = 0.3 * np.sign(v) + np.array([0.01, -0.02, 0.0, 0.03, -0.01])
    elif case == "no Stribeck rise":  # slowest torque below 1.01·Fc
        tau = written_out(np.array([0.3, 0.3, 0.05, 0.01, 0.0, 0.0]), v, a)
    elif case == "falling":  # a negative slope: σ2 starts at 0
        tau = np.sign(v) * (0.5 - 0.1 * np.abs(v))
    else:  # a line through the fast half crossing below 0: Fc starts at 1e-6
        tau = np.sign(v) * (0.5 * np.abs(v) - 0.05)
    rec, _ = recorded(monkeypatch, v, tau, a, 0.04)
    x0 = rec.calls[0][1]
    assert x0 == pytest.approx(start_written_out(v, tau, 0.04), rel=1e-12, abs=1e-15)
    if case == "no Stribeck rise":
        assert x0[1] == pytest.approx(1.01 * x0[0], rel=1e-12)
    if case == "below zero":
        assert x0[0] == 1e-6


def test_one_direction_pins_the_offset_within_1e_12(monkeypatch: pytest.MonkeyPatch):
    v, a = sweep(np.geomspace(0.02, 0.8, 8), both=False)
    rec, _ = recorded(monkeypatch, v, written_out(np.array([*TRUTH[:5], 0.0]), v, a), a, 0.05)
    lo, hi = rec.calls[0][2]["bounds"]
    assert (lo[5], hi[5]) == (-1e-12, 1e-12)
    assert rec.calls[0][1][5] == 0.0


def test_fewer_than_four_usable_plateaus_are_refused_with_the_counts():
    v, a = sweep(np.array([0.1, 0.3]))
    used = plateaus(v[:3], written_out(TRUTH, v[:3], a[:3]), a[:3])
    rejected = [PlateauResult(1, 0.0, 1.0, 0.2, 0.3, 0.0, 3.0, "too few counts", "synthetic")] * 2
    fit = JointFit(1, plateaus=used + rejected)
    with pytest.raises(AnalysisError, match=r"^joint 1: 3 usable plateaus \(2 rejected\); at "
                       r"least 4 are needed for the static friction map$"):
        fit_static_map(fit.plateaus, fit, 0.05)


# --- the labels, on a solution built by hand -------------------------------------------------

FC_, FS_, VS_, S2_ = 0.25, 0.5, 0.125, 0.5
SPEEDS = np.array([1.5 * VS_, 0.5, 1.0, 2.0])  # the slowest exactly at 1.5·vs


class Labels:
    """fit_static_map on a StaticSolution chosen here; standard errors exact powers of two."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.monkeypatch = monkeypatch
        for key in ("fc", "fs", "vs", "sigma2"):
            monkeypatch.setitem(MODEL_ERROR, key, 0.0)

    def run(self, x: tuple[float, ...] = (FC_, FS_, VS_, S2_), se: tuple[float, ...] = (
            2**-6, 2**-5, 2**-6, 2**-6, 0.0, 2**-8), speeds: np.ndarray = SPEEDS,
            both: bool = True, tau: np.ndarray | None = None) -> tuple[JointFit, StaticSolution]:
        xx = np.array([*x, 0.0, 0.003 if both else 0.0])
        v, a = sweep(speeds, both)
        a = a * 0
        tt = static_model(xx, v, a) if tau is None else tau
        sol = StaticSolution(xx, np.diag(np.square(se)), np.zeros(len(v)), v, tt, a)
        self.monkeypatch.setattr(static_fit, "solve_static", lambda *args: sol)
        fit = JointFit(1, plateaus=plateaus(v, tt, a))
        assert fit_static_map(fit.plateaus, fit, 0.05) is sol
        return fit, sol


@pytest.fixture
def labels(monkeypatch: pytest.MonkeyPatch) -> Labels:
    return Labels(monkeypatch)


def test_four_usable_plateaus_are_enough(labels: Labels):
    fit, _ = labels.run(speeds=SPEEDS[:2])
    assert fit.params["fc"].note == "static map from 4 plateaus"


def test_a_resolved_map_is_identified_with_its_standard_errors(labels: Labels):
    fit, _ = labels.run()
    note = "static map from 8 plateaus"
    assert fit.params == {
        "fc": static_fit.Estimate(FC_, 2**-6, IDENTIFIED, note=note),
        "fs": static_fit.Estimate(FS_, 2**-5, IDENTIFIED, note=note),
        "vs": static_fit.Estimate(VS_, 2**-6, IDENTIFIED, note=note),
        "sigma2": static_fit.Estimate(S2_, 2**-6, IDENTIFIED, note=note)}
    assert fit.warnings == []
    assert fit.inertia == 0.0
    assert fit.torque_offset == static_fit.Estimate(0.003, 2**-8, IDENTIFIED,
                                                    note="common to both directions")


def test_one_direction_takes_the_offset_as_zero(labels: Labels):
    fit, _ = labels.run(both=False)
    assert fit.torque_offset == static_fit.Estimate(0.0, None, static_fit.ASSUMED,
                                                    note="one direction only: taken as 0")
    assert fit.params["fs"].status == IDENTIFIED
    fit, _ = labels.run(speeds=-SPEEDS, both=False)  # the negative direction only
    assert fit.torque_offset is not None and fit.torque_offset.status == static_fit.ASSUMED
    fit, _ = labels.run(speeds=-SPEEDS / 4, both=False)  # … and slower than 1 rad/s
    assert fit.torque_offset is not None and fit.torque_offset.status == static_fit.ASSUMED
    # both directions, every speed below 1 rad/s: the offset is the fit's
    fit, _ = labels.run(speeds=np.array([1.5 * VS_, 0.25, 0.5, 0.75]))
    assert fit.torque_offset == static_fit.Estimate(0.003, 2**-8, IDENTIFIED,
                                                    note="common to both directions")


def test_the_transient_and_the_solution_are_frozen():
    t = Transient(50.0, np.zeros(2), np.ones(2))
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.sigma0 = 60.0  # type: ignore[misc]
    sol = StaticSolution(TRUTH, np.eye(6), np.zeros(2), np.ones(2), np.ones(2), np.zeros(2))
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.x = TRUTH  # type: ignore[misc]


@pytest.mark.parametrize("key,i", [("fc", 0), ("sigma2", 3)])
def test_a_standard_error_as_large_as_its_value_is_not_determined(labels: Labels, key: str,
                                                                   i: int):
    x = [FC_, FS_, VS_, S2_]
    se = [2**-6, 2**-5, 2**-6, 2**-6, 0.0, 2**-8]
    se[i] = x[i]  # exactly: not below the value
    fit, _ = labels.run(se=tuple(se))
    assert fit.params[key].status == NOT_DETERMINED
    assert fit.params[key].note == f"the fit leaves it uncertain ({x[i]:.3g} ± {x[i]:.2g})"
    se[i] = math.nextafter(x[i], 0.0)  # one step below: identified
    fit, _ = labels.run(se=tuple(se))
    assert fit.params[key] == static_fit.Estimate(x[i], se[i], IDENTIFIED,
                                                  note="static map from 8 plateaus")


def check_bound(fit: JointFit, sol: StaticSolution, why: str) -> None:
    assert fit.params["vs"] == static_fit.Estimate(None, None, NOT_DETERMINED, note=why)
    bound = fs_lower_bound(sol)
    assert bound is not None
    fs_min, at = bound
    assert fit.params["fs"] == static_fit.Estimate(fs_min, None, BOUND, side="lower", note=(
        f"Fs ≥ g(v) − σ2·v at the plateau at {at:+.3g} rad/s, less 3 of its standard errors"))
    assert fit.warnings == [f"Fs and vs not identified: {why}; the data give the lower bound "
                            f"Fs ≥ {fs_min:.4g} N·m (from the plateau at {at:+.3g} rad/s), vs "
                            "is not determined"]
    # identified Fc and σ2 stay identified
    assert fit.params["fc"].status == fit.params["sigma2"].status == IDENTIFIED


def test_the_slowest_plateau_just_past_one_and_a_half_vs_leaves_vs_not_determined(
        labels: Labels):
    speeds = SPEEDS.copy()
    speeds[0] = math.nextafter(1.5 * VS_, 1.0)
    fit, sol = labels.run(speeds=speeds)
    check_bound(fit, sol, "the slowest usable plateau (0.188 rad/s) does not reach the "
                "Stribeck region (fitted vs 0.125 rad/s)")


RESOLVE = "the plateaus do not resolve the Stribeck drop"


def test_a_drop_of_exactly_two_percent_of_fc_is_not_resolved(labels: Labels):
    fc, fs = 50 / 64, 51 / 64
    assert fs - fc == 0.02 * fc  # exactly at the edge
    se = (2**-6, 2**-8, 2**-6, 2**-6, 0.0, 2**-8)  # Fs's error below half the drop
    fit, sol = labels.run(x=(fc, fs, VS_, S2_), se=se)
    check_bound(fit, sol, RESOLVE)
    fit, _ = labels.run(x=(fc, math.nextafter(fs, 1.0), VS_, S2_), se=se)
    assert fit.params["fs"].status == fit.params["vs"].status == IDENTIFIED


@pytest.mark.parametrize("i", [1, 2])  # Fs's error at half the drop, vs's at half of vs
def test_an_error_of_half_the_drop_or_half_of_vs_is_not_resolved(labels: Labels, i: int):
    se = [2**-6, 2**-5, 2**-6, 2**-6, 0.0, 2**-8]
    se[i] = 0.5 * (FS_ - FC_) if i == 1 else 0.5 * VS_
    fit, sol = labels.run(se=tuple(se))
    check_bound(fit, sol, RESOLVE)
    se[i] = math.nextafter(se[i], 0.0)
    fit, _ = labels.run(se=tuple(se))
    assert fit.params["fs"].status == fit.params["vs"].status == IDENTIFIED


def test_without_a_positive_bound_fs_is_not_determined_too(labels: Labels):
    v, _ = sweep(SPEEDS)
    fit, sol = labels.run(se=(2**-6, 2**-2, 2**-6, 2**-6, 0.0, 2**-8), tau=0.5 * v)
    assert fs_lower_bound(sol) is None  # y = −c·sign(v): at most c, below its margin
    assert fit.params["fs"] == static_fit.Estimate(None, None, NOT_DETERMINED, note=RESOLVE)
    assert fit.params["vs"] == static_fit.Estimate(None, None, NOT_DETERMINED, note=RESOLVE)
    assert fit.warnings == [f"Fs and vs not determined: {RESOLVE}"]


def test_given_sigma0_the_fit_models_the_transient_of_each_plateau(
        monkeypatch: pytest.MonkeyPatch):
    seen: list[Transient | None] = []
    v, a = sweep(np.array([0.1, 0.3, 0.9]))
    tau = written_out(TRUTH, v, a)
    sol = StaticSolution(TRUTH, np.diag(np.full(6, 1e-8)), np.zeros(6), v, tau, a)

    def fake(used: list[PlateauResult], joint: int, prior_vs: float,
             transient: Transient | None) -> StaticSolution:
        assert (joint, prior_vs) == (2, 0.04)
        seen.append(transient)
        return sol

    monkeypatch.setattr(static_fit, "solve_static", fake)
    counts = [200.0, 0.5, 30.0, 1.0, 2.5, 12.0]
    reversal = [0.01, None, 0.0, 0.02, None, 0.003]
    ps = [PlateauResult(2, 0.0, 1.0, float(v[i]), float(tau[i]), float(a[i]), counts[i], None,
                        "synthetic", reversal[i]) for i in range(6)]
    delta = 2 * math.pi / 8192
    for sigma0 in (None, 0.0, -5.0, math.nan, math.inf):
        fit_static_map(ps, JointFit(2, plateaus=ps), 0.04, sigma0, delta)
    assert seen == [None] * 5
    fit_static_map(ps, JointFit(2, plateaus=ps), 0.04, 0.5, delta)  # any σ0 > 0
    assert seen[-1] is not None and seen[-1].sigma0 == 0.5
    fit_static_map(ps, JointFit(2, plateaus=ps), 0.04, 60.0, delta)
    t = seen[-1]
    assert t is not None and t.sigma0 == 60.0
    assert t.start.tolist() == [0.01, math.inf, 0.0, 0.02, math.inf, 0.003]
    assert t.length.tolist() == [200 * delta, delta, 30 * delta, delta, 2.5 * delta,
                                 12 * delta]
