"""σ0 from pre-sliding ramps, against answers known by construction.

tests/analysis/test_friction_presliding.py fits a simulated lab log of the demo's plant:
minutes with the JIT off, and two joints whose outcome is known only roughly. Here the joint
data are constructed (joint 2's, with joint 1 carrying other numbers), so each answer is known:

- the quasi-static displacement against its integral dx = dτ/(1 − sign(dτ)·τ/Fs) summed in a
  plain loop, and its loading and unloading branches −Fs·ln(1 − τ/Fs), Fs·ln(1 + τ/Fs);
- :func:`fit_sigma0`'s quasi-static fit on an angle that is exactly x0 + X(τ)/σ0 less half a
  count (the encoder's truncation), the output-error fit replaced by a stand-in that returns
  what each branch needs, and every bound, refusal and text at its edge;
- :func:`fit_dynamic` on angles simulated by :func:`simulate_joint` from the start state the
  fit assumes (the bristles holding the mean torque of the last 0.05 s, the logged velocity),
  with the angle before each window's first torque peak and its offset disturbed: the fit must
  return the simulated σ0; with noise added, its error must be the larger of the least-squares
  error and the 8-block jackknife's, both computed here from simulate_joint alone (central
  differences, the autocorrelation summed, scipy's least_squares for the refits);
- :func:`unresolved` at the edges of its creep and range tests.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np
import pytest
from scipy import optimize

from vsctl.analysis.friction.joint_sim import simulate_joint
from vsctl.analysis.friction.logdata import JointData
from vsctl.analysis.friction.presliding import (
    EDGE_TOLERANCE,
    MAX_PRESLIDING_MISFIT,
    MAX_RELAXATION_SHARE,
    MIN_PRESLIDING_COUNTS,
    fit_dynamic,
    fit_sigma0,
    presliding_displacement,
    unresolved,
)
from vsctl.analysis.friction.result import BOUND, IDENTIFIED, NOT_DETERMINED, JointFit
from vsctl.errors import AnalysisError
from vsctl.models.lugre import LugreParams

presliding = importlib.import_module("vsctl.analysis.friction.presliding")
uncertainty = importlib.import_module("vsctl.analysis.friction.uncertainty")

FS = 1000.0
CPR = 65536
DELTA = 2 * math.pi / CPR
JOINT = 1  # 0-based: joint 2
SIGMA0 = 400.0
STATIC = (0.3, 0.45, 0.05, 0.2)  # Fc, Fs, vs, σ2 of joint 2
N = 2000


def displacement_reference(tau: np.ndarray, fs: float) -> np.ndarray:
    """σ0·x of the quasi-static model summed tick by tick: the first tick adds nothing, each
    later one dτ/(1 − r) with r = sign(dτ)·τ/Fs held inside ±0.999."""
    out, acc = [], 0.0
    for i, t in enumerate(tau):
        dt = 0.0 if i == 0 else float(t - tau[i - 1])
        s = 1.0 if dt > 0 else (-1.0 if dt < 0 else 0.0)
        r = min(max(s * float(t) / fs, -0.999), 0.999)
        acc += dt / (1.0 - r)
        out.append(acc)
    return np.array(out)


def test_the_displacement_is_the_quasi_static_integral_summed():
    rng = np.random.default_rng(3)
    tau = np.cumsum(rng.normal(0.0, 0.02, 300))  # up and down, past ±Fs at times
    got = presliding_displacement(tau, 0.3)
    np.testing.assert_allclose(got, displacement_reference(tau, 0.3), rtol=1e-12, atol=1e-15)
    assert got[0] == 0.0 and np.max(np.abs(tau)) > 0.3


def test_the_displacement_follows_the_loading_and_unloading_branches():
    fs = 0.5
    up = np.linspace(0.0, 0.4, 20001)
    x = presliding_displacement(up, fs)
    assert x[-1] == pytest.approx(-fs * math.log(1 - 0.4 / fs), rel=1e-4)  # 0.805, not 0.4
    down = np.linspace(0.4, -0.4, 40001)
    xd = presliding_displacement(down, fs)
    # from 0.4 down to τ: ∫ dτ/(1 + τ/Fs) = Fs·ln((1 + τ/Fs)/(1 + 0.4/Fs))
    assert xd[-1] == pytest.approx(fs * math.log((1 - 0.4 / fs) / (1 + 0.4 / fs)), rel=1e-4)
    # at and beyond Fs the ratio is held at 0.999: each step counts 1000 times its size
    flat = presliding_displacement(np.array([0.0, 0.6, 0.7]), fs)
    np.testing.assert_allclose(flat, [0.0, 0.6 / (1 - 0.999), 0.7 / (1 - 0.999)], rtol=1e-12)
    back = presliding_displacement(np.array([0.0, -0.6, -0.7]), fs)
    np.testing.assert_allclose(back, [0.0, -0.6 / (1 - 0.999), -0.7 / (1 - 0.999)],
                               rtol=1e-12)


# --- fit_sigma0 --------------------------------------------------------------------------------

def triangle(n: int, peak: float) -> np.ndarray:
    """0 → peak → 0 over n ticks."""
    half = n // 2
    return np.r_[np.linspace(0.0, peak, half), np.linspace(peak, 0.0, n - half)]


def ramp_data(peaks: tuple[float, ...] = (0.3, -0.25), length: int = 400, sigma0: float = SIGMA0,
              fs_nm: float = STATIC[1], offsets: tuple[float, ...] = (0.2, -0.1),
              noise: float = 0.0) -> tuple[JointData, list[tuple[float, float]]]:
    """Joint 2 under triangular ramps of ``length`` ticks, 100 ticks apart, its angle exactly
    the quasi-static model x0 + X(τ)/σ0 less half a count (plus ``noise`` counts RMS); joint 1
    under other torques and angles. The ramps as (t_start, t_end), t_end exclusive."""
    gap = 100
    t = np.arange(N) / FS
    q = np.zeros((N, 2))
    tau = np.zeros((N, 2))
    q[:, 0] = np.linspace(0.3, 0.2, N)  # joint 1 moves a lot: a span of 1000+ counts
    tau[:, 0] = np.linspace(-1.0, 2.0, N)
    rng = np.random.default_rng(11)
    ramps = []
    start = gap
    for peak, x0 in zip(peaks, offsets, strict=True):
        w = slice(start, start + length)
        tau[w, JOINT] = triangle(length, peak)
        q[w, JOINT] = (x0 + displacement_reference(tau[w, JOINT], fs_nm) / sigma0
                       - 0.5 * DELTA + noise * DELTA * rng.standard_normal(length))
        ramps.append((start / FS, (start + length) / FS))
        start += length + gap
    v = np.zeros((N, 2))
    d = JointData(t, q, v, tau, np.zeros((N, 2), dtype=bool), DELTA, FS, "constructed", None)
    return d, ramps


def rows_of(ramps: list[tuple[float, float]]) -> list[np.ndarray]:
    """Each ramp's ticks (its end exclusive)."""
    return [np.arange(round(a * FS), round(b * FS)) for a, b in ramps]


