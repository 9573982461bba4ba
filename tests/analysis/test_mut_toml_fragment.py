"""The ``[friction]`` fragment identify-friction writes, against texts and tables known by hand.

tests/analysis/test_friction_fragment.py checks the passivity refusal on the example sweep log
with one joint fitted. Here a stand-in log (the one attribute the fragment reads, its
configuration table: the reference rig with other, unequal friction values) and estimates made
by hand reach every status of every key on each joint: the whole text is written out, the keys
read back with tomllib, each comment at its joint, each refusal with its whole message, and the
checks that pass at the edge of refusing.
"""

from __future__ import annotations

import copy
import tomllib
from typing import Any

import pytest

from vsctl.analysis.friction.result import (
    ASSUMED,
    BOUND,
    IDENTIFIED,
    Estimate,
    FrictionResult,
    JointFit,
    not_determined,
)
from vsctl.analysis.friction.toml_fragment import friction_fragment
from vsctl.config.load import default_table
from vsctl.errors import AnalysisError

# the log's rig: passive on both joints (σ1 (Fs − Fc)/Fc = 0.182 < 0.35 and 0.06 < 0.12)
LOG_FRICTION = {"sigma0": [120.0, 45.0], "sigma1": [0.4, 0.12], "sigma2": [0.35, 0.12],
                "fc": [0.33, 0.16], "fs": [0.48, 0.24], "vs": [0.045, 0.055]}


class Log:
    """What the fragment reads of a TrialLog: its rig_config_table."""

    def __init__(self, friction: dict[str, Any] | None = None) -> None:
        self.rig_config_table = default_table()
        if friction is not None:
            self.rig_config_table["friction"] = friction


def log_of(**changes: Any) -> Any:
    friction = copy.deepcopy(LOG_FRICTION)
    friction.update(changes)
    return Log(friction)


def ident(value: float, stderr: float) -> Estimate:
    return Estimate(value, stderr, IDENTIFIED)


def joint(n: int, **params: Estimate) -> JointFit:
    fit = JointFit(n)
    fit.params.update(params)
    return fit


def mixed() -> FrictionResult:
    """Every status on some key, the joints listed 2 before 1."""
    j1 = joint(1, fc=ident(0.31, 0.0021), sigma2=ident(0.33, 0.004), fs=ident(0.47, 0.0052),
               vs=not_determined("no plateau below 0.1 rad/s"),
               sigma0=Estimate(150.0, None, BOUND, side="lower", note="a torque of 0.3"),
               sigma1=Estimate(0.2, None, ASSUMED, note="2ζ√(σ0 J) − σ2: ζ = 0.5"))
    j2 = joint(2, fc=ident(0.17, 0.0013), sigma2=Estimate(0.1, None, ASSUMED, note="a guess"),
               fs=Estimate(0.3, None, BOUND, side="upper"), vs=ident(0.06, 0.003),
               sigma0=ident(50.0, 4.5), sigma1=not_determined("no bristle data"))
    return FrictionResult([j2, j1])


MIXED_TEXT = """\
# LuGre friction identified by vsctl identify-friction from a.mcap, b.mcap
# Keys are values the data identify (± one standard error in the comment) or, where
# marked, assumed (--fill-assumed). Bounds are comments. A parameter not written is left
# to the rig's configuration (-c rig.toml, or the reference rig).
[friction]
# fc: N·m; joint 1: identified ± 0.0021; joint 2: identified ± 0.0013
fc = [0.31, 0.17]
# sigma2: N·m·s/rad; joint 1: identified ± 0.004; joint 2: assumed, a guess
sigma2 = [0.33, 0.1]
# fs: N·m; joint 1: identified ± 0.0052; joint 2: a upper bound only, fs ≤ 0.3 — the log's
#   configured value written for it
fs = [0.47, 0.24]
# vs: rad/s; joint 1: not determined (no plateau below 0.1 rad/s) — the log's configured value
#   written for it; joint 2: identified ± 0.003
vs = [0.045, 0.06]
# sigma0: N·m/rad; joint 1: a lower bound only, sigma0 ≥ 150 — the log's configured value written
#   for it; joint 2: identified ± 4.5
sigma0 = [120.0, 50.0]
# sigma1: N·m·s/rad; joint 1: assumed, 2ζ√(σ0 J) − σ2: ζ = 0.5; joint 2: not determined (no
#   bristle data) — the log's configured value written for it
sigma1 = [0.2, 0.12]
# fs_max: joint 2: 0.3 N·m (a upper bound the data guarantee, not a value of the parameter)
# sigma0_min: joint 1: 150 N·m/rad (a lower bound the data guarantee, not a value of the
#   parameter)
"""


