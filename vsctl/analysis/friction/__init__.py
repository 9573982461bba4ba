"""LuGre friction identification from logs (paper eq. 35), with honest labels (docs/friction.md):
:func:`identify` fits each joint — the static map from the sweep's plateaus, σ0 from the
pre-sliding ramps, σ1 from the bristle sines — and says of every parameter whether it is
identified, a bound, assumed or not determined (:mod:`.result`); :func:`friction_fragment`
writes the ``[friction]`` fragment.
"""

from vsctl.analysis.friction.identify import configured_inertia, identify
from vsctl.analysis.friction.joint_sim import simulate_joint
from vsctl.analysis.friction.logdata import joint_data
from vsctl.analysis.friction.result import Estimate, FrictionResult, JointFit
from vsctl.analysis.friction.toml_fragment import friction_fragment

__all__ = [
    "Estimate",
    "FrictionResult",
    "JointFit",
    "configured_inertia",
    "friction_fragment",
    "identify",
    "joint_data",
    "simulate_joint",
]
