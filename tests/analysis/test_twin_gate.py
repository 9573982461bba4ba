"""``vsctl validate-twin``: a twin of the plant that wrote a log passes, a twin of another plant
fails; predictions say which plant they ran on."""

from pathlib import Path

import orjson
import pytest

from tests.helpers import run
from vsctl.config import load_config
from vsctl.config.plant import plant_toml
from vsctl.logio import read_log
from vsctl.sim.trial import simulate_to_file

# another plant: longer upper arm, shorter forearm, heavier links (the lab's log still carries
# the reference configuration, as a real rig's would)
OTHER = ("robot.l=[0.42, 0.29]", "robot.m=[8.0, 2.5]")
DURATION_S = 6.0


@pytest.fixture(scope="module")
def rigs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("twin")
    nominal, other = load_config(), load_config(overrides=OTHER)
    paths = {"nominal.toml": d / "nominal.toml", "other.toml": d / "other.toml",
             "nominal.mcap": d / "nominal.mcap", "other.mcap": d / "other.mcap"}
    paths["nominal.toml"].write_text(plant_toml(nominal))
    paths["other.toml"].write_text(plant_toml(other))
    simulate_to_file(nominal, paths["nominal.mcap"], duration_s=DURATION_S)
    simulate_to_file(other, paths["other.mcap"], duration_s=DURATION_S, firmware=nominal)
    return paths


def test_a_log_from_another_plant_fails_the_gate_on_the_nominal_plant(rigs, capsys):
    code, out, _ = run(["validate-twin", str(rigs["nominal.toml"]), str(rigs["nominal.mcap"]),
                        str(rigs["other.mcap"]), "--json"], capsys)
    assert code == 1
    doc = orjson.loads(out)
    assert doc["plant"]["name"] == "nominal.toml" and doc["plant"]["source"] == "file"
    assert doc["plant"]["calibrated"] is False
    own, foreign = doc["logs"]
    assert own["predicts"] and not own["reasons"]
    assert not foreign["predicts"]
    ratio = foreign["channels"]["joint_angle"]["ratio"]
    assert max(ratio) > 10  # the lengths move the joint angles far beyond the noise
    assert any(r.startswith("joint angle joint") for r in foreign["reasons"])
    assert own["seeds"] == [1, 2, 3]  # never the log's own seed 0


def test_the_same_log_passes_on_its_own_plant(rigs, capsys):
    code, out, _ = run(["validate-twin", str(rigs["other.toml"]), str(rigs["other.mcap"])],
                       capsys)
    assert code == 0
    assert out.splitlines()[0] == f"plant: plant file {rigs['other.toml']} (no calibration " \
                                  "record)"
    assert "the twin predicts this log" in out
    assert out.splitlines()[-1].startswith("verdict: the twin predicts 1 of 1 log ")


def test_the_gate_floor_comes_from_other_noise_of_the_twin(rigs):
    from vsctl.calibration.twin_gate import gate_log

    verdict, source = gate_log(read_log(rigs["other.mcap"]), rigs["other.toml"], seeds=2)
    assert verdict.predicts and source.kind == "file"
    for channel in verdict.channels:
        assert all(f > 0 for f in channel.floor_last.rms)  # two seeds do differ
        assert channel.gap_last.rms == channel.gap_servo.rms  # a 4 s servo phase: one window
    assert verdict.servo_from_s == 2.0 and verdict.last_from_s == 2.0


