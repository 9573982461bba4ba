"""What a command reads of a log (:mod:`vsctl.logio.select`), without a log: times parsed
from the command line's strings, topic globs, and windows resolved on trials given by hand —
each rule at its edge (0 s, the trial's end, 1 ns past it, an empty window) and each error's
whole text. Written for the mutants cosmic-ray made of the module (docs/testing.md,
"Mutation testing with cosmic-ray")."""

from __future__ import annotations

import dataclasses

import pytest

from vsctl.errors import ConfigError, LogError
from vsctl.logio.select import (
    NAMED,
    Selection,
    TimeSpec,
    TrialTimes,
    Window,
    parse_time,
    resolve,
    selection,
    split_globs,
)

EVENTS = ((0.0, "trial-start"), (1.5, "saturation"), (2.25, "invalid-frame"),
          (4.0, "saturation"), (9.5, "trial-end"))
SERVO = TrialTimes(10.0, EVENTS, 0.75, "visual-servo")
SWEEP = TrialTimes(10.0, EVENTS, None, "friction-sweep")


@pytest.mark.parametrize(("text", "anchor", "offset"), [
    ("12.5", None, 12.5), (" 3 ", None, 3.0), ("-2", None, -2.0), ("1e1", None, 10.0),
    ("end", "end", 0.0), ("end-10", "end", -10.0), ("pd-end+2", "pd-end", 2.0),
    ("start+.5", "start", 0.5), ("end-3.", "end", -3.0), ("saturation-0.5", "saturation", -0.5),
    ("invalid-frame", "invalid-frame", 0.0), ("a_b.c-d+1.25", "a_b.c-d", 1.25),
    ("x9", "x9", 0.0),
])
def test_a_time_is_seconds_or_a_name_with_an_optional_offset(text, anchor, offset):
    spec = parse_time("--to", text)
    assert spec == TimeSpec("--to", text, anchor, offset)
    assert spec.shown() == f"--to {text}"


@pytest.mark.parametrize("text", ["inf", "-inf", "nan", "Infinity"])
def test_a_time_must_be_a_finite_number_of_seconds(text):
    with pytest.raises(ConfigError, match=rf"^--from {text}: expected a finite number of "
                                          r"seconds$"):
        parse_time("--from", text)


@pytest.mark.parametrize("text", ["", "5s", "+end", "9end", "end+", "end+-1",
                                  "end 2", "-end", "end+1e3"])
def test_anything_else_is_refused_with_what_is_expected(text):
    with pytest.raises(ConfigError) as err:
        parse_time("--to", text)
    assert str(err.value) == (f"--to {text}: expected seconds from the trial start, or start, "
                              "end, pd-end or an event code, with an optional +S/-S offset")


def test_topic_globs_are_split_on_commas_stripped_and_kept_once_in_order():
    assert split_globs([]) == ()
    assert split_globs(["/rig/*, /sim/truth", " /rig/* ", "/a,/b,/a"]) == (
        "/rig/*", "/sim/truth", "/a", "/b")
    for bad in ("/rig/*,", ",/a", "/a,,/b", " "):
        with pytest.raises(ConfigError) as err:
            split_globs(["/x", bad])
        assert str(err.value) == f"--topics {bad!r}: an empty topic pattern"


def test_a_selection_from_the_command_lines_strings():
    sel = selection(["/rig/e*,/rig/camera"], "1.5", "end-1")
    assert sel == Selection(("/rig/e*", "/rig/camera"), TimeSpec("--from", "1.5", None, 1.5),
                            TimeSpec("--to", "end-1", "end", -1.0))
    assert selection() == Selection((), None, None)
    assert selection(end="2").start is None and selection(start="2").end is None
    assert (selection(start="2").start, selection(end="2").end) == (
        TimeSpec("--from", "2", None, 2.0), TimeSpec("--to", "2", None, 2.0))


