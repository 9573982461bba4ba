"""What a newcomer meets in the first hour: help, suggestions, counts in English, closing hints
that name the command as it was run, and one meaning per kind of line."""

import re
import sys
from pathlib import Path

import pytest

from tests.helpers import run
from vsctl.cli.main import COMMANDS, invoked_as

DOCS = Path(__file__).parents[2] / "docs"


def test_vsctl_help_shows_the_commands_and_help_command_shows_one(capsys):
    code, out, _ = run(["help"], capsys)
    assert code == 0 and "Commands:" in out
    assert all(name in out for name in COMMANDS)
    code, out, _ = run(["help", "info"], capsys)
    assert code == 0 and out.startswith("Usage: vsctl info [OPTIONS] LOG")
    code, out, _ = run(["help", "rig", "serve"], capsys)
    assert code == 0 and out.startswith("Usage: vsctl rig serve [OPTIONS]")
    code, _, err = run(["help", "simlate"], capsys)
    assert code == 2 and err == ("vsctl: error: no such command 'simlate' (did you mean "
                                 "'simulate'?) (see vsctl --help)\n")


def test_a_mistyped_command_gets_a_suggestion(capsys):
    code, _, err = run(["simlate"], capsys)
    assert code == 2 and err == ("vsctl: error: no such command 'simlate' (did you mean "
                                 "'simulate'?) (see vsctl --help)\n")
    code, _, err = run(["zzz"], capsys)
    assert code == 2 and err == "vsctl: error: no such command 'zzz' (see vsctl --help)\n"


def test_a_mistyped_table_lists_the_tables_and_suggests_one(tmp_path, capsys):
    code, _, err = run(["simulate", "-o", str(tmp_path / "x.mcap"), "--set",
                        "controler.kd=[10,1]"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("vsctl: error: --set controler.kd: controler is not a configuration "
                          "table; did you mean 'controller'? (tables: camera, controller, ")
    code, _, err = run(["simulate", "-o", str(tmp_path / "x.mcap"), "--set",
                        "controller.kdd=[10,1]"], capsys)
    assert code == 2 and "unknown key; did you mean 'kd'? (known keys in controller: " in err
    code, _, err = run(["simulate", "-o", str(tmp_path / "x.mcap"), "--set",
                        "experiments.friction_swep.speeds=5"], capsys)
    assert "did you mean 'friction_sweep'? (tables in experiments: bristle, friction_sweep," in err


def test_records_summary_labels_its_wall_time_and_counts_in_english(tmp_path, capsys):
    code, out, err = run(["record", "-o", str(tmp_path / "r.mcap"), "--duration", "1.5",
                          "--speed", "max", "-q", "--set", "trajectory.pd_init_s=0.5"], capsys)
    assert code == 0, err
    assert re.search(r"\(complete, wall time \d+\.\d s, 0 reconnects, no samples lost\)", out)


def test_the_docs_tie_each_kind_of_line_to_its_exit_code():
    """exit 2: ``vsctl: error:``; exit 1 of an early recording: ``vsctl: incomplete:``."""
    text = (DOCS / "cli.md").read_text("utf-8")
    (row2,) = [ln for ln in text.splitlines() if ln.startswith("| 2 |")]
    (row1,) = [ln for ln in text.splitlines() if ln.startswith("| 1 |")]
    assert "`vsctl: error: ...`" in row2 and "`vsctl: incomplete: ...`" in row1
    assert "vsctl: error" not in row1


def test_closing_hints_name_the_command_as_it_was_run(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [".venv/bin/vsctl", "record"])
    assert invoked_as() == ".venv/bin/vsctl"
    code, _, err = run(["record", "--rig", "127.0.0.1:7411", "--speed", "max", "-o", "x.mcap"],
                       capsys)
    assert code == 2 and "(.venv/bin/vsctl rig serve --sim --speed max)" in err
    code, _, err = run(["simlate"], capsys)
    assert err.endswith("(see .venv/bin/vsctl --help)\n")
    monkeypatch.setattr(sys, "argv", ["/usr/bin/python3", "-c"])
    assert invoked_as() == "vsctl"


@pytest.mark.parametrize("unit, n, text", [("phase", 8, "8 phases"), ("log", 2, "2 logs"),
                                           ("table", 6, "6 tables"), ("case", 1, "1 case")])
def test_progress_counts_are_english(unit, n, text):
    from vsctl.progress import count

    assert count(n, unit) == text


def test_the_readme_installs_twice_at_the_top_and_never_in_the_tour():
    """Two set-up commands, both complete; the tour needs no third install (the second's
    [test] extra brings the optional extras the tour uses)."""
    text = (DOCS.parent / "README.md").read_text("utf-8")
    installs = [ln for ln in text.splitlines() if "pip install" in ln and "apt-get" not in ln]
    assert installs == [
        "python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/vsctl demo",
        "python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/python -m "
        "pytest"]
    import tomllib

    extras = tomllib.loads((DOCS.parent / "pyproject.toml").read_text("utf-8"))[
        "project"]["optional-dependencies"]
    test_extra = " ".join(extras["test"])
    assert all(dep.split(">")[0] in test_extra for dep in extras["dask"] + extras["live"])


def test_a_mistyped_table_in_a_file_gets_a_suggestion(tmp_path, capsys):
    bad = tmp_path / "rig.toml"
    bad.write_text("[controler]\nkd = [10, 1]\n")
    code, _, err = run(["simulate", "-c", str(bad), "-o", str(tmp_path / "x.mcap")], capsys)
    assert code == 2 and err.startswith("vsctl: error: config key controler: unknown key; did "
                                        "you mean 'controller'? (known keys in the top level: ")


def test_the_tour_s_replay_runs_in_a_fresh_process():
    """``vsctl replay`` as the README's tour runs it, in a process that has imported nothing
    of vsctl before (vsctl's package lends its Python API's names, ``replay`` among them)."""
    import subprocess

    log = DOCS.parent / "firmware_logs" / "sim-circle-sosm-friction.mcap"
    done = subprocess.run([sys.executable, "-c", "from vsctl.cli.main import program; "
                           "program()", "replay", str(log), "--json"], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr


def test_the_recorders_salvage_hints_name_the_command_as_it_was_run(monkeypatch, capsys,
                                                                     tmp_path):
    from pathlib import Path

    from vsctl.record import WRITE_FAILED, RecordResult

    monkeypatch.setattr(sys, "argv", [".venv/bin/vsctl", "record"])
    out = tmp_path / "trial.mcap"
    out.with_name("trial.mcap.partial").write_bytes(b"kept")
    code, _, err = run(["record", "-o", str(out)], capsys)
    assert code == 2 and f"`.venv/bin/vsctl recover {out}.partial -o FILE`" in err
    result = RecordResult(Path("t.mcap.partial"), {}, 0, next(iter(WRITE_FAILED)), 0, 1.0,
                          planned_ticks=10, produced_ticks=5, received_ticks=5, rig_time=0.5,
                          planned_s=1.0, detail={"write": "disk full"}, program=".venv/bin/vsctl")
    assert "`.venv/bin/vsctl recover t.mcap.partial -o FILE`" in result.outcome()
