"""The paper's scenario on the simulated reference rig with the shipped defaults."""

from vsctl.analysis.tracking import reversal_errors, tracking_summary
from vsctl.logio import read_log


def test_converges_to_the_pixel_floor_without_saturation(paper_log):
    s = tracking_summary(read_log(paper_log))
    assert s.rms_last10_px <= 1.5
    assert s.saturated_ticks == 0
    assert s.max_abs_tau[0] < 0.5 * s.tau_max[0] and s.max_abs_tau[1] < 0.5 * s.tau_max[1]


def test_friction_compensation_is_better_at_velocity_reversals(paper_log, paper_log_sosm):
    with_f = reversal_errors(read_log(paper_log))
    without = reversal_errors(read_log(paper_log_sosm))
    assert with_f.count >= 5
    assert with_f.mean_peak_px < without.mean_peak_px


def test_friction_compensation_lowers_the_worst_error_of_the_last_10_s(paper_log,
                                                                       paper_log_sosm):
    # benchmarks/controller_truth.py: 1.44 vs 2.46 px at the shipped ξf = 100, Γf = 0.05
    with_f = tracking_summary(read_log(paper_log))
    without = tracking_summary(read_log(paper_log_sosm))
    assert with_f.max_last10_px < 0.8 * without.max_last10_px
    assert with_f.rms_last10_px < without.rms_last10_px