def span_counts(d: JointData, ramps: list[tuple[float, float]]) -> float:
    """The largest range of joint 2's angle over one ramp, in counts."""
    return max(float(np.ptp(d.q[w, JOINT])) for w in rows_of(ramps)) / DELTA


def no_dynamic(*_: Any) -> None:
    return None


def test_an_angle_on_the_quasi_static_model_gives_its_sigma0(monkeypatch):
    monkeypatch.setattr(presliding, "fit_dynamic", no_dynamic)
    d, ramps = ramp_data()
    fit = JointFit(2)
    fit_sigma0(d, JOINT, fit, ramps, STATIC)
    est = fit.params["sigma0"]
    assert est.status == IDENTIFIED and fit.warnings == []
    assert est.value == pytest.approx(SIGMA0, rel=1e-9)
    # exact data: the standard error is the model-error allowance alone, 3 % of σ0
    assert est.stderr == pytest.approx(0.03 * SIGMA0, rel=1e-6)
    span = span_counts(d, ramps)
    assert est.note == (f"quasi-static pre-sliding model on 2 pre-sliding ramp windows "
                        f"spanning {span:.0f} counts (residual 0.00 counts RMS)")


def test_the_quasi_static_error_is_the_least_squares_one(monkeypatch):
    monkeypatch.setattr(presliding, "fit_dynamic", no_dynamic)
    d, ramps = ramp_data(noise=0.3)
    fit = JointFit(2)
    fit_sigma0(d, JOINT, fit, ramps, STATIC)
    est = fit.params["sigma0"]
    # the regression written out: y = x0_i + X/σ0 with one offset per window
    rows = rows_of(ramps)
    cols = [np.concatenate([displacement_reference(d.tau[w, JOINT], STATIC[1]) for w in rows])]
    for i in range(len(rows)):
        cols.append(np.concatenate([np.full(len(r), float(i == k)) for k, r in enumerate(rows)]))
    a = np.column_stack(cols)
    y = np.concatenate([d.q[w, JOINT] + 0.5 * DELTA for w in rows])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ coef
    rc = r - r.mean()
    ac = np.array([rc[: len(rc) - k] @ rc[k:] for k in range(len(rc))])
    length = float(np.nonzero(ac / ac[0] < math.exp(-1))[0][0])
    var = r @ r / (len(y) - a.shape[1]) * length
    se_inv = math.sqrt(np.linalg.inv(a.T @ a)[0, 0] * var)
    s0 = 1 / coef[0]
    assert est.status == IDENTIFIED
    assert est.value == pytest.approx(s0, rel=1e-9)
    assert est.stderr == pytest.approx(math.hypot(se_inv * s0**2, 0.03 * s0), rel=1e-6)
    assert est.stderr > 0.03 * s0 * 1.001  # the noise counts
    misfit = math.sqrt(r @ r / len(r)) / DELTA
    assert f"(residual {misfit:.2f} counts RMS)" in est.note and misfit > 0.2


