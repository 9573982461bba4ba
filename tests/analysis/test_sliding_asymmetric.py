"""The sliding verdict with a different γs2, α and disturbance on each image axis.

The synthetic trials of ``test_sliding_verdict`` give both axes the same γs2 and α, so an axis
mixed up in ε4's reconstruction or in the verdict passes them. Here the arm is held still
(ẋs = 0), the controller's image estimate x̂s wanders off the true image by a different slow
offset on each axis, and the logged ẋr is what the controller would compute from it:
ẋr = ẋr⁰ − α(x̂s − xs) − γs2∫sign(Ssδ), so that ε4 = −d/dt ẋr⁰ + γs2·sign exactly.
"""

import math

import numpy as np
import pytest

from vsctl.analysis.sliding import CameraModel, TrialSignals, judge
from vsctl.models.arm import forward_kinematics_array
from vsctl.models.camera import project_array

FS = 1000.0
CAM = CameraModel(800.0, 0.1, (-117.8, 196.07))
L = (0.4, 0.3)
ALPHA = (5.0, 6.5)
TAU_MAX = (7.16, 3.82)


def synthetic(xr0: np.ndarray, sign: np.ndarray, gamma: tuple[float, float],
              offset: np.ndarray | None = None) -> TrialSignals:
    n = len(xr0)
    t = np.arange(n) / FS
    q = np.tile([-0.2, 1.0], (n, 1))
    xs = project_array(CAM.alpha, CAM.theta, CAM.beta, forward_kinematics_array(*L, q))
    xs_hat = xs if offset is None else xs + offset
    sd = 0.5 * sign
    xr = (xr0 - np.asarray(ALPHA) * (xs_hat - xs)
          - np.asarray(gamma) * np.cumsum(np.sign(sd), axis=0) / FS)
    return TrialSignals(t, q, sd, xr, xs_hat, None, gamma, ALPHA, L, TAU_MAX, FS, 30.0, False)


def chattering(n: int) -> np.ndarray:
    return np.tile(np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None], (1, 2))


N, AMP, W = 6000, 10.0, 2 * math.pi
T = np.arange(N) / FS
# ε4 = (A ω cos ωt, −0.5 A ω cos ωt): sup 62.8 px/s² on u, 31.4 on v
XR0 = np.column_stack([-AMP * np.sin(W * T), 0.5 * AMP * np.sin(W * T)])
CORE = slice(1000, -1000)


def test_each_axis_is_judged_against_its_own_gamma_s2():
    v, eps4 = judge(synthetic(XR0, chattering(N), (100.0, 40.0)), CAM)
    np.testing.assert_allclose(eps4[CORE, 0], AMP * W * np.cos(W * T[CORE]), atol=1.0)
    np.testing.assert_allclose(eps4[CORE, 1], -0.5 * AMP * W * np.cos(W * T[CORE]), atol=1.0)
    assert v.eps4_sup[0] == pytest.approx(AMP * W, rel=0.02)
    assert v.eps4_sup[1] == pytest.approx(0.5 * AMP * W, rel=0.02)
    assert v.holds and v.reasons == ()
    assert v.margin[0] == pytest.approx(100.0 - AMP * W, abs=2.0)
    assert v.margin[1] == pytest.approx(40.0 - 0.5 * AMP * W, abs=1.0)
    # the paper's norm condition min γs2 > sup ‖ε4‖ does not hold: 40 < 62.8
    assert not v.holds_norm


def test_the_axis_whose_gamma_s2_is_too_low_is_the_one_named():
    sig = synthetic(XR0, chattering(N), (100.0, 40.0))
    v, _ = judge(sig, CAM, (40.0, 100.0))  # γs2 swapped: u is no longer dominated
    assert not v.holds and len(v.reasons) == 1 and "ε4,u" in v.reasons[0]
    assert v.margin[0] < 0 < v.margin[1]
    assert v.gamma_s2 == (40.0, 100.0) and v.gamma_s2_trial == (100.0, 40.0)


def test_a_stuck_sign_adds_each_axis_own_gamma_s2_to_eps4():
    n = 4000
    v, eps4 = judge(synthetic(np.zeros((n, 2)), np.ones((n, 2)), (50.0, 20.0)), CAM)
    np.testing.assert_allclose(eps4[800:-800, 0], 50.0, atol=0.5)
    np.testing.assert_allclose(eps4[800:-800, 1], 20.0, atol=0.5)
    assert not v.holds


def test_the_image_estimates_offset_is_taken_out_with_each_axis_own_alpha():
    """x̂s − xs differs per axis; ε4 is the same as with x̂s = xs only if ẋr⁰ is rebuilt with
    α_u on u and α_v on v (swapped, d/dt of (α_v − α_u)(x̂s − xs) ≈ 9 px/s² would remain)."""
    offset = np.column_stack([2.0 * np.sin(3.0 * T), -1.5 * np.sin(2.0 * T + 0.3)])
    _, plain = judge(synthetic(XR0, chattering(N), (100.0, 40.0)), CAM)
    _, shifted = judge(synthetic(XR0, chattering(N), (100.0, 40.0), offset), CAM)
    np.testing.assert_allclose(shifted[CORE], plain[CORE], atol=1e-6)
