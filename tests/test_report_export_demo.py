"""``vsctl report`` on bad input, ``vsctl export`` and ``vsctl demo`` (the report's pages are
tested in tests/report/)."""

import pandas as pd
from pypdf import PdfReader

from tests.helpers import run
from vsctl.logio import read_log
from vsctl.logio import schemas as S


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


def test_demo_runs_end_to_end_and_its_report_holds_what_it_computed(tmp_path, capsys,
                                                                   monkeypatch):
    """With its friction branch in a process of its own (as on a machine with a free core);
    tests/test_demo.py has its failures and interrupts, and the demo in one process."""
    import vsctl.replay
    from vsctl.analysis.friction import friction_fragment, identify
    from vsctl.demo import FRICTION_TOPICS, JOBS_ENV

    monkeypatch.setenv(JOBS_ENV, "2")

    replayed: list[str] = []  # every open-loop replay, by log name
    real = vsctl.replay.open_loop

    def counted(log, *args, **kwargs):
        replayed.append(log.path.name)
        return real(log, *args, **kwargs)

    monkeypatch.setattr(vsctl.replay, "open_loop", counted)
    code, out, err = run(["demo", "--short", "-O", str(tmp_path)], capsys)
    assert code == 0, err
    # the report uses the demo's replay of the first circle: each circle is replayed once
    assert sorted(replayed) == ["circle-sosm-friction.mcap", "circle-sosm.mcap"]
    folder = next(tmp_path.iterdir())
    names = {p.name for p in folder.iterdir()}
    assert {"circle-sosm-friction.mcap", "circle-sosm.mcap", "friction-sweep.mcap",
            "presliding.mcap", "friction.toml", "report.pdf"} <= names
    assert "INCOMPLETE" not in names  # the mark of an unfinished demo, removed at its end
    assert "reproduces the firmware" in out and "report.pdf" in out
    reader = PdfReader(folder / "report.pdf")
    titles = [item.title for item in reader.outline]
    assert {"Summary", "Sliding condition", "Torque terms", "Static friction map",
            "Pre-sliding fit"} <= set(titles)
    summary = reader.pages[0].extract_text()
    assert "Identified friction" in summary and "better" in summary
    # the other process identified what this one identifies from the logs it wrote
    sweep, pre = folder / "friction-sweep.mcap", folder / "presliding.mcap"
    logs = [read_log(p, topics=FRICTION_TOPICS) for p in (sweep, pre)]
    assert (folder / "friction.toml").read_text("utf-8") == friction_fragment(
        identify(logs), logs[0], [str(sweep), str(pre)])
