"""Every command's exit codes (docs/cli.md): 0 done, 1 the analysis says no, 2 an error (one
``vsctl: error:`` line), 3 damaged input read in part."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from tests.helpers import run
from vsctl.cli.main import COMMANDS

SHORT = ["--set", "trajectory.pd_init_s=0.5"]
BAD_SET = ["--set", "robot.m=[-1,2]"]


def one_error_line(err: str) -> bool:
    return err.startswith("vsctl: error: ") and err.count("\n") == 1 and "Traceback" not in err


# ---- 2: usage errors, from click, are one line too (#17 item 13) ----

@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_unknown_option_is_one_line_and_exit_2(command, capsys):
    args = ["rig", "serve"] if command == "rig" else [command]
    code, out, err = run([*args, "--no-such-option"], capsys)
    assert code == 2 and out == ""
    assert err == f"vsctl: error: No such option '--no-such-option' (see vsctl {' '.join(args)}" \
                  " --help)\n"


@pytest.mark.parametrize("args", [["info"], ["replay"], ["velocity"], ["report"],
                                  ["identify-friction"], ["check-sliding"], ["export"],
                                  ["calibrate-camera"], ["recover"], ["sweep"], ["batch"]])
def test_a_missing_argument_is_one_line_and_exit_2(args, capsys):
    code, _, err = run(args, capsys)
    assert code == 2 and one_error_line(err) and "Missing argument" in err


def test_an_unknown_command_is_one_line_and_exit_2(capsys):
    code, _, err = run(["simulat"], capsys)
    assert code == 2 and one_error_line(err)
    assert "no such command 'simulat' (did you mean 'simulate'?)" in err


def test_a_bad_choice_is_one_line_and_exit_2(capsys):
    code, _, err = run(["simulate", "--experiment", "circle", "-o", "x.mcap"], capsys)
    assert code == 2 and one_error_line(err) and "'circle' is not one of" in err


# ---- 2: configuration errors on every command that uses a configuration ----

@pytest.mark.parametrize("command", ["replay", "velocity", "check-sliding", "calibrate-camera",
                                     "report", "identify-friction"])
def test_set_applies_over_the_logs_configuration_and_a_bad_value_exits_2(command, short_log,
                                                                         tmp_path, capsys):
    code, _, err = run([command, str(short_log), *BAD_SET, "-q"], capsys)  # -q: no progress
    assert code == 2 and one_error_line(err)
    assert "config key robot.m[0]: got -1, expected a positive number (kg)" in err


def test_simulate_and_record_refuse_a_bad_set_value(tmp_path, capsys):
    for command in ("simulate", "record"):
        code, _, err = run([command, "-o", str(tmp_path / "x.mcap"), *BAD_SET], capsys)
        assert code == 2 and one_error_line(err), command
    assert list(tmp_path.iterdir()) == []


# ---- 2: an input that cannot be used; an output in the way ----

@pytest.mark.parametrize("command", ["info", "replay", "velocity", "check-sliding",
                                     "calibrate-camera", "identify-friction", "report"])
def test_a_missing_log_exits_2(command, tmp_path, capsys):
    missing = tmp_path / "missing.mcap"
    code, _, err = run([command, str(missing)], capsys)
    assert code == 2 and err == f"vsctl: error: {missing}: no such file\n"


def test_export_and_recover_refuse_a_foreign_file_with_exit_2(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89PNG not a log at all" * 10)
    code, _, err = run(["export", str(junk), "-O", str(tmp_path / "t")], capsys)
    assert code == 2 and one_error_line(err)
    code, _, err = run(["recover", str(junk), "-o", str(tmp_path / "r.mcap")], capsys)
    assert code == 2 and one_error_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.mcap"]


def test_an_existing_output_needs_force_exit_2(short_log, tmp_path, capsys):
    out = tmp_path / "v.csv"
    out.write_text("mine")
    code, _, err = run(["velocity", str(short_log), "-o", str(out)], capsys)
    assert code == 2 and err == f"vsctl: error: {out}: exists; pass --force to overwrite it\n"
    assert out.read_text() == "mine"


@pytest.mark.parametrize("command", [["report"], ["replay"], ["replay", "--closed-loop"]])
def test_an_existing_output_is_refused_before_the_log_is_read(command, short_log, tmp_path,
                                                               capsys, monkeypatch):
    out = tmp_path / ("r.pdf" if command == ["report"] else "r.mcap")
    out.write_bytes(b"mine")

    def unread(*args: object, **kwargs: object) -> None:
        raise AssertionError("the log was read before the output was checked")

    monkeypatch.setattr("vsctl.logio.reader.read_log", unread)
    code, _, err = run([command[0], str(short_log), *command[1:], "-o", str(out)], capsys)
    assert code == 2 and err == f"vsctl: error: {out}: exists; pass --force to overwrite it\n"
    assert out.read_bytes() == b"mine"


# ---- outputs: extensions and stdout ----

def test_report_refuses_a_png_name_before_any_work(short_log, tmp_path, capsys):
    code, _, err = run(["report", str(short_log), "-o", str(tmp_path / "out.png")], capsys)
    assert code == 2 and one_error_line(err) and "out.png: expected a .pdf file name" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args", [["report", "LOG", "-o", "-"], ["simulate", "-o", "-"],
                                  ["replay", "LOG", "-o", "-"], ["recover", "LOG", "-o", "-"]])
def test_stdout_is_refused_for_binary_outputs(args, short_log, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run([str(short_log) if a == "LOG" else a for a in args], capsys)
    assert code == 2 and one_error_line(err)
    assert not (tmp_path / "-").exists()


def test_velocity_writes_its_csv_to_stdout(short_log, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(["velocity", str(short_log), "--method", "rig", "-o", "-"], capsys)
    assert code == 0 and not (tmp_path / "-").exists()
    lines = out.splitlines()
    assert lines[0] == "tick,t [s],qd_1 [rad/s],qd_2 [rad/s]" and len(lines) == 3001
    assert lines[2].split(",")[1] == "0.001"  # shortest repr, not 0.0010000000000000000208


def test_velocity_refuses_stdout_together_with_json(short_log, capsys):
    code, _, err = run(["velocity", str(short_log), "-o", "-", "--json"], capsys)
    assert code == 2 and one_error_line(err) and "--json" in err


# ---- record and simulate: durations, speed ----

@pytest.mark.parametrize("value", ["inf", "nan", "0", "-1", "1e9", "soon"])
def test_a_duration_must_be_finite_positive_and_at_most_an_hour(value, tmp_path, capsys):
    for command in ("record", "simulate"):
        code, _, err = run([command, "--duration", value, "-o", str(tmp_path / "x.mcap")],
                           capsys)
        assert code == 2 and one_error_line(err) and "--duration" in err, (command, value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("args", "line"), [
    (["-q", "-v"], "-q and -v: give one of them"),
    (["--speed", "2"], "--speed paces the live view: it needs --live"),
    (["--live", "0", "--speed", "fast"], "--speed fast: expected a number > 0 or 'max'"),
    (["--live", "0", "--speed", "0"], "--speed 0: expected a number > 0 or 'max'")])
def test_simulate_refuses_bad_progress_and_speed_options(args, line, tmp_path, capsys):
    code, _, err = run(["simulate", *args, "-o", str(tmp_path / "x.mcap")], capsys)
    assert code == 2 and err == f"vsctl: error: {line}\n"
    assert list(tmp_path.iterdir()) == []


def test_record_refuses_speed_max_with_a_rig_daemon(tmp_path, capsys):
    code, _, err = run(["record", "--rig", "127.0.0.1:7411", "--speed", "max", "-o",
                        str(tmp_path / "x.mcap")], capsys)
    assert code == 2 and one_error_line(err) and "--speed max" in err


# ---- optional extras ----

def test_sweep_and_batch_without_dask_say_how_to_install_it(short_log, tmp_path, capsys,
                                                              monkeypatch):
    monkeypatch.setitem(sys.modules, "dask", None)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    spec = Path(__file__).parents[2] / "fixtures" / "sweep-small.toml"
    code, _, err = run(["sweep", str(spec), "-o", str(tmp_path / "s.csv")], capsys)
    assert code == 2 and err == ("vsctl: error: vsctl sweep runs on Dask, an optional extra that "
                                 "is not installed: install vsctl with its dask extra (in the "
                                 "clone: pip install -e '.[dask]')\n")
    code, _, err = run(["batch", "info", str(short_log), "-o", str(tmp_path / "b.csv")], capsys)
    assert code == 2 and one_error_line(err)
    assert err.startswith("vsctl: error: vsctl batch runs on Dask") and "'.[dask]'" in err


# ---- 0 and 1 ----

def test_open_loop_replay_exits_0_when_it_reproduces_and_1_when_it_diverges(short_log, capsys):
    code, out, _ = run(["replay", str(short_log), "-q"], capsys)
    assert code == 0 and "reproduces the logged torques" in out
    code, out, _ = run(["replay", str(short_log), "-q", "--set", "controller.kd=[10,1]"],
                       capsys)
    assert code == 1 and "first divergence at tick" in out


def test_batch_exits_1_when_a_log_failed_and_names_it(short_log, tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a log")
    out = tmp_path / "b.csv"
    code, text, err = run(["batch", "info", str(short_log), str(junk), "-o", str(out),
                           "--workers", "1", "--json", "-q"], capsys)
    assert code == 1, err
    import orjson

    doc = orjson.loads(text)
    assert doc["logs"] == 2 and doc["failed"] == [str(junk)]
    code, _, err = run(["batch", "info", str(short_log), "-o", str(out), "--force",
                        "--workers", "1", "-q"], capsys)
    assert code == 0, err


@pytest.mark.parametrize("args", [["info", "LOG"], ["velocity", "LOG", "--method", "rig"],
                                  ["export", "LOG", "-O", "OUT"],
                                  ["recover", "LOG", "-o", "OUT/r.mcap"]])
def test_reading_commands_exit_0_on_a_complete_log(args, short_log, tmp_path, capsys):
    argv = [str(short_log) if a == "LOG" else a.replace("OUT", str(tmp_path)) for a in args]
    code, _, err = run(argv, capsys)
    assert code == 0, err


def test_json_on_every_command_that_prints_results():
    from click import Context

    from vsctl.cli.main import cli

    ctx = Context(cli)
    printing = ["simulate", "info", "replay", "velocity", "identify-friction", "report",
                "export", "check-sliding", "calibrate-camera", "record", "recover", "sweep",
                "batch", "demo"]
    for name in printing:
        command = cli.get_command(ctx, name)
        assert command is not None
        assert "--json" in {o for p in command.params for o in p.opts}, name


def test_record_on_the_built_in_rig_exits_0_and_prints_json(tmp_path, capsys):
    import orjson

    out = tmp_path / "r.mcap"
    code, text, err = run(["record", "-o", str(out), "--duration", "1.5", "--speed", "max",
                           "--json", "-q", *SHORT], capsys)
    assert code == 0, err
    doc = orjson.loads(text)
    assert doc["reason"] == "complete" and doc["lost"] == 0
    assert doc["counts"]["/rig/encoder"] == 1500 and out.exists()


def test_recover_exits_3_when_data_was_lost(short_log, tmp_path, capsys):
    cut = tmp_path / "cut.mcap"
    data = short_log.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    code, text, err = run(["recover", str(cut), "-o", str(tmp_path / "fixed.mcap"), "--json"],
                          capsys)
    assert code == 3, err
    import orjson

    assert orjson.loads(text)["complete"] is False


def test_identify_friction_writes_its_toml_fragment_to_stdout(sweep_log, tmp_path, capsys,
                                                              monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["identify-friction", str(sweep_log), "-o", "-", "-q"], capsys)
    assert code == 0, err
    assert out.startswith("# LuGre friction identified by vsctl identify-friction")
    assert "[friction]" in out and not (tmp_path / "-").exists()


def test_info_shows_the_event_texts(short_log, capsys):
    code, out, _ = run(["info", str(short_log)], capsys)
    assert code == 0
    start = next(line for line in out.splitlines() if "trial-start" in line)
    assert "simulated trial of 3 s" in start and start.split()[:2] == ["0.000", "s"]


def test_identify_friction_on_a_cut_sweep_warns_and_exits_3(tmp_path, capsys):
    sweep = Path(__file__).parents[2] / "firmware_logs" / "sim-friction-sweep.mcap"
    cut = tmp_path / "cut.mcap"
    data = sweep.read_bytes()
    cut.write_bytes(data[: len(data) * 7 // 10])  # joint 1's plateaus come first and survive
    code, out, err = run(["identify-friction", str(cut), "--joint", "1", "-q"], capsys)
    assert code == 3, err
    assert err.startswith(f"vsctl: warning: {cut} is damaged") and err.count("\n") == 1
    assert "joint 1:" in out


def test_calibrate_camera_exits_0_on_a_complete_log(short_log, capsys):
    code, out, err = run(["calibrate-camera", str(short_log), "--json", "-q"], capsys)
    assert code == 0, err
    import orjson

    assert orjson.loads(out)["frames"] > 0


@pytest.mark.parametrize("inherited", ["", "import signal; signal.signal(signal.SIGINT, "
                                                "signal.SIG_IGN); "])
def test_rig_serve_stopped_by_a_sigint_sent_as_it_listens_exits_0(inherited):
    """Ctrl-C stops the daemon cleanly, also when it inherited SIGINT ignored (a job a script
    starts in the background, POSIX), where a SIGINT it does not catch yet is lost: it catches
    it before it says it listens."""
    import re
    import signal
    import subprocess

    code = inherited + "from vsctl.cli.main import program; program()"
    proc = subprocess.Popen([sys.executable, "-c", code, "rig", "serve", "--sim", "--port", "0"],
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        assert re.search(r"127\.0\.0\.1:\d+", proc.stderr.readline())
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 0
        rest = proc.stderr.read()
        assert "stopping" in rest and "Traceback" not in rest
    finally:
        if proc.poll() is None:
            proc.kill()

