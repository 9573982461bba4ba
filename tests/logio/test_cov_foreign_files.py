"""Logs cut by a dying recorder, and logs written by another MCAP writer, read as they are —
branches of the linear and the selective reader no other test reached under branch coverage
(docs/testing.md, "Branch coverage"). The foreign copies are the short simulated trial
rewritten with the ``mcap`` library (tests/coverage_logs.py), which puts each channel's record
inside the chunk of its first message: before, a windowed read took that chunk for damaged,
and read none of the messages."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.opcode import Opcode
from mcap.reader import make_reader

from tests.coverage_logs import rewrite_log
from tests.helpers import run
from vsctl.logio.chunks import chunk_payload
from vsctl.logio.reader import scan
from vsctl.logio.select import Selection, parse_time

from .test_damage import records


def _after_second_chunk(data: bytes) -> int:
    """The end of the first record after the log's second chunk (a record boundary)."""
    recs = records(data)
    _, at, length = [r for r in recs if r[0] == Opcode.CHUNK][1]
    nxt = next(r for r in recs if r[1] >= at + 9 + length)
    return nxt[1] + 9 + nxt[2]


def test_a_log_cut_between_two_records_ends_early_and_keeps_what_it_holds(
        short_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = short_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:_after_second_chunk(data)])
    code, out, err = run(["info", str(cut)], capsys)
    assert code == 3
    assert err.startswith(f"vsctl: warning: {cut} is damaged: the file ends early (no footer); "
                          "recovered 2 chunks (total unknown), ")
    assert err.endswith("; results cover only what was read\n") and err.count("\n") == 1
    assert "  file        DAMAGED — the file ends early (no footer)\n" in out
    q = scan(cut).quality
    assert (q.footer, q.stopped_at, q.chunks_read) == (False, None, 2)


def test_a_log_cut_inside_a_record_header_says_where_the_read_stopped(
        short_log: Path, tmp_path: Path, capsys) -> None:
    data = short_log.read_bytes()
    at = _after_second_chunk(data)
    cut = tmp_path / "cut-header.mcap"
    cut.write_bytes(data[:at + 5])  # 5 of a record header's 9 bytes
    code, _out, err = run(["info", str(cut)], capsys)
    assert code == 3
    assert err.startswith(f"vsctl: warning: {cut} is damaged: read stopped at byte {at} (a "
                          "record header cut short by the end of the file); recovered 2 chunks")
    assert scan(cut).quality.chunks_read == 2


def test_the_mcap_magic_alone_is_not_a_log(tmp_path: Path, capsys) -> None:
    path = tmp_path / "magic.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    assert run(["info", str(path)], capsys) == (2, "", f"vsctl: error: {path}: not an MCAP "
                                                      "file\n")


def _chunk_opcodes(path: Path) -> bool:
    """Whether the file's first chunk begins with a schema or channel record (the mcap
    library's layout; vsctl's writer puts them before the chunks)."""
    data = path.read_bytes()
    _, at, length = next(r for r in records(data) if r[0] == Opcode.CHUNK)
    body = chunk_payload(data[at + 9:at + 9 + length])
    return body[0] in (Opcode.SCHEMA, Opcode.CHANNEL)


@pytest.mark.parametrize("select", [
    Selection((), parse_time("--from", "1.2"), parse_time("--to", "1.3")),
    Selection(("/rig/encoder", "/rig/camera"), parse_time("--from", "start"),
              parse_time("--to", "0.8")),
    Selection(("/rig/torque",), parse_time("--from", "2.0"), None),
], ids=["window", "topics-from-start", "topic-to-end"])
def test_a_window_of_a_log_written_by_the_mcap_library_is_read_whole(
        short_log: Path, tmp_path: Path, select: Selection) -> None:
    copy = tmp_path / "mcap-library.mcap"
    if not copy.exists():
        rewrite_log(short_log, copy)
    assert _chunk_opcodes(copy)  # the layout this test is about
    assert not _chunk_opcodes(short_log)
    want = scan(short_log, select=select)
    got = scan(copy, select=select)
    assert got.quality.damage() is None and got.quality.complete
    mine = {c.topic: c for c in want.channels.values() if len(c)}
    theirs = {c.topic: c for c in got.channels.values() if len(c)}
    assert set(theirs) == set(mine) and mine
    for topic, ch in mine.items():
        assert theirs[topic].sequence.tolist() == ch.sequence.tolist(), topic
        assert theirs[topic].publish_time.tolist() == ch.publish_time.tolist(), topic
        assert theirs[topic].data == ch.data, topic
    assert got.window == want.window


