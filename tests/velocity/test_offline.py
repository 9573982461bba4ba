import os
import subprocess
import sys

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from vsctl.velocity import offline


def filterpy_kalman_rts(q: np.ndarray, fs: float, params: offline.KalmanParams) -> np.ndarray:
    """The reference: filterpy's KalmanFilter + rts_smoother on the same model."""
    dt = 1.0 / fs
    qc = params.accel_psd
    r = params.quantum_rad**2 / 12.0
    out = np.empty_like(q)
    for j in range(2):
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.F = np.array([[1.0, dt], [0.0, 1.0]])
        kf.H = np.array([[1.0, 0.0]])
        kf.Q = qc * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        kf.R = np.array([[r]])
        kf.x = np.array([[q[0, j]], [0.0]])
        kf.P = np.diag([r, 1.0])
        means, covs, _, _ = kf.batch_filter(q[:, j].reshape(-1, 1, 1))
        smoothed, _, _, _ = kf.rts_smoother(means, covs)
        out[:, j] = smoothed[:, 1, 0]
    return out


def _encoder_angles(n: int, cpr: int, seed: int) -> np.ndarray:
    t = np.arange(n) / 1000.0
    rng = np.random.default_rng(seed)
    true = np.column_stack([0.3 * np.sin(2 * np.pi * 0.2 * t), 1.0 + 0.2 * np.sin(0.9 * t)])
    true += np.cumsum(rng.normal(0.0, 1e-5, (n, 2)), axis=0)
    step = 2 * np.pi / cpr
    return np.floor(true / step) * step


@pytest.mark.parametrize(("cpr", "accel_psd"), [(8192, 0.02), (2048, 0.02), (8192, 5.0),
                                                (65536, 1e-4)])
def test_the_compiled_smoother_is_filterpys(cpr, accel_psd):
    q = _encoder_angles(3000, cpr, cpr)
    params = offline.KalmanParams(accel_psd=accel_psd, quantum_rad=2 * np.pi / cpr)
    ours = offline.kalman_rts(q, 1000.0, params)
    ref = filterpy_kalman_rts(q, 1000.0, params)
    assert np.max(np.abs(ours - ref)) < 1e-11  # rad/s, on speeds of ~0.4 rad/s


def test_the_smoother_sees_a_ramp_exactly():
    """Noise-free constant velocity: filtered and smoothed velocity converge to it."""
    t = np.arange(2000) / 1000.0
    q = np.column_stack([0.25 * t, -0.1 * t])
    v = offline.kalman_rts(q, 1000.0, offline.KalmanParams(quantum_rad=1e-6))
    assert np.allclose(v[200:], [0.25, -0.1], atol=1e-6)


KERNEL_RUN = """
import os
import subprocess
import sys

import numpy as np
from vsctl.velocity import offline
rng = np.random.default_rng(4)
counts = np.cumsum(rng.integers(-1, 2, (600, 2)), axis=0)
v = offline.kalman_quantised(counts, 2 * np.pi / 4096, 1000.0, (0.05, 2.0))
z, h, r = offline.quantised_measurements(counts[:, 0], 2 * np.pi / 4096, 1000.0)
nll = offline.negative_log_likelihood(z, h, r, 1000.0, 0.05)
print(*[float(x).hex() for x in (*v[::37].ravel(), nll)])
"""


def test_the_kalman_kernels_give_the_same_bits_with_the_jit_disabled():
    def run(env: dict[str, str]) -> str:
        return subprocess.run([sys.executable, "-c", KERNEL_RUN], env={**os.environ, **env},
                              capture_output=True, text=True, check=True).stdout

    assert run({}) == run({"NUMBA_DISABLE_JIT": "1"})


@pytest.mark.parametrize("order, cutoff", [(2, 20.0), (2, 5.0), (4, 60.0), (1, 150.0)])
def test_zero_phase_is_scipys_butter_and_filtfilt_to_the_last_bit(order, cutoff):
    """zero_phase without scipy.signal gives what scipy's design and filtfilt give, on
    quantised encoder angles (a slow sweep and a chattering stop) at the control rate."""
    from scipy import signal

    rng = np.random.default_rng(3)
    t = np.arange(6000) / 1000.0
    angle = np.column_stack([0.3 * np.sin(0.7 * t), 0.02 * t + 1e-4 * rng.normal(size=len(t))])
    q = np.floor(angle / (2 * np.pi / 8192)) * (2 * np.pi / 8192)
    b, a = signal.butter(order, cutoff, fs=1000.0)
    pad = 3 * max(len(a), len(b))
    want = signal.filtfilt(b, a, np.gradient(q, 1e-3, axis=0), axis=0, padtype="odd",
                           padlen=pad)
    got = offline.zero_phase(q, 1000.0, offline.ZeroPhaseParams(order, cutoff))
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("window_s, polyorder", [(0.061, 3), (0.005, 2), (0.121, 4)])
def test_savgol_is_scipys_savgol_filter_to_the_last_bit(window_s, polyorder):
    """The Savitzky–Golay estimator without scipy.signal gives scipy's savgol_filter
    (interpolated edges) on quantised encoder angles at the control rate."""
    from scipy import signal

    rng = np.random.default_rng(4)
    t = np.arange(6000) / 1000.0
    angle = np.column_stack([0.3 * np.sin(0.7 * t), 0.02 * t + 1e-4 * rng.normal(size=len(t))])
    q = np.floor(angle / (2 * np.pi / 8192)) * (2 * np.pi / 8192)
    window = round(window_s * 1000.0) | 1
    want = signal.savgol_filter(q, window, polyorder, deriv=1, delta=1e-3, axis=0,
                                mode="interp")
    got = offline.savgol(q, 1000.0, offline.SavgolParams(window_s, polyorder))
    np.testing.assert_array_equal(got, want)
