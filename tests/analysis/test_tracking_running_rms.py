"""The running RMS behind "within 2 px" (:mod:`vsctl.analysis.tracking`): each window holds only
real samples — one cut short by a trial's ends averages the samples it holds, not zeros that are
not data — against a plain loop on a short made-up series, ends included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsctl.analysis.tracking import PixelErrors, _convergence, running_rms

SERIES = np.array([3.0, 0.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, 5.0])


def by_loop(x: list[float], win: int) -> list[float]:
    """The RMS over samples i − win//2 … i + (win − 1)//2 of those that exist."""
    out = []
    for i in range(len(x)):
        held = [x[k] for k in range(i - win // 2, i + (win - 1) // 2 + 1) if 0 <= k < len(x)]
        out.append(math.sqrt(sum(v * v for v in held) / len(held)))
    return out


@pytest.mark.parametrize("win", [1, 2, 3, 4, 5, 9, 10])
def test_the_running_rms_is_the_loop_s_over_the_samples_each_window_holds(win):
    np.testing.assert_allclose(running_rms(SERIES, win), by_loop(SERIES.tolist(), win),
                               rtol=1e-12)


def test_a_window_cut_short_at_the_ends_averages_only_its_samples():
    got = running_rms(np.array([3.0, 4.0, 0.0, 0.0, 12.0]), 3)
    # first: (3² + 4²)/2, not /3; last: (0² + 12²)/2
    np.testing.assert_allclose(got, [math.sqrt(12.5), math.sqrt(25 / 3), math.sqrt(16 / 3),
                                     math.sqrt(48), math.sqrt(72)], rtol=1e-12)


def test_an_error_above_2_px_at_the_trial_s_end_is_not_within_2_px():
    t = np.arange(60) / 30.0  # 2 s of frames at 30 Hz: a 15-frame window
    e = np.zeros((60, 2))
    e[-3:, 0] = 4.0  # the last three frames 4 px off: RMS 2.45 px over the 8 the end holds
    pe = PixelErrors(t, e, e, np.zeros_like(e))
    assert _convergence(pe, 0.0) == (None, True)  # zeros past the end made it 1.79 px
    e[-3:, 0] = 2.5  # 1.53 px over those 8: within 2 px from the first frame
    assert _convergence(PixelErrors(t, e, e, np.zeros_like(e)), 0.0) == (0.0, True)