def test_the_holding_torque_bounds_fs_from_below(monkeypatch):
    # a sweep's Fs below the ramps' peak: the model takes Fs ≥ peak/0.95 (the joint stayed)
    monkeypatch.setattr(presliding, "fit_dynamic", no_dynamic)
    fs_nm = 0.3 / 0.95
    d, ramps = ramp_data(fs_nm=fs_nm)
    fit = JointFit(2)
    fit_sigma0(d, JOINT, fit, ramps, (0.2, 0.25, 0.05, 0.2))
    assert fit.params["sigma0"].value == pytest.approx(SIGMA0, rel=1e-9)


def test_no_ramp_window_longer_than_100_ticks_is_not_determined():
    d, _ = ramp_data()
    for ramps in ([], [(0.1, 0.2)], [(0.1, 0.2), (0.6, 0.65)]):  # 100 and 50 ticks
        fit = JointFit(2)
        fit_sigma0(d, JOINT, fit, ramps, STATIC)
        why = "no pre-sliding data (record a presliding experiment)"
        assert fit.params["sigma0"].status == NOT_DETERMINED
        assert fit.params["sigma0"].note == why
        assert fit.warnings == [f"σ0 not determined: {why}"]


def test_a_window_of_101_ticks_is_fitted(monkeypatch):
    monkeypatch.setattr(presliding, "fit_dynamic", no_dynamic)
    d, _ = ramp_data(length=101)
    fit = JointFit(2)
    fit_sigma0(d, JOINT, fit, [(0.1, 0.201)], STATIC)
    assert fit.params["sigma0"].status == IDENTIFIED


def bound_of(fit: JointFit) -> tuple[float, str]:
    est = fit.params["sigma0"]
    assert est.status == BOUND and est.side == "lower" and est.stderr is None
    assert est.value is not None and len(fit.warnings) == 1
    return est.value, fit.warnings[0]


def test_too_few_counts_give_the_bound_of_the_peak_over_one_count_more():
    # σ0 = 40000: the ramps deflect the bristles by less than a fifth of a count
    d, ramps = ramp_data(sigma0=40000.0, peaks=(0.3, -0.35))
    span = span_counts(d, ramps)
    assert span < MIN_PRESLIDING_COUNTS
    fit = JointFit(2)
    fit_sigma0(d, JOINT, fit, ramps, STATIC)
    value, warning = bound_of(fit)
    assert value == pytest.approx(0.35 / ((span + 1) * DELTA), rel=1e-12)
    assert fit.params["sigma0"].note == (f"a torque of 0.35 N·m moved the joint less than "
                                         f"{span + 1:.0f} counts")
    assert warning == (f"σ0 not identified: pre-sliding spans {span:.1f} encoder counts (< 5); "
                       f"the data give the lower bound σ0 ≥ {value:.4g} N·m/rad (a torque of "
                       f"0.35 N·m moved the joint less than {span + 1:.0f} counts)")


def test_five_counts_pass_the_span_test(monkeypatch):
    monkeypatch.setattr(presliding, "fit_dynamic", no_dynamic)
    # scale σ0 so that the larger window spans exactly 5.0 counts
    d, ramps = ramp_data()
    s0 = SIGMA0 * span_counts(d, ramps) / 5.0 * (1 - 1e-9)
    d, ramps = ramp_data(sigma0=s0, peaks=(0.3, -0.25))
    assert 5.0 <= span_counts(d, ramps) < 5.0 + 1e-6
    fit = JointFit(2)
    fit_sigma0(d, JOINT, fit, ramps, STATIC)
    est = fit.params["sigma0"]
    # Fs/σ0 then spans fewer than 5 counts: the fit runs, and the creep test refuses it
    assert est.status == BOUND
    assert "the fitted pre-sliding span Fs/σ0 is" in fit.warnings[0]
    assert "pre-sliding spans" not in fit.warnings[0]


