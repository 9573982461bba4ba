"""``vsctl identify-friction`` on simulated experiments, other controllers, and bad input."""


import math
import re
import tomllib
from pathlib import Path

import numpy as np
import orjson
import pytest

from tests.helpers import run
from vsctl.analysis.friction import (
    Estimate,
    FrictionResult,
    JointFit,
    configured_inertia,
    friction_fragment,
    identify,
    joint_data,
)
from vsctl.analysis.friction.presliding import fit_sigma0
from vsctl.config import load_config
from vsctl.errors import AnalysisError
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file

TRUTH = load_config().friction


def rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def test_identifies_the_static_map_and_sigma0(sweep_log, presliding_log, tmp_path, capsys):
    out = tmp_path / "friction.toml"
    code, text, err = run(["identify-friction", str(sweep_log), str(presliding_log), "--json",
                           "-o", str(out)], capsys)
    assert code == 0, err
    for j in orjson.loads(text)["joints"]:
        i = j["joint"] - 1
        assert j["fc"]["status"] == "identified" and rel(j["fc"]["value"], TRUTH.fc[i]) < 0.02
        assert j["sigma2"]["status"] == "identified"
        assert rel(j["sigma2"]["value"], TRUTH.sigma2[i]) < 0.05
        assert j["fs"]["status"] == "identified" and rel(j["fs"]["value"], TRUTH.fs[i]) < 0.02
        assert j["vs"]["status"] == "identified" and rel(j["vs"]["value"], TRUTH.vs[i]) < 0.15
        assert j["sigma0"]["status"] == "identified"
        assert rel(j["sigma0"]["value"], TRUTH.sigma0[i]) < 0.2
        assert j["sigma1"]["status"] == "not determined" and j["sigma1"]["value"] is None
        assert j["plateaus_rejected"] > 0  # the slowest plateaus stick-slip
    # the fragment is accepted by -c on top of the reference rig
    cfg = load_config([out])
    assert cfg.friction.fc != TRUTH.fc


def _same_within(fast: object, slow: object, rtol: float, where: str = "") -> None:
    """Equal texts, statuses and structure; floats within rtol (relative)."""
    if isinstance(slow, dict):
        assert isinstance(fast, dict) and fast.keys() == slow.keys(), where
        for k in slow:
            _same_within(fast[k], slow[k], rtol, f"{where}.{k}")
    elif isinstance(slow, list):
        assert isinstance(fast, list) and len(fast) == len(slow), where
        for i, (a, b) in enumerate(zip(fast, slow, strict=True)):
            _same_within(a, b, rtol, f"{where}[{i}]")
    elif isinstance(slow, float):
        assert isinstance(fast, float) and math.isclose(fast, slow, rel_tol=rtol), where
    else:
        assert fast == slow, where


def test_the_fits_analytic_jacobians_identify_what_finite_differences_did(
        sweep_log, presliding_log, monkeypatch):
    """The pre-sliding fit's Jacobian is the joint simulator's forward sensitivity; with
    least_squares' own finite differences instead (the implementation before it), every
    status, note and bound is the same and every number within 1e-5 (the differences' own
    error moves the optimiser's last steps: 4e-9 on σ0, 1e-6 on its standard error, on the
    demo's logs)."""
    from scipy import optimize

    logs = [read_log(sweep_log), read_log(presliding_log)]
    fast = orjson.loads(orjson.dumps(identify(logs).as_dict()))
    real = optimize.least_squares

    def differences(*args, **kwargs):
        kwargs.pop("jac", None)
        return real(*args, **kwargs)

    monkeypatch.setattr(optimize, "least_squares", differences)
    slow = orjson.loads(orjson.dumps(identify(logs).as_dict()))
    assert fast != slow  # the Jacobians did differ
    _same_within(fast, slow, 1e-5)


def test_holds_on_logs_from_a_different_experiment_controller(tmp_path):
    """Softer PID position ramps with integral action: more stick-slip at low speed."""
    path = tmp_path / "other.mcap"
    other = ["experiments.friction_sweep.speeds=9", "experiments.friction_sweep.kp=[120,15]",
             "experiments.friction_sweep.ki=[60,8]", "experiments.friction_sweep.kv=[20,1.8]"]
    simulate_to_file(load_config(overrides=other), path, experiment="friction-sweep")
    result = identify([read_log(path)])
    for j in result.joints:
        i = j.joint - 1
        assert rel(j.params["fc"].value, TRUTH.fc[i]) < 0.03
        assert rel(j.params["sigma2"].value, TRUTH.sigma2[i]) < 0.08
        assert any(p.rejected and "stick-slip" in p.rejected for p in j.plateaus)


