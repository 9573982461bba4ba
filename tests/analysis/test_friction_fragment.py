"""The [friction] fragment identify-friction writes (vsctl.analysis.friction.toml_fragment): a
non-passive set is refused with the condition and the parameters the data did not give."""

from __future__ import annotations

from pathlib import Path

import pytest

from vsctl.analysis.friction.result import Estimate, FrictionResult, JointFit, not_determined
from vsctl.analysis.friction.toml_fragment import friction_fragment
from vsctl.errors import AnalysisError
from vsctl.logio.reader import read_log

EXAMPLE = Path(__file__).parents[2] / "firmware_logs" / "sim-friction-sweep.mcap"
CONFIGURED_SIGMA1 = 0.5  # the example log's (the reference rig's) joint-1 σ1


def joint_fit(sigma1: float | None, **values: float) -> JointFit:
    fit = JointFit(1)
    for k, v in values.items():
        fit.params[k] = Estimate(v, 0.01 * v, "identified")
    fit.params["sigma1"] = (not_determined("no bristle data") if sigma1 is None
                            else Estimate(sigma1, 0.01 * sigma1, "identified"))
    return fit


# a small Stribeck drop: the passivity limit σ2·Fc/(Fs − Fc) is 0.3·0.35/0.15 = 0.7 with σ2
# 0.3, and 0.1·0.35/0.15 = 0.23 with σ2 0.1 — below the configured σ1 of 0.5
VALUES = {"fc": 0.35, "fs": 0.5, "vs": 0.05, "sigma0": 100.0}


def test_a_refusal_names_the_configured_sigma1_that_breaks_passivity():
    log = read_log(EXAMPLE)
    assert log.rig_config_table["friction"]["sigma1"][0] == CONFIGURED_SIGMA1
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult([joint_fit(None, sigma2=0.1, **VALUES)]), log, ["x"])
    msg = str(err.value)
    assert "not passive" in msg and "σ1 of joint 1 the log's configured value, not identified" \
        in msg and msg.endswith("--allow-nonpassive writes it anyway")


def test_a_refusal_of_identified_values_names_none_as_configured():
    log = read_log(EXAMPLE)
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult([joint_fit(1.0, sigma2=0.3, **VALUES)]), log, ["x"])
    assert "not passive" in str(err.value) and "configured value" not in str(err.value)


def test_the_configured_sigma1_with_enough_damping_is_written():
    log = read_log(EXAMPLE)
    text = friction_fragment(FrictionResult([joint_fit(None, sigma2=0.3, **VALUES)]), log,
                             ["x"])
    assert "sigma2 = [0.3, " in text and "sigma1 =" not in text