def test_an_angle_that_falls_as_the_torque_rises_is_refused(monkeypatch):
    monkeypatch.setattr(presliding, "fit_dynamic", no_dynamic)
    d, ramps = ramp_data(sigma0=-SIGMA0)
    with pytest.raises(AnalysisError, match=r"^joint 2: the pre-sliding fit did not converge "
                       r"\(the angle does not follow the torque ramps\)$"):
        fit_sigma0(d, JOINT, JointFit(2), ramps, STATIC)


class Dynamic:
    """A stand-in for fit_dynamic: records its arguments, returns ``out``."""

    def __init__(self, out: tuple[float, float, float, str] | None) -> None:
        self.out = out
        self.args: tuple[Any, ...] = ()

    def __call__(self, *args: Any) -> tuple[float, float, float, str] | None:
        self.args = args
        return self.out


def run_with(monkeypatch: pytest.MonkeyPatch, out: tuple[float, float, float, str] | None,
             inertia: float | None = 0.02) -> tuple[JointFit, Dynamic, JointData]:
    dyn = Dynamic(out)
    monkeypatch.setattr(presliding, "fit_dynamic", dyn)
    d, ramps = ramp_data()
    fit = JointFit(2)
    fit_sigma0(d, JOINT, fit, ramps, STATIC, inertia)
    return fit, dyn, d


def test_the_output_error_fit_starts_from_the_quasi_static_sigma0(monkeypatch):
    fit, dyn, d = run_with(monkeypatch, (350.0, 20.0, 0.7, ""))
    dd, joint, f, windows, static, s0, inertia = dyn.args
    assert dd is d and joint == JOINT and f is fit and static == STATIC and inertia == 0.02
    assert [(int(w[0]), len(w)) for w in windows] == [(100, 400), (600, 400)]
    assert s0 == pytest.approx(SIGMA0, rel=1e-9)
    est = fit.params["sigma0"]
    assert (est.value, est.stderr, est.status) == (350.0, 20.0, IDENTIFIED)
    assert est.note.startswith("output-error fit of the joint's dynamics on 2 pre-sliding ramp")
    assert est.note.endswith("(residual 0.70 counts RMS)")


def test_an_unresolved_output_error_fit_gives_the_bound(monkeypatch):
    fit, _, d = run_with(monkeypatch, (350.0, 20.0, 0.7, "it ran to an edge"))
    value, warning = bound_of(fit)
    assert warning.startswith("σ0 not identified: it ran to an edge; the data give the lower "
                              "bound σ0 ≥ ")
    span = max(np.ptp(d.q[w, JOINT]) for w in (slice(100, 500), slice(600, 1000))) / DELTA
    assert value == pytest.approx(0.3 / ((span + 1) * DELTA), rel=1e-12)


@pytest.mark.parametrize(("misfit", "bound"), [(MAX_PRESLIDING_MISFIT, False),
                                                (MAX_PRESLIDING_MISFIT * (1 + 1e-9), True)])
def test_a_misfit_beyond_1_5_counts_gives_the_bound(monkeypatch, misfit, bound):
    fit, _, _ = run_with(monkeypatch, (350.0, 20.0, misfit, ""))
    if not bound:
        assert fit.params["sigma0"].status == IDENTIFIED
        return
    _, warning = bound_of(fit)
    assert warning.startswith("σ0 not identified: the angle does not follow the pre-sliding "
                              "model (residual 1.5 counts RMS, > 1.5): the joint slipped or "
                              "vibrated under the ramps; lower experiments.presliding."
                              "peak_fraction; the data give")


@pytest.mark.parametrize("counts", [5.0, 4.999])
def test_a_fitted_span_under_five_counts_gives_the_bound(monkeypatch, counts):
    s0 = STATIC[1] / (counts * DELTA)
    fit, _, _ = run_with(monkeypatch, (s0, 0.1 * s0, 0.5, ""))
    if counts >= MIN_PRESLIDING_COUNTS:
        assert fit.params["sigma0"].status == IDENTIFIED
        return
    _, warning = bound_of(fit)
    assert warning.startswith("σ0 not identified: the fitted pre-sliding span Fs/σ0 is 5.0 "
                              "encoder counts (< 5; the rest of the motion was creep); ")


