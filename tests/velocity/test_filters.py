"""The numpy filters of the analyses give scipy.signal's numbers (scipy is the reference)."""

import numpy as np
import pytest
from scipy import ndimage, signal

from vsctl.errors import AnalysisError
from vsctl.velocity import filters as F
from vsctl.velocity.rig import butterworth


def _signals() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    t = np.arange(4000) / 1000.0
    return {
        "noise": rng.normal(size=(4000, 2)),
        "sine and random walk": np.column_stack([np.sin(7 * t) + 0.3,
                                                 np.cumsum(rng.normal(size=4000))]),
        "switching ±1 (a sign series)": np.sign(np.sin(31 * t))[:, None] * [1.0, -1.0],
        "quantised ramp, one column": np.round(2e3 * t**2) / 8192.0,
    }


SIGNALS = _signals()


@pytest.mark.parametrize("name", SIGNALS)
@pytest.mark.parametrize(("order", "cutoff"), [(1, 5.0), (2, 7.5), (3, 40.0), (4, 120.0)])
def test_filtfilt_equals_scipys_to_the_last_bit(name, order, cutoff):
    x = SIGNALS[name]
    b, a = butterworth(order, cutoff, 1000.0)
    np.testing.assert_array_equal(F.filtfilt(b, a, x), signal.filtfilt(b, a, x, axis=0))


@pytest.mark.parametrize("padlen", [0, 5, 40])
def test_filtfilt_with_another_padding_length_equals_scipys(padlen):
    x = SIGNALS["sine and random walk"]
    b, a = butterworth(2, 20.0, 1000.0)
    np.testing.assert_array_equal(F.filtfilt(b, a, x, padlen=padlen),
                                  signal.filtfilt(b, a, x, axis=0, padlen=padlen))


def test_the_steady_state_is_scipys_and_a_step_passes_unchanged():
    b, a = butterworth(3, 30.0, 1000.0)
    np.testing.assert_allclose(F.lfilter_zi(b, a), signal.lfilter_zi(b, a), rtol=1e-14)
    step = np.ones(500)
    np.testing.assert_allclose(F.filtfilt(b, a, step), step, rtol=1e-12)


def test_a_signal_shorter_than_the_padding_is_an_analysis_error():
    b, a = butterworth(2, 50.0, 1000.0)
    with pytest.raises(AnalysisError, match="more than 9 needed"):
        F.filtfilt(b, a, np.zeros(9))


@pytest.mark.parametrize("name", SIGNALS)
@pytest.mark.parametrize(("window", "polyorder", "deriv"),
                         [(21, 3, 0), (67, 3, 0), (5, 2, 0), (61, 3, 1), (7, 4, 2), (9, 3, 4)])
def test_savgol_equals_scipys_to_the_last_bit_edges_included(name, window, polyorder, deriv):
    x = SIGNALS[name]
    got = F.savgol_filter(x, window, polyorder, deriv, delta=1e-3)
    want = signal.savgol_filter(x, window, polyorder, deriv=deriv, delta=1e-3, axis=0,
                                mode="interp")
    np.testing.assert_array_equal(got, want)


def test_savgol_smooths_a_cubic_exactly():
    t = np.linspace(-1.0, 1.0, 301)
    y = 2 * t**3 - t + 0.5
    np.testing.assert_allclose(F.savgol_filter(y, 31, 3), y, atol=1e-12)
    np.testing.assert_allclose(F.savgol_filter(y, 31, 3, deriv=1, delta=t[1] - t[0]),
                               6 * t**2 - 1, atol=1e-9)


def test_a_general_convolution_sums_as_scipy_ndimage():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(700, 2))
    for w in (rng.normal(size=9), np.array([1.0, 2.0, 3.0]), np.array([-1.0, 0.0, 1.0])):
        np.testing.assert_array_equal(F.convolve_centred(x, w),
                                      ndimage.convolve1d(x, w, axis=0, mode="constant"))


def test_a_window_longer_than_the_signal_is_an_analysis_error():
    with pytest.raises(AnalysisError, match="window of 21 samples"):
        F.savgol_filter(np.zeros(20), 21, 3)
