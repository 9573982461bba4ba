"""``vsctl report``, ``vsctl export`` and ``vsctl demo``."""

from pathlib import Path

import pandas as pd
from pypdf import PdfReader

from tests.helpers import run
from vsctl.logio import read_log
from vsctl.logio import schemas as S


def pdf_text(path: Path) -> list[str]:
    return [page.extract_text() for page in PdfReader(path).pages]


def test_report_of_two_trials_has_every_page(paper_log, paper_log_sosm, tmp_path, capsys):
    out = tmp_path / "cmp.pdf"
    code, _text, err = run(["report", str(paper_log), str(paper_log_sosm), "-o", str(out)],
                          capsys)
    assert code == 0, err
    pages = pdf_text(out)
    titles = ["Trial summary", "Image plane", "Pixel error", "Joints", "Torques and velocity",
              "Controller internals", "Sliding condition"]
    assert len(pages) == len(titles)
    for page, title in zip(pages, titles, strict=True):
        assert title in page
    assert "RMS pixel error, last 10 s (px)" in pages[0]
    assert "sosm-friction" in pages[0] and "paper-sosm" in pages[0]
    assert "u (px)" in pages[1] and "t (s)" in pages[2]


def test_report_of_a_friction_sweep(sweep_log, tmp_path, capsys):
    out = tmp_path / "sweep.pdf"
    code, _, err = run(["report", str(sweep_log), "-o", str(out)], capsys)
    assert code == 0, err
    pages = pdf_text(out)
    assert "Friction sweep" in pages[-1] and "rejected" in pages[-1]


def test_bad_log_leaves_no_pdf(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a log")
    out = tmp_path / "bad.pdf"
    code, _, err = run(["report", str(bad), "-o", str(out)], capsys)
    assert code == 2 and err.startswith("vsctl: error: ") and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == [bad]


def test_export_writes_one_table_per_channel_with_units(short_log, tmp_path, capsys):
    out = tmp_path / "tables"
    code, _, err = run(["export", str(short_log), "-O", str(out)], capsys)
    assert code == 0, err
    enc = pd.read_csv(out / "rig_encoder.csv")
    assert {"tick", "t [s]", "counts_1 [counts]", "counts_2 [counts]", "q_1 [rad]",
            "q_2 [rad]", "qd_1 [rad/s]", "qd_2 [rad/s]"} <= set(enc)
    log = read_log(short_log)
    qd_2 = log.channel(S.TOPIC_ENCODER)["qd"][:, 1]
    assert enc["qd_2 [rad/s]"].to_numpy().tolist() == qd_2.tolist()
    text = (out / "rig_encoder.csv").read_text().splitlines()[1].split(",")
    assert all(float(x) == float(repr(float(x))) and x == repr(float(x))
               for x in text if "." in x or "e" in x)  # the shortest repr that round-trips
    assert (out / "controller_state.csv").exists() and (out / "rig_events.csv").exists()
    code, _, err = run(["export", str(short_log), "-O", str(out)], capsys)
    assert code == 2 and "--force" in err
    code, _, err = run(["export", str(short_log), "-O", str(out), "--format", "parquet"],
                       capsys)
    assert code == 0, err
    assert len(pd.read_parquet(out / "rig_torque.parquet")) == len(enc)


def test_demo_runs_end_to_end(tmp_path, capsys):
    code, out, err = run(["demo", "-O", str(tmp_path)], capsys)
    assert code == 0, err
    folder = next(tmp_path.iterdir())
    names = {p.name for p in folder.iterdir()}
    assert {"circle-sosm-friction.mcap", "circle-sosm.mcap", "friction-sweep.mcap",
            "presliding.mcap", "friction.toml", "report.pdf"} <= names
    assert "reproduces the firmware" in out and "report.pdf" in out
