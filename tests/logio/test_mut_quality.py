"""The damage report of a read (:mod:`vsctl.logio.quality`), on reads described by hand: when a
read is complete (each condition alone spoils it, a selection's skipped chunks count), each
phrase the one warning line is made of, written out in full, and who is told of a damaged
read. Written for the survivors of a mutation run (docs/testing.md)."""

from __future__ import annotations

import pytest

from vsctl.logio.quality import DAMAGED_EXIT, DamageWatch, ReadQuality, _watchers, notice


def test_the_exit_status_of_a_damaged_read():
    assert DAMAGED_EXIT == 3


def test_a_read_with_its_footer_and_nothing_wrong_is_complete():
    assert ReadQuality("a", footer=True).complete
    assert ReadQuality("a", footer=True, chunks_read=4, chunks_expected=4).complete
    assert ReadQuality("a", footer=True, chunks_read=3, chunks_skipped=1,
                       chunks_expected=4).complete
    assert ReadQuality("a", footer=True, chunks_read=0, chunks_expected=0).complete


@pytest.mark.parametrize("spoilt", [
    {"footer": False},
    {"crc_failures": ["chunk at byte 9 fails its CRC"]},
    {"problems": ["a torn record"]},
    {"stopped_at": "byte 9"},
    {"chunks_read": 3, "chunks_expected": 4},  # one chunk neither read nor skipped
    {"chunks_read": 5, "chunks_expected": 4},
    {"chunks_read": 3, "chunks_skipped": 2, "chunks_expected": 4},
    {"chunks_read": 0, "chunks_skipped": 3, "chunks_expected": 4},
])
def test_each_kind_of_damage_alone_makes_a_read_incomplete(spoilt):
    q = ReadQuality("a", **({"footer": True} | spoilt))
    assert not q.complete
    assert q.damage() is not None


def test_a_complete_read_has_no_damage_and_tells_no_one():
    q = ReadQuality("a", footer=True)
    assert q.damage() is None
    seen: list[ReadQuality] = []
    with DamageWatch(seen.append).active() as watch:
        notice(q)
    assert watch.damaged == [] and seen == []


def test_the_damage_phrase_in_full():
    assert ReadQuality("a").damage() == "the file ends early (no footer)"
    assert ReadQuality("a", stopped_at="byte 12 (a torn record)").damage() == (
        "read stopped at byte 12 (a torn record)")  # a stop says more than a missing footer
    assert ReadQuality("a", footer=True, crc_failures=["x"]).damage() == "1 CRC failure (x)"
    assert ReadQuality("a", footer=True, crc_failures=["x", "y"]).damage() == (
        "2 CRC failures (x; y)")
    assert ReadQuality("a", footer=True, crc_failures=["x", "y", "z"]).damage() == (
        "3 CRC failures (x; y; z)")
    assert ReadQuality("a", footer=True, crc_failures=["w", "x", "y", "z"]).damage() == (
        "4 CRC failures (w; x; y, …)")
    assert ReadQuality("a", footer=True, problems=["p", "q", "r", "s"]).damage() == "p; q; r"
    assert ReadQuality("a", footer=True, problems=["p"]).damage() == "p"
    assert ReadQuality("a", stopped_at="byte 3", crc_failures=["x"], problems=["p", "q"]
                       ).damage() == "read stopped at byte 3; 1 CRC failure (x); p; q"
    # a summary that counts more chunks than the file holds, and nothing else wrong
    assert ReadQuality("a", footer=True, chunks_read=1, chunks_expected=2).damage() == (
        "found 1 chunk, the summary counts 2")
    assert ReadQuality("a", footer=True, chunks_read=1, chunks_skipped=2, chunks_expected=4
                       ).damage() == "found 3 chunks, the summary counts 4"
    assert ReadQuality("a", footer=True, chunks_read=5, chunks_expected=4).damage() == (
        "found 5 chunks, the summary counts 4")
    assert ReadQuality("a", footer=True, chunks_read=0, chunks_expected=2).damage() == (
        "found 0 chunks, the summary counts 2")


