"""Is vsctl's own MCAP reader worth keeping? It against the ``mcap`` library, on speed and on
damage, in one run (docs/log-format.md, "Why vsctl has its own reader").

Speed — the paper's 30 s trial (``firmware_logs/sim-circle-sosm-friction.mcap`` by default)
read into numpy columns, every field of every channel:

* **vsctl** — ``read_log`` and every channel's ``columns`` (CRCs of every chunk, the summary and
  the data section checked; every value held to its channel's schema);
* **mcap, seeking** — ``mcap.reader.make_reader(f, validate_crcs=...)`` on the file (it reads
  the summary and its chunk indexes), ``iter_messages(log_time_order=False)``, one
  ``orjson.loads`` a message, then ``numpy.asarray`` of each field's values: no value checked
  against a schema;
* **mcap, parsed** — the seeking reader with chunk CRCs, each message parsed, no columns made
  (what "iterates and parses every message" costs);
* **mcap, streaming** — ``mcap.reader.NonSeekingReader`` (reads the file front to back, as
  vsctl does; with ``validate_crcs=True`` the chunk and data-section CRCs are checked), also in
  file order (``log_time_order=False``: in log-time order it would hold every message first).

CPU times (the machine is shared: wall times follow the load). *warm*: in one process after a
first read, the collector then frozen (``gc.freeze()``, as the vsctl program does after numba's
first call: without it every collection of the library's 120 902 message dicts walks numba's
objects too), best of ``--repeat``; *cold*: a fresh process (from bytecode), its whole CPU: the
interpreter, the reader's import and its first read (vsctl's including numba's start and its
cached kernels' loading), best of ``--repeat`` fresh processes run in turn.

Writing — the log's messages written again from their JSON (the container's work: records,
chunks, indexes, CRCs, zstd), by the mcap library's ``Writer`` and by vsctl's ``McapSink``, and
zstd alone on the same bytes (the library compresses at zstd's level 3, vsctl at level 1).

Damage — copies of the log with one fault each, read by each reader:

* truncated — the file cut at 60 % of its length (a recorder killed mid-trial);
* bad CRC — one bit of a chunk's ``uncompressed_crc`` field flipped (its data intact);
* damaged chunk — 64 bytes of a chunk's compressed records zeroed;
* one bit flipped — in the middle of a chunk's compressed records.

For each: what the reader does (an exception, and how many messages it had yielded before it;
or the messages it read and whether they equal the intact file's).

    python benchmarks/mcap_reader_choice.py [LOG] [--repeat N]
"""

from __future__ import annotations

import argparse
import gc
import os
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import orjson
from mcap.reader import NonSeekingReader, make_reader
from trees import with_bytecode

from vsctl.logio.reader import read_log

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "firmware_logs" / "sim-circle-sosm-friction.mcap"

Columns = dict[str, dict[str, Any]]


def columns_of(rows: dict[str, list[Any]]) -> Columns:
    """Each topic's messages as one numpy array per field (lists of numbers become (N, k))."""
    out: Columns = {}
    for topic, msgs in rows.items():
        keys = list(msgs[0]) if msgs else []
        out[topic] = {k: np.asarray([m.get(k) for m in msgs]) for k in keys}
    return out


def vsctl_columns(path: Path, rows: dict[str, list[Any]] | None = None) -> tuple[int, str]:
    log = read_log(path)
    n = 0
    for ch in log.channels.values():
        _ = ch.columns
        n += len(ch)
    return n, log.quality.damage() or "complete"


def _rows(messages: Any, rows: dict[str, list[Any]]) -> dict[str, list[Any]]:
    for _schema, channel, message in messages:
        rows.setdefault(channel.topic, []).append(orjson.loads(message.data))
    return rows


def mcap_seeking(path: Path, crcs: bool, rows: dict[str, list[Any]] | None = None) -> Columns:
    """``rows``: filled as messages are read (what was read when the library raised)."""
    with open(path, "rb") as f:
        return columns_of(_rows(make_reader(f, validate_crcs=crcs)
                                .iter_messages(log_time_order=False), {} if rows is None
                                else rows))


