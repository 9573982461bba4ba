"""A log as analyses see it (:mod:`vsctl.logio.trial`), built by hand from payloads the standard
library's ``json`` wrote: a channel's pandas table against one built from ``json.loads``, a
missing field, the trial's start time from each channel that can give it, the metadata's
readers, and which channel ``channel()`` and ``has()`` accept — with and without a window or a
topic selection. Written for the survivors of a mutation run (docs/testing.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from vsctl.errors import LogError
from vsctl.logio import schemas as S
from vsctl.logio.quality import ReadQuality
from vsctl.logio.select import Window
from vsctl.logio.trial import ChannelData, Payload, TrialLog, group_events


def channel(topic: str, msgs: list[dict[str, Any]], publish0: int = 10**18) -> ChannelData:
    """A channel of ``msgs`` as JSON text in one buffer; publish times 1 ms apart from
    ``publish0``, log times 7 ns after them, sequences from 5."""
    raw = [json.dumps(m, ensure_ascii=False).encode() for m in msgs]
    ends = np.cumsum([len(r) for r in raw], dtype=np.int64)
    starts = ends - np.array([len(r) for r in raw], dtype=np.int64)
    publish = publish0 + 1_000_000 * np.arange(len(msgs), dtype=np.int64)
    return ChannelData(topic, S.SCHEMAS[topic][0], publish + 7, publish,
                       np.arange(5, 5 + len(msgs), dtype=np.int64),
                       Payload(b"".join(raw), starts, ends), "made.mcap")


def log(channels: dict[str, ChannelData], metadata: dict[str, str] | None = None,
        window: Window | None = None, selected: frozenset[str] | None = None) -> TrialLog:
    return TrialLog(Path("made.mcap"), "lib", metadata or {}, None, {}, channels,
                    ReadQuality("made.mcap", footer=True), window, selected)


def encoder(i: int, t: float) -> dict[str, Any]:
    return {"tick": 3 + i, "t": t, "counts": [100 * i - 7, -3 * i], "q": [0.5 * i, -0.25],
            "qd": [1.5, -2.0 * i]}


def event(i: int, t: float) -> dict[str, Any]:
    return {"t": t, "level": ("info", "warning", "error")[i % 3], "code": f"c{i}",
            "text": f"event {i} é", "data": [None, {"k": i, "v": [1, 2]}, {}][i % 3]}


def at(topic: str, t: float) -> dict[str, Any]:
    """A complete message of ``topic`` at rig time ``t``."""
    if topic == S.TOPIC_ENCODER:
        return encoder(1, t)
    if topic == S.TOPIC_EVENTS:
        return event(1, t)
    if topic == S.TOPIC_TORQUE:
        return {"tick": 4, "t": t, "tau": [0.5, -1.5], "tau_demand": [0.5, -2.0],
                "dac": [100, -300]}
    assert topic == S.TOPIC_CAMERA
    return {"frame": 2, "t": t, "tick": 70, "xs": [320.5, 110.0], "valid": True}


def test_a_channels_table_is_the_one_pandas_builds_from_json():
    msgs = [encoder(i, 0.001 * i) for i in range(4)]
    ch = channel(S.TOPIC_ENCODER, msgs)
    got = ch.frame()
    want = pd.DataFrame({"log_time_ns": ch.log_time, "publish_time_ns": ch.publish_time,
                         "sequence": ch.sequence})
    for key in ("tick", "t", "counts", "q", "qd"):
        values = [json.loads(r)[key] for r in ch.raw]
        if isinstance(values[0], list):
            for i in range(2):
                want[f"{key}_{i + 1}"] = [v[i] for v in values]
        else:
            want[key] = values
    assert list(got.columns) == ["log_time_ns", "publish_time_ns", "sequence", "tick", "t",
                                 "counts_1", "counts_2", "q_1", "q_2", "qd_1", "qd_2"]
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    assert got["counts_2"].tolist() == [0, -3, -6, -9]  # joint 2's, not joint 1's


def test_an_events_table_holds_the_strings_and_the_data_as_json_text():
    msgs = [event(i, 0.5 * i) for i in range(4)]
    got = channel(S.TOPIC_EVENTS, msgs).frame()
    assert got["t"].tolist() == [0.0, 0.5, 1.0, 1.5]
    assert got["level"].tolist() == ["info", "warning", "error", "info"]
    assert got["text"].tolist() == [m["text"] for m in msgs]
    # an object as its JSON text (which reads back to it), a null as a missing value
    data = got["data"].tolist()
    assert pd.isna(data[0]) and pd.isna(data[3])
    assert [json.loads(d) for d in data[1:3]] == [{"k": 1, "v": [1, 2]}, {}]
    assert all(isinstance(d, str) for d in data[1:3])


def test_a_field_the_channel_lacks_is_one_error_naming_it():
    ch = channel(S.TOPIC_ENCODER, [encoder(0, 0.0)])
    with pytest.raises(LogError, match=r"^channel /rig/encoder: no field 'nope'$"):
        _ = ch["nope"]
    assert ch["counts"].tolist() == [[-7, 0]]


def test_payloads_whose_starts_and_ends_disagree_in_number_are_an_error_not_cut_short():
    ch = channel(S.TOPIC_ENCODER, [encoder(i, 0.0) for i in range(3)])
    b, s, e = ch.payload
    bad = ChannelData(ch.topic, ch.schema_name, ch.log_time, ch.publish_time, ch.sequence,
                      Payload(b, s, e[:2]))
    with pytest.raises(ValueError, match="zip"):
        _ = bad.raw


# the trial's start: publish time of the first message minus its rig time (3 s: exactly
# 3·10⁹ ns; 999999999 ns a second would give 3 ns more, 10⁹ + 3 s far less)
T0 = 10**18


@pytest.mark.parametrize("first", [S.TOPIC_ENCODER, S.TOPIC_EVENTS, S.TOPIC_TORQUE,
                                   S.TOPIC_CAMERA])
def test_the_trial_start_comes_from_the_first_channel_in_the_order_that_has_a_message(first):
    order = [S.TOPIC_ENCODER, S.TOPIC_EVENTS, S.TOPIC_TORQUE, S.TOPIC_CAMERA]
    chans = {S.TOPIC_STATE: channel(S.TOPIC_STATE, [{"t": 3.0}], T0 + 10**9)}
    for k, topic in enumerate(order):
        if k < order.index(first):  # the channels before it: present but empty
            chans[topic] = channel(topic, [])
        else:  # the later ones would each give another start
            t = 3.0 + k
            chans[topic] = channel(topic, [at(topic, t)], T0 + 3 * 10**9 + k * 10**12)
    want = T0 + order.index(first) * 10**12 - order.index(first) * 10**9
    assert log(chans).t0_ns == want
    assert log({}).t0_ns == 0
    assert log({S.TOPIC_STATE: chans[S.TOPIC_STATE]}).t0_ns == 0  # state gives no start


def test_the_trial_start_is_exact_to_the_nanosecond():
    # 0.000123456 s: 123456 ns after rounding, not truncated
    ch = channel(S.TOPIC_ENCODER, [encoder(0, 0.000123456)], 5 * 10**17 + 999)
    assert log({S.TOPIC_ENCODER: ch}).t0_ns == 5 * 10**17 + 999 - 123456


def test_from_start_with_no_window_a_window_from_zero_and_a_later_one():
    assert log({}).from_start
    assert log({}, window=Window(0.0, 1.0, 2.0)).from_start
    assert not log({}, window=Window(0.5, 1.0, 2.0)).from_start


def test_experiment_params_missing_not_an_object_or_not_json():
    assert log({}).experiment_params == {}
    assert log({}, {"experiment_params": "[1, 2]"}).experiment_params == {}
    assert log({}, {"experiment_params": '{"a": [1, 2.5]}'}).experiment_params == {"a": [1, 2.5]}
    with pytest.raises(LogError, match=r"^made\.mcap: experiment_params metadata is not valid "
                                       r"JSON$"):
        _ = log({}, {"experiment_params": "{oops"}).experiment_params


def test_has_wants_at_least_one_message():
    chans = {S.TOPIC_ENCODER: channel(S.TOPIC_ENCODER, [encoder(0, 0.0)]),
             S.TOPIC_TORQUE: channel(S.TOPIC_TORQUE, [])}
    lg = log(chans)
    assert lg.has(S.TOPIC_ENCODER)
    assert not lg.has(S.TOPIC_TORQUE)
    assert not lg.has(S.TOPIC_CAMERA)


def test_channel_returns_a_channel_of_one_message_with_or_without_a_window():
    one = {S.TOPIC_ENCODER: channel(S.TOPIC_ENCODER, [encoder(0, 0.0)])}
    assert len(log(one).channel(S.TOPIC_ENCODER)) == 1
    assert len(log(one, window=Window(0.0, 1.0, 2.0)).channel(S.TOPIC_ENCODER)) == 1


def test_channel_names_why_a_channel_is_missing():
    empty = {S.TOPIC_ENCODER: channel(S.TOPIC_ENCODER, [])}
    with pytest.raises(LogError, match=r"^made\.mcap: no /rig/encoder message in the window "
                                       r"0\.250–1\.000 s of a 2\.000 s trial \(--from start "
                                       r"--to end\), and the fit needs it$"):
        log(empty, window=Window(0.25, 1.0, 2.0)).channel(S.TOPIC_ENCODER, "the fit")
    with pytest.raises(LogError, match=r"^made\.mcap: the log has no /rig/encoder channel, "
                                       r"which the fit needs$"):
        log(empty).channel(S.TOPIC_ENCODER, "the fit")
    with pytest.raises(LogError, match=r"^made\.mcap: /rig/encoder is not among the topics "
                                       r"selected \(--topics\), and this command needs it$"):
        log(empty, selected=frozenset({S.TOPIC_TORQUE})).channel(S.TOPIC_ENCODER)


def test_events_and_their_levels():
    msgs = [event(i, 0.5 * i) for i in range(5)]
    lg = log({S.TOPIC_EVENTS: channel(S.TOPIC_EVENTS, msgs)})
    assert lg.events() == msgs
    assert log({}).events() == []
    assert group_events([*msgs, {"t": 0.0}]) == {"info": 2, "warning": 2, "error": 1, "?": 1}


def test_reading_a_log_does_not_load_pandas():
    # pandas (a second or more to import) is loaded only by frame()
    code = ("import sys\n"
            "from vsctl.logio.trial import TrialLog\n"
            "from vsctl.logio.reader import read_log\n"
            "print('pandas' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60).stdout
    assert out.strip() == "False"


def test_a_foreign_channels_nested_lists_are_kept_as_json_text_not_a_traceback():
    # a channel vsctl-log/1 does not define may hold a matrix a message: a 3-D column, which
    # pandas cannot hold as columns (this raised pandas' ValueError before)
    msgs = [{"t": 0.1 * i, "m": [[1.5, 2], [3, -0.5 * i]], "k": [i, 2 * i]} for i in range(3)]
    raw = [json.dumps(m).encode() for m in msgs]
    ends = np.cumsum([len(r) for r in raw], dtype=np.int64)
    seq = np.arange(3, dtype=np.int64)
    ch = ChannelData("/other", "x", seq, seq, seq,
                     Payload(b"".join(raw), ends - [len(r) for r in raw], ends))
    got = ch.frame()
    assert list(got.columns) == ["log_time_ns", "publish_time_ns", "sequence", "t", "m", "k_1",
                                 "k_2"]
    assert [json.loads(v) for v in got["m"]] == [m["m"] for m in msgs]
    assert got["m"][1] == "[[1.5,2],[3,-0.5]]"  # the message's own numbers, integers kept
    assert got["k_2"].tolist() == [0, 2, 4]
