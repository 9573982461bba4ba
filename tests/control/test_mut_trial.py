"""Edges of the trial controllers that ``test_trial.py`` did not stand on (docs/testing.md,
"Mutation testing": cosmic-ray's survivors in ``trial.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from vsctl.config import load_config
from vsctl.control import trial as tr
from vsctl.errors import ConfigError
from vsctl.samples import Event


@pytest.mark.parametrize(("name", "code", "what"), [("presliding", "ramp-start", "torque ramps"),
                                                    ("bristle", "bristle-start", "bristle sines")])
def test_a_joint_active_from_the_first_row_of_the_first_block_is_a_start(name, code,
                                                                          what) -> None:
    # a fresh controller has seen no joint active yet: joint 1 (index 0) running from the
    # first tick it is handed starts there, as joint 2 would
    for joint in (0, 1):
        c = tr.make_controller(load_config(), name, (-0.15, 0.9))
        assert c.events(np.array([3.0, 3.001]), np.array([joint, joint])) == [
            (0, Event(3.0, "info", code, f"joint {joint + 1} {what}", {"joint": joint + 1}))]


@pytest.mark.parametrize("name", ["", "abc", "bristl", "Bristle", "pd", "visual"])
def test_any_name_but_an_experiments_is_refused_whatever_it_sorts_next_to(name) -> None:
    # names sorting before, at a prefix of, and between the experiments' names
    with pytest.raises(ConfigError, match=rf"experiment {name!r}: expected one of "
                                          r"visual-servo, friction-sweep, presliding, "
                                          r"bristle, pd-hold"):
        tr.make_controller(load_config(), name, (-0.15, 0.9))


def test_the_three_things_the_loop_can_run_have_three_codes() -> None:
    # one code each for the visual servo, the joint PID and the open-loop torque rows
    codes = (tr.CONTROL_SOSM, tr.CONTROL_PID, tr.CONTROL_PRESLIDING)
    assert len(set(codes)) == 3
    runs = {tr.make_controller(load_config(), name, (-0.15, 0.9)).control
            for name in tr.EXPERIMENTS}
    assert runs == set(codes)
