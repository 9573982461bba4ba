"""The asymmetric reference trials: reproduced tick by tick, and what makes them worth pinning.

The three trials of ``test_reference_trials`` run configurations whose image-axis pairs are equal
(α, γs1, γs2, κs) and never bring joint 2 near its torque limit, so a joint or axis mixed up in
the loop, or one joint's torque limit applied to the other, reproduces them. The trials of
``reference_trials.ASYMMETRIC_TRIALS`` differ in every pair, saturate each joint, and together
run each branch of the controller; these tests check that they still do, and that the DAC codes
of every tick are the clipped demand's, computed here from the DAC's own definition.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import tests.control.test_reference_trials as base
from tests.control.reference_trials import ASYMMETRIC_TRIALS, DIRECTORY, Trial, config_of
from tests.logio.per_message import trial_samples
from vsctl.config import config_to_table
from vsctl.config.schema import CONTROLLER_KINDS
from vsctl.control.trial import make_controller
from vsctl.samples import ControllerStateSample
from vsctl.sim.log_blocks import trial_blocks

IDS = [t.name for t in ASYMMETRIC_TRIALS]
SERVO_TRIALS = [t for t in ASYMMETRIC_TRIALS if t.experiment == "visual-servo"]
FLOWS = ("calibrated", "jacobian", "frame-difference")


@pytest.mark.parametrize("trial", ASYMMETRIC_TRIALS, ids=IDS)
def test_the_simulator_reproduces_the_asymmetric_trial(trial: Trial) -> None:
    base.test_the_simulator_reproduces_the_reference_trial(trial)


def _lists(table: dict[str, Any], prefix: str = "") -> list[tuple[str, list[Any]]]:
    out: list[tuple[str, list[Any]]] = []
    for key, value in table.items():
        if isinstance(value, dict):
            out += _lists(value, f"{prefix}{key}.")
        elif isinstance(value, list):
            out.append((prefix + key, value))
    return out


@pytest.mark.parametrize("trial", ASYMMETRIC_TRIALS, ids=IDS)
def test_every_pair_of_the_trials_configuration_differs_between_its_entries(trial: Trial
                                                                            ) -> None:
    with np.load(DIRECTORY / f"{trial.name}.npz") as ref:
        config = config_of(str(ref["config_json"]))
    lists = _lists(config_to_table(config))
    assert len(lists) > 30  # every pair of the schema, not an empty walk
    for key, values in lists:
        assert len(values) >= 2, f"{key} = {values}: one value for all joints or parameters"
        assert len(set(values)) == len(values), f"{key} = {values}"


@pytest.mark.parametrize("trial", ASYMMETRIC_TRIALS, ids=IDS)
def test_each_joint_saturates_at_its_own_limit_and_every_dac_code_is_the_clipped_demand(
        trial: Trial) -> None:
    """code = round(clip(τ, ±τmax,j)·Vj/LSB), LSB = 2·full scale / 2^bits, on every tick."""
    with np.load(DIRECTORY / f"{trial.name}.npz") as ref:
        config = config_of(str(ref["config_json"]))
        demand, codes = ref["tau_demand"], ref["dac"]
    tau_max = np.array(config.robot.tau_max)
    assert tau_max[0] != tau_max[1]
    over = np.abs(demand) > tau_max
    assert over[:, 0].sum() > 20 and over[:, 1].sum() > 20, over.sum(axis=0)
    lsb = 2 * config.dac.full_scale_v / 2 ** config.dac.bits
    clipped = np.clip(demand, -tau_max, tau_max)
    expected = np.rint(clipped * np.array(config.dac.volts_per_nm) / lsb).astype(np.int64)
    np.testing.assert_array_equal(codes, expected)
    # the saturated ticks sit on the limit's own code, not the other joint's
    for j in range(2):
        limit_code = round(tau_max[j] * config.dac.volts_per_nm[j] / lsb)
        assert set(np.abs(codes[over[:, j], j]).tolist()) == {limit_code}


def test_the_servo_trials_run_each_branch_of_the_controller() -> None:
    """PD initialisation then the servo in each trial; both theorems; each flow estimator."""
    kinds, flows = set(), set()
    for trial in SERVO_TRIALS:
        with np.load(DIRECTORY / f"{trial.name}.npz") as ref:
            config = config_of(str(ref["config_json"]))
        ctrl = make_controller(config, trial.experiment)
        modes = [s.mode for s in trial_samples(trial_blocks(config, trial.duration_s, ctrl))
                 if isinstance(s, ControllerStateSample)]
        pd = round(config.trajectory.pd_init_s * config.rates.control_hz)
        assert modes[:pd] == ["pd-init"] * pd and set(modes[pd:]) == {"visual-servo"}
        kinds.add(config.controller.kind)
        flows.add(config.controller.visual_flow)
    assert kinds == set(CONTROLLER_KINDS)
    assert flows == set(FLOWS)
