"""--topics and --from/--to on every reading command: the same options, one error line and exit
2 for a bad selection, and what the window means said where it changes an answer."""

from __future__ import annotations

import json

import click
import pytest

from tests.helpers import run
from vsctl.cli.main import cli

from .test_exit_codes import one_error_line

READING = ["info", "export", "report", "velocity", "check-sliding"]


@pytest.mark.parametrize("command", READING)
def test_every_reading_command_has_the_same_selection_options(command):
    ctx = click.Context(cli, info_name="vsctl")
    cmd = cli.get_command(ctx, command)
    assert cmd is not None
    opts = {o.opts[0]: o for o in cmd.params if isinstance(o, click.Option)}
    for name in ("--topics", "--from", "--to"):
        assert name in opts, (command, name)
    assert opts["--topics"].multiple


@pytest.mark.parametrize("command", READING)
@pytest.mark.parametrize(("selection", "message"), [
    (["--from", "nowhere"], "no event 'nowhere' in the log"),
    (["--from", "2", "--to", "1"], "the window is empty"),
    (["--to", "99"], "after the trial's end"),
    (["--topics", "/no/such*"], "matches no topic of the log"),
    (["--from", "5s"], "expected seconds from the trial start"),
])
def test_a_bad_selection_is_one_error_line_and_exit_2(short_log, tmp_path, capsys, command,
                                                      selection, message):
    extra = {"export": ["-O", str(tmp_path / "t")], "report": ["-o", str(tmp_path / "r.pdf")],
             "check-sliding": ["--no-predict"]}.get(command, [])
    code, _, err = run([command, str(short_log), *extra, *selection], capsys)
    assert code == 2 and one_error_line(err) and message in err, err


def test_info_says_how_many_chunks_it_read_and_which_window(short_log, capsys):
    code, out, _ = run(["info", str(short_log), "--from", "1", "--to", "1.5"], capsys)
    assert code == 0
    assert "window      1.000–1.500 s of a 3.000 s trial (--from 1 --to 1.5)" in out
    assert "RMS, last 10 s of the window" in out
    assert "torque terms not determined: the open-loop replay runs the controller from the " \
           "trial's first tick, and the window starts at 1.000 s" in out
    code, out, _ = run(["info", str(short_log), "--json", "--topics", "/rig/events"], capsys)
    doc = json.loads(out)
    assert doc["read"]["topics"] == ["/rig/events"] and doc["read"]["chunks_read"] == 2
    assert doc["read"]["chunks_read"] + doc["read"]["chunks_skipped"] == \
        doc["read"]["chunks_total"]


def test_export_writes_only_the_selected_channels_and_the_windows_rows(short_log, tmp_path,
                                                                       capsys):
    out_dir = tmp_path / "tables"
    code, out, _ = run(["export", str(short_log), "-O", str(out_dir), "--json",
                        "--topics", "/rig/encoder,/rig/camera", "--from", "pd-end",
                        "--to", "pd-end+1"], capsys)
    assert code == 0
    doc = json.loads(out)
    assert set(doc) == {"/rig/encoder", "/rig/camera"}
    assert doc["/rig/encoder"]["rows"] == 1001 and doc["/rig/camera"]["rows"] == 31  # 0.5-1.5 s


def test_the_rig_velocity_method_needs_the_window_to_start_at_the_trial_start(short_log,
                                                                             capsys):
    code, _, err = run(["velocity", str(short_log), "--method", "rig", "--from", "1"], capsys)
    assert code == 2 and "needs the window to start at the trial start" in err
    code, out, _ = run(["velocity", str(short_log), "--method", "rig", "--to", "1"], capsys)
    assert code == 0 and "RMS difference from the logged qd 0, 0 rad/s" in out


def test_check_sliding_on_a_window_judges_the_window_and_needs_no_predict(short_log, capsys):
    code, _, err = run(["check-sliding", str(short_log), "--from", "1"], capsys)
    assert code == 2 and "give --no-predict" in err
    code, out, _ = run(["check-sliding", str(short_log), "--from", "1", "--no-predict"], capsys)
    assert code in (0, 1)
    assert out.startswith("sliding condition on the window 1.000–3.000 s of a 3.000 s trial")
    assert "reaching: not determined — the window starts 0.500 s after the servo start" in out


def test_a_report_of_a_window_says_what_its_rows_mean(short_log):
    from vsctl.logio.reader import read_log
    from vsctl.logio.select import selection
    from vsctl.report import _window_notes

    late = read_log(short_log, select=selection(start="1", end="2.5"))
    notes = _window_notes("short", late)
    assert notes[0].startswith("short: only 1.000–2.500 s of the 3.000 s trial read")
    assert "'reaching' is the window's first entry" in notes[1]
    assert all(len(n) <= 170 for n in notes)  # what the summary page shows of a note
    early = read_log(short_log, select=selection(end="2"))
    assert len(_window_notes("short", early)) == 1  # from the start: the reaching is the trial's
    assert _window_notes("short", read_log(short_log)) == []


def test_a_report_refuses_a_window_on_friction_logs(sweep_log, tmp_path, capsys):
    code, _, err = run(["report", str(sweep_log), "-q", "--from", "1", "-o",
                        str(tmp_path / "f.pdf")], capsys)
    assert code == 2 and one_error_line(err)
    assert "identified from the whole experiment" in err


def test_info_does_not_call_unread_events_none(short_log, capsys):
    code, out, _ = run(["info", str(short_log), "--topics", "/rig/encoder"], capsys)
    assert code == 0 and "events      not read (--topics)" in out
