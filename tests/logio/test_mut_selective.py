"""The selective read (:mod:`vsctl.logio.selective`) against the ``mcap`` library: small logs
written here — by vsctl's writer (channels before the first chunk) and by the mcap library
(channels inside the chunks) — read with a selection and compared with what ``mcap``'s own
reader gives, cut by hand to the topics (``fnmatch``) and to the closed rig-time window. The
trial start t0 is known by construction (each topic with its own publish-time offset from its
rig time, so the rule that picks t0 shows); events lie in chunks that are neither the first nor
the last; log times lag publish times by unequal delays. Fast (tens of milliseconds a read) and
without tests/conftest.py's simulated logs. Written for the mutants cosmic-ray made of the
module (docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import fnmatch
import io
import json
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from vsctl.errors import LogError
from vsctl.logio import index as ix
from vsctl.logio import schemas as S
from vsctl.logio.reader import scan
from vsctl.logio.scanner import ScanResult
from vsctl.logio.select import selection
from vsctl.logio.writer import LogWriter, TrialMetadata
from vsctl.samples import Received, TickBlock

from .test_mut_scanner import records, resealed, where

NS = 1_000_000_000
T0 = 1_765_000_000_123_456_789
PD_INIT_S = 0.35
# (rig time, code) of the trial's events: the middle two in chunks neither first nor last
EVENTS = [(0.0, "trial-start"), (0.7, "saturation"), (1.25, "invalid-frame"),
          (1.31, "saturation"), (2.0, "trial-end")]
# log time − publish time of each topic's k-th message (ns): unequal, never negative
DELAY = {S.TOPIC_ENCODER: lambda k: 1_000_000 * (k % 5), S.TOPIC_TORQUE: lambda k: 3_000_000,
         S.TOPIC_CAMERA: lambda k: 40_000_000, S.TOPIC_EVENTS: lambda k: 0}

Row = tuple[int, int, int, bytes]  # log time, publish time, sequence, payload
Message = tuple[str, float, int, int, int, bytes]  # topic, t, log, publish, sequence, payload


def trial(offsets: dict[str, int] | None = None,
          delay: dict[str, Callable[[int], int]] | None = None) -> list[Message]:
    """A 2 s trial's messages in rig-time order: encoder every 10 ms from 0 to 2 s, torque
    5 ms after each of the first 200, camera every 33 ms from 2 ms, and EVENTS. ``offsets``:
    each topic's publish time − (T0 + t), 0 for a topic not named; ``delay``: log time −
    publish time of each topic's k-th message (DELAY by default)."""
    offsets = offsets or {}
    delay = delay or DELAY
    rows: list[tuple[float, int, str, dict[str, Any]]] = []
    for k in range(201):
        rows.append((k / 100, 0, S.TOPIC_ENCODER, {"tick": 10 * k, "t": k / 100,
                                                    "counts": [k, -3 * k]}))
    for k in range(200):
        rows.append((k / 100 + 0.005, 1, S.TOPIC_TORQUE, {"tick": 10 * k + 5,
                                                          "t": k / 100 + 0.005}))
    for k in range(60):
        t = round(0.002 + 0.033 * k, 6)
        rows.append((t, 2, S.TOPIC_CAMERA, {"frame": k, "t": t, "xs": [k, 2 * k]}))
    for t, code in EVENTS:
        rows.append((t, 3, S.TOPIC_EVENTS, {"t": t, "level": "info", "code": code,
                                            "text": code}))
    rows.sort(key=lambda r: (r[0], r[1]))
    seen: dict[str, int] = {}
    out: list[Message] = []
    for t, _, topic, body in rows:
        k = seen.get(topic, 0)
        seen[topic] = k + 1
        publish = T0 + round(t * NS) + offsets.get(topic, 0)
        out.append((topic, t, publish + delay[topic](k), publish, 100 + k,
                    json.dumps(body).encode()))
    return out


def rig_config(pd: Any = PD_INIT_S) -> dict[str, Any]:
    return {"rates": {"control_hz": 1000.0}, "trajectory": {"pd_init_s": pd}}