def mcap_streaming(path: Path, crcs: bool, rows: dict[str, list[Any]] | None = None
                   ) -> Columns:
    with open(path, "rb") as f:
        return columns_of(_rows(NonSeekingReader(f, validate_crcs=crcs)
                                .iter_messages(log_time_order=False),
                                {} if rows is None else rows))


def mcap_parsed(path: Path, rows: dict[str, list[Any]] | None = None) -> dict[str, list[Any]]:
    """The messages iterated and parsed, no columns: the seeking reader with chunk CRCs."""
    with open(path, "rb") as f:
        return _rows(make_reader(f, validate_crcs=True).iter_messages(log_time_order=False),
                     {} if rows is None else rows)


READERS: dict[str, Callable[..., Any]] = {
    "vsctl read_log + columns": vsctl_columns,
    "mcap seeking, CRCs not checked": lambda p, rows=None: mcap_seeking(p, False, rows),
    "mcap seeking, chunk CRCs checked": lambda p, rows=None: mcap_seeking(p, True, rows),
    "mcap streaming, CRCs checked": lambda p, rows=None: mcap_streaming(p, True, rows),
}
# timed, not put through the damage (the same reader as "seeking, chunk CRCs checked")
PARSED = "mcap seeking, CRCs, parsed (no columns)"

# a fresh process: import the reader, read once (what a command pays the first time)
_COLD = """
import sys, time
kind = sys.argv[2]
if kind == "vsctl":
    from vsctl.logio.reader import read_log
    def read(p):
        log = read_log(p)
        for ch in log.channels.values():
            _ = ch.columns
else:
    import numpy as np, orjson
    from mcap.reader import NonSeekingReader, make_reader
    def read(p):
        rows = {}
        with open(p, "rb") as f:
            reader = (make_reader(f, validate_crcs=True) if kind == "seeking"
                      else NonSeekingReader(f, validate_crcs=True))
            for _s, ch, m in reader.iter_messages(log_time_order=False):
                rows.setdefault(ch.topic, []).append(orjson.loads(m.data))
        for msgs in rows.values():
            for k in msgs[0]:
                np.asarray([x.get(k) for x in msgs])
read(sys.argv[1])
print(time.process_time())  # CPU of the whole process: interpreter, imports, the read
"""


def warm(path: Path, repeat: int) -> dict[str, float]:
    """Best of ``repeat`` in-process reads of each reader, taken in turn."""
    readers = {**READERS, PARSED: mcap_parsed}
    for read in readers.values():
        read(path)  # first read: imports, numba's kernels loaded
    # as the vsctl program does after numba's first call: the collector no longer walks
    # numba's objects on each pass, which would otherwise tax the library's 120 902 dicts
    gc.collect()
    gc.freeze()
    best = dict.fromkeys(readers, float("inf"))
    for _ in range(repeat):
        for name, read in readers.items():
            t = time.process_time()
            read(path)
            best[name] = min(best[name], time.process_time() - t)
    return best


