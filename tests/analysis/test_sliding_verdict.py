"""The verdict of vsctl.analysis.sliding on synthetic trials whose ε4 is known exactly.

The arm is held still (q̇ = 0, so ẋs = 0 and x̂s is the true image position); the logged ẋr is
then what the controller would compute, ẋr = ẋr⁰ − γs2∫sign(Ssδ), and ε4 = −d/dt ẋr⁰ + γs2 sign.
"""

import dataclasses
import math

import numpy as np
import pytest

from vsctl.analysis.sliding import CameraModel, TrialSignals, judge
from vsctl.models.arm import forward_kinematics_array
from vsctl.models.camera import project_array

FS = 1000.0
CAM = CameraModel(800.0, 0.1, (-117.8, 196.07))
L = (0.4, 0.3)


def synthetic(xr0: np.ndarray, sign: np.ndarray, gamma: float,
              demand: np.ndarray | None = None, left: bool = False) -> TrialSignals:
    n = len(xr0)
    t = np.arange(n) / FS
    q = np.tile([-0.2, 1.0], (n, 1))
    xs = project_array(CAM.alpha, CAM.theta, CAM.beta, forward_kinematics_array(*L, q))
    sd = 0.5 * sign  # px/s: inside the layer is decided by the noise estimate; only sign counts
    xr = xr0 - gamma * np.cumsum(np.sign(sd), axis=0) / FS
    return TrialSignals(t, q, sd, xr, xs, demand, (gamma, gamma), (5.0, 5.0), L, (7.16, 3.82),
                        FS, 30.0, left)


def chattering(n: int) -> np.ndarray:
    return np.tile(np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None], (1, 2))


def test_a_slow_disturbance_comes_out_as_itself_when_the_sign_chatters():
    n, amp, w = 6000, 10.0, 2 * math.pi * 1.0  # ε4 = A ω cos(ω t) = 62.8 px/s² peak, 1 Hz
    t = np.arange(n) / FS
    xr0 = np.column_stack([-amp * np.sin(w * t), 0.5 * amp * np.sin(w * t)])
    v, eps4 = judge(synthetic(xr0, chattering(n), 100.0), CAM)
    core = slice(1000, -1000)
    np.testing.assert_allclose(eps4[core, 0], amp * w * np.cos(w * t[core]), atol=1.0)
    np.testing.assert_allclose(eps4[core, 1], -0.5 * amp * w * np.cos(w * t[core]), atol=1.0)
    assert v.eps4_sup[0] == pytest.approx(amp * w, rel=0.02)
    assert v.holds and v.margin[0] == pytest.approx(100.0 - amp * w, abs=2.0)


def test_a_sign_stuck_at_plus_one_adds_gamma_s2_to_eps4():
    n = 4000
    sign = np.ones((n, 2))
    v, eps4 = judge(synthetic(np.zeros((n, 2)), sign, 50.0), CAM)
    np.testing.assert_allclose(eps4[800:-800], 50.0, atol=0.5)
    assert not v.holds  # ε4 = γs2 exactly: not dominated


def test_the_verdict_takes_the_sup_after_reaching_not_the_99th_percentile():
    n, g = 30000, 150.0
    t = np.arange(n) / FS
    burst = np.exp(-(((t - 15.0) / 0.08) ** 2))  # one burst of ε4 ≈ 200 px/s² for < 1 % of it
    xr0 = np.column_stack([-20.0 * burst, np.zeros(n)])
    v, _ = judge(synthetic(xr0, chattering(n), g), CAM)
    assert v.eps4_p99[0] < g < v.eps4_sup[0]
    assert not v.holds and any("ε4,u" in r for r in v.reasons)


def test_saturation_or_a_joint_limit_means_it_does_not_hold():
    n = 3000
    quiet = np.zeros((n, 2))
    demand = np.zeros((n, 2))
    demand[1500, 1] = 4.0  # beyond joint 2's 3.82 N·m
    assert judge(synthetic(quiet, chattering(n), 100.0), CAM)[0].holds
    sat = judge(synthetic(quiet, chattering(n), 100.0, demand), CAM)[0]
    assert not sat.holds and sat.saturated_fraction == pytest.approx(1 / n)
    assert not judge(synthetic(quiet, chattering(n), 100.0, left=True), CAM)[0].holds


def test_a_static_check_compares_the_same_eps4_with_another_gamma():
    n = 4000
    t = np.arange(n) / FS
    xr0 = np.column_stack([-10 * np.sin(2 * math.pi * t), np.zeros(n)])
    sig = synthetic(xr0, chattering(n), 100.0)
    own, eps_own = judge(sig, CAM)
    other, eps_other = judge(sig, CAM, (30.0, 30.0))
    np.testing.assert_array_equal(eps_own, eps_other)
    assert own.holds and not other.holds and other.static_check and not own.static_check


def test_a_camera_at_the_control_rate_gets_a_verdict():
    """Two camera periods are then 2 ticks: the noise estimate's cubic still gets 5."""
    n, amp, w = 6000, 10.0, 2 * math.pi * 1.0
    t = np.arange(n) / FS
    xr0 = np.column_stack([-amp * np.sin(w * t), 0.5 * amp * np.sin(w * t)])
    v, _ = judge(dataclasses.replace(synthetic(xr0, chattering(n), 100.0), camera_hz=FS), CAM)
    assert v.holds and v.eps4_sup[0] == pytest.approx(amp * w, rel=0.05)
