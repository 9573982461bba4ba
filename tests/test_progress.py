"""vsctl.progress: the library reports, the command line chooses how it is shown."""

import io

from vsctl import progress
from vsctl.progress import LineReporter, SilentReporter, reporter_for, reporting


def test_without_a_reporter_tasks_show_nothing_and_items_pass_through(capsys):
    assert list(progress.tracked(range(5), "counting", 5)) == [0, 1, 2, 3, 4]
    assert capsys.readouterr() == ("", "")


def test_plain_lines_report_a_long_task_when_it_ends():
    stream = io.StringIO()
    with reporting(LineReporter(stream)), progress.task("work", 10, "case") as bar:
        for _ in range(10):
            bar.advance()
        bar.start = 0.0  # type: ignore[attr-defined]  # pretend it ran long
    line = stream.getvalue()
    assert line.startswith("work: 10 cases in ") and line.count("\n") == 1
    assert line.rstrip().endswith("cases/s")


def test_a_short_task_says_nothing_unless_verbose():
    quiet_stream, verbose_stream = io.StringIO(), io.StringIO()
    with reporting(LineReporter(quiet_stream)):
        list(progress.tracked(range(100), "quick", 100, "tick"))
    with reporting(LineReporter(verbose_stream, verbose=True)):
        list(progress.tracked(range(100), "quick", 100, "tick"))
    assert quiet_stream.getvalue() == ""
    lines = verbose_stream.getvalue().splitlines()
    assert [ln.split()[1] for ln in lines[:10]] == [str(p) for p in range(10, 101, 10)]
    assert lines[-1].startswith("quick: 100 ticks in ")


def test_a_task_in_trial_seconds_reports_its_speed_against_real_time():
    stream = io.StringIO()
    with reporting(LineReporter(stream)), progress.task("simulating", 3.0, "s") as bar:
        bar.advance(3.0)
        bar.start = 0.0  # type: ignore[attr-defined]  # pretend it ran long
    assert stream.getvalue().startswith("simulating: 3 s of trial in ")
    assert stream.getvalue().rstrip().endswith("× real time")


def test_quiet_wins_and_a_terminal_gets_a_bar():
    assert isinstance(reporter_for(quiet=True, verbose=False, tty=True), SilentReporter)
    assert isinstance(reporter_for(quiet=False, verbose=True, tty=False), LineReporter)
    assert type(reporter_for(quiet=False, verbose=False, tty=True)).__name__ == "BarReporter"


def test_the_bar_shows_rate_and_time_left():
    stream = io.StringIO()
    with reporting(progress.BarReporter(stream)), progress.task("sweep", 4, "case") as bar:
        bar.advance(2)
        bar.bar.refresh()  # type: ignore[attr-defined]
        shown = stream.getvalue()
    assert "sweep" in shown and "2/4" in shown and "case/s" in shown and "<" in shown


def test_a_step_without_units_says_only_how_long_it_took():
    stream = io.StringIO()
    with reporting(LineReporter(stream, verbose=True)), progress.task("drawing", None, ""):
        pass
    assert stream.getvalue().startswith("drawing: done in ") and stream.getvalue().count("\n") == 1


def test_counts_read_as_english():
    assert [progress.count(n, u) for n, u in ((8, "phase"), (1, "phase"), (2, "log"),
                                             (6, "table"), (4, "case"), (2.5, "s"), (0, "log"))
            ] == ["8 phases", "1 phase", "2 logs", "6 tables", "4 cases", "2.5 s", "0 logs"]
    stream = io.StringIO()
    with reporting(LineReporter(stream)), progress.task("demo", 8, "phase") as bar:
        bar.advance(8)
        bar.start = 0.0  # type: ignore[attr-defined]  # pretend it ran long
    assert stream.getvalue().startswith("demo: 8 phases in ")
    assert "/s" not in stream.getvalue()  # eight phases: no rate
