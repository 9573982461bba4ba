"""The trial kept in memory (:mod:`vsctl.logio.memory`) against the same file read back: blocks
built by hand through :class:`LogWriter` with a :class:`KeptLog` tap, every channel's times,
sequences, payloads and columns against ``mcap``'s reader and :func:`read_log` of the file —
all channels kept or some, several blocks (the records of each appended at the buffer's end),
a block of no records, events, and the metadata, truth record and attachment. Fast with the JIT
on or off (the simulation tests reach it only through whole trials). Written for a mutation
run (docs/testing.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader

from vsctl.logio import read_log
from vsctl.logio import schemas as S
from vsctl.logio.memory import KeptLog
from vsctl.logio.writer import LogWriter
from vsctl.samples import Event, PixelSample, Received, TickBlock

from .test_mut_bulk_kernels import META, block_of

TRUTH = {"m": [1.5, 2.25]}
TOML = "[rig]\nid = 'é'\n"


def blocks() -> list[TickBlock]:
    """Three blocks of 7, 0 and 5 ticks, with events and frames among them; sequences run on
    across blocks, and joint 2's values differ from joint 1's."""
    out = []
    k0 = 0
    for n, seed in ((7, 1), (0, 2), (5, 3)):
        t = (k0 + np.arange(n)) / 1000.0
        counts = np.array([[3 * k - 11, -7 * k + 2] for k in range(k0, k0 + n)],
                          dtype=np.int64).reshape(n, 2)
        dac = np.array([[k % 5, -(k % 3)] for k in range(k0, k0 + n)],
                       dtype=np.int64).reshape(n, 2)
        irregular = [] if n == 0 else [
            (1, Event(float(t[1]), "info", f"e{seed}", "an event é", {"k": seed})),
            (n - 1, PixelSample(seed, float(t[n - 1]), k0 + n - 1, (100.5 + seed, 7.25),
                                seed != 2))]
        if n == 0:
            irregular = [(0, Event(0.0065, "warning", "empty", "a block of no ticks", None))]
        out.append(block_of(n, t, counts, dac, seed=seed, irregular=irregular, k0=k0))
        k0 += n
    return out


def write(path: Path, keep: tuple[str, ...] | None, rig_toml: str | None = TOML,
          source: list[TickBlock] | None = None) -> tuple[KeptLog, LogWriter]:
    kept = KeptLog(keep)
    with open(path, "wb") as stream:
        writer = LogWriter(stream, META, rig_toml=rig_toml, truth=TRUTH, topics=tuple(S.SCHEMAS),
                           taps=[kept])
        for block in blocks() if source is None else source:
            writer.take(block)
        writer.finish()
    return kept, writer


def by_mcap(path: Path) -> dict[str, list[tuple[int, int, int, bytes]]]:
    out: dict[str, list[tuple[int, int, int, bytes]]] = {}
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(ch.topic, []).append((m.sequence, m.log_time, m.publish_time, m.data))
    return out


def same_columns(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert list(a) == list(b)
    for key in a:
        assert a[key].dtype == b[key].dtype, key
        assert a[key].tolist() == b[key].tolist(), key


@pytest.mark.parametrize("keep", [None, tuple(S.SCHEMAS), (S.TOPIC_TORQUE, S.TOPIC_EVENTS),
                                  (S.TOPIC_CAMERA,), ()])
def test_the_kept_trial_is_the_file_read_back(tmp_path, keep):
    path = tmp_path / "t.mcap"
    kept, writer = write(path, keep)
    log = kept.trial_log(path, writer, TOML)
    ref = by_mcap(path)
    wanted = list(S.SCHEMAS) if keep is None else list(keep)
    assert sorted(log.channels) == sorted(wanted)
    read = read_log(path)
    for topic in wanted:
        ch = log.channels[topic]
        want = ref.get(topic, [])
        assert ch.schema_name == S.SCHEMAS[topic][0]
        assert ch.path == str(path)
        assert ch.sequence.tolist() == [s for s, _, _, _ in want], topic
        assert ch.log_time.tolist() == [t for _, t, _, _ in want], topic
        assert ch.publish_time.tolist() == [p for _, _, p, _ in want], topic
        assert ch.raw == [d for _, _, _, d in want], topic
        same_columns(ch.columns, read.channels[topic].columns)
    assert log.path == path
    assert log.library == read.library == writer.library
    assert log.metadata == read.metadata
    assert log.truth_record == read.truth_record == {"plant": orjson.dumps(TRUTH).decode()}
    assert log.attachments == read.attachments == {"rig.toml": TOML.encode()}
    assert log.complete and log.quality.footer
    assert log.quality.messages_read == sum(len(ref.get(t, [])) for t in wanted)
    times = [t for topic in wanted for _, t, _, _ in ref.get(topic, [])]
    assert log.quality.seconds_read == (
        (max(times) - min(times)) / 1e9 if times else None)
    assert log.events() == read.events() if S.TOPIC_EVENTS in wanted else log.events() == []


def test_the_sequences_are_read_from_all_four_bytes(tmp_path):
    # a rig link's messages carry the rig's sequences: past 255, 65535 and 2^24 they need the
    # record's higher bytes (log time = rig time, as in a simulated trial)
    seqs = [0, 255, 256, 65535, 65536, 0x01020304, 0xFFFFFFFF]
    received = [Received(S.TOPIC_CAMERA, k / 1000, orjson.dumps(
        {"frame": k, "t": k / 1000, "tick": k, "xs": [1.5, 2.5], "valid": True}),
        META.started_at_ns + k * 1_000_000, s) for k, s in enumerate(seqs)]
    path = tmp_path / "seq.mcap"
    kept, writer = write(path, (S.TOPIC_CAMERA,), source=[TickBlock.of(received=received)])
    ch = kept.trial_log(path, writer, None).channels[S.TOPIC_CAMERA]
    assert [s for s, _, _, _ in by_mcap(path)[S.TOPIC_CAMERA]] == seqs
    assert ch.sequence.tolist() == seqs
    assert ch.raw == [r.data for r in received]


def test_without_a_configuration_file_there_is_no_attachment_and_no_records_no_span(tmp_path):
    path = tmp_path / "none.mcap"
    kept, writer = write(path, None, rig_toml=None, source=[TickBlock.of()])
    log = kept.trial_log(path, writer, None)
    read = read_log(path)
    assert log.attachments == read.attachments == {}
    assert sorted(log.channels) == sorted(read.channels) == sorted(S.SCHEMAS)
    assert all(len(ch) == 0 for ch in log.channels.values())
    assert log.quality.messages_read == 0 and log.quality.seconds_read is None
    assert log.t0_ns == 0


def test_a_fresh_kept_log_holds_nothing(tmp_path):
    path = tmp_path / "x.mcap"
    with open(path, "wb") as stream:
        writer = LogWriter(stream, META, topics=(S.TOPIC_ENCODER,))
        writer.finish()
    log = KeptLog().trial_log(path, writer, None)
    assert log.channels == {}
    assert log.quality.messages_read == 0