def test_a_fitted_span_is_fs_over_sigma0_with_the_holding_bound(monkeypatch):
    # Fs below the ramp's peak/0.95: the span uses peak/0.95 = 0.3158 N·m, not the sweep's 0.25
    dyn = Dynamic((0.3 / 0.95 / (4.0 * DELTA), 1.0, 0.5, ""))
    monkeypatch.setattr(presliding, "fit_dynamic", dyn)
    d, ramps = ramp_data(fs_nm=0.3 / 0.95)
    fit = JointFit(2)
    fit_sigma0(d, JOINT, fit, ramps, (0.2, 0.25, 0.05, 0.2))
    assert "Fs/σ0 is 4.0 encoder counts" in fit.warnings[0]


@pytest.mark.parametrize(("stderr", "bound"), [(349.999, False), (350.0, True)])
def test_an_error_as_large_as_sigma0_gives_the_bound(monkeypatch, stderr, bound):
    fit, _, _ = run_with(monkeypatch, (350.0, stderr, 0.5, ""))
    if not bound:
        assert fit.params["sigma0"].status == IDENTIFIED
        return
    _, warning = bound_of(fit)
    assert warning.startswith("σ0 not identified: the fit leaves it uncertain (350 ± 3.5e+02 "
                              "N·m/rad); the data give")


def test_a_nan_error_gives_the_bound(monkeypatch):
    fit, _, _ = run_with(monkeypatch, (350.0, math.nan, 0.5, ""))
    assert fit.params["sigma0"].status == BOUND


# --- fit_dynamic -------------------------------------------------------------------------------

P = LugreParams(sigma0=SIGMA0, sigma1=0.6, sigma2=STATIC[3], fc=STATIC[0], fs=STATIC[1],
                vs=STATIC[2])
J = 0.012
HOLD = 50  # 0.05 s at 1 kHz


def simulated_ramps(inertia: float = J) -> tuple[JointData, list[np.ndarray], list[int]]:
    """Joint 2 simulated under two windows of 300 ticks from the start the fit assumes; before
    each window a torque varying over its last 60 ticks; the angle before each window's first
    peak, and its offset, disturbed. The windows and their first peaks."""
    n = 1200
    tau = np.zeros((n, 2))
    q = np.zeros((n, 2))
    v = np.zeros((n, 2))
    tau[:, 0] = 0.5  # joint 1: other numbers
    q[:, 0] = 0.1
    v[:, 0] = -0.3
    windows, firsts = [], []
    for start, peak, v0, lead in ((200, 0.3, 2e-4, 0.05), (750, -0.28, -1e-4, -0.08)):
        tau[start - 60:start, JOINT] = np.linspace(0.0, 2 * lead, 60)
        w = np.arange(start, start + 300)
        # a step at the release from the holding PD (the spring rings), a ramp to the peak at
        # tick 150, held, then down
        tau[w, JOINT] = np.r_[np.linspace(peak * 0.3, peak, 150), np.full(30, peak),
                              np.linspace(peak, 0.0, 120)]
        v[start, JOINT] = v0
        z0 = float(np.mean(tau[start - HOLD:start, JOINT])) / SIGMA0
        x = simulate_joint(P, inertia, tau[w, JOINT], 1 / FS, z0, substeps=2, v0=v0)
        k = int(np.argmax(np.abs(tau[w, JOINT]) >= 0.95 * abs(peak)))
        q[w, JOINT] = 0.05 + x
        q[w[:k], JOINT] += 2e-3 * np.sin(np.arange(k))  # before the first peak: not compared
        windows.append(w)
        firsts.append(k)
    d = JointData(np.arange(n) / FS, q, v, tau, np.zeros((n, 2), dtype=bool), DELTA, FS,
                  "simulated", None)
    return d, windows, firsts


def test_the_output_error_fit_returns_the_simulated_sigma0():
    d, windows, _ = simulated_ramps()
    fit = JointFit(2)
    got = fit_dynamic(d, JOINT, fit, windows, STATIC, 0.7 * SIGMA0, J)
    assert got is not None
    s0, stderr, misfit, why = got
    assert s0 == pytest.approx(SIGMA0, rel=1e-5)
    assert fit.presliding_x is not None and len(fit.presliding_x) == 2
    assert fit.presliding_x[0] == s0
    assert fit.presliding_x[1] == pytest.approx(P.sigma1, rel=1e-3)
    assert misfit < 1e-4 and why == ""
    assert stderr == pytest.approx(0.03 * SIGMA0, rel=1e-3)  # exact data: the allowance


