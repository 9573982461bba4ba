"""LuGre friction identification from logs (paper eq. 35), with honest labels.

- :mod:`.logdata` — a log's encoder and torque as arrays;
- :mod:`.plateaus` — the sweep's constant-velocity plateaus found, measured, used or rejected;
- :mod:`.static_fit` — Fc, Fs, vs, σ2 from the plateaus, and the lower bound of Fs;
- :mod:`.presliding` — σ0 from the pre-sliding ramps (output-error fit of
  :mod:`.joint_sim`), or its lower bound;
- :mod:`.uncertainty` — standard errors and one-sided margins;
- :mod:`.result` — the estimates and their statuses (identified, bound, assumed, not
  determined);
- :mod:`.identify` — all of it per joint; :mod:`.toml_fragment` — the ``[friction]`` fragment.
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
