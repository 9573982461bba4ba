"""A simulated log conforms to vsctl-log/1."""

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader

from vsctl.config import load_config
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.velocity.rig import rig_filter, rig_velocity

REQUIRED_CONFIG_KEYS = [
    "rates.control_hz", "rates.camera_hz", "encoder.cpr", "robot.plane", "robot.m", "robot.l",
    "robot.lc", "robot.inertia", "robot.tau_max", "camera.alpha", "camera.theta", "camera.beta",
    "velocity_filter.order", "velocity_filter.cutoff_hz", "controller.kind",
]


def _mcap(path):  # type: ignore[no-untyped-def]
    f = open(path, "rb")  # noqa: SIM115
    return f, make_reader(f)


def test_header_schemas_and_encodings(short_log):
    f, reader = _mcap(short_log)
    with f:
        header = reader.get_header()
        assert header.library.startswith("vsctl ") and header.profile == ""
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        topics = {c.topic: c for c in summary.channels.values()}
        for topic in (S.TOPIC_ENCODER, S.TOPIC_TORQUE, S.TOPIC_CAMERA, S.TOPIC_STATE,
                      S.TOPIC_EVENTS):
            ch = topics[topic]
            schema = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "json"
            assert schema.encoding == "jsonschema"
            assert schema.name == S.SCHEMAS[topic][0]
            doc = orjson.loads(schema.data)
            assert doc["description"]
            for name, prop in doc["properties"].items():
                assert "description" in prop or "enum" in prop, (topic, name)


def test_sequences_are_gap_free_and_publish_times_follow_rig_time(short_log):
    log = read_log(short_log)
    for topic, ch in log.channels.items():
        assert np.array_equal(ch.sequence, np.arange(len(ch))), topic
    enc = log.channel(S.TOPIC_ENCODER)
    rel = (enc.publish_time - log.t0_ns) / 1e9
    assert np.allclose(rel, enc["t"], atol=1e-9)
    assert np.array_equal(enc["tick"], np.arange(len(enc)))
    assert len(enc) == 3000 and len(log.channel(S.TOPIC_CAMERA)) == 90


def test_metadata_keys(short_log):
    log = read_log(short_log)
    m = log.metadata
    for key in ("format", "experiment", "source", "rig_id", "started_at", "vsctl_version",
                "rig_config", "experiment_params"):
        assert key in m, key
    assert m["format"] == "vsctl-log/1" and m["source"] == "sim"
    table = log.rig_config_table
    for dotted in REQUIRED_CONFIG_KEYS:
        node = table
        for part in dotted.split("."):
            node = node[part]
    plant = orjson.loads(log.truth_record["plant"])
    assert {"robot", "camera", "friction"} <= set(plant)


def test_logged_qd_equals_euler_plus_butterworth_of_counts(short_log):
    log = read_log(short_log)
    enc = log.channel(S.TOPIC_ENCODER)
    cfg = log.config
    q = enc["counts"] * (2 * np.pi / cfg.encoder.cpr)
    qd = rig_velocity(rig_filter(cfg.velocity_filter.order, cfg.velocity_filter.cutoff_hz,
                                    cfg.rates.control_hz), q)
    assert np.max(np.abs(qd - enc["qd"])) < 1e-9
    assert np.array_equal(q, enc["q"])


def test_events_mark_trial_start_and_end(short_log):
    codes = [e["code"] for e in read_log(short_log).events()]
    assert codes[0] == "trial-start" and codes[-1] == "trial-end"


def test_the_configuration_in_the_log_round_trips(short_log):
    cfg = read_log(short_log).config
    assert cfg == load_config(overrides=["trajectory.pd_init_s=0.5"])


@pytest.mark.parametrize("topic", [S.TOPIC_TORQUE, S.TOPIC_STATE, S.TOPIC_TRUTH])
def test_control_rate_channels_share_ticks(short_log, topic):
    log = read_log(short_log)
    assert np.array_equal(log.channel(topic)["tick"], log.channel(S.TOPIC_ENCODER)["tick"])
