"""The plant's constants vector as its docstring lays it out (docs/testing.md, "Mutation
testing": a flag of 2.0 for the vertical plane survived the plant's own tests, which read it
only as ``!= 0``)."""

from __future__ import annotations

import numpy as np
import pytest

from vsctl.models.arm import ArmParams
from vsctl.models.lugre import LugreParams
from vsctl.sim.plant import PLANT_VECTOR, Plant, plant_vector

# every entry different, so a swapped slot shows
ARM = ArmParams(m1=2.1, m2=1.3, l1=0.41, l2=0.37, lc1=0.19, lc2=0.16, i1=0.071, i2=0.023,
                vertical=True, gravity=9.79)
J1 = LugreParams(2750.0, 45.2, 1.819, 6.975, 8.558, 0.0611)
J2 = LugreParams(260.0, 0.6, 0.0176, 0.28, 0.33, 0.01)


@pytest.mark.parametrize("vertical", [True, False])
def test_the_plant_vector_holds_the_named_constants_in_order(vertical: bool) -> None:
    arm = ARM._replace(vertical=vertical)
    v = plant_vector(Plant(arm, (J1, J2)))
    names = PLANT_VECTOR.split()
    assert v.shape == (len(names),) == (19,)
    m1, m2, l1, lc1, lc2, i1, i2 = 2.1, 1.3, 0.41, 0.19, 0.16, 0.071, 0.023
    expected = {
        "th1": i1 + i2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2),  # paper-notes, eq. 1
        "th2": m2 * l1 * lc2,
        "th3": i2 + m2 * lc2**2,
        "vertical": 1.0 if vertical else 0.0,  # a flag, exactly 1.0 or 0.0
        "gravity": 9.79,
        "th4": m1 * lc1 + m2 * l1,
        "th5": m2 * lc2,
        **{f"{k}_1": x for k, x in zip(LugreParams._fields, J1, strict=True)},
        **{f"{k}_2": x for k, x in zip(LugreParams._fields, J2, strict=True)},
    }
    assert dict(zip(names, v.tolist(), strict=True)) == pytest.approx(expected, rel=1e-15)
    assert v[names.index("vertical")] == expected["vertical"]
    assert v.dtype == np.float64 and not v.flags.writeable
