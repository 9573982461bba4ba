"""The DAC of the rig (Sensoray 626 analog out) on its own: LSB, code range, rounding, joints.

Until now the LSB formula was pinned only through the reference trials' exact codes. Here each
value is computed from the converter's definition — a bipolar ±full-scale output of ``bits``
bits spans 2·full scale in 2^bits codes, two's complement — not through vsctl's helpers, on
unequal volts per N·m for the two joints and more than one resolution.
"""

from __future__ import annotations

from fractions import Fraction

import pytest

from vsctl.config import load_config
from vsctl.config.params import dac_params_from_config
from vsctl.models.sensors import DacParams, dac_code_value, dac_torque_value


def dac_code(dac: DacParams, joint: int, tau: float) -> int:
    return int(dac_code_value(dac.lsb_v, dac.code_min, dac.code_max, dac.volts_per_nm[joint],
                              tau))


def dac_torque(dac: DacParams, joint: int, code: int) -> float:
    return float(dac_torque_value(dac.lsb_v, dac.volts_per_nm[joint], code))


@pytest.mark.parametrize(("bits", "full_scale"), [(14, 10.0), (12, 5.0), (16, 10.0)])
def test_the_lsb_and_the_code_range_are_the_converters(bits: int, full_scale: float) -> None:
    dac = dac_params_from_config(load_config(overrides=[f"dac.bits={bits}",
                                                        f"dac.full_scale_v={full_scale}"]))
    assert Fraction(dac.lsb_v) == Fraction(2 * full_scale) / 2**bits  # exact: a power of 2
    assert dac.code_min == -(2 ** (bits - 1)) and dac.code_max == 2 ** (bits - 1) - 1
    # the reference rig: 20 V over 16384 codes is 1.220703125 mV
    if (bits, full_scale) == (14, 10.0):
        assert dac.lsb_v == 0.001220703125


def test_each_joint_gets_its_own_volts_per_newton_metre() -> None:
    config = load_config(overrides=["dac.volts_per_nm=[1.2552,2.3622]"])
    dac = dac_params_from_config(config)
    lsb = 20.0 / 2**14
    for joint, vpn in enumerate((1.2552, 2.3622)):
        for tau in (0.3, -0.3, 1.0, -2.5):
            assert dac_code(dac, joint, tau) == round(tau * vpn / lsb)
            assert dac_torque(dac, joint, dac_code(dac, joint, tau)) == pytest.approx(
                round(tau * vpn / lsb) * lsb / vpn, rel=1e-15)
    assert dac_code(dac, 0, 1.0) == 1028 and dac_code(dac, 1, 1.0) == 1935


def test_codes_round_to_nearest_and_clip_at_both_ends() -> None:
    dac = dac_params_from_config(load_config())
    vpn = dac.volts_per_nm[0]
    lsb = 20.0 / 2**14
    step = lsb / vpn  # N·m a code
    assert dac_code(dac, 0, 2.4 * step) == 2 and dac_code(dac, 0, 2.6 * step) == 3
    assert dac_code(dac, 0, -2.4 * step) == -2 and dac_code(dac, 0, -2.6 * step) == -3
    assert dac_code(dac, 0, 1e6) == 8191 and dac_code(dac, 0, -1e6) == -8192
    assert dac_code(dac, 1, 1e6) == 8191 and dac_code(dac, 1, -1e6) == -8192