def test_every_status_is_written_as_its_joint_s_key_or_comment():
    text = friction_fragment(mixed(), log_of(), ["a.mcap", "b.mcap"])
    assert text == MIXED_TEXT
    assert tomllib.loads(text) == {"friction": {
        "fc": [0.31, 0.17], "sigma2": [0.33, 0.1], "fs": [0.47, 0.24], "vs": [0.045, 0.06],
        "sigma0": [120.0, 50.0], "sigma1": [0.2, 0.12]}}
    assert max(len(line) for line in text.splitlines()) <= 100


def test_a_key_no_joint_gives_is_left_to_the_configuration():
    same = not_determined("no plateaus")
    j1 = joint(1, fc=ident(0.3, 0.01), sigma2=ident(0.3, 0.01), fs=ident(0.45, 0.01), vs=same,
               sigma0=same, sigma1=same)
    j2 = joint(2, fc=ident(0.15, 0.01), sigma2=ident(0.1, 0.01), fs=ident(0.2, 0.01), vs=same,
               sigma0=Estimate(30.0, None, BOUND, side="lower"), sigma1=same)
    text = friction_fragment(FrictionResult([j1, j2]), log_of(), ["s"])
    lines = text.splitlines()
    assert "# vs not written, left to the rig's configuration: both joints: not determined (no " \
        "plateaus)" in lines
    assert "# sigma1 not written, left to the rig's configuration: both joints: not determined " \
        "(no plateaus)" in lines
    assert "# sigma0 not written, left to the rig's configuration: joint 1: not determined (no " \
        "plateaus);" in lines
    assert "#   joint 2: a lower bound only, sigma0 ≥ 30" in lines
    assert "# fc: N·m; both joints: identified ± 0.01" in lines
    assert set(tomllib.loads(text)["friction"]) == {"fc", "sigma2", "fs"}


def test_a_joint_not_fitted_carries_the_log_s_values():
    j2 = joint(2, fc=ident(0.17, 0.001), sigma2=ident(0.11, 0.001), fs=ident(0.23, 0.002),
               vs=ident(0.05, 0.001), sigma0=ident(44.0, 2.0), sigma1=ident(0.1, 0.01))
    text = friction_fragment(FrictionResult([j2]), log_of(), ["s"])
    assert tomllib.loads(text)["friction"] == {
        "fc": [0.33, 0.17], "sigma2": [0.35, 0.11], "fs": [0.48, 0.23], "vs": [0.045, 0.05],
        "sigma0": [120.0, 44.0], "sigma1": [0.4, 0.1]}
    assert "# fc: N·m; joint 1: not fitted — the log's configured value written for it; joint " \
        "2: identified ±" in text.splitlines()


def full(n: int, **values: float) -> JointFit:
    """Every parameter identified, at ``values`` over the log's own for joint ``n``."""
    base = {k: v[n - 1] for k, v in LOG_FRICTION.items()} | values
    return joint(n, **{k: ident(v, 0.01 * v) for k, v in base.items()})


def test_values_equal_to_a_joint_s_note_twice_are_both_joints():
    text = friction_fragment(FrictionResult([full(1), full(2)]), log_of(), ["s"])
    # different errors are said per joint
    assert "# vs: rad/s; joint 1: identified ± 0.00045; joint 2: identified ± 0.00055" in text
    same = FrictionResult([full(1, vs=0.05), full(2, vs=0.05)])
    assert "# vs: rad/s; both joints: identified ± 0.0005" in friction_fragment(same, log_of(),
                                                                                 ["s"])


