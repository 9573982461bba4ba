"""``vsctl identify-friction`` on simulated experiments, other controllers, and bad input."""


import orjson
import pytest

from tests.helpers import run
from vsctl.analysis.friction import (
    Estimate,
    JointFit,
    configured_inertia,
    fit_sigma0,
    identify,
    joint_data,
)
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
        assert j["sigma1"]["status"] == "assumed"
        assert j["plateaus_rejected"] > 0  # the slowest plateaus stick-slip
    # the fragment is accepted by -c on top of the reference rig
    cfg = load_config([out])
    assert cfg.friction.fc != TRUTH.fc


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
    assert s0.status == "bound"
    assert s0.value < TRUTH.sigma0[1]  # a correct lower bound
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
    from vsctl.samples import EncoderSample

    path = tmp_path / "enc.mcap"
    write_trial(path, [EncoderSample(k, k / 1000, (k, 0), (0.0, 0.0), (0.0, 0.0))
                       for k in range(100)], TrialMetadata("friction-sweep", "rig", "lab", {}))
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
    for k in ("fc", "fs", "vs", "sigma2"):
        fit.params[k] = Estimate(light[k], None, "identified")
    ramps = [(float(r["t_start"]), float(r["t_end"])) for r in log.experiment_params["ramps"]
             if r["joint"] == 1]
    fit_sigma0(d, 0, fit, ramps, configured_inertia(log, 0))
    s0 = fit.params["sigma0"]
    assert s0.status == "identified" and rel(s0.value, light["sigma0"]) < 0.1