def test_the_output_error_fit_takes_the_inertia_too_when_none_is_given():
    d, windows, _ = simulated_ramps(inertia=0.02)
    fit = JointFit(2)
    fit.inertia = 0.015
    got = fit_dynamic(d, JOINT, fit, windows, STATIC, 0.8 * SIGMA0, None)
    assert got is not None
    assert got[0] == pytest.approx(SIGMA0, rel=1e-4)
    assert fit.presliding_x is not None and len(fit.presliding_x) == 3
    assert fit.presliding_x[2] == pytest.approx(0.02, rel=1e-3)


def test_a_previous_solution_is_the_start():
    d, windows, _ = simulated_ramps()
    fit = JointFit(2)
    fit.presliding_x = (SIGMA0, P.sigma1)
    got = fit_dynamic(d, JOINT, fit, windows, STATIC, 0.25 * SIGMA0, J)
    # from the guess alone the range is 0.05σ0…1.25σ0; the start sits clipped inside it
    assert got is not None and got[0] == pytest.approx(SIGMA0, rel=1e-5)


def test_a_solution_on_the_range_s_edge_is_unresolved():
    d, windows, _ = simulated_ramps()
    fit = JointFit(2)
    got = fit_dynamic(d, JOINT, fit, windows, STATIC, 0.15 * SIGMA0, J)  # range 0.03…0.75 σ0
    assert got is not None
    assert got[0] == pytest.approx(0.75 * SIGMA0, rel=1e-6)
    assert got[3].startswith("the pre-sliding fit ran to the upper end of its σ0 range")


# --- unresolved --------------------------------------------------------------------------------

LO, HI = [10.0, 0.0], [250.0, 50.0]


def test_a_relaxation_of_exactly_the_share_is_a_creep():
    rise = 0.5
    s1 = MAX_RELAXATION_SHARE * rise * 100.0 - 0.5  # σ1 + σ2 = 0.4 · 0.5 · 100
    why = unresolved(np.array([100.0, s1]), LO, HI, 0.5, rise)
    assert why == ("the pre-sliding fit follows the angle as a creep, not a bristle spring: "
                   "its relaxation time (σ1 + σ2)/σ0 = 0.2 s (σ1 + σ2 = 20 N·m·s/rad at σ0 = "
                   "100) is 0.4 of the ramps' 0.5 s rise (at most 0.4), so a softer σ0 with "
                   "more damping follows it as well (a joint shaken under the ramps — e.g. by "
                   "the other joint's holding controller through the inertial coupling — "
                   "creeps)")
    assert unresolved(np.array([100.0, s1 * (1 - 1e-9)]), LO, HI, 0.5, rise) == ""


def test_the_edge_of_the_range_is_a_millionth_of_it():
    edge = EDGE_TOLERANCE * (HI[0] - LO[0])
    low = unresolved(np.array([LO[0] + edge, 0.0]), LO, HI, 0.0, 1.0)
    assert low == ("the pre-sliding fit ran to the lower end of its σ0 range (10 in 10…250 "
                   "N·m/rad): the angle does not pin σ0")
    assert unresolved(np.array([LO[0] + 1.01 * edge, 0.0]), LO, HI, 0.0, 1.0) == ""
    high = unresolved(np.array([HI[0] - edge, 0.0]), LO, HI, 0.0, 1.0)
    assert high == ("the pre-sliding fit ran to the upper end of its σ0 range (250 in 10…250 "
                    "N·m/rad): the angle does not pin σ0")
    assert unresolved(np.array([HI[0] - 1.01 * edge, 0.0]), LO, HI, 0.0, 1.0) == ""


@pytest.mark.parametrize("inertia", [-0.012, 0.0, math.nan])
def test_an_inertia_that_is_not_positive_is_fitted(inertia):
    d, windows, _ = simulated_ramps()
    fit = JointFit(2)
    fit.inertia = J
    got = fit_dynamic(d, JOINT, fit, windows, STATIC, 0.8 * SIGMA0, inertia)
    assert got is not None and got[0] == pytest.approx(SIGMA0, rel=1e-4)
    assert fit.presliding_x is not None and len(fit.presliding_x) == 3
    assert fit.presliding_x[2] == pytest.approx(J, rel=1e-3)


