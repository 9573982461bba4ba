"""The plant apart from the firmware: which keys are which, the task camera, plant files."""

from pathlib import Path

import numpy as np
import pytest

from vsctl.config import config_to_table, load_config
from vsctl.config.load import config_from_table, default_table
from vsctl.config.plant import build_rig, plant_toml, read_plant_file
from vsctl.config.schema import key_role, plant_keys
from vsctl.control import sosm
from vsctl.control.trajectory import circle_from_config, desired_image_array
from vsctl.errors import ConfigError

T = np.linspace(0.0, 12.0, 50)


def test_the_plant_is_the_arm_friction_camera_and_drives():
    keys = set(plant_keys())
    assert {"robot.m", "robot.tau_max", "friction.sigma1", "camera.latency_s",
            "sim.cogging_nm", "sim.torque_noise_nm"} <= keys
    assert not keys & {"sim.q0", "sim.seed", "task_camera.alpha", "estimates.alpha",
                       "controller.kd", "rates.camera_hz"}
    assert key_role("sim.seed") == "simulation" and key_role("task_camera.beta") == "firmware"
    assert key_role("sim.cogging_cycles[1]") == "plant"


def test_the_desired_path_does_not_move_when_only_the_plant_camera_changes():
    nominal = load_config()
    moved = load_config(overrides=["camera.alpha=880", "camera.theta=0.2",
                                   "camera.beta=[-100, 200]", "camera.latency_s=0.05"])
    path = desired_image_array(circle_from_config(nominal), T)
    assert np.array_equal(desired_image_array(circle_from_config(moved), T), path)
    assert np.array_equal(sosm.controller_vector(sosm.controller_params(moved)),
                          sosm.controller_vector(sosm.controller_params(nominal)))
    # the firmware's task camera does move it
    task = load_config(overrides=["task_camera.alpha=880"])
    assert not np.allclose(desired_image_array(circle_from_config(task), T), path)


def test_a_table_written_before_the_split_takes_its_task_camera_from_its_camera():
    table = default_table()
    del table["task_camera"]
    table["camera"].update(alpha=850.0, theta=0.2, beta=[-90.0, 180.0])
    config = config_from_table(table)
    assert (config.task_camera.alpha, config.task_camera.theta,
            config.task_camera.beta) == (850.0, 0.2, (-90.0, 180.0))
    # an override of the plant camera after reading leaves the task as the log had it
    moved = load_config(overrides=["camera.alpha=700"], base=table)
    assert moved.task_camera.alpha == 850.0 and moved.camera.alpha == 700.0


def _plant_file(tmp_path: Path, text: str, name: str = "plant.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_plant_file_round_trips_the_plant(tmp_path):
    heavy = load_config(overrides=["robot.m=[8, 2.5]", "friction.fc=[0.4, 0.2]"])
    pf = read_plant_file(_plant_file(tmp_path, plant_toml(heavy)))
    assert pf.plant["robot"]["m"] == [8.0, 2.5] and not pf.calibrated
    rig = build_rig(None, plant_file=pf.path)
    assert rig.plant.robot.m == (8.0, 2.5) and rig.plant.friction.fc == (0.4, 0.2)
    assert rig.firmware == load_config()  # the firmware is the configuration's
    assert config_to_table(rig.plant)["controller"] == config_to_table(rig.firmware)["controller"]
    assert rig.source.kind == "file" and rig.source.modified == ()


def test_a_what_if_of_a_plant_key_applies_over_the_plant_file_and_is_named(tmp_path):
    path = _plant_file(tmp_path, plant_toml(load_config(overrides=["robot.m=[8, 2.5]"])))
    rig = build_rig(None, overrides=["friction.fc=[0.3, 0.1]", "controller.kd=[10, 1]"],
                    plant_file=path)
    assert rig.plant.robot.m == (8.0, 2.5) and rig.plant.friction.fc == (0.3, 0.1)
    assert rig.firmware.controller.kd == (10.0, 1.0) == rig.plant.controller.kd
    assert rig.source.modified == ("friction.fc",)
    assert "friction.fc" in rig.source.describe()


def test_a_calibration_record_makes_it_a_calibrated_plant(tmp_path):
    text = plant_toml(load_config()) + (
        '\n[calibration]\nformat = "vsctl-plant/1"\nlogs = ["a.mcap", "b.mcap"]\n'
        '[calibration.values."robot.m"]\nvalue = [6.72, 2.03]\nse = [0.1, 0.02]\n'
        'status = "identified"\n')
    rig = build_rig(None, plant_file=_plant_file(tmp_path, text, "lab.toml"))
    assert rig.source.calibrated and rig.source.logs == ("a.mcap", "b.mcap")
    assert rig.source.describe() == ("plant: calibrated plant " + str(tmp_path / "lab.toml")
                                     + ", calibrated from 2 logs")
    assert rig.source.nominal == ()
    assert rig.source.as_dict()["name"] == "lab.toml"


@pytest.mark.parametrize(("extra", "message"), [
    ("\n[controller]\nkd = [1, 1]\n", "holds [controller], a firmware table; a plant file "
     "holds only [robot], [friction], [camera], [sim] (cogging_nm, cogging_cycles, "
     "torque_noise_nm) and [calibration]"),
    ("\n[task_camera]\nalpha = 1.0\n", "holds [task_camera], a firmware table"),
    ('\n[calibration]\nformat = "vsctl-plant/9"\n', "[calibration] format is 'vsctl-plant/9', "
     "expected 'vsctl-plant/1'"),
])
def test_a_plant_file_with_anything_else_is_refused(tmp_path, extra, message):
    path = _plant_file(tmp_path, plant_toml(load_config()) + extra)
    with pytest.raises(ConfigError, match=r"^plant file .*plant\.toml: ") as err:
        read_plant_file(path)
    assert message in str(err.value)


def test_a_plant_file_with_a_simulation_key_is_refused(tmp_path):
    text = plant_toml(load_config())
    with pytest.raises(ConfigError, match=r"holds sim\.seed, a simulation key"):
        read_plant_file(_plant_file(tmp_path, text.replace("[sim]\n", "[sim]\nseed = 3\n")))


def test_the_keys_a_plant_file_leaves_out_keep_the_nominal_value_and_are_named(tmp_path):
    heavy = plant_toml(load_config(overrides=["robot.m=[8, 2.5]"]))
    text = "\n".join(line for line in heavy.splitlines()
                     if not line.startswith(("sigma1 =", "pixel_noise_px =")))
    text = text.split("[sim]")[0]  # no [sim]: the drive noise was not determined
    nominal = load_config(overrides=["friction.sigma1=[0.4, 0.1]"])
    rig = build_rig(config_to_table(nominal), plant_file=_plant_file(tmp_path, text))
    assert rig.plant.robot.m == (8.0, 2.5)
    assert rig.plant.friction.sigma1 == (0.4, 0.1) and rig.plant.sim == nominal.sim
    assert rig.source.nominal == ("friction.sigma1", "camera.pixel_noise_px", "sim.cogging_nm",
                                  "sim.cogging_cycles", "sim.torque_noise_nm")
    assert "not in the file, nominal: friction.sigma1, camera.pixel_noise_px" in \
        rig.source.describe()


def test_an_invalid_plant_is_refused_naming_the_file(tmp_path):
    path = _plant_file(tmp_path, plant_toml(load_config()).replace("fs = [0.5, 0.22]",
                                                                   "fs = [0.1, 0.22]"))
    with pytest.raises(ConfigError, match=r"^plant file .*: config key friction\.fs\[0\]"):
        build_rig(None, plant_file=path)