def test_too_little_presliding_gives_a_bound(sweep_log, tmp_path):
    path = tmp_path / "tiny.mcap"
    simulate_to_file(load_config(overrides=["experiments.presliding.peak_fraction=0.1"]), path,
                     experiment="presliding")
    result = identify([read_log(sweep_log), read_log(path)], joints=(1,))
    s0 = result.joints[0].params["sigma0"]
    assert s0.status == "bound" and s0.side == "lower"
    assert s0.value is not None and s0.value < TRUTH.sigma0[1]  # a correct lower bound
    assert any("σ0 not identified" in w for w in result.joints[0].warnings)


def test_a_joint_that_never_moves_is_refused(tmp_path, capsys):
    path = tmp_path / "hold.mcap"
    simulate_to_file(load_config(overrides=["sim.q0=[0.0, 1.0]",
                                            "experiments.pd_hold.pose=[0.0, 1.0]"]), path,
                     experiment="pd-hold", duration_s=1.0)
    # -q: a loaded machine may take over a second to read it, and say so on stderr
    code, _, err = run(["identify-friction", str(path), "--joint", "1", "-q"], capsys)
    assert code == 2 and "never moves" in err and err.count("\n") == 1


def test_too_few_plateaus_are_refused(tmp_path):
    path = tmp_path / "short.mcap"
    simulate_to_file(load_config(overrides=["experiments.friction_sweep.speeds=9"]), path,
                     experiment="friction-sweep", duration_s=12.0)
    with pytest.raises(AnalysisError, match="usable plateaus"):
        identify([read_log(path)], joints=(0,))


def test_a_log_without_torque_is_refused(tmp_path, capsys):
    from vsctl.logio.writer import TrialMetadata, write_trial
    from vsctl.samples import EncoderSample, TickBlock

    path = tmp_path / "enc.mcap"
    write_trial(path, [TickBlock.of([EncoderSample(k, k / 1000, (k, 0), (0.0, 0.0), (0.0, 0.0))
                                     for k in range(100)])],
                TrialMetadata("friction-sweep", "rig", "lab", {}))
    code, _, err = run(["identify-friction", str(path)], capsys)
    assert code == 2 and "no /rig/torque channel" in err


def test_existing_output_needs_force(sweep_log, tmp_path, capsys):
    out = tmp_path / "f.toml"
    out.write_text("keep me")
    code, _, err = run(["identify-friction", str(sweep_log), "-o", str(out)], capsys)
    assert code == 2 and "--force" in err
    assert out.read_text() == "keep me"


def test_sigma0_from_a_ringing_presliding_response(tmp_path):
    """A passive, lightly damped joint (σ1 = 0.05 N·m·s/rad, ζ ≈ 0.003): released from the
    holding PD, its pre-sliding spring rings against the arm's inertia for the whole experiment.
    The quasi-static model reads that as a softer spring (σ0 about 3× low, a bound); the
    output-error fit of the joint's dynamics recovers σ0."""
    light = {"sigma0": 72.29, "sigma1": 0.0525, "sigma2": 0.0524, "fc": 0.3688, "fs": 0.5528,
             "vs": 0.051}
    overrides = [f"friction.{k}=[{v}, {getattr(TRUTH, k)[1]}]" for k, v in light.items()]
    cfg = load_config(overrides=overrides)
    path = tmp_path / "ringing.mcap"
    simulate_to_file(cfg, path, experiment="presliding")
    log = read_log(path)
    d = joint_data(log)
    fit = JointFit(1)
    ramps = [(float(r["t_start"]), float(r["t_end"])) for r in log.experiment_params["ramps"]
             if r["joint"] == 1]
    static = (light["fc"], light["fs"], light["vs"], light["sigma2"])
    fit_sigma0(d, 0, fit, ramps, static, configured_inertia(log, 0))
    s0 = fit.params["sigma0"]
    assert s0.status == "identified" and s0.value is not None
    assert rel(s0.value, light["sigma0"]) < 0.1


EXAMPLE = Path(__file__).parent.parent / "firmware_logs" / "sim-friction-sweep.mcap"


