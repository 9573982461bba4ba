"""The configuration rule that the circle lies inside the arm's reach: |centre| + r < l1 + l2.

Checked on both sides of the boundary, with a centre off both axes (so that each of its
coordinates counts), a centre with negative coordinates, and link lengths that differ (so that
each link counts).
"""

from __future__ import annotations

import math

import pytest

from vsctl.config import load_config
from vsctl.errors import ConfigError


def circle(center: tuple[float, float], radius: float, l: tuple[float, float] = (0.4, 0.3)
           ) -> list[str]:
    return [f"trajectory.center=[{center[0]},{center[1]}]", f"trajectory.radius={radius}",
            f"robot.l=[{l[0]},{l[1]}]", f"robot.lc=[{l[0] / 2},{l[1] / 2}]"]


@pytest.mark.parametrize("center", [(0.3, 0.4), (-0.3, 0.4), (0.4, -0.3), (-0.1, -0.5)])
def test_a_circle_just_inside_the_reach_is_accepted_and_just_outside_refused(
        center: tuple[float, float]) -> None:
    far = math.hypot(*center)
    inside = round(0.7 - far - 0.005, 6)
    assert load_config(overrides=circle(center, inside)).trajectory.radius == inside
    outside = round(0.7 - far + 0.005, 6)
    with pytest.raises(ConfigError, match=r"config key trajectory.radius: got .*, expected a "
                                          r"circle inside the arm's reach of 0.7 m"):
        load_config(overrides=circle(center, outside))


def test_touching_the_reach_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"trajectory\.radius"):
        load_config(overrides=circle((0.0, 0.5), 0.25, (0.5, 0.25)))


@pytest.mark.parametrize("l", [(0.5, 0.2), (0.2, 0.5)])
def test_the_reach_is_the_sum_of_both_links(l: tuple[float, float]) -> None:
    ok = load_config(overrides=[*circle((0.4, 0.2), 0.2, l), "sim.q0=[0.0,0.5]"])
    assert ok.robot.l == l
    with pytest.raises(ConfigError, match=r"reach of 0\.7 m"):
        load_config(overrides=[*circle((0.4, 0.2), 0.26, l), "sim.q0=[0.0,0.5]"])
