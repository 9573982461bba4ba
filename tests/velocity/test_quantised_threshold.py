"""The quantiser's measurement model at its threshold: one count is a boundary, two a cell.

:func:`vsctl.velocity.offline.quantised_measurements` reads a change by exactly one count as a
crossed boundary and a change by two or more as a cell centre; its other test uses jumps of 1
and 3 only, so the rule's edge (±2) and downward jumps of two were never run. Here it is
compared, on count sequences made of dwells and jumps of −3…+3 (±2 among them), with the rule
written out again tick by tick.
"""

from __future__ import annotations

import numpy as np
import pytest

from vsctl.velocity import offline

FS = 1000.0
D = 0.01  # the quantum, rad


def reference(c: np.ndarray, d: float, fs: float, dwell: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    cell = d * d / 12
    z, h, r = np.empty(len(c)), np.zeros(len(c)), np.empty(len(c))
    last_change = 0
    for k in range(len(c)):
        step = int(c[k] - c[k - 1]) if k else 0
        gap = 1
        if step:
            gap, last_change = k - last_change, k
        if k and abs(step) == 1:  # the boundary between the two cells, half a tick back
            z[k], h[k], r[k] = max(c[k], c[k - 1]) * d, -0.5 / fs, (d / gap) ** 2 / 12
        else:
            z[k] = (c[k] + 0.5) * d
            r[k] = cell if k == 0 or abs(step) >= 2 else dwell * cell
    return z, h, r


def test_a_jump_of_exactly_two_counts_is_a_cell_either_way():
    z, h, r = offline.quantised_measurements(np.array([4, 4, 6, 6, 4, 3]), D, FS)
    cell = D * D / 12
    assert z[2] == pytest.approx(6.5 * D) and h[2] == 0 and r[2] == pytest.approx(cell)
    assert z[4] == pytest.approx(4.5 * D) and h[4] == 0 and r[4] == pytest.approx(cell)
    # 4 → 3 right after the −2 jump: the boundary 4Δ, one tick since the last change
    assert z[5] == pytest.approx(4 * D) and h[5] == -0.5 / FS
    assert r[5] == pytest.approx(D**2 / 12)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("dwell", [offline.DWELL_VARIANCE_FACTOR, 2.5])
def test_the_measurements_follow_the_rule_written_out_tick_by_tick(seed: int, dwell: float):
    rng = np.random.default_rng(seed)
    steps = rng.choice([-3, -2, -1, 0, 0, 0, 0, 1, 2, 3], size=400)
    counts = 1000 + np.cumsum(steps)
    assert {-2, 2} <= set(np.diff(counts).tolist())
    got = offline.quantised_measurements(counts, D, FS, dwell)
    for name, a, b in zip("zhr", got, reference(counts, D, FS, dwell), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0, err_msg=name)