def test_a_start_outside_the_range_starts_a_billionth_inside_its_edge():
    # a previous solution below the range of σ0 (0.2…5 σ0 guess) and above σ1's: the fit starts
    # from the edges moved 1e-9 inside, bit for bit as if that had been the previous solution
    d, windows, _ = simulated_ramps()
    crit = 2.0 * math.sqrt(SIGMA0 * J)
    results = []
    for start in ((0.1 * SIGMA0, 20.0 * crit),
                  (0.2 * SIGMA0 * (1 + 1e-9), 10.0 * crit * (1 - 1e-9))):
        fit = JointFit(2)
        fit.presliding_x = start
        got = fit_dynamic(d, JOINT, fit, windows, STATIC, SIGMA0, J)
        results.append((got, fit.presliding_x))
    assert results[0] == results[1]
    assert results[0][0] is not None and results[0][0][0] == pytest.approx(SIGMA0, rel=1e-5)


def noisy_ramps(power: int, rms: float, seed: int
                ) -> tuple[JointData, list[np.ndarray], list[int]]:
    """:func:`simulated_ramps` with white noise on the compared angle, its RMS ``rms`` counts
    times the ``power`` of its sensitivity to σ0 (scaled to 1 at its largest): with a power
    of 0 noise of one size, with a larger one noise where the angle pins σ0, which the
    jackknife sees and the least-squares error, pooling it, does not."""
    d, windows, firsts = simulated_ramps()
    rng = np.random.default_rng(seed)
    q = d.q.copy()
    for w, k in zip(windows, firsts, strict=True):
        z0 = float(np.mean(d.tau[w[0] - HOLD:w[0], JOINT]))
        sens = [simulate_joint(LugreParams(s0, *list(P)[1:]), J, d.tau[w, JOINT], 1 / FS,
                               z0 / s0, substeps=2, v0=float(d.v[w[0], JOINT]))
                for s0 in (SIGMA0 * 1.001, SIGMA0 * 0.999)]
        weight = np.abs(sens[0] - sens[1])[k:]
        weight /= weight.max()
        q[w[k:], JOINT] += rms * DELTA * weight**power * rng.standard_normal(len(w) - k)
    return JointData(d.t, q, d.v, d.tau, d.saturated, d.delta, d.fs, d.source, None), windows, \
        firsts


def residual_of(d: JointData, windows: list[np.ndarray], firsts: list[int], x: np.ndarray
                ) -> np.ndarray:
    """The compared residual in counts, from simulate_joint alone: each window's angle from
    its first peak on less the simulated one, less its mean."""
    p = LugreParams(x[0], x[1], STATIC[3], STATIC[0], STATIC[1], STATIC[2])
    parts = []
    for w, k in zip(windows, firsts, strict=True):
        z0 = float(np.mean(d.tau[w[0] - HOLD:w[0], JOINT])) / x[0]
        sim = simulate_joint(p, J, d.tau[w, JOINT], 1 / FS, z0, substeps=2,
                             v0=float(d.v[w[0], JOINT]))
        r = (d.q[w, JOINT] - d.q[w[0], JOINT] - sim)[k:]
        parts.append(r - r.mean())
    return np.concatenate(parts) / DELTA


@pytest.mark.parametrize(("power", "rms", "seed", "larger"), [(0, 4.0, 5, "least squares"),
                                                             (4, 8.0, 3, "jackknife")])
