"""Controller truth (#13): every torque-shaping number is a configuration key that the log
carries and replay follows; old logs read with the old constants; the torque's terms add up."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import orjson
import pytest

from tests.helpers import run
from vsctl.config import load_config
from vsctl.config.load import ADDED_KEYS, config_from_table, config_to_table
from vsctl.control import sosm
from vsctl.control.trial import make_controller
from vsctl.logio import read_log
from vsctl.logio.writer import TrialMetadata, write_trial
from vsctl.replay import open_loop, replay_config, torque_terms
from vsctl.sim.log_blocks import trial_blocks
from vsctl.sim.trial import sim_topics, simulate_to_file

# values away from the defaults for every key that #13 moved out of the code
NON_DEFAULT = ["controller.calibration_p0=0.8", "controller.calibration_min_px=0.1",
               "controller.pd_ramp_fraction=0.5", "controller.viscous_regressor=true",
               "controller.gamma_v=[0.3]", "controller.adaptation_law=sigma-modification",
               "controller.adaptation_sigma=0.05", "trajectory.pd_init_s=0.5"]
DEFAULTS_BACK = ["controller.calibration_p0=0.05", "controller.calibration_min_px=0.5",
                 "controller.pd_ramp_fraction=0.75", "controller.viscous_regressor=false",
                 "controller.adaptation_law=gradient"]


@pytest.fixture(scope="module")
def non_default_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("truth") / "non-default.mcap"
    simulate_to_file(load_config(overrides=NON_DEFAULT), path, duration_s=2.5)
    return path


def test_the_new_keys_are_written_into_the_log(non_default_log):
    c = read_log(non_default_log).config.controller
    assert (c.calibration_p0, c.calibration_min_px, c.pd_ramp_fraction) == (0.8, 0.1, 0.5)
    assert c.viscous_regressor and c.gamma_v == (0.3,)
    assert (c.adaptation_law, c.adaptation_sigma) == ("sigma-modification", 0.05)


def test_replay_reproduces_a_log_made_with_non_default_values(non_default_log):
    log = read_log(non_default_log)
    result = open_loop(log, replay_config(log))
    assert result.divergence is None
    assert max(result.tau_max_abs_error) == 0.0


@pytest.mark.parametrize("back", DEFAULTS_BACK)
def test_each_key_forced_back_to_its_default_changes_the_torques(non_default_log, back):
    log = read_log(non_default_log)
    result = open_loop(log, replay_config(log, overrides=[back]))
    assert result.divergence is not None, f"{back} did not change the torque"


def test_a_log_without_the_new_keys_reads_as_the_old_constants():
    table = config_to_table(load_config())
    for dotted in ADDED_KEYS:
        section, name = dotted.split(".")
        del table[section][name]
    c = config_from_table(copy.deepcopy(table)).controller
    assert (c.calibration_p0, c.calibration_min_px, c.pd_ramp_fraction) == (0.05, 0.5, 0.75)
    assert not c.viscous_regressor and c.adaptation_law == "gradient"


def test_a_log_written_before_the_keys_existed_replays_exactly(tmp_path):
    # a trial as vsctl 0.1.0 logged it: its rig_config has none of the keys added since
    config = load_config(overrides=["trajectory.pd_init_s=0.5"])
    table = config_to_table(config)
    for dotted in ADDED_KEYS:
        section, name = dotted.split(".")
        del table[section][name]
    controller = make_controller(config, "visual-servo")
    meta = TrialMetadata(experiment="visual-servo", source="sim", rig_id="old",
                         rig_config=table, experiment_params=controller.params_record(),
                         started_at_ns=0)
    path = tmp_path / "old.mcap"
    write_trial(path, trial_blocks(config, 2.0, controller), meta, topics=sim_topics(controller))
    log = read_log(path)
    assert "calibration_p0" not in log.rig_config_table["controller"]
    result = open_loop(log, replay_config(log))
    assert result.divergence is None and max(result.tau_max_abs_error) == 0.0


def test_the_torque_terms_sum_to_the_logged_demand(non_default_log):
    terms = torque_terms(read_log(non_default_log))
    assert terms.determined
    total = sum(terms.terms.values(), np.zeros_like(terms.demand))
    assert np.max(np.abs(total - terms.logged_demand)) <= 1e-9
    # with the viscous regressor on, each adapted block acts
    rms = terms.rms()
    for name in ("kd", "rigid", "friction", "viscous"):
        assert max(rms[name]) > 0.0, name


def test_info_json_reports_the_torque_terms(short_log, capsys):
    code, out, _ = run(["info", str(short_log), "--json"], capsys)
    assert code == 0
    doc = orjson.loads(out)["torque_terms"]
    assert doc["determined"] and set(doc["terms"]) == set(sosm.TERM_NAMES)
    assert doc["sum_error_nm"] <= 1e-9 and doc["reproduction_error_nm"] == 0.0
    # at Table I's Γ the rigid-body term is tiny next to −Kd Ŝq (#13 item 3)
    assert max(doc["terms"]["rigid"]["share"]) < 0.01 < min(doc["terms"]["kd"]["share"])


def test_torque_terms_are_not_determined_when_replay_does_not_reproduce(short_log):
    log = read_log(short_log)
    terms = open_loop(log, replay_config(log, overrides=["controller.kd=[25, 2]"])).terms
    assert not terms.determined and terms.as_dict()["determined"] is False


def test_the_viscous_term_is_one_column_of_q_dot_r_per_joint():
    config = load_config(overrides=["controller.viscous_regressor=true"])
    params = sosm.controller_params(config)
    assert len(params.gamma) == 3 + 4 + 2 and params.viscous
    # with sosm (Theorem 1) the term is not used
    assert not sosm.controller_params(
        load_config(overrides=["controller.viscous_regressor=true",
                               "controller.kind=sosm"])).viscous
