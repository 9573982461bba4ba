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


@kernel
def dac_code_value(lsb_v: float, code_min: int, code_max: int, volts_per_nm: float,
                   tau: float) -> int:
    """DAC code written for a torque (N·m) of a joint with ``volts_per_nm``, rounded to the
    nearest code and clipped to [``code_min``, ``code_max``]."""
    code = round(tau * volts_per_nm / lsb_v)
    return max(code_min, min(code_max, code))


@kernel
def dac_torque_value(lsb_v: float, volts_per_nm: float, code: int) -> float:
    """Torque the servopack is asked for by a DAC code, N·m."""
    return code * lsb_v / volts_per_nm