def test_the_error_of_sigma0_is_the_larger_of_its_least_squares_and_jackknife_errors(
        power, rms, seed, larger):
    d, windows, firsts = noisy_ramps(power, rms, seed)
    fit = JointFit(2)
    got = fit_dynamic(d, JOINT, fit, windows, STATIC, 0.8 * SIGMA0, J)
    assert got is not None and fit.presliding_x is not None
    s0, stderr, misfit, _ = got
    x = np.array(fit.presliding_x)

    def res(y: np.ndarray) -> np.ndarray:
        return residual_of(d, windows, firsts, y)

    r = res(x)
    assert misfit == pytest.approx(math.sqrt(r @ r / len(r)), rel=1e-6)
    steps = 1e-5 * np.abs(x)
    jac = np.column_stack([(res(x + np.eye(2)[i] * steps[i]) - res(x - np.eye(2)[i] * steps[i]))
                           / (2 * steps[i]) for i in range(2)])
    rc = r - r.mean()
    ac = np.array([rc[: len(rc) - k] @ rc[k:] for k in range(len(rc))])
    length = float(np.nonzero(ac / ac[0] < math.exp(-1))[0][0])
    se_ls = math.sqrt(np.linalg.inv(jac.T @ jac)[0, 0] * (r @ r) / (len(r) - 2) * length)
    lo = [0.2 * 0.8 * SIGMA0, 0.0]
    crit = 2.0 * math.sqrt(0.8 * SIGMA0 * J)
    hi = [5.0 * 0.8 * SIGMA0, 10.0 * crit]
    refits = []
    for b in np.array_split(np.arange(len(r)), 8):
        keep = np.ones(len(r), dtype=bool)
        keep[b] = False
        sol = optimize.least_squares(lambda y, keep=keep: res(y)[keep], x, bounds=(lo, hi),
                                     x_scale="jac", xtol=1e-12, ftol=1e-12)
        refits.append(sol.x[0])
    jk = np.array(refits)
    se_jk = math.sqrt(7 / 8 * np.sum((jk - jk.mean()) ** 2))
    se = math.sqrt(stderr**2 - (0.03 * s0) ** 2)  # less the model-error allowance
    assert se == pytest.approx(max(se_ls, se_jk), rel=1e-3)
    # the data do what they were made for: one error clearly the larger
    assert (se_ls > 1.2 * se_jk) if larger == "least squares" else (se_jk > 1.2 * se_ls)


class Optimize:
    """scipy.optimize as presliding calls it, recording each least_squares start and range."""

    def __init__(self) -> None:
        self.calls: list[tuple[list[float], list[float], list[float], int]] = []

    def least_squares(self, fun: Any, x0: np.ndarray, **kw: Any) -> Any:
        lo, hi = kw["bounds"]
        self.calls.append((list(x0), list(lo), list(hi), kw["max_nfev"]))
        return optimize.least_squares(fun, x0, **kw)


@pytest.mark.parametrize("inertia", [J, None])
def test_the_fit_starts_at_a_tenth_of_critical_damping_inside_its_range(monkeypatch, inertia):
    rec = Optimize()
    monkeypatch.setattr(presliding, "optimize", rec)
    monkeypatch.setattr(uncertainty, "optimize", rec)  # the jackknife's refits
    d, windows, _ = simulated_ramps()
    fit = JointFit(2)
    fit.inertia = 0.015  # the start of J when none is given
    guess = 0.8 * SIGMA0
    assert fit_dynamic(d, JOINT, fit, windows, STATIC, guess, inertia) is not None
    j0 = J if inertia is not None else 0.015
    crit = 2.0 * math.sqrt(guess * j0)
    x0, lo, hi, nfev = rec.calls[0]
    extra = [] if inertia is not None else [j0]
    assert x0 == pytest.approx([guess, 0.1 * crit, *extra], rel=1e-15)
    assert lo == [0.2 * guess, 0.0] + ([] if inertia is not None else [1e-4])
    assert hi == [5.0 * guess, 10.0 * crit] + ([] if inertia is not None else [100.0])
    assert nfev == 100
    # then one refit a jackknife block, from the solution, with at most 50 evaluations
    assert len(rec.calls) == 9 and {c[3] for c in rec.calls[1:]} == {50}
    assert all(c[0] == list(fit.presliding_x or ()) for c in rec.calls[1:])


def test_a_joint_fit_without_an_inertia_starts_j_at_a_hundredth():
    # no inertia configured and none from the static fit: J starts at 0.01 kg·m²
    rec = Optimize()
    d, windows, _ = simulated_ramps()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(presliding, "optimize", rec)
        fit_dynamic(d, JOINT, JointFit(2), windows, STATIC, SIGMA0, None)
    x0, _, hi, _ = rec.calls[0]
    crit = 2.0 * math.sqrt(SIGMA0 * 0.01)
    assert x0 == pytest.approx([SIGMA0, 0.1 * crit, 0.01], rel=1e-15)
    assert hi[1] == pytest.approx(10.0 * crit, rel=1e-15)


def test_a_previous_solution_of_other_parameters_is_not_the_start():
    # a solution (σ0, σ1) of a pass with J given does not start a pass that fits J too
    d, windows, _ = simulated_ramps()
    fit = JointFit(2)
    fit.inertia = J
    fit.presliding_x = (SIGMA0, P.sigma1)
    got = fit_dynamic(d, JOINT, fit, windows, STATIC, 0.8 * SIGMA0, None)
    assert got is not None and got[0] == pytest.approx(SIGMA0, rel=1e-4)
    assert fit.presliding_x is not None and len(fit.presliding_x) == 3
