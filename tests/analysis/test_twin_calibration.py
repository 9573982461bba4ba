"""Calibration of the simulated rig from its logs (vsctl.calibration)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import run
from vsctl.calibration.base_params import regressor_rows
from vsctl.calibration.calibrate import Calibration, calibrate_rig
from vsctl.calibration.camera_geometry import image_of, latency_from_times
from vsctl.calibration.consistent import LinkParams, decompose, theta_b
from vsctl.calibration.lab_logs import write_lab_log
from vsctl.calibration.values import BOUND, IDENTIFIED
from vsctl.config.load import config_from_table, default_table, load_config, merge
from vsctl.errors import AnalysisError
from vsctl.models.arm import (
    ArmParams,
    base_parameters,
    coriolis_matrix,
    end_effector,
    inertia_matrix,
)
from vsctl.models.camera import CameraParams, project
from vsctl.models.lugre import LugreParams, steady_friction_array

# A rig unlike the nominal one (masses, lengths, centres of mass, inertias, friction, camera
# and drives all differ), recorded with the nominal configuration in its logs.
PLANT = {
    "robot": {"m": [7.6, 1.75], "l": [0.43, 0.27], "lc": [0.17, 0.1], "inertia": [0.33, 0.0135]},
    "friction": {"sigma0": [80.0, 30.0], "sigma1": [0.6, 0.12], "sigma2": [0.35, 0.09],
                 "fc": [0.32, 0.17], "fs": [0.5, 0.24], "vs": [0.045, 0.06]},
    "camera": {"alpha": 880.0, "theta": 0.18, "beta": [-150.0, 185.0], "latency_s": 0.042},
    "sim": {"cogging_nm": [0.012, 0.004], "torque_noise_nm": [0.003, 0.0015], "seed": 3},
}
# shorter experiments than the shipped ones, to keep the test quick
FIRMWARE = {"sim": {"seed": 8}, "experiments": {"friction_sweep": {"speeds": 10}}}
TRIAL_S = 12.0


def truth() -> dict[str, tuple[float, ...]]:
    r, c, f = PLANT["robot"], PLANT["camera"], PLANT["friction"]
    arm = ArmParams(*r["m"], *r["l"], *r["lc"], *r["inertia"], False, 9.81)
    out: dict[str, tuple[float, ...]] = {
        "camera.alpha_l": (c["alpha"] * r["l"][0], c["alpha"] * r["l"][1]),
        "camera.theta": (c["theta"],), "camera.beta": tuple(c["beta"]),
        "camera.latency_s": (c["latency_s"],),
        "robot.theta_b": base_parameters(arm),
    }
    out.update({f"friction.{k}": tuple(v) for k, v in f.items()})
    return out


@pytest.fixture(scope="module")
def lab_logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("lab")
    plant = config_from_table(merge(default_table(), PLANT))
    firmware = config_from_table(merge(default_table(), FIRMWARE))
    out = []
    for experiment, duration in (("visual-servo", TRIAL_S), ("friction-sweep", None),
                                 ("presliding", None), ("bristle", None)):
        out.append(write_lab_log(plant, firmware, experiment, folder / f"{experiment}.mcap",
                                 duration_s=duration))
    return out


@pytest.fixture(scope="module")
def calibration(lab_logs: list[Path]) -> Calibration:
    return calibrate_rig(lab_logs)


def test_calibration_recovers_each_identified_value_within_three_standard_errors(
        calibration: Calibration) -> None:
    checked = 0
    for key, true in truth().items():
        v = calibration.value(key)
        for i, t in enumerate(true):
            if v.status[i] == IDENTIFIED:
                assert abs(v.value[i] - t) <= 3 * v.se[i], (key, i, v.value[i], v.se[i], t)
                checked += 1
            elif v.status[i] == BOUND:
                assert (t >= v.value[i]) if v.side[i] == "lower" else (t <= v.value[i]), key
    # the camera, lengths, base parameters and the static friction map at least
    assert checked >= 5 + 1 + 3 + 8


def test_the_scale_convention_is_stated_and_the_lengths_follow_from_it(
        calibration: Calibration) -> None:
    alpha = calibration.value("camera.alpha")
    assert alpha.status == ("assumed",)
    assert "α·l only" in alpha.note and "reach l1 + l2" in alpha.note
    lengths = calibration.value("robot.l")
    assert lengths.status == ("assumed", "assumed")
    assert sum(lengths.value) == pytest.approx(0.7)  # the logs' nominal reach
    products = calibration.value("camera.alpha_l").value
    a = alpha.value[0]
    assert lengths.value == pytest.approx((products[0] / a, products[1] / a))


def test_the_plant_file_holds_plant_tables_and_reproduces_the_identified_dynamics(
        calibration: Calibration) -> None:
    table = tomllib.loads(calibration.text)
    assert set(table) <= {"robot", "friction", "camera", "sim", "calibration"}
    assert table["calibration"]["format"] == "vsctl-plant/1"
    assert [log["name"] for log in table["calibration"]["logs"]] == [
        "visual-servo.mcap", "friction-sweep.mcap", "presliding.mcap", "bristle.mcap"]
    assert all(len(log["sha256"]) == 64 for log in table["calibration"]["logs"])
    # σ1 from the bristle log: identified, in [calibration.values] and the [friction] table
    sigma1 = table["calibration"]["values"]["friction.sigma1"]
    assert sigma1["status"] == ["identified", "identified"]
    assert table["friction"]["sigma1"] == pytest.approx(sigma1["value"])
    assert all(se < 0.5 * v for se, v in zip(sigma1["se"], sigma1["value"], strict=True))
    r = table["robot"]
    arm = ArmParams(*r["m"], *r["l"], *r["lc"], *r["inertia"], False, 9.81)
    assert base_parameters(arm) == pytest.approx(calibration.value("robot.theta_b").value,
                                                 rel=1e-6)
    assert all(0 < lc <= length for lc, length in zip(r["lc"], r["l"], strict=True))


def test_the_plant_file_is_a_configuration_that_c_takes(calibration: Calibration,
                                                        tmp_path: Path) -> None:
    path = tmp_path / "plant.toml"
    path.write_text(calibration.text, "utf-8")
    config = load_config([path])
    assert config.camera.theta == calibration.value("camera.theta").value[0]


def test_regressor_rows_equal_h_times_acceleration_plus_c_times_velocity() -> None:
    rng = np.random.default_rng(4)
    arm = ArmParams(6.0, 2.2, 0.41, 0.29, 0.16, 0.11, 0.3, 0.016, False, 9.81)
    th = np.array(base_parameters(arm))
    q, v, a = (rng.uniform(-2, 2, (50, 2)) for _ in range(3))
    y1, y2 = regressor_rows(q, v, a)
    for k in range(50):
        qk, vk, ak = tuple(q[k]), tuple(v[k]), tuple(a[k])
        ha = np.array(inertia_matrix(arm, qk)) @ ak
        cv = np.array(coriolis_matrix(arm, qk, vk)) @ vk
        assert y1[k] @ th == pytest.approx(ha[0] + cv[0], rel=1e-12, abs=1e-12)
        assert y2[k] @ th == pytest.approx(ha[1] + cv[1], rel=1e-12, abs=1e-12)


def test_the_image_model_is_the_camera_of_the_forward_kinematics() -> None:
    rng = np.random.default_rng(5)
    q = rng.uniform(-2, 2, (20, 2))
    alpha, l1, l2, theta, beta = 850.0, 0.41, 0.28, 0.15, (-120.0, 200.0)
    got = image_of(np.array([alpha * l1, alpha * l2, theta, *beta]), q)
    cam = CameraParams(alpha, theta, *beta)
    for k in range(20):
        want = project(cam, end_effector(l1, l2, q[k, 0], q[k, 1]))
        assert tuple(got[k]) == pytest.approx(want, rel=1e-12)


def test_the_latency_interval_holds_the_delay_the_rig_applies() -> None:
    fs, latency = 1000.0, 0.0423
    t = np.arange(300) / 30.0
    tick = np.ceil((t + latency) * fs - 1e-9)
    value, se, (lo, hi) = latency_from_times(t, tick, fs)
    assert lo <= latency <= hi
    assert abs(value - latency) <= 2 * se
    assert hi - lo <= 1.0 / fs


def test_the_decomposition_reproduces_the_base_parameters_with_a_physical_arm() -> None:
    theta = (0.95, 0.07, 0.032)
    links = decompose(theta, (0.4, 0.3), LinkParams((6.72, 2.03), (0.151, 0.12),
                                                    (0.296, 0.0153)))
    x = np.array([*links.m, *links.lc, *links.inertia])
    assert theta_b(x, 0.4) == pytest.approx(theta, rel=1e-6)
    assert all(v > 0 for v in x) and links.lc[0] <= 0.4 and links.lc[1] <= 0.3


def test_base_parameters_no_arm_can_have_are_refused() -> None:
    with pytest.raises(AnalysisError, match="no physical"):
        decompose((0.9, -0.05, 0.03), (0.4, 0.3), LinkParams((6.72, 2.03), (0.151, 0.12),
                                                             (0.296, 0.0153)))


def test_the_steady_friction_the_fit_takes_out_is_the_stribeck_curve_odd_in_v() -> None:
    p = LugreParams(100.0, 0.5, 0.3, 0.35, 0.5, 0.05)
    v = np.array([0.01, 0.05, 0.3])
    want = 0.35 + 0.15 * np.exp(-(v / 0.05) ** 2) + 0.3 * v
    f = steady_friction_array(p.sigma2, p.fc, p.fs, p.vs, np.concatenate([v, -v, [1e-9]]))
    assert f[:3] == pytest.approx(want)
    assert f[3:6] == pytest.approx(-want)
    assert math.isclose(float(f[6]), 0.5, rel_tol=1e-6)


def test_calibrate_rig_writes_a_plant_that_simulate_and_closed_loop_replay_take(
        lab_logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plant = tmp_path / "plant.toml"
    code, out, err = run(["calibrate-rig", *map(str, lab_logs), "-o", str(plant), "-q"],
                         capsys)
    assert code == 0, err
    assert "camera.alpha_l" in out and f"wrote {plant}" in out
    assert tomllib.loads(plant.read_text("utf-8"))["calibration"]["format"] == "vsctl-plant/1"
    code, _, err = run(["calibrate-rig", *map(str, lab_logs), "-o", str(plant)], capsys)
    assert (code, err.strip()) == (2, f"vsctl: error: {plant}: exists; pass --force to "
                                      "overwrite it")
    code, _, err = run(["simulate", "-c", str(plant), "--duration", "2.5", "-q",
                        "-o", str(tmp_path / "sim.mcap")], capsys)
    assert code == 0, err
    code, _, err = run(["replay", str(lab_logs[0]), "--closed-loop", "-c", str(plant), "-q",
                        "-o", str(tmp_path / "replayed.mcap")], capsys)
    assert code == 0, err


def test_calibrate_rig_without_a_visual_servo_trial_is_one_line_exit_2(
        lab_logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["calibrate-rig", str(lab_logs[1]), "-o", str(tmp_path / "p.toml")],
                       capsys)
    assert code == 2
    assert err.startswith("vsctl: error: calibration needs a visual-servo trial")
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p.toml").exists()


def test_calibrate_rig_of_a_missing_log_is_one_line_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["calibrate-rig", str(tmp_path / "none.mcap"), "-o",
                        str(tmp_path / "p.toml")], capsys)
    assert code == 2 and err.startswith("vsctl: error: ")
    assert len(err.strip().splitlines()) == 1