def test_a_selection_is_windowed_by_either_end_and_everything_with_neither_nor_topics():
    a = TimeSpec("--from", "1", None, 1.0)
    cases = {Selection(): (False, True), Selection(("/a",)): (False, False),
             Selection(start=a): (True, False), Selection(end=a): (True, False),
             Selection(("/a",), a, a): (True, False)}
    for sel, (windowed, everything) in cases.items():
        assert (sel.windowed, sel.everything) == (windowed, everything), sel


def test_globs_select_the_topics_they_match_and_a_glob_matching_none_is_refused():
    available = ["/rig/encoder", "/rig/events", "/rig/camera", "/sim/truth"]
    assert Selection().matching(available, "x.mcap") == set(available)
    assert Selection(("/rig/e*", "/sim/*")).matching(available, "x.mcap") == {
        "/rig/encoder", "/rig/events", "/sim/truth"}
    assert Selection(("/rig/camera",)).matching(available, "x.mcap") == {"/rig/camera"}
    with pytest.raises(LogError) as err:
        Selection(("/rig/*", "/lab/*")).matching(available, "x.mcap")
    assert str(err.value) == ("x.mcap: --topics /lab/*: matches no topic of the log (it has "
                              "/rig/camera, /rig/encoder, /rig/events, /sim/truth)")


def window(start: str | None, end: str | None, times: TrialTimes = SERVO) -> Window:
    return resolve(selection((), start, end), times, "t.mcap")


@pytest.mark.parametrize(("start", "end", "a", "b"), [
    (None, None, 0.0, 10.0), ("2", None, 2.0, 10.0), (None, "3", 0.0, 3.0),
    ("start", "end", 0.0, 10.0), ("start+1", "end-1", 1.0, 9.0),
    ("pd-end", "pd-end+0.25", 0.75, 1.0), ("saturation", "saturation+1", 1.5, 2.5),
    ("invalid-frame-0.25", "trial-end", 2.0, 9.5), ("trial-start", "0.5", 0.0, 0.5),
    ("0", "end", 0.0, 10.0), ("9.999", None, 9.999, 10.0),
])
def test_a_window_is_resolved_on_the_trials_own_times(start, end, a, b):
    w = window(start, end)
    assert (w.from_s, w.to_s, w.trial_end_s) == (a, b, 10.0)
    assert (w.from_text, w.to_text) == (start or "start", end or "end")


def test_a_window_end_a_nanosecond_past_the_trial_is_the_trials_end():
    w = window("1", "10.000000001")
    assert (w.from_s, w.to_s) == (1.0, 10.0) and w.to_end
    w = window("1", "end+0.000000001")
    assert w.to_s == 10.0


@pytest.mark.parametrize(("start", "end", "message"), [
    ("-0.000001", None, r"--from -0.000001 is -0.000 s, before the trial start \(0 s\)"),
    ("start-1", None, r"--from start-1 is -1.000 s, before the trial start \(0 s\)"),
    ("10", None, r"--from 10 is 10.000 s, not before the trial's end \(10.000 s\)"),
    ("end", None, r"--from end is 10.000 s, not before the trial's end \(10.000 s\)"),
    (None, "10.0000000011", r"--to 10.0000000011 is 10.000 s, after the trial's end "
                            r"\(10.000 s\)"),
    (None, "end+1", r"--to end\+1 is 11.000 s, after the trial's end \(10.000 s\)"),
    ("2", "2", r"the window is empty: --from 2 \(2.000 s\) is not before --to 2 \(2.000 s\)"),
    ("3", "saturation", r"the window is empty: --from 3 \(3.000 s\) is not before --to "
                        r"saturation \(1.500 s\)"),
    (None, "-1", r"the window is empty: the trial start \(0.000 s\) is not before --to -1 "
                 r"\(-1.000 s\)"),
    (None, "0", r"the window is empty: the trial start \(0.000 s\) is not before --to 0 "
                r"\(0.000 s\)"),
    ("10.5", None, r"--from 10.5 is 10.500 s, not before the trial's end \(10.000 s\)"),
])
def test_a_window_outside_the_trial_or_empty_is_refused(start, end, message):
    with pytest.raises(LogError, match=rf"^t\.mcap: {message}$"):
        window(start, end)


