"""σ0 from the pre-sliding ramps (vsctl.analysis.friction.presliding): a joint the ramps do not
resolve is a bound, never an identified value off the truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vsctl.analysis.friction.logdata import joint_data, listed_ramps
from vsctl.analysis.friction.presliding import MAX_RELAXATION_SHARE, fit_sigma0, unresolved
from vsctl.analysis.friction.result import BOUND, IDENTIFIED, JointFit
from vsctl.calibration.draw import draw_plant
from vsctl.calibration.lab_logs import write_lab_log
from vsctl.config.load import config_from_table, config_to_table, load_config, merge
from vsctl.config.params import arm_params_from_config
from vsctl.logio.reader import read_log
from vsctl.models.arm import inertia_matrix

DEMO_SEED = 28  # `vsctl demo`'s default plant


@pytest.fixture(scope="module")
def demo_plant_ramps(tmp_path_factory: pytest.TempPathFactory
                     ) -> tuple[Path, dict[str, list[float]], np.ndarray]:
    """The demo's default drawn plant's pre-sliding ramps, designed from and logged with the
    nominal configuration (as the demo records them); its true friction and inertia matrix at
    the ramps' pose."""
    firmware = load_config()
    drawn = draw_plant(np.random.default_rng(DEMO_SEED))
    plant = config_from_table(merge(config_to_table(firmware), drawn))
    out = write_lab_log(plant, firmware, "presliding",
                        tmp_path_factory.mktemp("ramps") / "presliding.mcap")
    pose = firmware.experiments.friction_sweep.pose
    h = np.asarray(inertia_matrix(arm_params_from_config(plant.robot), (pose[0], pose[1])))
    return out, drawn["friction"], h


def sigma0_of(demo_plant_ramps: tuple[Path, dict[str, list[float]], np.ndarray], joint: int
              ) -> tuple[JointFit, float]:
    """fit_sigma0 on the ramps of ``joint`` (0-based) given the true static map and inertia:
    whatever goes wrong is the pre-sliding fit's own; and the true σ0."""
    path, friction, h = demo_plant_ramps
    log = read_log(path)
    fit = JointFit(joint + 1)
    ramps = listed_ramps(log, joint)
    assert ramps
    static = tuple(float(friction[k][joint]) for k in ("fc", "fs", "vs", "sigma2"))
    fit_sigma0(joint_data(log), joint, fit, ramps, static,  # type: ignore[arg-type]
               float(h[joint, joint]))
    return fit, float(friction["sigma0"][joint])


def test_a_joint_shaken_under_its_ramps_gives_a_bound_that_holds(demo_plant_ramps):
    # joint 2's bristles deflect 2.7 counts at Fs (σ0 173), but the ramps move it 9: the
    # other joint's holding PID, chattering on count pulses, shakes it through the coupling
    # and it creeps; the fit followed the creep with a heavily damped soft spring (σ0 33 ± 13,
    # "identified", 10σ off the truth)
    fit, true_s0 = sigma0_of(demo_plant_ramps, 1)
    est = fit.params["sigma0"]
    assert est.status == BOUND and est.side == "lower"
    assert est.value is not None and est.value <= true_s0
    assert any("as a creep, not a bristle spring" in w for w in fit.warnings)


def test_a_joint_the_ramps_resolve_is_still_identified_within_its_errors(demo_plant_ramps):
    fit, true_s0 = sigma0_of(demo_plant_ramps, 0)
    est = fit.params["sigma0"]
    assert est.status == IDENTIFIED and est.value is not None and est.stderr is not None
    assert abs(est.value - true_s0) <= 3 * est.stderr


def test_a_creeping_or_edge_solution_does_not_resolve_sigma0():
    lo, hi = [10.0, 0.0], [250.0, 50.0]
    rise = 1.0
    slow = MAX_RELAXATION_SHARE * rise * 100.0  # σ1 + σ2 that relax σ0 = 100 in the limit
    assert unresolved(np.array([100.0, 0.9 * slow]), lo, hi, 0.0, rise) == ""
    assert "creep" in unresolved(np.array([100.0, slow]), lo, hi, 0.0, rise)
    # σ2 counts in the damping; a shorter rise makes the same damping a creep
    assert "creep" in unresolved(np.array([100.0, 0.0]), lo, hi, slow, rise)
    assert "creep" in unresolved(np.array([100.0, 0.5 * slow]), lo, hi, 0.0, 0.5 * rise)
    assert "lower end" in unresolved(np.array([10.0, 0.0]), lo, hi, 0.0, rise)
    assert "upper end" in unresolved(np.array([250.0, 0.0]), lo, hi, 0.0, rise)
    assert unresolved(np.array([10.5, 0.0]), lo, hi, 0.0, rise) == ""