def by_vsctl(path: Path, messages: list[Message], experiment: str = "visual-servo",
             config: dict[str, Any] | None = None) -> Path:
    """The messages through vsctl's writer (chunks every 0.1 s of rig time; channels, schemas
    and metadata before the first chunk). Publish time is T0 + t there."""
    meta = TrialMetadata(experiment, "rig", "rig", rig_config() if config is None else config,
                         started_at_ns=T0)
    topics = tuple(dict.fromkeys(m[0] for m in messages))
    with open(path, "wb") as f:
        w = LogWriter(f, meta, topics=topics, flush_interval_s=0.1)
        w.take(TickBlock.of(received=[Received(topic, t, data, log, seq)
                                      for topic, t, log, _, seq, data in messages]))
        w.finish()
    return path


def trial_metadata(experiment: str = "visual-servo",
                   config: dict[str, Any] | None = None) -> dict[str, str]:
    return {"format": S.FORMAT, "experiment": experiment,
            "rig_config": json.dumps(rig_config() if config is None else config)}


def by_library(path: Path, messages: list[Message], *, chunk_size: int = 1500,
               meta: dict[str, str] | None = None) -> Path:
    """The messages through the mcap library's writer (its own chunking; schemas and channels
    inside the first chunk, the trial's metadata before it)."""
    f = io.BytesIO()
    w = Writer(f, chunk_size=chunk_size, compression=CompressionType.NONE)
    w.start(profile="", library="test-writer")
    w.add_metadata(S.TRIAL_METADATA, trial_metadata() if meta is None else meta)
    ids: dict[str, int] = {}
    for topic, _, log, publish, seq, data in messages:
        if topic not in ids:
            sid = w.register_schema(topic, "jsonschema", b"{}")
            ids[topic] = w.register_channel(topic, "json", sid)
        w.add_message(ids[topic], log_time=log, data=data, publish_time=publish, sequence=seq)
    w.finish()
    path.write_bytes(f.getvalue())
    return path


