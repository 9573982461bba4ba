"""``vsctl report LOG`` without ``-o`` writes reports/<log's name>.pdf in the working
directory, making the reports folder where it is missing, and takes the folder back when no
report was written into it."""

from __future__ import annotations

from pathlib import Path

import pytest
from pypdf import PdfReader

from tests.helpers import run


def test_a_report_without_o_in_a_fresh_directory_makes_the_reports_folder(
        short_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("VSCTL_REPORT_JOBS", "1")
    code, out, err = run(["report", str(short_log), "-q"], capsys)
    assert code == 0, err
    pdf = tmp_path / "reports" / f"{short_log.stem}.pdf"
    assert out.startswith(f"wrote {Path('reports') / pdf.name}: ")
    assert len(PdfReader(pdf).pages) > 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reports"]
    code, _, err = run(["report", str(short_log), "-q"], capsys)  # the folder exists now
    assert code == 2 and err.strip() == (f"vsctl: error: {Path('reports') / pdf.name}: exists; "
                                         "pass --force to overwrite it")


def test_a_report_that_fails_leaves_no_reports_folder_behind(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.mcap").write_bytes(b"not an mcap file")
    code, _, err = run(["report", "bad.mcap", "-q"], capsys)
    assert code == 2 and err.startswith("vsctl: error: ") and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == [tmp_path / "bad.mcap"]


def test_the_help_says_where_the_report_goes_without_o(capsys: pytest.CaptureFixture[str]):
    code, out, _ = run(["report", "--help"], capsys)
    assert code == 0
    assert "reports/<first log's name>.pdf in the working directory" in " ".join(out.split())
    assert "made if it is missing" in " ".join(out.split())