def cold(path: Path, repeat: int) -> dict[str, float]:
    """Best of ``repeat`` fresh processes of each reader, in turn."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    kinds = {"vsctl": "vsctl read_log + columns", "seeking": "mcap seeking, chunk CRCs checked",
             "streaming": "mcap streaming, CRCs checked"}
    best = dict.fromkeys(kinds.values(), float("inf"))
    for _ in range(repeat):
        for kind, name in kinds.items():
            out = subprocess.run([sys.executable, "-c", _COLD, str(path), kind], env=env,
                                 capture_output=True, text=True, check=True).stdout
            best[name] = min(best[name], float(out.split()[-1]))
    return best


def _messages(path: Path) -> tuple[list[Any], list[Any], list[tuple[int, int, int, int, bytes]]]:
    """The log's schemas, channels and messages (channel id, log time, publish time,
    sequence, JSON bytes) in file order."""
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    msgs = []
    with open(path, "rb") as f:
        for schema, channel, m in NonSeekingReader(f).iter_messages():
            if schema is not None:
                schemas[schema.id] = schema
            channels[channel.id] = channel
            msgs.append((channel.id, m.log_time, m.publish_time, m.sequence, m.data))
    return list(schemas.values()), list(channels.values()), msgs


def write_cpu(path: Path, repeat: int) -> dict[str, float]:
    """CPU of writing the log's messages again, their JSON given (the container's work only):
    with the mcap library's ``Writer`` (chunks of the log's mean uncompressed size, its zstd
    at the library's level, which it does not let a caller choose; chunk and data CRCs) and
    with vsctl's ``McapSink`` (a chunk every 100 ms of log time, its records packed here and
    taken by ``add_packed``, as vsctl's writers give them; zstd level ``ZSTD_LEVEL``);
    and zstd alone on the same bytes at both levels, to tell the containers' work from the
    compressor's."""
    import io

    import zstandard
    from mcap.writer import CompressionType, Writer

    from vsctl.logio.mcap_sink import ZSTD_LEVEL, McapSink

    schemas, channels, msgs = _messages(path)
    raw = sum(len(m[4]) + 31 for m in msgs)
    chunk_size = raw // max(1, len(_chunks(path.read_bytes())))

    def with_mcap() -> None:
        w = Writer(io.BytesIO(), chunk_size=chunk_size, compression=CompressionType.ZSTD,
                   enable_data_crcs=True)
        w.start(profile="", library="bench")
        sid = {sc.id: w.register_schema(sc.name, sc.encoding, sc.data) for sc in schemas}
        ids = {ch.id: w.register_channel(ch.topic, ch.message_encoding, sid[ch.schema_id])
               for ch in channels}
        for cid, lt, pt, seq, data in msgs:
            w.add_message(ids[cid], lt, data, pt, seq)
        w.finish()

    def with_vsctl() -> None:
        sink = McapSink(io.BytesIO(), profile="", library="bench")
        sid = {sc.id: sink.register_schema(sc.name, sc.encoding, sc.data) for sc in schemas}
        ids = {ch.id: sink.register_channel(ch.topic, ch.message_encoding, sid[ch.schema_id])
               for ch in channels}
        head = struct.Struct("<BQHIQQ").pack  # a Message record: opcode 0x05, length, …
        first = 0
        while first < len(msgs):  # a chunk per 100 ms of log time, its records packed here
            last = first
            while last < len(msgs) and msgs[last][1] - msgs[first][1] < 100_000_000:
                last += 1
            batch = msgs[first:last]
            records = [head(0x05, 22 + len(d), ids[c], q, lt, pt) + d for c, lt, pt, q, d in batch]
            sizes = np.array([len(r) for r in records], dtype=np.int64)
            sink.add_packed(b"".join(records), np.array([ids[m[0]] for m in batch]),
                            np.array([m[1] for m in batch]), np.cumsum(sizes) - sizes)
            sink.flush()
            first = last
        sink.finish()

    blob = b"".join(m[4] for m in msgs)
    parts = [blob[i:i + chunk_size] for i in range(0, len(blob), chunk_size)]

    def zstd_at(level: int) -> Callable[[], None]:
        c = zstandard.ZstdCompressor(level=level)
        return lambda: [c.compress(p) for p in parts] and None

    jobs = {"mcap Writer": with_mcap, "vsctl McapSink": with_vsctl,
            f"zstd alone, level {ZSTD_LEVEL} (vsctl's)": zstd_at(ZSTD_LEVEL),
            "zstd alone, level 3 (zstandard's default)": zstd_at(3)}
    best = dict.fromkeys(jobs, float("inf"))
    for _ in range(repeat):
        for name, job in jobs.items():
            t = time.process_time()
            job()
            best[name] = min(best[name], time.process_time() - t)
    return best


def _chunks(data: bytes) -> list[tuple[int, int]]:
    """(offset, length) of every chunk record, from the summary's chunk indexes."""
    import io

    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    return sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)


