"""Encoder, torque saturation and DAC of the rig (Sensoray 626, Yaskawa servopacks in torque mode).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from vsctl.jit import kernel


@kernel
def encoder_counts(q: float, cpr: int) -> int:
    """Quadrature counts after ×4 decoding of a true angle q (rad): floor(q / Δ), Δ = 2π/cpr."""
    return math.floor(q * cpr / (2.0 * math.pi))


@kernel
def counts_to_angle(counts: int, cpr: int) -> float:
    """The angle the rig computes from counts, rad. One definition, used everywhere."""
    return counts * (2.0 * math.pi / cpr)


@kernel
def saturate(tau: float, tau_max: float) -> float:
    """Clip a torque demand to ±tau_max, N·m."""
    return max(-tau_max, min(tau_max, tau))


class DacParams(NamedTuple):
    lsb_v: float  # volts per code
    code_min: int
    code_max: int
    volts_per_nm: tuple[float, float]


def dac_code(dac: DacParams, joint: int, tau: float) -> int:
    """DAC code written for a torque (N·m), rounded to the nearest code and clipped."""
    return int(dac_code_value(dac.lsb_v, dac.code_min, dac.code_max, dac.volts_per_nm[joint],
                              tau))


@kernel
def dac_code_value(lsb_v: float, code_min: int, code_max: int, volts_per_nm: float,
                   tau: float) -> int:
    """:func:`dac_code` on flat arguments (the compiled trial loop's form)."""
    code = round(tau * volts_per_nm / lsb_v)
    return max(code_min, min(code_max, code))


def dac_torque(dac: DacParams, joint: int, code: int) -> float:
    """Torque the servopack is asked for by a DAC code, N·m."""
    return float(dac_torque_value(dac.lsb_v, dac.volts_per_nm[joint], code))


@kernel
def dac_torque_value(lsb_v: float, volts_per_nm: float, code: int) -> float:
    """:func:`dac_torque` on flat arguments (the compiled trial loop's form)."""
    return code * lsb_v / volts_per_nm
