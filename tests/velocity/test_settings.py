"""Offline estimator settings chosen from the log: quantum, q_c by maximum likelihood, matched
cutoff and window; the quantised measurements and their smoother against filterpy."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from vsctl.velocity import offline
from vsctl.velocity import settings as vs

FS = 1000.0


def white_acceleration_counts(accel_psd: float, n: int, cpr: int, seed: int
                              ) -> tuple[np.ndarray, np.ndarray]:
    """Counts (floor quantiser) and true velocity of two joints driven by white acceleration of
    density ``accel_psd``: the Kalman model itself, sampled exactly (Q of offline.process_noise)."""
    dt = 1.0 / FS
    q00, q01, q11 = offline.process_noise(accel_psd, dt)
    chol = np.linalg.cholesky(np.array([[q00, q01], [q01, q11]]))
    w = np.random.default_rng(seed).standard_normal((n, 2, 2)) @ chol.T  # (tick, joint, state)
    x = np.array([[0.0, 0.3], [1.0, -0.2]])
    angle = np.empty((n, 2))
    velocity = np.empty((n, 2))
    for k in range(n):
        x = np.stack([x[:, 0] + dt * x[:, 1], x[:, 1]], axis=1) + w[k]
        angle[k], velocity[k] = x[:, 0], x[:, 1]
    return np.floor(angle * cpr / (2 * np.pi)).astype(np.int64), velocity


@pytest.mark.parametrize("accel_psd", [1e-3, 1.0])
def test_maximum_likelihood_recovers_the_process_noise_within_a_factor_of_1_5(accel_psd):
    """Over three decades (a constant choice cannot pass both cases): measured within 25 %
    on 10 s at cpr 8192, for q_c from 1e-3 to 10 and cpr 8192 or 65536."""
    counts, _ = white_acceleration_counts(accel_psd, 10_000, 8192, seed=7)
    choice = vs.ml_accel_psd(counts, vs.encoder_quantum(counts, 8192), FS)
    assert all(accel_psd / 1.5 < q < accel_psd * 1.5 for q in choice.value), choice.value
    assert choice.how.startswith("maximum likelihood")
    assert "not determined" not in choice.how


def test_a_maximum_at_the_search_bound_is_called_not_determined():
    counts, _ = white_acceleration_counts(1.0, 3000, 8192, seed=3)
    choice = vs.ml_accel_psd(counts, vs.encoder_quantum(counts, 8192), FS,
                             grid=np.arange(-6.0, -4.0, 0.25))
    assert "search bound" in choice.how and "not determined" in choice.how


def test_the_chosen_smoother_is_closer_to_the_truth_than_far_off_settings():
    counts, truth = white_acceleration_counts(0.1, 5000, 8192, seed=11)
    quantum = vs.encoder_quantum(counts, 8192)
    chosen = vs.ml_accel_psd(counts, quantum, FS).value

    def error(q_c: tuple[float, float]) -> float:
        v = offline.kalman_quantised(counts, quantum.rad, FS, q_c)
        return float(np.sqrt(np.mean((v - truth)[500:-500] ** 2)))

    assert error(chosen) < error((1e-3, 1e-3)) and error(chosen) < error((10.0, 10.0))


def test_matched_cutoff_and_window_follow_the_signal():
    """A faster-varying velocity gets a higher zero-phase cutoff and a shorter window."""
    picks = []
    for accel_psd in (1e-3, 10.0):
        counts, _ = white_acceleration_counts(accel_psd, 3000, 8192, seed=5)
        quantum = vs.encoder_quantum(counts, 8192)
        q = counts * quantum.rad
        kal = offline.kalman_quantised(counts, quantum.rad, FS,
                                       vs.ml_accel_psd(counts, quantum, FS).value)
        picks.append((vs.matched_cutoff(q, FS, kal).value, vs.matched_window(q, FS, kal).value))
    (cut_slow, win_slow), (cut_fast, win_fast) = picks
    assert all(a < b for a, b in zip(cut_slow, cut_fast, strict=True))
    assert all(a > b for a, b in zip(win_slow, win_fast, strict=True))


def test_the_quantum_is_the_step_of_the_counts():
    counts = np.array([[0, 0], [4, 0], [8, -4], [4, -8]])
    q = vs.encoder_quantum(counts, 8192)
    assert q.steps == 4 and q.rad == pytest.approx(4 * 2 * np.pi / 8192)
    assert vs.encoder_quantum(counts // 4, 8192).steps == 1
    still = vs.encoder_quantum(np.zeros((10, 2), dtype=np.int64), 1024)
    assert still.rad == 2 * np.pi / 1024 and "never change" in still.how


def test_quantised_measurements_read_boundaries_cells_and_dwells():
    d = 0.01
    z, h, r = offline.quantised_measurements(np.array([5, 5, 6, 6, 6, 5, 8]), d, FS)
    cell = d * d / 12
    # first tick: cell centre; a dwell: cell centre, 4 cells' variance
    assert z[0] == pytest.approx(5.5 * d) and r[0] == pytest.approx(cell) and h[0] == 0
    assert z[1] == pytest.approx(5.5 * d) and r[1] == pytest.approx(4 * cell)
    # 5 → 6 at tick 2 (2 ticks after the start): boundary 6Δ half a tick earlier, (Δ/2)²/12
    assert z[2] == pytest.approx(6 * d) and h[2] == -0.5 / FS
    assert r[2] == pytest.approx((d / 2) ** 2 / 12)
    # 6 → 5 at tick 5, three ticks after the previous change: boundary 6Δ, (Δ/3)²/12
    assert z[5] == pytest.approx(6 * d) and r[5] == pytest.approx((d / 3) ** 2 / 12)
    # 5 → 8 jumps three counts: the cell of 8
    assert z[6] == pytest.approx(8.5 * d) and r[6] == pytest.approx(cell) and h[6] == 0


def test_the_quantised_smoother_is_filterpys():
    counts, _ = white_acceleration_counts(0.5, 2000, 4096, seed=2)
    quantum = 2 * np.pi / 4096
    z, h, r = offline.quantised_measurements(counts[:, 0], quantum, FS)
    ours = offline.smoothed_velocity(z, h, r, FS, 0.5)
    dt = 1 / FS
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = np.array([[1.0, dt], [0.0, 1.0]])
    kf.Q = 0.5 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    kf.x = np.array([[z[0]], [0.0]])
    kf.P = np.diag([r[0], 1.0])
    means, covs, _, _ = kf.batch_filter(z.reshape(-1, 1, 1),
                                        Rs=[np.array([[x]]) for x in r],
                                        Hs=[np.array([[1.0, x]]) for x in h])
    smoothed, _, _, _ = kf.rts_smoother(means, covs)
    assert np.max(np.abs(ours - smoothed[:, 1, 0])) < 1e-12  # rad/s (measured 1.7e-14), on ~1 rad/s
