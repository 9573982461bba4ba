"""The simulated rig reproduces the recorded reference trials tick by tick.

A re-implementation of the closed loop (e.g. a compiled controller or plant, the speed issue)
must keep these passing: torque demands and the controller's internals to 1e-12, DAC codes,
encoder counts and camera pixels exactly. If a change of the numbers is intended, regenerate
with ``python fixtures/reference-trials/generate.py`` and say why in the commit.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.control.reference_trials import DIRECTORY, STATE_FIELDS, TRIALS, Trial, config_of, record


@pytest.mark.parametrize("trial", TRIALS, ids=[t.name for t in TRIALS])
def test_the_simulator_reproduces_the_reference_trial(trial: Trial) -> None:
    with np.load(DIRECTORY / f"{trial.name}.npz") as ref:
        assert str(ref["experiment"]) == trial.experiment
        config = config_of(str(ref["config_json"]))
        got = record(config, trial._replace(duration_s=float(ref["duration_s"])))
        n = len(ref["tau_demand"])
        assert n == round(trial.duration_s * config.rates.control_hz)
        for key in ("dac", "counts", "frame_tick", "frame_xs"):
            np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
        np.testing.assert_allclose(got["tau_demand"], ref["tau_demand"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got["qd"], ref["qd"], rtol=0, atol=1e-12)
        if trial.experiment == "visual-servo":
            for key in STATE_FIELDS:
                np.testing.assert_allclose(got[key], ref[key], rtol=1e-12, atol=1e-12,
                                           err_msg=key)
        else:
            assert not set(STATE_FIELDS) & set(ref.files)


def test_the_reference_trials_servo_and_sweep() -> None:
    """The recordings are not trivial: the arm moves, the servo adapts, the sweep slides."""
    with np.load(DIRECTORY / "sosm-friction.npz") as ref:
        assert np.ptp(ref["counts"][:, 0]) > 50
        theta = ref["theta_hat"]
        assert theta.shape[1] == 7 and np.all(np.abs(theta[-1, 3:]) > 0)
    with np.load(DIRECTORY / "friction-sweep.npz") as ref:
        assert np.ptp(ref["counts"][:, 0]) > 150