def damaged_copies(data: bytes) -> dict[str, bytes]:
    chunks = _chunks(data)
    start, length = chunks[len(chunks) // 2]
    records = start + 1 + 8 + 8 + 8 + 8 + 4  # opcode, length, start/end time, size, CRC
    records += 4 + int.from_bytes(data[records:records + 4], "little")  # compression string
    records += 8  # records' length; the compressed records follow
    middle = (records + start + 1 + 8 + length) // 2
    crc = start + 1 + 8 + 8 + 8 + 8
    out = {"truncated at 60 %": data[:int(len(data) * 0.6)]}
    b = bytearray(data)
    b[crc] ^= 0x01
    out["bad CRC (a chunk's uncompressed_crc)"] = bytes(b)
    b = bytearray(data)
    b[middle:middle + 64] = bytes(64)
    out["damaged chunk (64 bytes zeroed)"] = bytes(b)
    b = bytearray(data)
    b[middle] ^= 0x10
    out["one bit flipped in a chunk"] = bytes(b)
    return out


def _same(a: Columns, b: Columns) -> bool:
    if a.keys() != b.keys():
        return False
    for topic in a:
        if a[topic].keys() != b[topic].keys():
            return False
        for k in a[topic]:
            x, y = a[topic][k], b[topic][k]
            if x.shape != y.shape or not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                return False
    return True


def damage(path: Path) -> list[tuple[str, str, str]]:
    """(fault, reader, outcome) for every damaged copy and reader."""
    data = path.read_bytes()
    intact = {name: read(path) for name, read in READERS.items() if name.startswith("mcap")}
    rows: list[tuple[str, str, str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for fault, blob in damaged_copies(data).items():
            p = Path(tmp) / "damaged.mcap"
            p.write_bytes(blob)
            for name, read in READERS.items():
                partial: dict[str, list[Any]] = {}
                try:
                    got = read(p, partial)
                except Exception as err:  # what the library raises is the finding
                    text = str(err).splitlines()[0] if str(err) else ""
                    n = sum(len(m) for m in partial.values())
                    outcome = f"raises {type(err).__name__} after {n} messages: {text[:50]}"
                else:
                    if name.startswith("vsctl"):
                        n, what = got
                        outcome = f"{n} messages, {what[:90]}"
                    else:
                        n = sum(len(next(iter(c.values()), [])) for c in got.values())
                        same = "same as intact" if _same(got, intact[name]) else "DIFFERENT"
                        outcome = f"{n} messages, no error: {same}"
                rows.append((fault, name, outcome))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", nargs="?", type=Path, default=LOG)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--parts", default="warm,cold,write,damage",
                    help="which to run, comma-separated (default: all)")
    args = ap.parse_args()
    parts = set(args.parts.split(","))
    with_bytecode(ROOT)
    size = args.log.stat().st_size
    print(f"{args.log} ({size / 1e6:.1f} MB), load {os.getloadavg()[0]:.1f}, "
          f"{os.cpu_count()} cores")
    if "cold" in parts:  # first: a fresh process each, before this one holds anything
        c = cold(args.log, args.repeat)
        base = c["vsctl read_log + columns"]
        print(f"cold, a fresh process: CPU of the whole process (interpreter, import, first "
              f"read), best of {args.repeat} (s):")
        for name, s in c.items():
            print(f"  {name:40s} {s:6.3f}  {s / base:5.2f}×")
    if "write" in parts:
        wr = write_cpu(args.log, args.repeat)
        print(f"writing the log's messages again, their JSON given, CPU best of "
              f"{args.repeat} (s):")
        for name, s in wr.items():
            print(f"  {name:42s} {s:6.3f}")
    if "warm" in parts:
        w = warm(args.log, args.repeat)
        base = w["vsctl read_log + columns"]
        print(f"warm, in-process (collector frozen after the first reads), CPU best of "
              f"{args.repeat} (s, and against vsctl):")
        for name, s in w.items():
            print(f"  {name:40s} {s:6.3f}  {s / base:5.2f}×")
    print(f"load {os.getloadavg()[0]:.1f}")
    if "damage" not in parts:
        return 0
    print("\ndamage (what each reader does):")
    last = None
    for fault, name, outcome in damage(args.log):
        if fault != last:
            print(f"  {fault}:")
            last = fault
        print(f"    {name:40s} {outcome}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