@pytest.mark.parametrize(("friction", "key"), [
    ({k: v for k, v in LOG_FRICTION.items() if k != "vs"}, "vs"),
    (LOG_FRICTION | {"vs": [0.045]}, "vs"),
    (LOG_FRICTION | {"vs": [0.045, "fast"]}, "vs"),
    (LOG_FRICTION | {"vs": 0.05}, "vs"),
])
def test_an_open_value_the_log_does_not_configure_is_refused(friction, key):
    j1 = full(1)
    j1.params[key] = not_determined("no data")
    j2 = full(2)
    j2.params[key] = Estimate(0.1, None, BOUND, side="upper")
    log = Log(friction)
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult([full(1), j2]), log, ["s"])
    assert str(err.value) == (f"joint 2: friction.{key} was not identified and the log's "
                              "configuration has no value for it; cannot write the pair")


def test_an_open_value_of_joint_1_names_joint_1():
    j1 = full(1)
    j1.params["vs"] = not_determined("no data")
    log = Log({k: v for k, v in LOG_FRICTION.items() if k != "vs"})
    with pytest.raises(AnalysisError, match=r"^joint 1: friction\.vs was not identified"):
        friction_fragment(FrictionResult([j1, full(2)]), log, ["s"])


def test_a_fragment_no_configuration_accepts_is_refused_naming_the_base():
    # Fs of joint 1 identified below the Fc the log configures for it
    j1 = full(1, fs=0.3)
    j1.params["fc"] = not_determined("no plateaus")
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult([j1, full(2)]), log_of(), ["s"])
    assert str(err.value) == (
        "the friction fragment merged over the log's configuration is not a valid configuration "
        "(config key friction.fs[0]: got 0.3, expected at least friction.fc[0] = 0.33 N·m); "
        "--fill-assumed writes every parameter")


def test_a_fragment_only_the_reference_rig_refuses_is_refused_naming_it():
    # fs only: 0.34 N·m sits above the log's Fc (0.2) and below the reference rig's (0.35)
    fits = [joint(n, **{k: not_determined("x") for k in LOG_FRICTION}) for n in (1, 2)]
    fits[0].params["fs"] = ident(0.34, 0.01)
    fits[1].params["fs"] = ident(0.24, 0.01)
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult(fits), log_of(fc=[0.2, 0.16]), ["s"])
    assert str(err.value) == (
        "the friction fragment merged over the reference rig is not a valid configuration "
        "(config key friction.fs[0]: got 0.34, expected at least friction.fc[0] = 0.35 N·m); "
        "--fill-assumed writes every parameter")
    with pytest.raises(AnalysisError, match="merged over the reference rig is not a valid"):
        # --allow-nonpassive waives passivity only, never validity
        friction_fragment(FrictionResult(fits), log_of(fc=[0.2, 0.16]), ["s"],
                          allow_nonpassive=True)
    fits[0].params["fs"] = ident(0.35, 0.01)  # exactly the reference rig's Fc: accepted
    assert "fs = [0.35, 0.24]" in friction_fragment(FrictionResult(fits), log_of(fc=[0.2, 0.16]),
                                                    ["s"])


def test_a_non_passive_joint_2_is_refused_with_the_keys_the_log_gave_it():
    # joint 2: σ2 0.05 identified, σ1 0.12 and Fs 0.24 configured: 0.12·0.08/0.16 = 0.06 ≥ 0.05
    j2 = joint(2, fc=ident(0.16, 0.001), sigma2=ident(0.05, 0.001), vs=ident(0.05, 0.001),
               sigma0=ident(45.0, 1.0), fs=not_determined("x"), sigma1=not_determined("y"))
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult([full(1), j2]), log_of(), ["s"])
    assert str(err.value) == (
        "the friction fragment merged over the log's configuration: joint 2: LuGre parameters "
        "are not passive: σ2 = 0.05 ≤ σ1 (Fs − Fc)/Fc = 0.06 N·m·s/rad (Barabanov & Ortega "
        "2000) (σ1, Fs of joint 2 the log's configured values, not identified; --fill-assumed "
        "chooses a passive σ1); --allow-nonpassive writes it anyway")
    text = friction_fragment(FrictionResult([full(1), j2]), log_of(), ["s"],
                             allow_nonpassive=True)
    assert "sigma2 = [0.35, 0.05]" in text


