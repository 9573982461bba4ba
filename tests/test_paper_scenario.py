"""The paper's scenario on the simulated reference rig with the shipped defaults."""

from vsctl.analysis.tracking import reversal_rms, tracking_summary, velocity_reversals
from vsctl.logio import read_log


def test_converges_to_the_pixel_floor_without_saturation(paper_log):
    s = tracking_summary(read_log(paper_log))
    assert s.rms_last10_px <= 1.5
    assert s.saturated_ticks == 0
    assert s.max_abs_tau[0] < 0.5 * s.tau_max[0] and s.max_abs_tau[1] < 0.5 * s.tau_max[1]


def test_friction_compensation_is_better_at_velocity_reversals(paper_log, paper_log_sosm):
    with_f = read_log(paper_log)
    without = read_log(paper_log_sosm)
    assert len(velocity_reversals(with_f)) >= 5
    assert reversal_rms(with_f) < reversal_rms(without)