def test_info_on_a_window_of_a_log_written_by_the_mcap_library_warns_of_nothing(
        short_log: Path, tmp_path: Path, capsys) -> None:
    copy = rewrite_log(short_log, tmp_path / "mcap-library.mcap")
    code, out, err = run(["info", "--from", "1.2", "--to", "1.3", str(copy)], capsys)
    assert (code, err) == (0, "")
    assert "  file        complete\n" in out
    assert "  /rig/encoder            101   1000.00 Hz     0  vsctl.EncoderSample\n" in out


def test_a_window_without_a_channels_messages_names_the_window(short_log: Path,
                                                               tmp_path: Path,
                                                               capsys) -> None:
    hole = rewrite_log(short_log, tmp_path / "hole.mcap",
                       edit=lambda topic, n, m: None if topic == "/rig/encoder"
                       and 1.0 <= m["t"] < 2.0 else m)
    code, out, err = run(["velocity", "--json", "--method", "savgol", "--from", "1.2",
                          "--to", "1.3", str(hole)], capsys)
    assert (code, out) == (2, "")
    assert err == (f"vsctl: error: {hole}: no /rig/encoder message in the window 1.200–1.300 s "
                   "of a 3.000 s trial (--from 1.2 --to 1.3), and velocity estimation needs "
                   "it\n")


def test_a_topic_vsctl_log_1_does_not_define_is_exported_without_units(short_log: Path,
                                                                       tmp_path: Path,
                                                                       capsys) -> None:
    with open(short_log, "rb") as f:
        stats = make_reader(f).get_summary()
    assert stats is not None and stats.statistics is not None
    t0 = stats.statistics.message_start_time
    lab = [(t0 + k * 500_000_000, {"t": k * 0.5, "celsius": 21.0 + 0.25 * k})
           for k in range(6)]
    path = rewrite_log(short_log, tmp_path / "lab.mcap", extra=("/lab/temperature", lab))
    code, out, _ = run(["export", "-O", str(tmp_path / "tables"), str(path)], capsys)
    assert code == 0 and "/lab/temperature           6 rows → " in out
    lines = (tmp_path / "tables" / "lab_temperature.csv").read_text().splitlines()
    assert lines[0] == "log_time_ns,publish_time_ns,sequence,t,celsius"  # no [unit]
    assert lines[1:] == [f"{t},{t},{k},{k * 0.5},{21.0 + 0.25 * k}"
                         for k, (t, _) in enumerate(lab)]
    encoder = (tmp_path / "tables" / "rig_encoder.csv").read_text().splitlines()[0]
    assert "t [s]" in encoder  # the channels vsctl-log/1 defines keep theirs


def test_a_window_of_a_log_without_rig_time_cannot_be_placed(short_log: Path, tmp_path: Path,
                                                             capsys) -> None:
    with open(short_log, "rb") as f:
        stats = make_reader(f).get_summary()
    assert stats is not None and stats.statistics is not None
    t0 = stats.statistics.message_start_time
    # the trial's metadata, and one foreign channel whose messages carry no rig time t
    lab = [(t0 + k * 500_000_000, {"celsius": 21.0 + 0.25 * k}) for k in range(6)]
    path = rewrite_log(short_log, tmp_path / "no-t.mcap", edit=lambda topic, n, m: None,
                       extra=("/lab/temperature", lab))
    assert run(["info", "--from", "1.0", "--to", "2.0", str(path)], capsys) == (
        2, "", f"vsctl: error: {path}: no message with a rig time t: a window cannot be "
               "placed\n")