def test_a_plant_file_with_firmware_tables_is_refused(rigs, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(rigs["nominal.toml"].read_text() + "\n[controller]\nkd = [1, 1]\n")
    code, out, err = run(["validate-twin", str(bad), str(rigs["nominal.mcap"])], capsys)
    assert (code, out) == (2, "")
    assert err == (f"vsctl: error: plant file {bad}: holds [controller], a firmware table; a "
                   "plant file holds only [robot], [friction], [camera], [sim] (cogging_nm, "
                   "cogging_cycles, torque_noise_nm) and [calibration]\n")
    code, _, err = run(["replay", str(rigs["nominal.mcap"]), "--closed-loop", "--plant",
                        str(bad), "-o", str(tmp_path / "r.mcap")], capsys)
    assert code == 2 and err.count("\n") == 1 and "holds [controller]" in err
    assert not (tmp_path / "r.mcap").exists()


def test_one_seed_gives_no_floor(rigs, capsys):
    code, _, err = run(["validate-twin", str(rigs["nominal.toml"]), str(rigs["nominal.mcap"]),
                        "--seeds", "1"], capsys)
    assert code == 2 and "--seeds" in err


def test_closed_loop_replay_on_a_plant_file_says_so_and_keeps_the_firmware(rigs, tmp_path,
                                                                           capsys):
    out_log = tmp_path / "on-other.mcap"
    code, out, _ = run(["replay", str(rigs["nominal.mcap"]), "--closed-loop", "--plant",
                        str(rigs["other.toml"]), "-o", str(out_log), "--json"], capsys)
    assert code == 0
    doc = orjson.loads(out)
    assert doc["plant"] == {"source": "file", "file": str(rigs["other.toml"]),
                            "name": "other.toml", "calibrated": False, "calibrated_from": [],
                            "modified_keys": [], "fitted_keys": [], "nominal_keys": []}
    replayed = read_log(out_log)
    assert replayed.config.robot.l == (0.4, 0.3)  # rig_config: the firmware's, nominal
    assert replayed.experiment_params["plant"]["name"] == "other.toml"
    code, out, _ = run(["replay", str(rigs["nominal.mcap"]), "--closed-loop", "-o",
                        str(tmp_path / "on-log.mcap"), "--set", "friction.fc=[0.3, 0.1]"],
                       capsys)
    assert code == 0
    assert ("  plant: the log's nominal plant (its rig_config), not calibrated; changed on top: "
            "friction.fc") in out.splitlines()


def test_a_plant_file_needs_the_closed_loop(rigs, capsys):
    code, _, err = run(["replay", str(rigs["nominal.mcap"]), "--plant",
                        str(rigs["other.toml"])], capsys)
    assert code == 2
    assert err == "vsctl: error: --plant sets the simulated plant: it needs --closed-loop\n"


def test_the_sliding_prediction_says_which_plant_its_trials_ran_on(rigs):
    from vsctl.sweep.sliding_predict import PredictOptions, predict
    from vsctl.sweep.sliding_whatif import what_if_rig

    log = read_log(rigs["nominal.mcap"])
    config, _, source = what_if_rig(log, plant=rigs["other.toml"])
    assert source.kind == "file" and source.path == rigs["other.toml"]
    assert config.robot.l == (0.42, 0.29) and config.camera == load_config().camera
    config, fit, source = what_if_rig(log)
    assert source.kind == "log" and config.camera.alpha == fit.alpha
    assert set(source.fitted) <= {"camera.alpha", "camera.theta", "camera.beta",
                                  "camera.latency_s"} and "camera.alpha" in source.fitted
    opts = PredictOptions(trial_s=1.0, grid=2, rounds=0, confirm_s=0.0, limits=False,
                          workers=1)
    pred = predict(log, opts, plant=rigs["other.toml"])
    assert pred.as_dict()["plant"]["name"] == "other.toml"


def test_a_sweep_runs_its_cases_on_the_plant_file_it_names(rigs, tmp_path):
    from vsctl.sweep.runner import run_case
    from vsctl.sweep.spec import load_spec

    spec = tmp_path / "sweep.toml"
    spec.write_text(f'[sweep]\nplant = "{rigs["other.toml"]}"\nduration_s = 2.5\n'
                    '[grid]\n"controller.kd" = [[20, 1.65]]\n"friction.fc" = [[0.3, 0.1]]\n')
    plan = load_spec(spec)
    source = plan.plant_source()
    assert source.kind == "file" and source.modified == ("friction.fc",)
    overrides = plan.cases[0].overrides()
    on_file = run_case(None, overrides, 2.5, ("max_abs_tau_1",), str(rigs["other.toml"]))
    on_config = run_case(None, overrides, 2.5, ("max_abs_tau_1",))
    assert on_file["max_abs_tau_1"] != on_config["max_abs_tau_1"]
    spec.write_text('[sweep]\nduration_s = 2.5\n[grid]\n"controller.kd" = [[20, 1.65]]\n')
    assert load_spec(spec).plant_source().describe() == (
        "plant: the configuration's nominal plant, not calibrated")


def test_simulate_on_a_plant_file_writes_a_log_as_a_lab_would(rigs, tmp_path, capsys):
    out = tmp_path / "lab.mcap"
    code, text, _ = run(["simulate", "--plant", str(rigs["other.toml"]), "--duration", "2.5",
                         "-o", str(out), "--json"], capsys)
    assert code == 0
    assert orjson.loads(text)["plant"]["name"] == "other.toml"
    log = read_log(out)
    assert log.config.robot.l == (0.4, 0.3)  # rig_config: the lab's nominal configuration
    assert log.truth_record is not None
    assert orjson.loads(log.truth_record["plant"])["robot"]["l"] == [0.42, 0.29]
    assert log.experiment_params["plant"]["source"] == "file"