def test_a_joint_not_fitted_is_configured_in_every_passivity_key():
    # joint 1 not fitted: its whole set is the log's, here not passive
    log = log_of(sigma2=[0.1, 0.12])  # joint 1: 0.1 ≤ 0.182
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult([full(2)]), log, ["s"])
    assert "(σ1, σ2, Fs, Fc of joint 1 the log's configured values, not identified;" \
        in str(err.value)


def test_a_single_configured_key_is_singular():
    j1 = full(1, sigma2=0.15)  # 0.4·0.15/0.33 = 0.182 ≥ 0.15 with σ1 configured
    j1.params["sigma1"] = not_determined("no bristle data")
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult([j1, full(2)]), log_of(), ["s"])
    assert "σ2 = 0.15 ≤ σ1 (Fs − Fc)/Fc = 0.1818 N·m·s/rad (Barabanov & Ortega 2000) (σ1 of " \
        "joint 1 the log's configured value, not identified; --fill-assumed chooses a passive " \
        "σ1); --allow-nonpassive" in str(err.value)


def test_an_identified_non_passive_set_names_no_configured_key():
    j1 = full(1, sigma2=0.15)
    with pytest.raises(AnalysisError) as err:
        friction_fragment(FrictionResult([j1, full(2)]), log_of(), ["s"])
    assert str(err.value).endswith("(Barabanov & Ortega 2000); --allow-nonpassive writes it "
                                   "anyway")


def test_passivity_is_the_log_s_rig_s_not_the_reference_rig_s():
    # the fragment leaves σ1 and Fs to the configuration: passive with the log's (σ1 0.4 …),
    # not with the reference rig's Fs (0.5) and σ1 (0.5) on joint 1: 0.5·0.17/0.33 = 0.26 > 0.2
    fits = [full(1, sigma2=0.2), full(2)]
    for k in ("sigma1", "fs"):
        fits[0].params[k] = not_determined("x")
    text = friction_fragment(FrictionResult(fits), log_of(), ["s"])
    assert "sigma2 = [0.2, 0.12]" in text


def test_bounds_are_named_by_their_side():
    j1 = full(1)
    j2 = full(2)
    j1.params["vs"] = Estimate(0.02, None, BOUND, side="upper")
    j2.params["vs"] = Estimate(0.01, None, BOUND, side="lower")
    j1.params["sigma0"] = Estimate(12345.678, None, BOUND, side="lower")
    j2.params["sigma0"] = Estimate(23.5, None, BOUND, side="lower")
    j2.params["sigma1"] = Estimate(None, None, BOUND, side="lower")  # no value: not a bound
    text = friction_fragment(FrictionResult([j2, j1]), log_of(), ["s"])
    assert ("# vs_bound: joint 1: 0.02, joint 2: 0.01 rad/s (a lower/upper bound the data "
            "guarantee, not a\n#   value of the parameter)\n") in text
    assert ("# sigma0_min: joint 1: 12345.7, joint 2: 23.5 N·m/rad (a lower bound the data "
            "guarantee, not a\n#   value of the parameter)\n") in text
    assert "sigma1_" not in text
    assert "joint 2: not determined () — the log's\n#   configured value" in text


@pytest.mark.parametrize("width", [98, 99])
def test_a_comment_is_wrapped_past_98_characters(width):
    head = "# sigma1: N·m·s/rad; both joints: assumed, "
    word = "x" * (width - len(head) - len("from "))
    line = f"{head}from {word}"  # ``width`` characters, its last word long
    assert len(line) == width
    fits = [full(1), full(2)]
    for f in fits:
        f.params["sigma1"] = Estimate(0.1, None, ASSUMED, note=f"from {word}")
    lines = friction_fragment(FrictionResult(fits), log_of(), ["s"]).splitlines()
    if width == 98:
        assert line in lines
    else:
        assert f"{head}from" in lines and f"#   {word}" in lines