def mcap_rows(path: Path) -> dict[str, list[Row]]:
    """Every message per topic, as mcap's reader gives it (file order)."""
    out: dict[str, list[Row]] = {}
    with open(path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append(
                (m.log_time, m.publish_time, m.sequence, bytes(m.data)))
    return out


def expected(path: Path, globs: tuple[str, ...], a: float | None, b: float | None,
             t0: int = T0) -> dict[str, list[Row]]:
    """mcap's messages of the topics ``globs`` match (all when empty) with publish time in
    [t0 + a, t0 + b] (closed; None: no bound)."""
    lo = None if a is None else t0 + round(a * NS)
    hi = None if b is None else t0 + round(b * NS)
    out = {}
    for topic, rows in mcap_rows(path).items():
        if globs and not any(fnmatch.fnmatchcase(topic, g) for g in globs):
            continue
        kept = [r for r in rows if (lo is None or r[1] >= lo) and (hi is None or r[1] <= hi)]
        if kept:
            out[topic] = kept
    return out


def got(result: ScanResult) -> dict[str, list[Row]]:
    """The messages a read kept, per topic (channels it emptied left out)."""
    return {ch.topic: list(zip(ch.log_time.tolist(), ch.publish_time.tolist(),
                               ch.sequence.tolist(), ch.data, strict=True))
            for ch in result.channels.values() if len(ch)}


def no_summary(path: Path, out: Path) -> Path:
    """A copy whose footer points to no summary (summary start 0): read linearly, whole."""
    data = bytearray(path.read_bytes())
    at = where(bytes(data), Opcode.FOOTER)[0]
    struct.pack_into("<Q", data, at + 9, 0)
    out.write_bytes(bytes(data))
    return out


def trial_end_s(path: Path, t0: int = T0) -> float:
    return (max(r[1] for rows in mcap_rows(path).values() for r in rows) - t0) / NS


WINDOWS = [  # (--from, --to, a, b): the window's ends on this trial, in seconds
    ("0.5", "1.25", 0.5, 1.25),
    ("start", "0.3", 0.0, 0.3),
    ("end-0.45", None, 1.55, 2.0),
    ("saturation", "saturation+0.2", 0.7, 0.9),
    ("invalid-frame-0.05", "trial-end", 1.2, 2.0),
    ("pd-end", "pd-end+0.1", PD_INIT_S, PD_INIT_S + 0.1),
    (None, "0.0205", 0.0, 0.0205),
]


@pytest.fixture(scope="module", params=["vsctl", "library", "no-summary"])
def log(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    where_ = tmp_path_factory.mktemp("sel")
    if request.param == "vsctl":
        return by_vsctl(where_ / "v.mcap", trial())
    path = by_library(where_ / "l.mcap", trial())
    return path if request.param == "library" else no_summary(path, where_ / "n.mcap")


@pytest.mark.parametrize(("frm", "to", "a", "b"), WINDOWS)
@pytest.mark.parametrize("globs", [(), ("/rig/e*",), ("/rig/camera", "/rig/to*")],
                         ids=["all", "glob", "two"])
def test_a_window_reads_what_mcaps_reader_finds_in_it(log, frm, to, a, b, globs):
    result = scan(log, select=selection(globs, frm, to))
    want = expected(log, globs, a, b)
    assert got(result) == want
    w = result.window
    assert w is not None
    assert (w.from_s, w.to_s) == pytest.approx((a, b), abs=1e-12)
    assert w.trial_end_s == trial_end_s(log) == 2.0
    assert (w.from_text, w.to_text) == (frm or "start", to or "end")
    q = result.quality
    assert q.complete and q.problems == [] and q.crc_failures == []
    assert result.selected == (None if not globs else frozenset(
        t for t in mcap_rows(log) if any(fnmatch.fnmatchcase(t, g) for g in globs)))
    kept = [r for rows in want.values() for r in rows]
    assert q.messages_read == len(kept)
    assert q.seconds_read == (max(r[0] for r in kept) - min(r[0] for r in kept)) / NS
    if log.name == "n.mcap":
        assert q.selection_note == ("the file has no intact summary: every chunk read, then "
                                    "cut to the selection")
    else:
        assert q.selection_note is None
        assert q.chunks_skipped > 0 and q.chunks_read + q.chunks_skipped == q.chunks_expected


def test_the_window_is_closed_at_both_ends(log):
    result = scan(log, select=selection((S.TOPIC_ENCODER,), "0.5", "1.25"))
    enc = got(result)[S.TOPIC_ENCODER]
    assert [json.loads(r[3])["t"] for r in (enc[0], enc[-1])] == [0.5, 1.25]
    assert len(enc) == 76


def test_the_topics_a_command_decodes_narrow_the_selection(log):
    result = scan(log, topics={S.TOPIC_ENCODER, S.TOPIC_EVENTS},
                  select=selection(("/rig/*",), "0.6", "1.4"))
    assert got(result) == expected(log, (S.TOPIC_ENCODER, S.TOPIC_EVENTS), 0.6, 1.4)
    assert result.selected == {S.TOPIC_ENCODER, S.TOPIC_EVENTS}


def chunk_channels(path: Path) -> list[set[str]]:
    """The topics each chunk holds, as the summary's chunk index says (file order)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    topic = {cid: ch.topic for cid, ch in summary.channels.items()}
    return [{topic[c] for c in ci.message_index_offsets}
            for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)]


@pytest.mark.parametrize("writer", [by_vsctl, by_library], ids=["vsctl", "library"])
def test_a_topic_selection_reads_exactly_the_chunks_that_hold_its_topics(tmp_path, writer):
    path = writer(tmp_path / "t.mcap", trial())
    holding = [S.TOPIC_EVENTS in c for c in chunk_channels(path)]
    assert 3 <= sum(holding) < len(holding)
    result = scan(path, select=selection(("/rig/ev*",)))
    q = result.quality
    assert (q.chunks_read, q.chunks_skipped) == (sum(holding), len(holding) - sum(holding))
    assert q.complete and q.selection_note is None and result.window is None
    assert got(result) == expected(path, (S.TOPIC_EVENTS,), None, None)
    assert result.selected == {S.TOPIC_EVENTS}
    assert q.messages_read == len(EVENTS)
    assert q.seconds_read == 2.0  # the events' log times: 0 s to 2 s, no delay


def test_a_torn_file_places_the_window_on_the_whole_trial_not_on_the_topics_selected(
        tmp_path):
    """Without an intact summary the trial's end and events are the whole log's, as through
    the chunk index: the selected camera ends before the trial, and has no events."""
    path = by_library(tmp_path / "l.mcap", trial())
    flat = no_summary(path, tmp_path / "n.mcap")
    for p in (path, flat):
        result = scan(p, topics={S.TOPIC_CAMERA},
                      select=selection((S.TOPIC_CAMERA,), "saturation", "end"))
        assert result.window is not None and result.window.trial_end_s == 2.0
        assert got(result) == expected(path, (S.TOPIC_CAMERA,), 0.7, 2.0)


def test_the_trial_start_is_taken_from_the_encoder_then_the_events_torque_camera(tmp_path):
    """Each topic published at its own offset from T0 + t: the encoder's gives t0; without
    encoder messages the events', then the torque's, then the camera's."""
    offsets = {S.TOPIC_ENCODER: 0, S.TOPIC_EVENTS: 2_000_000, S.TOPIC_TORQUE: -1_500_000,
               S.TOPIC_CAMERA: 700_000}
    order = [S.TOPIC_ENCODER, S.TOPIC_EVENTS, S.TOPIC_TORQUE, S.TOPIC_CAMERA]
    for n, first in enumerate(order):
        msgs = [m for m in trial(offsets) if m[0] in order[n:]]
        path = by_library(tmp_path / f"o{n}.mcap", msgs)
        t0 = T0 + offsets[first]
        result = scan(path, select=selection((), "0.4", "1.2"))
        assert got(result) == expected(path, (), 0.4, 1.2, t0=t0), first
        assert result.window is not None
        assert result.window.trial_end_s == pytest.approx(trial_end_s(path, t0), abs=1e-12)


def with_first(topic: str, body: bytes | None, offsets: dict[str, int]) -> list[Message]:
    """The trial with ``topic``'s first message's payload replaced (None: left out)."""
    msgs = trial(offsets)
    i = next(i for i, m in enumerate(msgs) if m[0] == topic)
    if body is None:
        return msgs[:i] + msgs[i + 1:]
    return [*msgs[:i], (*msgs[i][:5], body), *msgs[i + 1:]]


@pytest.mark.parametrize(("body", "t0_from"), [
    (b'{"tick": 0}', S.TOPIC_EVENTS),  # no t: the next topic's first message
    (b'{"tick": 0, "t": true}', S.TOPIC_EVENTS),  # a boolean is no time
    (b'{"tick": 0, "t": "0"}', S.TOPIC_EVENTS),
    (b'[0.0]', S.TOPIC_EVENTS),  # not an object
    (b'{"t": ', S.TOPIC_EVENTS),  # not JSON
    (b'{"tick": 0, "t": 0}', S.TOPIC_ENCODER),  # an integer t is a time
])
def test_the_trial_start_skips_a_first_message_without_a_numeric_t(tmp_path, body, t0_from):
    offsets = {S.TOPIC_ENCODER: 0, S.TOPIC_EVENTS: 2_000_000}
    path = by_library(tmp_path / "f.mcap", with_first(S.TOPIC_ENCODER, body, offsets))
    result = scan(path, select=selection((S.TOPIC_TORQUE,), "0.5", "0.8"))
    assert got(result) == expected(path, (S.TOPIC_TORQUE,), 0.5, 0.8, t0=T0 + offsets[t0_from])


@pytest.mark.parametrize("flat", [False, True], ids=["index", "no-summary"])
def test_a_log_without_a_rig_time_cannot_be_windowed(tmp_path, flat):
    msgs = [(*m[:5], b'{"tick": 1}') for m in trial()]
    path = by_library(tmp_path / "x.mcap", msgs)
    path = no_summary(path, tmp_path / "n.mcap") if flat else path
    with pytest.raises(LogError, match=r"^.*x?\.mcap: no message with a rig time t: a window "
                                       r"cannot be placed$"):
        scan(path, select=selection((), "0.5", None))


@pytest.mark.parametrize("event", [b'{"t": 0.7, "level": "info"}', b'{"code": "x"}',
                                   b'{"t": "soon", "code": "x"}', b'[1]', b'{"t": 0.7, "cod'])
def test_an_event_without_a_time_and_a_code_is_refused(tmp_path, event):
    msgs = trial()
    i = [k for k, m in enumerate(msgs) if m[0] == S.TOPIC_EVENTS][2]
    msgs[i] = (*msgs[i][:5], event)
    path = by_library(tmp_path / "e.mcap", msgs)
    with pytest.raises(LogError, match=r"e\.mcap: an event on /rig/events has no rig time t "
                                       r"and code: a window cannot be placed by events$"):
        scan(path, select=selection((), "1.0", None))


@pytest.mark.parametrize(("experiment", "config", "message"), [
    ("friction-sweep", rig_config(), "a friction-sweep trial has no PD initialisation"),
    ("visual-servo", {"rates": {}}, "a visual-servo trial has no PD initialisation"),
    ("visual-servo", {"trajectory": []}, "a visual-servo trial has no PD initialisation"),
    ("visual-servo", rig_config("0.35"), "a visual-servo trial has no PD initialisation"),
    ("visual-servo", "{not json", "a visual-servo trial has no PD initialisation"),
    (None, rig_config(), r"a \? trial has no PD initialisation"),
])
def test_pd_end_needs_a_visual_servo_trial_with_a_numeric_pd_init(tmp_path, experiment,
                                                                    config, message):
    meta = {"format": S.FORMAT,
            "rig_config": config if isinstance(config, str) else json.dumps(config)}
    if experiment is not None:
        meta["experiment"] = experiment
    for flat in (False, True):
        path = by_library(tmp_path / "p.mcap", trial(), meta=meta)
        path = no_summary(path, tmp_path / "n.mcap") if flat else path
        with pytest.raises(LogError, match=r"--from pd-end: " + message +
                           r" \(pd-end is for visual-servo trials\)$"):
            scan(path, select=selection((), "pd-end", None))


def test_pd_end_is_the_trials_own_pd_init_an_integer_too(tmp_path):
    path = by_library(tmp_path / "p.mcap", trial(),
                      meta={"format": S.FORMAT, "experiment": "visual-servo",
                            "rig_config": json.dumps(rig_config(1))})
    result = scan(path, select=selection((S.TOPIC_ENCODER,), "pd-end", "pd-end+0.25"))
    assert result.window is not None and (result.window.from_s, result.window.to_s) == (1, 1.25)
    assert got(result) == expected(path, (S.TOPIC_ENCODER,), 1.0, 1.25)


def const(ms: float) -> Callable[[int], int]:
    return lambda k: round(ms * 1_000_000)


# every topic at its own constant delay, so the least and greatest are seen in any chunk
LAGGING = {S.TOPIC_ENCODER: const(2), S.TOPIC_TORQUE: const(3), S.TOPIC_CAMERA: const(40),
           S.TOPIC_EVENTS: const(1)}  # a recorder behind the rig: every delay > 0
AHEAD = {S.TOPIC_ENCODER: const(-2), S.TOPIC_TORQUE: const(-3), S.TOPIC_CAMERA: const(-40),
         S.TOPIC_EVENTS: const(-1)}  # log times before publish times: every delay < 0
MIXED = {S.TOPIC_ENCODER: const(-2), S.TOPIC_TORQUE: const(3), S.TOPIC_CAMERA: const(40),
         S.TOPIC_EVENTS: const(-5)}


@pytest.mark.parametrize("delays", [LAGGING, AHEAD, MIXED], ids=["lagging", "ahead", "mixed"])
@pytest.mark.parametrize("edge", ["start", "end"])
def test_the_search_starts_at_the_chunks_the_index_log_times_put_in_the_window(
        tmp_path, monkeypatch, delays, edge):
    """The chunk search starts where the index's log times could hold the window: a chunk
    whose log times meet [from + least delay, to + greatest delay], the delays (log − publish
    time, and 0) of the messages; a window's end placed at a chunk's log-time edge."""
    path = by_vsctl(tmp_path / "d.mcap", trial(delay=delays))
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    index = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    seen = [r[0] - r[1] for rows in mcap_rows(path).values() for r in rows]
    dlo, dhi = min(0, *seen), max(0, *seen)
    # the window's start exactly on the 8th chunk's last log time (the chunk is in), or its
    # end 1 ns before the 12th chunk's first (the chunk is out)
    if edge == "start":
        lo = index[8].message_end_time - dlo
        a, b = (lo - T0) / NS, 1.6
        assert T0 + round(a * NS) == lo
    else:
        hi = index[12].message_start_time - dhi - 1
        a, b = 0.3, (hi - T0) / NS
        assert T0 + round(b * NS) == hi
    calls = []
    real = ix.plan

    def plan(summary, wanted, lo_ns, hi_ns, decode, guess):
        calls.append((lo_ns, hi_ns, [guess(c) for c in summary.chunks]))
        return real(summary, wanted, lo_ns, hi_ns, decode, guess)

    monkeypatch.setattr(ix, "plan", plan)
    result = scan(path, select=selection((), str(a), str(b)))
    assert got(result) == expected(path, (), a, b)
    ((lo_ns, hi_ns, guessed),) = calls
    assert (lo_ns, hi_ns) == (T0 + round(a * NS), T0 + round(b * NS))
    want = [c.message_end_time >= lo_ns + dlo and c.message_start_time <= hi_ns + dhi
            for c in index]
    assert guessed == want
    assert 0 < sum(want) < len(want)


@pytest.mark.parametrize("nth", [0, -1], ids=["first", "last"])
def test_a_damaged_chunk_the_search_decodes_is_named_as_a_whole_read_names_it(tmp_path, nth):
    """A probed chunk (the first, the last) whose records length claims 40 bytes more than
    its record holds: the same damage as the linear read finds, and the window placed on
    what that read finds (the trial's end of the chunks before a damaged last one), the other
    chunks' messages kept."""
    path = by_vsctl(tmp_path / "v.mcap", trial())
    data = bytearray(path.read_bytes())
    at = [p for p, op, _ in records(bytes(data)) if op == Opcode.CHUNK][nth]
    (name_len,) = struct.unpack_from("<I", data, at + 9 + 28)
    length_at = at + 9 + 32 + name_len
    (length,) = struct.unpack_from("<Q", data, length_at)
    struct.pack_into("<Q", data, length_at, length + 40)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    whole = scan(bad)
    damage = [p for p in whole.quality.problems if p.startswith(f"chunk at byte {at} ")]
    assert damage == [f"chunk at byte {at} has records running past the chunk record"]
    result = scan(bad, select=selection((), "0.05", "end"))
    q = result.quality
    assert [p for p in q.problems if p.startswith("chunk at")] == damage
    n = len([op for _, op, _ in records(bytes(data)) if op == Opcode.CHUNK])
    assert q.selection_note == (f"chunk {nth % n}, which places the window, is damaged: every "
                                "chunk read, then cut to the selection")
    assert result.window is not None and whole.window is None
    assert result.window.trial_end_s == (max(r[1] for rows in got(whole).values()
                                             for r in rows) - T0) / NS
    assert got(result) == {t: [r for r in rows if r[1] >= T0 + 50_000_000]
                           for t, rows in got(whole).items()}


def test_no_chunk_is_decompressed_twice(tmp_path, monkeypatch):
    """Chunks decoded while planning are merged into the read, not decoded again (a log of
    vsctl's writer: its channel records are before the first chunk)."""
    from vsctl.logio import scanner, selective

    path = by_vsctl(tmp_path / "v.mcap", trial())
    bodies: list[bytes] = []
    for module in (scanner, selective):
        real = module.read_chunk

        def counting(body, *args, real=real, **kwargs):
            bodies.append(bytes(body[:24]))  # its start and end times and its size
            return real(body, *args, **kwargs)

        monkeypatch.setattr(module, "read_chunk", counting)
    result = scan(path, select=selection((), "0.6", "1.3"))
    assert len(bodies) == len(set(bodies)) == result.quality.chunks_read
    assert got(result) == expected(path, (), 0.6, 1.3)


@pytest.mark.parametrize("start", [100, 104, 108, 112])  # the camera's first tick
@pytest.mark.parametrize("register", ["up front", "at its first message", "its schema earlier"])
@pytest.mark.parametrize(("globs", "frm", "to"), [
    ((S.TOPIC_CAMERA,), None, None), ((), "1.5", "1.8"), ((S.TOPIC_CAMERA,), "1.5", "1.8"),
    ((S.TOPIC_ENCODER,), None, None)])
def test_channels_whose_records_are_in_chunks_of_other_topics_are_read(tmp_path, start,
                                                                        register, globs, frm,
                                                                        to):
    """The mcap library writes schema and channel records into the open chunk: a camera
    starting at 1 s has its record in the first chunk (registered up front, a chunk of
    encoder messages only) or in a middle one — neither holds what the selection needs, and
    both are read, so that every channel is known (no message lost, no channel reported as
    differing from the summary); so is a chunk holding only its schema's record."""
    f = io.BytesIO()
    w = Writer(f, chunk_size=500, compression=CompressionType.NONE)
    w.start(profile="", library="test-writer")
    w.add_metadata(S.TRIAL_METADATA, trial_metadata())
    sid = w.register_schema("s", "jsonschema", b"{}")
    enc = w.register_channel(S.TOPIC_ENCODER, "json", sid)
    cam = w.register_channel(S.TOPIC_CAMERA, "json", sid) if register == "up front" else None
    cam_sid = sid
    for k in range(200):
        at = T0 + k * 10_000_000
        w.add_message(enc, at, json.dumps({"t": k / 100}).encode(), at, k)
        if k == 50 and register == "its schema earlier":
            cam_sid = w.register_schema("camera", "jsonschema", b'{"type": "object"}')
        if k >= start:
            if cam is None:
                cam = w.register_channel(S.TOPIC_CAMERA, "json", cam_sid)
            w.add_message(cam, at, json.dumps({"t": k / 100, "frame": k}).encode(), at, k)
    w.finish()
    path = tmp_path / "late.mcap"
    path.write_bytes(f.getvalue())
    result = scan(path, select=selection(globs, frm, to))
    q = result.quality
    assert q.problems == [] and q.complete
    assert got(result) == expected(path, globs, None if frm is None else float(frm),
                                   None if to is None else float(to))
    camera = next(c for c in result.channels.values() if c.topic == S.TOPIC_CAMERA)
    assert camera.schema_name == ("camera" if register == "its schema earlier" else "s")


def test_a_chunks_channel_record_the_summary_names_otherwise_is_damage(tmp_path):
    """The summary's /rig/torque renamed /rig/torquf (sorting after it) and resealed: the
    first chunk's channel record is not the summary's — the chunk is damaged for the search,
    which gives way to a whole read, and the channel differs from the summary."""
    path = by_library(tmp_path / "l.mcap", trial())
    data = path.read_bytes()
    start = struct.unpack_from("<Q", data, where(data, Opcode.FOOTER)[0] + 9)[0]
    channel = next(p for p, op, _ in records(data)
                   if op == Opcode.CHANNEL and p >= start and b"/rig/torque" in data[p:p + 40])
    cid = struct.unpack_from("<H", data, channel + 9)[0]  # id, schema id, topic (length, text)
    at = channel + 9 + 2 + 2 + 4
    assert data[at:at + 11] == b"/rig/torque"
    bad = tmp_path / "renamed.mcap"
    bad.write_bytes(resealed(data[:at] + b"/rig/torquf" + data[at + 11:]))
    differs = f"channel {cid} (/rig/torquf) differs between the data section and the summary"
    topic_only = scan(bad, select=selection((S.TOPIC_ENCODER,)))
    assert topic_only.quality.problems == [differs]
    windowed = scan(bad, select=selection((), "0.5", "1.0"))
    assert windowed.quality.selection_note == ("chunk 0, which places the window, is damaged: "
                                               "every chunk read, then cut to the selection")
    assert windowed.quality.problems == [differs]


def test_the_trials_end_is_the_latest_last_message_of_any_channel(tmp_path):
    """Camera frames written after the encoder's last message (they arrived late), with
    earlier rig times: the file's last chunks hold only those, and the trial's end is the
    encoder's last message, in its own last chunk."""
    msgs = [m for m in trial() if m[0] != S.TOPIC_EVENTS or m[1] < 2.0]  # no event at the end
    late = [m for m in msgs if m[0] == S.TOPIC_CAMERA and m[1] > 1.0]
    msgs = [m for m in msgs if m not in late] + late
    path = by_library(tmp_path / "late.mcap", msgs)
    last = chunk_channels(path)
    assert last[-1] == {S.TOPIC_CAMERA} and last[-2] == {S.TOPIC_CAMERA}
    result = scan(path, select=selection((S.TOPIC_ENCODER,), "end-0.1", None))
    assert result.window is not None and result.window.trial_end_s == 2.0
    assert got(result) == expected(path, (S.TOPIC_ENCODER,), 1.9, 2.0)


def test_the_prelude_walk_stops_at_the_first_chunk_not_at_the_summarys_channels(tmp_path):
    """A small log of the mcap library's writer behind a 12 kB metadata record (its prelude
    is a quarter of the file): the camera registered up front, its channel record in the
    first chunk, which holds only encoder messages. The walk for channel records stops at
    the first chunk; one running on would meet the summary's copies of the channel records
    (as if seen), skip that chunk, and the camera's messages would have no channel."""
    f = io.BytesIO()
    w = Writer(f, chunk_size=500, compression=CompressionType.NONE)
    w.start(profile="", library="test-writer")
    w.add_metadata(S.TRIAL_METADATA, trial_metadata())
    w.add_metadata("padding", {"x": "0" * 12_000})
    sid = w.register_schema("s", "jsonschema", b"{}")
    enc = w.register_channel(S.TOPIC_ENCODER, "json", sid)
    cam = w.register_channel(S.TOPIC_CAMERA, "json", sid)
    for k in range(200):
        at = T0 + k * 10_000_000
        w.add_message(enc, at, json.dumps({"t": k / 100}).encode(), at, k)
        if k >= 100:
            w.add_message(cam, at, json.dumps({"t": k / 100, "frame": k}).encode(), at, k)
    w.finish()
    path = tmp_path / "padded.mcap"
    path.write_bytes(f.getvalue())
    data = path.read_bytes()
    first = next(p for p, op, _ in records(data) if op == Opcode.CHUNK)
    summary = struct.unpack_from("<Q", data, where(data, Opcode.FOOTER)[0] + 9)[0]
    assert summary < 8 * first  # 9 × the prelude's end reaches past the summary's start
    assert chunk_channels(path)[0] == {S.TOPIC_ENCODER}
    result = scan(path, select=selection((S.TOPIC_CAMERA,)))
    q = result.quality
    assert q.problems == [] and q.complete
    assert got(result) == expected(path, (S.TOPIC_CAMERA,), None, None)
    assert len(got(result)[S.TOPIC_CAMERA]) == 100


def prelude_damaged(path: Path, kind: str) -> tuple[Path, int]:
    """vsctl's log with its second prelude channel record damaged, the file's size and every
    other record kept: its body cut after the id ("eof": the next field finds no byte), one
    byte into the schema id ("short") or one byte short of its last field ("meta"), the rest
    of the record an unknown-opcode record; or a byte of its topic not UTF-8 ("utf8").
    Returns the copy and the record's offset."""
    data = bytearray(path.read_bytes())
    first = next(p for p, op, _ in records(bytes(data)) if op == Opcode.CHUNK)
    at, n = [(p, n) for p, op, n in records(bytes(data)) if op == Opcode.CHANNEL and p < first][1]
    if kind == "meta":  # its id and schema id, an empty topic and encoding, 3 of the 4 bytes
        # of its metadata's length; then a record of opcode 0x00, whose first byte would
        # complete that length (as 0) for a read that runs past the record
        body = bytes(data[at + 9:at + 13]) + bytes(4 + 4 + 3)
        struct.pack_into("<BQ", data, at, Opcode.CHANNEL, len(body))
        data[at + 9:at + 9 + len(body)] = body
        struct.pack_into("<BQ", data, at + 9 + len(body), 0x00, n - len(body) - 9)
    elif kind == "utf8":
        assert data[at + 9 + 8:at + 9 + 9] == b"/"
        data[at + 9 + 8] = 0xFF  # the topic's first byte
    else:
        cut = {"eof": 2, "short": 3}[kind]
        struct.pack_into("<BQ", data, at, Opcode.CHANNEL, cut)
        struct.pack_into("<BQ", data, at + 9 + cut, 0x80, n - cut - 9)
    out = path.with_name(f"{kind}.mcap")
    out.write_bytes(bytes(data))
    return out, at


@pytest.mark.parametrize(("kind", "why"), [("eof", "EndOfFile"), ("short", "error"),
                                           ("meta", "error"), ("utf8", "UnicodeDecodeError")])
def test_a_damaged_prelude_channel_record_is_named_not_raised(tmp_path, kind, why):
    """A prelude channel record the mcap library cannot read (EndOfFile, struct.error,
    UnicodeDecodeError; a body whose fields would read whole with one byte past the record):
    the selective read names it as the whole read does, the data section's CRC failed, its
    channel's messages not read, the others' as mcap reads the undamaged log — and it reads
    every chunk to look for that channel's record (none is skipped)."""
    good = by_vsctl(tmp_path / "v.mcap", trial())
    bad, at = prelude_damaged(good, kind)
    named = f"an unreadable channel record at byte {at} ({why})"
    assert named in scan(bad).quality.problems
    for globs, frm, to, a, b in (((S.TOPIC_ENCODER,), None, None, None, None),
                                 ((), "0.5", "1.0", 0.5, 1.0)):
        result = scan(bad, select=selection(globs, frm, to))
        q = result.quality
        assert named in q.problems and q.crc_failures == ["the data section fails its CRC"]
        assert q.chunks_skipped == 0
        want = expected(good, globs, a, b)
        want.pop(S.TOPIC_EVENTS, None)  # the damaged record's channel
        assert got(result) == want
