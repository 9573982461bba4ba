import numpy as np
import pytest

from vsctl.analysis.velocity import Estimators, encoder_data, log_velocity
from vsctl.logio.reader import read_log


def test_an_estimate_is_computed_once_per_log_and_shared_read_only(short_log):
    log = read_log(short_log)
    v = log_velocity(log, "kalman")
    assert log_velocity(log, "kalman") is v
    assert np.array_equal(v, Estimators(encoder_data(log)).velocity("kalman"))
    with pytest.raises(ValueError, match="read-only"):
        v[0, 0] = 1.0
    other = read_log(short_log)  # another loaded copy computes its own
    assert log_velocity(other, "kalman") is not v