def test_the_chunks_phrase():
    assert ReadQuality("a", chunks_read=3, chunks_expected=7).chunks_phrase() == (
        "recovered 3 of 7 chunks")
    assert ReadQuality("a", chunks_read=3).chunks_phrase() == (
        "recovered 3 chunks (total unknown)")
    assert ReadQuality("a", chunks_read=3, chunks_skipped=2, chunks_expected=7
                       ).chunks_phrase() == (
        "recovered 3 of 7 chunks (2 not read: outside the selection)")
    assert ReadQuality("a", chunks_read=3, chunks_skipped=1).chunks_phrase() == (
        "recovered 3 chunks (total unknown) (1 not read: outside the selection)")


def test_the_warning_line_in_full():
    q = ReadQuality("/x/t.mcap", chunks_read=2, chunks_expected=5, messages_read=1234,
                    seconds_read=1.23456)
    assert q.warning() == ("/x/t.mcap is damaged: the file ends early (no footer); recovered 2 "
                           "of 5 chunks, 1234 messages (1.235 s); results cover only what was "
                           "read")
    q = ReadQuality("t.mcap", stopped_at="byte 8", chunks_read=0, messages_read=0)
    assert q.warning() == ("t.mcap is damaged: read stopped at byte 8; recovered 0 chunks "
                           "(total unknown), 0 messages; results cover only what was read")
    q = ReadQuality("t.mcap", chunks_read=1, messages_read=5, seconds_read=0.0)
    assert "5 messages (0.000 s);" in q.warning()


def test_a_watch_is_told_each_damaged_read_once_and_only_while_active():
    seen: list[str] = []
    watch = DamageWatch(lambda q: seen.append(q.path))
    before = list(_watchers)
    cut = ReadQuality("a.mcap", chunks_read=1)
    notice(cut)  # not active yet
    with watch.active():
        notice(cut)
        notice(ReadQuality("a.mcap", chunks_read=1))  # the same file, the same damage: once
        notice(ReadQuality("a.mcap", footer=True, crc_failures=["x"]))  # other damage
        notice(ReadQuality("b.mcap", chunks_read=1))  # the same damage, another file
        notice(ReadQuality("c.mcap", footer=True))  # complete
    notice(ReadQuality("d.mcap"))  # no longer active
    assert seen == ["a.mcap", "a.mcap", "b.mcap"]
    assert [(q.path, q.damage()) for q in watch.damaged] == [
        ("a.mcap", "the file ends early (no footer)"), ("a.mcap", "1 CRC failure (x)"),
        ("b.mcap", "the file ends early (no footer)")]
    assert _watchers == before


def test_every_active_watch_is_told_and_one_without_an_echo_collects():
    outer, inner = DamageWatch(), DamageWatch()
    with outer.active(), inner.active():
        notice(ReadQuality("a.mcap"))
    with outer.active():
        notice(ReadQuality("b.mcap"))
    assert [q.path for q in outer.damaged] == ["a.mcap", "b.mcap"]
    assert [q.path for q in inner.damaged] == ["a.mcap"]


def test_a_watch_is_removed_when_its_block_raises():
    before = list(_watchers)
    watch = DamageWatch()
    with pytest.raises(KeyError), watch.active():
        raise KeyError("x")
    assert _watchers == before
    notice(ReadQuality("a.mcap"))
    assert watch.damaged == []


def test_the_lists_of_a_fresh_read_are_its_own():
    a, b = ReadQuality("a"), ReadQuality("b")
    a.crc_failures.append("x")
    a.problems.append("p")
    assert b.crc_failures == [] and b.problems == []
    assert (b.footer, b.chunks_read, b.chunks_expected, b.chunks_skipped, b.messages_read,
            b.seconds_read, b.stopped_at, b.selection_note) == (False, 0, None, 0, 0, None,
                                                                None, None)
