"""A drawing process started before the logs are read draws the same report, hands back its
errors, ends however the report ends, and leaves the computing process without matplotlib."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from pypdf import PdfReader

import vsctl.report as report_pkg
from tests.helpers import run
from vsctl import processes
from vsctl.errors import ConfigError
from vsctl.logio import read_log
from vsctl.report import build, drawer, make_report
from vsctl.report import pdf as report_pdf


def _texts(path: Path) -> list[str]:
    return [page.extract_text() for page in PdfReader(path).pages]


def test_a_report_drawn_by_the_early_process_has_the_same_pages(short_log: Path,
                                                                 tmp_path: Path):
    here = make_report([read_log(short_log)], tmp_path / "here.pdf")
    proc = drawer.DrawingProcess()
    try:
        there = make_report([read_log(short_log)], tmp_path / "there.pdf", drawer=proc)
        with pytest.raises(processes.ForkedError, match="takes no more requests"):
            proc.draw(tmp_path / "again.pdf", there.content)  # one report a process
    finally:
        proc.stop()
    assert there.records == here.records and there.pages == here.pages
    assert _texts(tmp_path / "there.pdf") == _texts(tmp_path / "here.pdf")
    assert len(PdfReader(tmp_path / "there.pdf").outline) == len(here.pages)
    assert proc.exitcode == 0


def test_an_error_in_the_drawing_process_is_raised_here_and_leaves_no_pdf(
        short_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    def broken(path: Path, rep: object) -> None:
        raise report_pdf.EmptyAxesError("report page 'Torques' has an axes without data")

    monkeypatch.setattr(report_pdf, "write_pdf", broken)  # the fork inherits it
    with _forced(monkeypatch) as proc:
        assert proc is not None
        with pytest.raises(report_pdf.EmptyAxesError, match="Torques"):
            make_report([read_log(short_log)], tmp_path / "r.pdf", drawer=proc)
    assert not list(tmp_path.iterdir())
    assert proc.exitcode == 0


def test_the_modules_it_is_told_to_prepare_are_imported_there_before_the_report(
        short_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    assert "json.tool" not in sys.modules  # so that the fork cannot have inherited it

    def telling(path: Path, rep: object) -> None:
        raise RuntimeError(f"json.tool imported: {'json.tool' in sys.modules}")

    monkeypatch.setattr(report_pdf, "write_pdf", telling)  # the fork inherits it
    with _forced(monkeypatch) as proc:
        assert proc is not None
        proc.prepare(["json.tool"])
        with pytest.raises(RuntimeError, match=r"json\.tool imported: True"):
            make_report([read_log(short_log)], tmp_path / "r.pdf", drawer=proc)
    assert "json.tool" not in sys.modules


def test_a_module_it_cannot_prepare_is_raised_here_when_the_report_is_drawn(
        short_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    with _forced(monkeypatch) as proc:
        assert proc is not None
        proc.prepare(["vsctl.no_such_module"])
        with pytest.raises(ModuleNotFoundError, match=r"vsctl\.no_such_module"):
            make_report([read_log(short_log)], tmp_path / "r.pdf", drawer=proc)
    assert not list(tmp_path.iterdir())
    assert proc.exitcode == 0


@pytest.mark.parametrize("friction", [True, False])
def test_friction_pages_have_the_drawing_process_import_the_identification_first(
        friction: bool, short_log: Path, presliding_log: Path, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch):
    """Their classes are unpickled there: imported while this process identifies."""
    calls: list[str] = []

    class Spy:
        def prepare(self, modules: list[str]) -> None:
            calls.append(f"prepare {modules}")

        def draw(self, path: Path, rep: object) -> list[object]:
            calls.append("draw")
            path.write_bytes(b"")
            return []

    monkeypatch.setattr(report_pkg, "build",
                        lambda logs, computed, twin_plant=None: calls.append("build"))
    log = read_log(presliding_log if friction else short_log)
    make_report([log], tmp_path / "r.pdf", drawer=Spy())  # type: ignore[arg-type]
    prepared = ["prepare ['vsctl.analysis.friction']"] if friction else []
    assert calls == [*prepared, "build", "draw"]


def _forced(monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    monkeypatch.setenv(processes.JOBS_ENV, "2")
    return drawer.drawing_process()


def test_a_drawing_process_given_nothing_ends_with_the_block(monkeypatch: pytest.MonkeyPatch):
    with pytest.raises(ValueError, match="bad log"), _forced(monkeypatch) as proc:
        assert proc is not None
        raise ValueError("bad log")
    assert proc.exitcode is not None


@pytest.mark.parametrize(("value", "parallel"), [("1", False), ("2", True)])
def test_the_jobs_variable_overrides_the_load_rule(monkeypatch: pytest.MonkeyPatch,
                                                    value: str, parallel: bool):
    monkeypatch.setenv(processes.JOBS_ENV, value)
    assert processes.second_core_free() is parallel
    with drawer.drawing_process() as proc:
        assert (proc is not None) is parallel
    assert report_pdf.drawing_jobs(9) == (2 if parallel else 1)


def test_a_bad_jobs_value_is_one_error_line(short_log: Path, tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]):
    monkeypatch.setenv(processes.JOBS_ENV, "many")
    with pytest.raises(ConfigError, match="expected 1"):
        processes.second_core_free()
    code, _, err = run(["report", str(short_log), "-o", str(tmp_path / "r.pdf")], capsys)
    assert code == 2 and err.strip().splitlines() == [
        "vsctl: error: VSCTL_REPORT_JOBS='many': expected 1 (draw in one process) or 2 (in "
        "two, whatever the load)"]


def test_the_command_with_a_drawing_process_never_imports_matplotlib_here(short_log: Path,
                                                                          tmp_path: Path):
    script = ("import atexit, sys\nfrom vsctl.cli.main import main\n"
              "atexit.register(lambda: print('matplotlib here:', 'matplotlib' in sys.modules))\n"
              f"main(['report', {str(short_log)!r}, '-o', {str(tmp_path / 'r.pdf')!r}, '-q'])\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=True, env={**_env(), processes.JOBS_ENV: "2"})
    assert "matplotlib here: False" in done.stdout
    assert len(PdfReader(tmp_path / "r.pdf").pages) == len(
        report_pdf.pages_of(build([read_log(short_log)])))


def _env() -> dict[str, str]:
    import os

    return dict(os.environ)


def test_a_process_with_other_threads_draws_in_itself_unless_told(
        monkeypatch: pytest.MonkeyPatch):
    import threading

    monkeypatch.delenv(processes.JOBS_ENV, raising=False)
    monkeypatch.setattr(processes.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    monkeypatch.setattr(processes.os, "cpu_count", lambda: 2)
    assert processes.second_core_free() is (threading.active_count() == 1)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert not processes.second_core_free()
        monkeypatch.setenv(processes.JOBS_ENV, "2")
        assert processes.second_core_free()
    finally:
        stop.set()
        other.join()
