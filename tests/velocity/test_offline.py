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
