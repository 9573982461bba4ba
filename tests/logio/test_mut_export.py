"""``vsctl export``'s tables (:mod:`vsctl.logio.export`) on small logs the ``mcap`` library wrote:
each table read back by pandas against the messages ``mcap``'s reader gives (decoded by the
standard library's ``json``), the tables' names and units, empty channels left out, and every
refusal — with what it leaves behind. Fast (the other export tests read a simulated trial).
Written for a mutation run (docs/testing.md)."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from vsctl.errors import VsctlError
from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.export import ExportResult, export_log, table_name

TRIAL = {"format": S.FORMAT}


def encoder(k: int) -> dict[str, object]:
    return {"tick": k, "t": k / 1000, "counts": [3 * k - 4, -k], "q": [0.1 * k, -2.5 + k / 3],
            "qd": [1e-17 * k, 2.0 ** -k]}


def event(k: int) -> dict[str, object]:
    return {"t": 0.5 * k, "level": "info", "code": f"c{k}", "text": "x, \"y\"\né",
            "data": {"k": k} if k else None}


def write(path: Path, channels: dict[str, list[dict[str, object]]]) -> Path:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata(S.TRIAL_METADATA, TRIAL)
        for topic, msgs in channels.items():
            name = S.SCHEMAS[topic][0] if topic in S.SCHEMAS else "x"
            cid = w.register_channel(topic, "json", w.register_schema(name, "jsonschema", b"{}"))
            for k, m in enumerate(msgs):
                w.add_message(cid, log_time=10**18 + k, publish_time=10**18 + 2 * k,
                              data=json.dumps(m).encode(), sequence=k)
        w.finish()
    return path


def by_mcap(path: Path, topic: str) -> list[tuple[int, int, int, dict[str, object]]]:
    with open(path, "rb") as f:
        return [(m.log_time, m.publish_time, m.sequence, json.loads(m.data))
                for _, _, m in make_reader(f).iter_messages(topics=[topic])]


@pytest.fixture
def log_path(tmp_path: Path) -> Path:
    return write(tmp_path / "t.mcap", {
        S.TOPIC_ENCODER: [encoder(k) for k in range(6)],
        S.TOPIC_EVENTS: [event(k) for k in range(3)],
        S.TOPIC_TORQUE: [],
        "/other/thing": [{"a": 1.5, "b": [1, 2, 3]}]})


def test_table_names():
    assert table_name(S.TOPIC_ENCODER) == "rig_encoder"
    assert table_name(S.TOPIC_STATE) == "controller_state"
    assert table_name("/a/b/c/") == "a_b_c"
    assert table_name("plain") == "plain"
    assert table_name("/") == "root"
    assert table_name("") == "root"


def test_each_non_empty_channel_is_a_csv_table_of_its_messages(log_path, tmp_path):
    out = tmp_path / "out"
    result = export_log(read_log(log_path), out, "csv")
    assert result == ExportResult(
        {S.TOPIC_ENCODER: out / "rig_encoder.csv", S.TOPIC_EVENTS: out / "rig_events.csv",
         "/other/thing": out / "other_thing.csv"},
        {S.TOPIC_ENCODER: 6, S.TOPIC_EVENTS: 3, "/other/thing": 1})
    assert sorted(p.name for p in out.iterdir()) == ["other_thing.csv", "rig_encoder.csv",
                                                       "rig_events.csv"]
    enc = pd.read_csv(out / "rig_encoder.csv")
    assert list(enc.columns) == [
        "log_time_ns", "publish_time_ns", "sequence", "tick", "t [s]", "counts_1 [counts]",
        "counts_2 [counts]", "q_1 [rad]", "q_2 [rad]", "qd_1 [rad/s]", "qd_2 [rad/s]"]
    want = by_mcap(log_path, S.TOPIC_ENCODER)
    assert enc["log_time_ns"].tolist() == [w[0] for w in want]
    assert enc["publish_time_ns"].tolist() == [w[1] for w in want]
    assert enc["sequence"].tolist() == [w[2] for w in want]
    for col, key, i in (("counts_2 [counts]", "counts", 1), ("q_1 [rad]", "q", 0),
                        ("qd_1 [rad/s]", "qd", 0), ("qd_2 [rad/s]", "qd", 1)):
        assert enc[col].tolist() == [w[3][key][i] for w in want], col  # bit for bit
    assert enc["t [s]"].tolist() == [w[3]["t"] for w in want]
    ev = pd.read_csv(out / "rig_events.csv", keep_default_na=False)
    assert list(ev.columns) == ["log_time_ns", "publish_time_ns", "sequence", "t [s]", "level",
                                "code", "text", "data"]
    assert ev["text"].tolist() == ["x, \"y\"\né"] * 3
    assert [json.loads(d) if d else None for d in ev["data"]] == [None, {"k": 1}, {"k": 2}]
    other = pd.read_csv(out / "other_thing.csv")
    assert list(other.columns) == ["log_time_ns", "publish_time_ns", "sequence", "a", "b_1",
                                   "b_2", "b_3"]  # no units for a channel the format lacks
    assert other.iloc[0, 3:].tolist() == [1.5, 1, 2, 3]


def test_parquet_tables_hold_the_same(log_path, tmp_path):
    pytest.importorskip("pyarrow")
    export_log(read_log(log_path), tmp_path / "csv", "csv")
    result = export_log(read_log(log_path), tmp_path / "pq", "parquet")
    assert result.files[S.TOPIC_ENCODER] == tmp_path / "pq" / "rig_encoder.parquet"
    a = pd.read_csv(tmp_path / "csv" / "rig_encoder.csv")
    b = pd.read_parquet(tmp_path / "pq" / "rig_encoder.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_an_unknown_format_is_refused_before_anything_is_made(log_path, tmp_path):
    with pytest.raises(VsctlError, match=r"^export format 'CSV': expected csv or parquet$"):
        export_log(read_log(log_path), tmp_path / "t", "CSV")
    assert not (tmp_path / "t").exists()


def test_parquet_without_pyarrow_is_one_error(log_path, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow raises ImportError
    with pytest.raises(VsctlError, match=r"^Parquet export needs pyarrow: pip install "
                                         r"'vsctl\[parquet\]'$"):
        export_log(read_log(log_path), tmp_path / "t", "parquet")
    assert not (tmp_path / "t").exists()


def test_a_file_in_the_folders_place_is_refused_and_kept(log_path, tmp_path):
    (tmp_path / "t").write_text("mine")
    with pytest.raises(VsctlError, match=r"/t: exists and is not a folder$"):
        export_log(read_log(log_path), tmp_path / "t", "csv")
    assert (tmp_path / "t").read_text() == "mine"


def test_a_log_of_empty_channels_has_nothing_to_export(tmp_path):
    path = write(tmp_path / "e.mcap", {S.TOPIC_ENCODER: []})
    with pytest.raises(VsctlError, match=r"e\.mcap: no messages to export$"):
        export_log(read_log(path), tmp_path / "t", "csv")
    assert not (tmp_path / "t").exists()


def test_an_existing_table_needs_force_and_nothing_is_written_without_it(log_path, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "rig_events.csv").write_text("mine")
    with pytest.raises(VsctlError, match=r"/out/rig_events\.csv: exists; pass --force to "
                                         r"overwrite it$"):
        export_log(read_log(log_path), out, "csv")
    assert sorted(p.name for p in out.iterdir()) == ["rig_events.csv"]
    assert (out / "rig_events.csv").read_text() == "mine"
    export_log(read_log(log_path), out, "csv", force=True)
    assert len(pd.read_csv(out / "rig_events.csv")) == 3
    assert sorted(p.name for p in out.iterdir()) == ["other_thing.csv", "rig_encoder.csv",
                                                       "rig_events.csv"]


def test_a_table_that_fails_leaves_no_table_and_no_new_folder(log_path, tmp_path, monkeypatch):
    log = read_log(log_path)
    calls = []

    def fail_second(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(self, *args, **kwargs)

    real = pd.DataFrame.to_csv
    monkeypatch.setattr(pd.DataFrame, "to_csv", fail_second)
    with pytest.raises(VsctlError, match=r"/new/deep: cannot be written \(No space left on "
                                         r"device\)$"):
        export_log(log, tmp_path / "new" / "deep", "csv")
    assert not (tmp_path / "new").exists()  # nor the parent made for it
    existing = tmp_path / "mine"
    existing.mkdir()
    (existing / "keep.txt").write_text("x")
    calls.clear()
    with pytest.raises(VsctlError, match="No space left on device"):
        export_log(log, existing, "csv")
    assert sorted(p.name for p in existing.iterdir()) == ["keep.txt"]  # the folder stays


def test_a_folder_that_cannot_be_made_is_one_error(log_path, tmp_path):
    (tmp_path / "f").write_text("a file")
    with pytest.raises(VsctlError, match=r"f/out"):
        export_log(read_log(log_path), tmp_path / "f" / "out", "csv")


def test_the_csv_numbers_read_back_to_the_same_doubles(tmp_path):
    values = [0.1, 1 / 3, 2.0 ** -1074, 1.7976931348623157e308, -0.0, 123456789.12345679]
    path = write(tmp_path / "n.mcap", {S.TOPIC_ENCODER: [
        {**encoder(k), "q": [v, -v]} for k, v in enumerate(values)]})
    export_log(read_log(path), tmp_path / "o", "csv")
    with open(tmp_path / "o" / "rig_encoder.csv", newline="") as f:
        back = list(csv.DictReader(f))  # Python's float() of the text: no parser of pandas'
    assert [float(r["q_1 [rad]"]) for r in back] == values
    assert [math.copysign(1, float(r["q_2 [rad]"])) for r in back] == [
        math.copysign(1, -v) for v in values]


def test_of_several_tables_in_the_way_the_first_is_named(log_path, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("rig_events.csv", "other_thing.csv", "rig_encoder.csv"):
        (out / name).write_text("mine")
    with pytest.raises(VsctlError, match=r"/out/rig_encoder\.csv: exists; pass --force"):
        export_log(read_log(log_path), out, "csv")  # the log's first channel's table
