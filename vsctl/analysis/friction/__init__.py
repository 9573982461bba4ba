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
from vsctl.analysis.friction.logdata import JointData, joint_data
from vsctl.analysis.friction.plateaus import trapezoid
from vsctl.analysis.friction.presliding import fit_sigma0
from vsctl.analysis.friction.result import Estimate, FrictionResult, JointFit, PlateauResult
from vsctl.analysis.friction.static_fit import Transient
from vsctl.analysis.friction.toml_fragment import friction_fragment

__all__ = [
    "Estimate",
    "FrictionResult",
    "JointData",
    "JointFit",
    "PlateauResult",
    "Transient",
    "configured_inertia",
    "fit_sigma0",
    "friction_fragment",
    "identify",
    "joint_data",
    "simulate_joint",
    "trapezoid",
]