@pytest.fixture(scope="module")
def example_toml(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """The fragment identify-friction writes from the shipped example sweep (too short for
    Fs), and the result as JSON."""
    out = tmp_path_factory.mktemp("example") / "friction.toml"
    log = read_log(EXAMPLE)
    result = identify([log])
    out.write_text(friction_fragment(result, log, [str(EXAMPLE)]))
    return out, orjson.loads(orjson.dumps(result.as_dict()))


def test_on_the_example_sweep_every_bound_is_on_the_right_side_of_the_truth(example_toml):
    """The example's true Fs = 0.5 / 0.22 N·m: the sweep is too short to identify it, so Fs is
    a lower bound below the truth, vs and σ0 are not determined, and no value is NaN."""
    _, doc = example_toml
    for j in doc["joints"]:
        i = j["joint"] - 1
        fs = j["fs"]
        assert fs["status"] == "bound" and fs["side"] == "lower"
        assert 0 < fs["value"] <= TRUTH.fs[i]
        assert j["vs"] == {"value": None, "stderr": None, "status": "not determined",
                           "note": j["vs"]["note"]}
        for key in ("fc", "fs", "vs", "sigma0", "sigma1", "sigma2"):
            e = j[key]
            assert e["value"] is None or math.isfinite(e["value"])
            if e["status"] == "identified":
                assert e["stderr"] < e["value"]
                assert abs(e["value"] - getattr(TRUTH, key)[i]) < 3 * e["stderr"]
            if e["status"] == "bound":
                assert (e["value"] <= getattr(TRUTH, key)[i]) == (e["side"] == "lower")


def test_the_example_fragment_writes_only_identified_values_and_runs_in_simulate(
        example_toml, tmp_path, capsys):
    out, _ = example_toml
    table = tomllib.loads(out.read_text())["friction"]
    assert set(table) == {"fc", "sigma2"}  # identified; the rest is left to the rig
    text = out.read_text()
    assert "fs_min" in text and not re.search(r"\bnan\b", text, re.IGNORECASE)
    cfg = load_config([out])
    assert cfg.friction.fs == TRUTH.fs  # the rig's own
    code, _, err = run(["simulate", "-c", str(out), "--experiment", "pd-hold",
                        "--duration", "0.2", "-o", str(tmp_path / "s.mcap")], capsys)
    assert code == 0, err


def test_fill_assumed_chooses_a_passive_sigma1_and_says_where_from(tmp_path, capsys):
    out = tmp_path / "filled.toml"
    code, text, err = run(["identify-friction", str(EXAMPLE), "--joint", "2", "--json",
                           "--fill-assumed", "-o", str(out)], capsys)
    assert code == 0, err
    j = orjson.loads(text)["joints"][0]
    assert all(j[k]["status"] in ("identified", "assumed") for k in
               ("fc", "fs", "vs", "sigma0", "sigma1", "sigma2"))
    assert "passivity limit" in j["sigma1"]["note"]
    assert "configuration" in j["fs"]["note"] and "≥" in j["fs"]["note"]
    s1, s2, fc, fs = (j[k]["value"] for k in ("sigma1", "sigma2", "fc", "fs"))
    assert s2 > s1 * (fs - fc) / fc * 1.9  # half the limit: a margin of 2
    cfg = load_config([out])
    assert cfg.friction.sigma1[1] == pytest.approx(s1)


def _fit(**values: float) -> JointFit:
    fit = JointFit(1)
    for k, v in values.items():
        fit.params[k] = Estimate(v, 0.01 * v, "identified")
    return fit


def test_a_non_passive_set_is_refused_unless_allowed(example_toml):
    log = read_log(EXAMPLE)
    values = {"fc": 0.35, "fs": 0.5, "vs": 0.05, "sigma0": 100.0, "sigma2": 0.3}
    non_passive = FrictionResult([_fit(**values, sigma1=1.0)])  # limit σ2·Fc/(Fs−Fc) = 0.7
    with pytest.raises(AnalysisError, match=r"not passive.*--allow-nonpassive"):
        friction_fragment(non_passive, log, ["x"])
    text = friction_fragment(non_passive, log, ["x"], allow_nonpassive=True)
    assert tomllib.loads(text)["friction"]["sigma1"] == [1.0, 0.15]
    passive = FrictionResult([_fit(**values, sigma1=0.6)])
    assert "sigma1 = [0.6, 0.15]" in friction_fragment(passive, log, ["x"])


def test_a_fragment_that_would_break_the_configuration_is_refused():
    """An identified Fc above the configured Fs with Fs left to the rig: Fs < Fc is no
    configuration, so the fragment is refused rather than written."""
    log = read_log(EXAMPLE)
    fit = _fit(fc=0.6)
    for k in ("fs", "vs", "sigma0", "sigma1", "sigma2"):
        fit.params[k] = Estimate(None, None, "not determined", note="test")
    with pytest.raises(AnalysisError, match="not a valid configuration"):
        friction_fragment(FrictionResult([fit]), log, ["x"])


SHORT_SWEEP = ("experiments.friction_sweep.speeds=6", "experiments.presliding.cycles=1")


@pytest.mark.parametrize("seed", [101, 102, 103])  # the benchmark draws from seed 7
def test_on_random_rigs_every_bound_holds_and_every_identified_truth_is_within_3_sigma(
        seed, tmp_path):
    """The calibration benchmark's harness on a rig it does not draw: random LuGre parameters
    over the plausible range, a short sweep (6 speeds a direction) and one pre-sliding cycle."""
    from benchmarks.friction_identification import draw, misses, score, simulate_case

    truth = draw(np.random.default_rng(seed))
    paths = simulate_case(truth, 1000 + seed, tmp_path, extra=SHORT_SWEEP)
    outcomes = score(seed, identify([read_log(p) for p in paths]), truth)
    assert not misses(outcomes)
    assert any(o.status == "identified" for o in outcomes if o.param in ("fc", "sigma2"))
    for o in outcomes:
        assert o.status != "identified" or (o.stderr is not None and o.stderr < o.value)