def test_the_trial_end_in_the_empty_window_message_when_no_to_is_given():
    short = TrialTimes(2.0, (), None, "presliding")
    w = resolve(Selection(start=TimeSpec("--from", "1.999", None, 1.999)), short, "s.mcap")
    assert (w.from_s, w.to_s) == (1.999, 2.0)


def test_an_event_names_its_first_occurrence_and_a_missing_name_lists_those_there_are():
    assert window("saturation", None).from_s == 1.5  # not 4.0
    with pytest.raises(LogError) as err:
        window("landing+1", None)
    assert str(err.value) == ("t.mcap: --from landing+1: no event 'landing' in the log (names: "
                              "start, end, pd-end, invalid-frame, saturation, trial-end, "
                              "trial-start)")
    assert NAMED == ("start", "end", "pd-end")
    empty = TrialTimes(5.0, (), None, "presliding")
    with pytest.raises(LogError) as err:
        resolve(selection((), None, "stop"), empty, "e.mcap")
    assert str(err.value) == ("e.mcap: --to stop: no event 'stop' in the log (names: start, "
                              "end, pd-end)")


def test_pd_end_is_refused_for_a_trial_without_a_pd_initialisation():
    with pytest.raises(LogError) as err:
        window(None, "pd-end+1", SWEEP)
    assert str(err.value) == ("t.mcap: --to pd-end+1: a friction-sweep trial has no PD "
                              "initialisation (pd-end is for visual-servo trials)")
    assert window("start", "end", SWEEP).to_s == 10.0  # the other names still work
    assert window("saturation", None, SWEEP).from_s == 1.5


def test_a_windows_edges_duration_label_and_record():
    w = Window(0.0, 10.0, 10.0)
    assert (w.from_start, w.to_end, w.whole, w.duration_s) == (True, True, True, 10.0)
    assert (w.from_text, w.to_text) == ("start", "end")
    later = Window(5e-324, 10.0, 10.0)
    assert (later.from_start, later.to_end, later.whole) == (False, True, False)
    early = Window(-1.0, 9.999999, 10.0, "start-1", "9.999999")
    assert (early.from_start, early.to_end, early.whole) == (True, False, False)
    past = Window(1.0, 10.5, 10.0)
    assert past.to_end and past.duration_s == 9.5
    w = Window(1.25, 3.5, 12.0, "saturation", "end-8.5")
    assert w.duration_s == 2.25
    assert w.label() == "1.250–3.500 s of a 12.000 s trial (--from saturation --to end-8.5)"
    assert w.as_dict() == {"from_s": 1.25, "to_s": 3.5, "trial_end_s": 12.0,
                           "from": "saturation", "to": "end-8.5"}


def test_the_selection_types_are_frozen():
    for value in (TimeSpec("--to", "1", None, 1.0), Selection(), Window(0.0, 1.0, 1.0),
                  SERVO):
        field = dataclasses.fields(value)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(value, field, None)


def test_event_codes_sorting_before_and_after_the_named_times_are_events():
    """An event whose code sorts before ``end``, ``pd-end`` or ``start`` is still an event."""
    codes = ("abort", "drift", "enc", "endstop", "pd", "pd-end2", "stall", "start2")
    times = TrialTimes(10.0, tuple((1.0 + k, c) for k, c in enumerate(codes)), 0.5,
                       "visual-servo")
    for k, code in enumerate(codes):
        w = resolve(selection((), code, None), times, "t.mcap")
        assert w.from_s == 1.0 + k, code
    assert resolve(selection((), "end-1", "end"), times, "t.mcap").from_s == 9.0
